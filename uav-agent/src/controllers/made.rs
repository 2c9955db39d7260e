//! Where a process's controllers come from: synthesized up front, or one
//! goal at a time on first use, and kept once per (map, kind).

use super::{ChainTable, ControllerKind, Controllers, Family, GoalLoad, GoalSource, GoalTable};
use crate::error::Result;
use crate::rh::{Form, synthesize_chain};
use crate::spec::Poses;
use crate::synth::{
    chain_goals, synthesize_rh_watched, synthesize_whole_watched, whole_goal_table, workers,
};
use crate::work::{NoClock, Unwatched, Watch};
use messages::{Cell, Map};
use std::sync::{Arc, Mutex};

/// Synthesizes the controllers of `kind` for `map`.
pub fn synthesize(map: &Map, kind: ControllerKind) -> Result<Controllers> {
    synthesize_watched(map, kind, workers(), &Unwatched)
}

/// [`synthesize`] on `threads` threads, watched: progress per goal, and a
/// stop between goals ([`crate::Error::Cancelled`]).
pub fn synthesize_watched(
    map: &Map,
    kind: ControllerKind,
    threads: usize,
    watch: &dyn Watch,
) -> Result<Controllers> {
    let poses = Poses::new(map);
    let clock = NoClock;
    match kind {
        ControllerKind::Whole => {
            let w = synthesize_whole_watched(map, &poses, &clock, threads, watch)?;
            Controllers::from_families(map, Some(&w), None, kind)
        }
        ControllerKind::Rh => {
            let m = synthesize_rh_watched(map, &poses, Form::Mixed, &clock, threads, watch)?;
            Controllers::from_families(map, None, Some(&m), kind)
        }
    }
}

/// Synthesizes one goal's controller when a step first needs it: a runtime
/// that pays only for the goals it gets.
#[derive(Debug, Clone, Copy, Default)]
pub struct SynthSource;

impl GoalSource for SynthSource {
    fn load(&self, Family { map, poses, kind }: Family<'_>, goal: Cell) -> GoalLoad {
        if !goal_cells(map, kind).contains(&goal) {
            return Ok(None);
        }
        let t = match kind {
            ControllerKind::Whole => whole_goal_table(map, poses, goal)
                .map_err(|e| e.to_string())?
                .map(GoalTable::Whole),
            ControllerKind::Rh => {
                let c = synthesize_chain(poses, goal, Form::Mixed, &NoClock)
                    .map_err(|e| e.to_string())?;
                Some(GoalTable::Rh(ChainTable::from_chain(&c)))
            }
        };
        Ok(t)
    }
}

/// A runtime that synthesizes each goal on first use.
pub fn lazy_synthesized(map: &Map, kind: ControllerKind) -> Arc<Controllers> {
    Arc::new(Controllers::lazy(map.clone(), kind, Arc::new(SynthSource)))
}

/// Controllers already made in this process, per (map, kind).
static MADE: Mutex<Vec<(Map, ControllerKind, Arc<Controllers>)>> = Mutex::new(Vec::new());

/// The controllers of `kind` for `map`, synthesized once per process and
/// shared (`Send + Sync`): later calls for the same map and kind return the
/// same `Arc`.
pub fn controllers_for(map: &Map, kind: ControllerKind) -> Result<Arc<Controllers>> {
    if let Some(c) = made_before(map, kind) {
        return Ok(c);
    }
    // Synthesize outside the lock; if two threads race, the first one stored wins.
    Ok(keep(map, kind, Arc::new(synthesize(map, kind)?)))
}

/// The controllers of `kind` for `map` made earlier in this process.
pub fn made_before(map: &Map, kind: ControllerKind) -> Option<Arc<Controllers>> {
    let cache = MADE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    cache
        .iter()
        .find(|(m, k, _)| m == map && *k == kind)
        .map(|(_, _, c)| c.clone())
}

/// Keeps `made` as this process's controllers of `kind` for `map` (unless
/// some were kept first: those are returned).
pub fn keep(map: &Map, kind: ControllerKind, made: Arc<Controllers>) -> Arc<Controllers> {
    let mut cache = MADE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, _, c)) = cache.iter().find(|(m, k, _)| m == map && *k == kind) {
        return c.clone();
    }
    cache.push((map.clone(), kind, made.clone()));
    made
}

/// The goals a kind of runtime supports on `map` (for docs and tests).
pub fn goal_cells(map: &Map, kind: ControllerKind) -> Vec<Cell> {
    match kind {
        ControllerKind::Whole => map.cells().filter(|&c| map.is_flyable(c)).collect(),
        ControllerKind::Rh => chain_goals(map),
    }
}
