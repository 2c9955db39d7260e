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

mod chain;
mod made;

pub use chain::{ChainTable, chain_tables};
pub use made::{
    SynthSource, controllers_for, goal_cells, keep, lazy_synthesized, made_before, synthesize,
    synthesize_watched,
};

use crate::error::{Error, Result};
use crate::spec::{Inputs, Poses, water_after};
use crate::synth::{RhFamily, WholeFamily};
use crate::table::Packed;
use messages::{Action, Cell, Map, UavState, Water};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};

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
    /// The command-line spelling (`whole`, `rh`), which traces also use:
    /// clap's value name, so that a family has one short name.
    pub fn flag(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .expect("no family is hidden from the command line")
            .get_name()
            .to_string()
    }

    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Whole => "whole-grid",
            ControllerKind::Rh => "receding-horizon",
        }
    }
}

/// Water levels per pose in a whole-grid table.
const LEVELS: usize = Water::FULL.0 as usize + 1;

/// The tables of one map; what the artifact stores.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tables {
    /// Per cell index: the whole-grid strategy of that goal.
    pub whole: Option<Vec<Option<Packed>>>,
    /// Per cell index: the receding-horizon chain of that goal.
    pub rh: Option<Vec<Option<ChainTable>>>,
}

/// One goal's controller, of either family.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalTable {
    /// Entry `pose * 5 + w`.
    Whole(Packed),
    Rh(ChainTable),
}

/// Where a lazily loaded runtime finds a goal's controller the first time
/// it is needed: an artifact file read one goal at a time, or synthesis of
/// that one goal.
pub trait GoalSource: Send + Sync + std::fmt::Debug {
    /// The controller of `goal` in `family`, `Ok(None)` when the goal has
    /// none (an unrealizable goal, or one the family does not cover).
    fn load(&self, family: Family<'_>, goal: Cell) -> GoalLoad;
}

/// What [`GoalSource::load`] answers.
pub type GoalLoad = std::result::Result<Option<GoalTable>, String>;

/// What a runtime's controllers are made for: the map, its poses and the
/// controller family.
#[derive(Debug, Clone, Copy)]
pub struct Family<'a> {
    pub map: &'a Map,
    pub poses: &'a Poses,
    pub kind: ControllerKind,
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
                let family = Family {
                    map: &self.map,
                    poses: &self.poses,
                    kind: self.kind,
                };
                match src.load(family, goal) {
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
}
