//! The loaded controllers of a map and the one step rule of DESIGN 8.
//!
//! [`Controllers::step`] is the whole runtime, a pure function of
//! (memory, inputs, state, goal): the Stop rule first, then the move the
//! table holds for the state, then the water rule. Every lookup is an index
//! into a packed table, so a step costs the same for any map.
//!
//! - Whole grid: one table per goal, entry `pose * 5 + w`. The strategy's
//!   counter is read from `w` ([`crate::synth::counter_for`]): on every
//!   closed-loop state the counter points at the base exactly when the tank
//!   is empty (it advances to GF w > 0 only at the goal when a drop empties
//!   the tank, and back only on a refill), so no counter is stored, and a
//!   goal change keeps a UAV with an empty tank heading home.
//! - Receding horizon: one chain per forest goal and one for the base; the
//!   memory is the region in use. It is kept while the pose stays winning in
//!   it, lowered when the UAV enters an inner band whose game wins the pose,
//!   and chosen afresh from the pose's band when the chain changes (new goal,
//!   empty tank, refill) or the pose is not winning in it.

use crate::error::{Error, Result};
use crate::rh::{ChainResult, Form};
use crate::spec::{Inputs, Poses, water_after};
use crate::synth::{RhFamily, WholeFamily, chain_goals, synthesize_rh, synthesize_whole, workers};
use crate::table::Packed;
use messages::{Action, Cell, Map, UavState, Water};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// Which controllers steer the UAV.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
pub enum ControllerKind {
    /// One whole-grid GR(1) strategy per goal.
    Whole,
    /// Receding-horizon region controllers with the runtime region switch.
    Rh,
}

impl ControllerKind {
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Whole => "whole-grid",
            ControllerKind::Rh => "receding-horizon",
        }
    }
}

/// Water levels per pose in a whole-grid table.
const LEVELS: usize = Water::FULL.0 as usize + 1;

/// One goal's receding-horizon chain as the runtime holds it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChainTable {
    pub goal: Cell,
    /// Game kept per region (`regions[j - 1]`), strict or reach.
    pub forms: Vec<Form>,
    /// Band of each pose of Phi after Algorithm 2.
    pub bands: Vec<u8>,
    /// Region `j` at index `j - 1`: the move per pose where the region wins.
    pub regions: Vec<Packed>,
    pub realizable: Vec<bool>,
}

impl ChainTable {
    pub fn from_chain(c: &ChainResult) -> ChainTable {
        ChainTable {
            goal: c.goal,
            forms: c.regions.iter().map(|r| r.form).collect(),
            bands: c.bands.clone(),
            regions: c
                .regions
                .iter()
                .map(|r| Packed::from_actions(&r.actions))
                .collect(),
            realizable: c.regions.iter().map(|r| r.realizable).collect(),
        }
    }

    /// The move of region `j` at `pose`, if it wins there.
    fn action(&self, j: u8, pose: usize) -> Option<Action> {
        self.regions.get(usize::from(j).checked_sub(1)?)?.get(pose)
    }
}

/// The tables of one map; what the artifact stores.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tables {
    /// Per cell index: the whole-grid strategy of that goal.
    pub whole: Option<Vec<Option<Packed>>>,
    /// Per cell index: the receding-horizon chain of that goal.
    pub rh: Option<Vec<Option<ChainTable>>>,
}

/// The runtime's chains, one per goal, from a family (the mixed one).
pub fn chain_tables(map: &Map, family: &RhFamily) -> Vec<Option<ChainTable>> {
    let mut out = vec![None; map.cell_count()];
    for c in &family.chains {
        out[map.index(c.goal)] = Some(ChainTable::from_chain(c));
    }
    out
}

/// Controller memory between ticks: the receding-horizon chain (cell index
/// + 1, 0 = none) and region in use. Always the default for whole-grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Memory {
    chain: u16,
    region: u8,
}

impl Memory {
    /// The region in use, if any.
    pub fn region(self) -> Option<u8> {
        (self.region > 0).then_some(self.region)
    }
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    pub next: UavState,
    pub dropped: bool,
    pub memory: Memory,
}

/// The controllers of one map: immutable, `Send + Sync`, shared by `Arc`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Controllers {
    map: Map,
    poses: Poses,
    kind: ControllerKind,
    tables: Tables,
}

