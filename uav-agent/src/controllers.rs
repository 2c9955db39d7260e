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
use crate::rh::{ChainResult, Form, Range};
use crate::spec::{Inputs, Poses, water_after};
use crate::synth::{
    RhFamily, WholeFamily, chain_goals, synthesize_rh_watched, synthesize_whole_watched, workers,
};
use crate::table::Packed;
use messages::{Action, Cell, Map, UavState, Water};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex, OnceLock};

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
///
/// Region `j`'s table covers the poses of bands `ranges[j - 1]` (its
/// game's domain), listed band by band and in pose order inside a band, so
/// a lookup is a few index reads whatever the map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainTable {
    pub goal: Cell,
    /// Game kept per region (`regions[j - 1]`), strict or reach.
    pub forms: Vec<Form>,
    /// Band of each pose of Phi after Algorithm 2.
    pub bands: Vec<u8>,
    /// Bands each region's game ranged over.
    pub ranges: Vec<Range>,
    /// Region `j` at index `j - 1`: the move per pose of its range where it wins.
    pub regions: Vec<Packed>,
    pub realizable: Vec<bool>,
    /// Derived from `bands`: `start[b]` poses lie in bands below `b`.
    start: Vec<u32>,
    /// Derived from `bands`: a pose's place among the poses of its band.
    slot: Vec<u16>,
}

/// What an artifact stores of a chain (the derived index is rebuilt).
#[derive(Serialize)]
struct ChainWireRef<'a> {
    goal: Cell,
    forms: &'a [Form],
    bands: &'a [u8],
    ranges: &'a [Range],
    regions: &'a [Packed],
    realizable: &'a [bool],
}

#[derive(Deserialize)]
struct ChainWire {
    goal: Cell,
    forms: Vec<Form>,
    bands: Vec<u8>,
    ranges: Vec<Range>,
    regions: Vec<Packed>,
    realizable: Vec<bool>,
}

impl Serialize for ChainTable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        ChainWireRef {
            goal: self.goal,
            forms: &self.forms,
            bands: &self.bands,
            ranges: &self.ranges,
            regions: &self.regions,
            realizable: &self.realizable,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for ChainTable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let w = ChainWire::deserialize(d)?;
        Ok(ChainTable::with_index(
            w.goal,
            w.forms,
            w.bands,
            w.ranges,
            w.regions,
            w.realizable,
        ))
    }
}

impl ChainTable {
    fn with_index(
        goal: Cell,
        forms: Vec<Form>,
        bands: Vec<u8>,
        ranges: Vec<Range>,
        regions: Vec<Packed>,
        realizable: Vec<bool>,
    ) -> ChainTable {
        let top = bands.iter().copied().max().map_or(0, usize::from);
        let mut count = vec![0u32; top + 2];
        let mut slot = Vec::with_capacity(bands.len());
        for &b in &bands {
            slot.push(count[usize::from(b) + 1] as u16);
            count[usize::from(b) + 1] += 1;
        }
        for b in 1..count.len() {
            count[b] += count[b - 1];
        }
        ChainTable {
            goal,
            forms,
            bands,
            ranges,
            regions,
            realizable,
            start: count,
            slot,
        }
    }

    pub fn from_chain(c: &ChainResult) -> ChainTable {
        let mut t = ChainTable::with_index(
            c.goal,
            c.regions.iter().map(|r| r.form).collect(),
            c.bands.clone(),
            c.regions.iter().map(|r| r.range).collect(),
            Vec::new(),
            c.regions.iter().map(|r| r.realizable).collect(),
        );
        t.regions = c
            .regions
            .iter()
            .map(|r| Packed::new(t.range_len(r.range).unwrap_or(0)))
            .collect();
        for r in &c.regions {
            for &(p, a) in &r.actions {
                t.set(r.j, usize::from(p), Some(a));
            }
        }
        t
    }

    /// Poses in bands `lo..=hi`; `None` past the last band.
    fn range_len(&self, (lo, hi): Range) -> Option<usize> {
        let end = *self.start.get(usize::from(hi) + 1)?;
        let begin = *self.start.get(usize::from(lo))?;
        (lo <= hi).then(|| (end - begin) as usize)
    }

    /// Where `pose` sits in region `j`'s table, if in its range.
    fn entry(&self, j: u8, pose: usize) -> Option<usize> {
        let (lo, hi) = *self.ranges.get(usize::from(j).checked_sub(1)?)?;
        let b = *self.bands.get(pose)?;
        if b < lo || b > hi {
            return None;
        }
        Some(
            (self.start[usize::from(b)] - self.start[usize::from(lo)]) as usize
                + usize::from(self.slot[pose]),
        )
    }

    /// The move of region `j` at `pose`, if it wins there.
    pub fn action(&self, j: u8, pose: usize) -> Option<Action> {
        let i = self.entry(j, pose)?;
        self.regions.get(usize::from(j) - 1)?.get(i)
    }

    /// Sets region `j`'s move at `pose` (ignored outside its range).
    pub fn set(&mut self, j: u8, pose: usize, a: Option<Action>) {
        if let Some(i) = self.entry(j, pose) {
            if let Some(t) = self.regions.get_mut(usize::from(j) - 1) {
                t.set(i, a);
            }
        }
    }

    /// The sizes agree with each other and with Phi: what a loaded chain
    /// must satisfy before use.
    pub fn is_well_formed(&self, phi: usize) -> bool {
        self.bands.len() == phi
            && self.regions.len() == self.realizable.len()
            && self.regions.len() == self.forms.len()
            && self.regions.len() == self.ranges.len()
            && self.regions.len() <= usize::from(u8::MAX - 1)
            && self
                .regions
                .iter()
                .zip(&self.ranges)
                .all(|(t, &r)| t.is_well_formed() && self.range_len(r) == Some(t.len()))
    }

    /// Bytes the chain takes once packed.
    pub fn byte_len(&self) -> usize {
        self.bands.len() + self.regions.iter().map(Packed::byte_len).sum::<usize>()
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

/// One goal's controller, of either family.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalTable {
    /// Entry `pose * 5 + w`.
    Whole(Packed),
    Rh(ChainTable),
}

impl GoalTable {
    pub fn byte_len(&self) -> usize {
        match self {
            GoalTable::Whole(t) => t.byte_len(),
            GoalTable::Rh(c) => c.byte_len(),
        }
    }
}

/// Where a lazily loaded runtime finds a goal's controller the first time
/// it is needed: an artifact file read one goal at a time, or synthesis of
/// that one goal.
pub trait GoalSource: Send + Sync + std::fmt::Debug {
    /// The controller of `goal`, `Ok(None)` when the goal has none (an
    /// unrealizable goal, or one the family does not cover).
    fn load(
        &self,
        map: &Map,
        poses: &Poses,
        kind: ControllerKind,
        goal: Cell,
    ) -> std::result::Result<Option<GoalTable>, String>;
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

/// The controllers of one map: `Send + Sync`, shared by `Arc`. Either
/// every goal is held from the start, or each goal's controller comes from
/// a [`GoalSource`] the first time a step needs it (and stays).
#[derive(Debug, Clone)]
pub struct Controllers {
    map: Map,
    poses: Poses,
    kind: ControllerKind,
    /// Per cell index: the goal's controller once known.
    goals: Vec<OnceLock<Option<GoalTable>>>,
    source: Option<Arc<dyn GoalSource>>,
}

impl Controllers {
    /// Checks the tables against the map before anything reads them.
    pub fn new(
        map: Map,
        kind: ControllerKind,
        tables: Tables,
    ) -> std::result::Result<Controllers, String> {
        let cells = map.cell_count();
        let list: Vec<Option<GoalTable>> = match kind {
            ControllerKind::Whole => {
                let w = tables.whole.ok_or("no whole-grid tables")?;
                w.into_iter().map(|t| t.map(GoalTable::Whole)).collect()
            }
            ControllerKind::Rh => {
                let r = tables.rh.ok_or("no receding-horizon tables")?;
                r.into_iter().map(|t| t.map(GoalTable::Rh)).collect()
            }
        };
        if list.len() != cells {
            return Err(format!(
                "{} {} goals for {cells} cells",
                list.len(),
                kind.name()
            ));
        }
        let mut c = Controllers::empty(map, kind, None);
        for (i, t) in list.into_iter().enumerate() {
            if let Some(t) = &t {
                c.check(i, t)?;
            }
            c.goals[i] = OnceLock::from(t);
        }
        if c.goal_table(c.map.base()).is_none() {
            return Err(format!("no {} controller for the base", kind.name()));
        }
        Ok(c)
    }

    /// A runtime that takes each goal's controller from `source` when a step
    /// first needs it.
    pub fn lazy(map: Map, kind: ControllerKind, source: Arc<dyn GoalSource>) -> Controllers {
        Controllers::empty(map, kind, Some(source))
    }

    fn empty(map: Map, kind: ControllerKind, source: Option<Arc<dyn GoalSource>>) -> Controllers {
        let poses = Poses::new(&map);
        let goals = (0..map.cell_count()).map(|_| OnceLock::new()).collect();
        Controllers {
            map,
            poses,
            kind,
            goals,
            source,
        }
    }