impl Controllers {
    /// Checks the tables against the map before anything reads them.
    pub fn new(
        map: Map,
        kind: ControllerKind,
        tables: Tables,
    ) -> std::result::Result<Controllers, String> {
        let poses = Poses::new(&map);
        let cells = map.cell_count();
        match kind {
            ControllerKind::Whole => {
                let w = tables.whole.as_ref().ok_or("no whole-grid tables")?;
                if w.len() != cells {
                    return Err(format!("{} whole-grid goals for {cells} cells", w.len()));
                }
                for t in w.iter().flatten() {
                    if !t.is_well_formed() || t.len() != poses.len() * LEVELS {
                        return Err("a whole-grid table of the wrong size".into());
                    }
                }
                if w[map.index(map.base())].is_none() {
                    return Err("no whole-grid table for the base".into());
                }
            }
            ControllerKind::Rh => {
                let r = tables.rh.as_ref().ok_or("no receding-horizon tables")?;
                if r.len() != cells {
                    return Err(format!("{} chains for {cells} cells", r.len()));
                }
                for (i, c) in r.iter().enumerate() {
                    let Some(c) = c else { continue };
                    if !map.contains(c.goal) || map.index(c.goal) != i {
                        return Err(format!("chain of {} filed under cell {i}", c.goal));
                    }
                    if c.bands.len() != poses.len()
                        || c.regions.len() != c.realizable.len()
                        || c.regions.len() != c.forms.len()
                        || c.regions.len() > usize::from(u8::MAX - 1)
                        || c.regions
                            .iter()
                            .any(|t| !t.is_well_formed() || t.len() != poses.len())
                    {
                        return Err(format!("chain of {} has tables of the wrong size", c.goal));
                    }
                }
                if r[map.index(map.base())].is_none() {
                    return Err("no receding-horizon chain for the base".into());
                }
            }
        }
        Ok(Controllers {
            map,
            poses,
            kind,
            tables,
        })
    }

    /// Builds the runtime from freshly synthesized families.
    pub fn from_families(
        map: &Map,
        whole: Option<&WholeFamily>,
        rh: Option<&RhFamily>,
        kind: ControllerKind,
    ) -> Result<Controllers> {
        let tables = Tables {
            whole: whole.map(|w| w.tables.clone()),
            rh: rh.map(|f| chain_tables(map, f)),
        };
        Controllers::new(map.clone(), kind, tables).map_err(|reason| Error::Synthesis {
            goal: map.base(),
            reason,
        })
    }

    pub fn map(&self) -> &Map {
        &self.map
    }