    /// A goal's controller fits the map and the family.
    fn check(&self, i: usize, t: &GoalTable) -> std::result::Result<(), String> {
        match (self.kind, t) {
            (ControllerKind::Whole, GoalTable::Whole(t)) => {
                if !t.is_well_formed() || t.len() != self.poses.len() * LEVELS {
                    return Err("a whole-grid table of the wrong size".into());
                }
            }
            (ControllerKind::Rh, GoalTable::Rh(c)) => {
                if !self.map.contains(c.goal) || self.map.index(c.goal) != i {
                    return Err(format!("chain of {} filed under cell {i}", c.goal));
                }
                if !c.is_well_formed(self.poses.len()) {
                    return Err(format!("chain of {} has tables of the wrong size", c.goal));
                }
            }
            _ => {
                return Err(format!(
                    "a controller of another family than {}",
                    self.kind.name()
                ));
            }
        }
        Ok(())
    }

    /// The controller of `goal`, loaded (or synthesized) on first use. A
    /// source that fails is logged once and the goal counts as none.
    pub fn goal_table(&self, goal: Cell) -> Option<&GoalTable> {
        if !self.map.contains(goal) {
            return None;
        }
        let i = self.map.index(goal);
        self.goals[i]
            .get_or_init(|| {
                let src = self.source.as_ref()?;
                match src.load(&self.map, &self.poses, self.kind, goal) {
                    Ok(Some(t)) => match self.check(i, &t) {
                        Ok(()) => Some(t),
                        Err(e) => {
                            tracing::error!(%goal, "controller refused: {e}");
                            None
                        }
                    },
                    Ok(None) => None,
                    Err(e) => {
                        tracing::error!(%goal, "controller not loaded: {e}");
                        None
                    }
                }
            })
            .as_ref()
    }

    /// The goals whose controllers are held now (for tests and reports).
    pub fn loaded_goals(&self) -> Vec<Cell> {
        self.goals
            .iter()
            .enumerate()
            .filter(|(_, g)| g.get().is_some())
            .map(|(i, _)| self.map.cell_at(i))
            .collect()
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

    /// Every goal's tables (a lazy runtime loads them all first).
    pub fn tables(&self) -> Tables {
        let list = self.map.cells().map(|c| self.goal_table(c).cloned());
        match self.kind {
            ControllerKind::Whole => Tables {
                whole: Some(
                    list.map(|t| match t {
                        Some(GoalTable::Whole(t)) => Some(t),
                        _ => None,
                    })
                    .collect(),
                ),
                rh: None,
            },
            ControllerKind::Rh => Tables {
                whole: None,
                rh: Some(
                    list.map(|t| match t {
                        Some(GoalTable::Rh(c)) => Some(c),
                        _ => None,
                    })
                    .collect(),
                ),
            },
        }
    }

    /// Goals this runtime can steer to; any other goal counts as none.
    pub fn supports(&self, goal: Cell) -> bool {
        self.goal_table(goal).is_some()
    }

    /// The chain a receding-horizon runtime uses for `goal`.
    pub fn chain(&self, goal: Cell) -> Option<&ChainTable> {
        match self.goal_table(goal)? {
            GoalTable::Rh(c) => Some(c),
            GoalTable::Whole(_) => None,
        }
    }

    fn whole(&self, goal: Cell) -> Option<&Packed> {
        match self.goal_table(goal)? {
            GoalTable::Whole(t) => Some(t),
            GoalTable::Rh(_) => None,
        }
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
                let t = self.whole(goal.unwrap_or(base));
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

    /// Bytes the held tables take once packed.
    pub fn table_bytes(&self) -> usize {
        self.goals
            .iter()
            .filter_map(|g| g.get())
            .flatten()
            .map(GoalTable::byte_len)
            .sum()
    }
}

/// Synthesizes the controllers of `kind` for `map`.
pub fn synthesize(map: &Map, kind: ControllerKind) -> Result<Controllers> {
    synthesize_watched(map, kind, workers(), &crate::synth::Unwatched)
}

/// [`synthesize`] on `threads` threads, watched: progress per goal, and a
/// stop between goals ([`Error::Cancelled`]).
pub fn synthesize_watched(
    map: &Map,
    kind: ControllerKind,
    threads: usize,
    watch: &dyn crate::synth::Watch,
) -> Result<Controllers> {
    let poses = Poses::new(map);
    let clock = crate::synth::NoClock;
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
    fn load(
        &self,
        map: &Map,
        poses: &Poses,
        kind: ControllerKind,
        goal: Cell,
    ) -> std::result::Result<Option<GoalTable>, String> {
        if !goal_cells(map, kind).contains(&goal) {
            return Ok(None);
        }
        let t = match kind {
            ControllerKind::Whole => crate::synth::whole_goal_table(map, poses, goal)
                .map_err(|e| e.to_string())?
                .map(GoalTable::Whole),
            ControllerKind::Rh => {
                let c = crate::rh::synthesize_chain(
                    map,
                    poses,
                    goal,
                    Form::Mixed,
                    &crate::synth::NoClock,
                )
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