    pub fn poses(&self) -> &Poses {
        &self.poses
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    pub fn tables(&self) -> &Tables {
        &self.tables
    }

    /// Goals this runtime can steer to; any other goal counts as none.
    pub fn supports(&self, goal: Cell) -> bool {
        if !self.map.contains(goal) {
            return false;
        }
        let i = self.map.index(goal);
        match self.kind {
            ControllerKind::Whole => self.tables.whole.as_ref().is_some_and(|w| w[i].is_some()),
            ControllerKind::Rh => self.tables.rh.as_ref().is_some_and(|r| r[i].is_some()),
        }
    }

    /// The chain a receding-horizon runtime uses for `goal`.
    pub fn chain(&self, goal: Cell) -> Option<&ChainTable> {
        if !self.map.contains(goal) {
            return None;
        }
        self.tables.rh.as_ref()?.get(self.map.index(goal))?.as_ref()
    }

    /// One tick of DESIGN 8 (module doc).
    pub fn step(
        &self,
        memory: Memory,
        inputs: Inputs,
        state: UavState,
        goal: Option<Cell>,
    ) -> Step {
        if inputs.forced_stop() {
            return Step {
                next: state,
                dropped: false,
                memory,
            };
        }
        let goal = goal.filter(|&g| self.supports(g));
        let base = self.map.base();
        let target = match goal {
            Some(g) if state.water.0 > 0 => g,
            _ => base,
        };
        let pose = self.poses.find(state.cell, state.heading);
        let (action, memory) = match (pose, self.kind) {
            (None, _) => (None, memory),
            (Some(p), ControllerKind::Whole) => {
                let t = self
                    .tables
                    .whole
                    .as_ref()
                    .and_then(|w| w[self.map.index(goal.unwrap_or(base))].as_ref());
                let w = usize::from(state.water.0).min(LEVELS - 1);
                (t.and_then(|t| t.get(p * LEVELS + w)), Memory::default())
            }
            (Some(p), ControllerKind::Rh) => self.rh_action(memory, p, target),
        };
        // Off the verified domain only (a state outside Phi, or a corrupted
        // sense): keep flying if any legal move exists.
        let action = action.or_else(|| {
            pose.and_then(|p| self.poses.moves(p).next().map(|(a, _)| a))
                .or_else(|| {
                    self.map
                        .moves(state.cell, state.heading)
                        .next()
                        .map(|(a, _, _)| a)
                })
        });
        let Some((cell, heading)) =
            action.and_then(|a| self.map.step(state.cell, state.heading, a))
        else {
            return Step {
                next: state,
                dropped: false,
                memory,
            };
        };
        let (water, dropped) = water_after(base, goal, cell, inputs.drop, state.water);
        Step {
            next: UavState {
                cell,
                heading,
                water,
            },
            dropped,
            memory,
        }
    }

    fn rh_action(&self, memory: Memory, pose: usize, target: Cell) -> (Option<Action>, Memory) {
        let Some(chain) = self.chain(target) else {
            return (None, Memory::default());
        };
        let tag = self.map.index(target) as u16 + 1;
        let band = chain.bands[pose].max(1);
        let wins = |j: u8| chain.action(j, pose).is_some();
        let region = if memory.chain == tag && memory.region > 0 && wins(memory.region) {
            if band < memory.region && wins(band) {
                band
            } else {
                memory.region
            }
        } else {
            band
        };
        (chain.action(region, pose), Memory { chain: tag, region })
    }

    /// Bytes the tables take once packed.
    pub fn table_bytes(&self) -> usize {
        let whole: usize = self
            .tables
            .whole
            .iter()
            .flatten()
            .flatten()
            .map(Packed::byte_len)
            .sum();
        let rh: usize = self
            .tables
            .rh
            .iter()
            .flatten()
            .flatten()
            .map(|c| c.bands.len() + c.regions.iter().map(Packed::byte_len).sum::<usize>())
            .sum();
        whole + rh
    }
}

/// Synthesizes the controllers of `kind` for `map`.
pub fn synthesize(map: &Map, kind: ControllerKind) -> Result<Controllers> {
    let poses = Poses::new(map);
    let clock = crate::synth::NoClock;
    match kind {
        ControllerKind::Whole => {
            let w = synthesize_whole(map, &poses, &clock, workers())?;
            Controllers::from_families(map, Some(&w), None, kind)
        }
        ControllerKind::Rh => {
            let m = synthesize_rh(map, &poses, Form::Mixed, &clock, workers())?;
            Controllers::from_families(map, None, Some(&m), kind)
        }
    }
}

/// Controllers already made in this process, per (map, kind).
static MADE: Mutex<Vec<(Map, ControllerKind, Arc<Controllers>)>> = Mutex::new(Vec::new());

/// The controllers of `kind` for `map`, synthesized once per process and
/// shared (`Send + Sync`): later calls for the same map and kind return the
/// same `Arc`.
pub fn controllers_for(map: &Map, kind: ControllerKind) -> Result<Arc<Controllers>> {
    if let Some(c) = lookup(map, kind) {
        return Ok(c);
    }
    // Synthesize outside the lock; if two threads race, the first one stored wins.
    let made = Arc::new(synthesize(map, kind)?);
    let mut cache = MADE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, _, c)) = cache.iter().find(|(m, k, _)| m == map && *k == kind) {
        return Ok(c.clone());
    }
    cache.push((map.clone(), kind, made.clone()));
    Ok(made)
}

fn lookup(map: &Map, kind: ControllerKind) -> Option<Arc<Controllers>> {
    let cache = MADE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    cache
        .iter()
        .find(|(m, k, _)| m == map && *k == kind)
        .map(|(_, _, c)| c.clone())
}

/// The goals a kind of runtime supports on `map` (for docs and tests).
pub fn goal_cells(map: &Map, kind: ControllerKind) -> Vec<Cell> {
    match kind {
        ControllerKind::Whole => map.cells().filter(|&c| map.is_flyable(c)).collect(),
        ControllerKind::Rh => chain_goals(map),
    }
}
