//! Receding-horizon regions (DESIGN 4; the paper's II.C, V.A and VIII).
//!
//! For a goal `g`, `W_0` holds the poses at `g` and `W_j` (`j >= 1`) those
//! whose cell is at Manhattan distance `3(j-1)..3j` from `g` (`W_1` without
//! `g` itself: 1..=2), the paper's Definition 6. Each `W_j` is its own GR(1)
//! game over poses (water is abstracted: no rule of a region reads it):
//!
//! - strict form, the paper's (2): the game ranges over `W_j | W_{j-1}`,
//!   so every move stays there; the guarantee is GF `W_{j-1}`;
//! - reach form: only a move made from `W_j` is confined to `W_j | W_{j-1}`
//!   (from `W_1`, to `W_0 | W_1 | W_2`); other moves are free in Phi;
//! - mixed (the runtime's chains): per region, strict where it wins every
//!   pose of the band, else reach.
//!
//! `W_1`'s guarantee is GF (at g) and its initial poses include `W_0`.
//! Initial inputs are free: the runtime may switch into a region on any tick.
//!
//! Algorithm 2: a pose of `W_j` whose game is lost (for some input) moves to
//! `W_{j+1}`; every game that reads a band that changed is solved again,
//! innermost first, until nothing moves. A band whose poses are all lost
//! keeps them (moving them out would leave the next band without a target):
//! that region stays unrealizable. Moves past the outermost band open a new
//! band, reported as created by Algorithm 2.

use crate::error::Result;
use crate::solver::{Strategy, solve};
use crate::spec::{Guarantee, Inputs, Poses, UavSpec, WaterModel};
use crate::synth::{Clock, strategy_action};
use messages::{Action, Cell, Map, Water};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Width of a band in Manhattan distance (DESIGN 4).
pub const BAND_WIDTH: u32 = 3;

/// Algorithm 2 opens no band past this one (bands are `u8`, and the
/// runtime's region index too); a region there keeps its lost poses.
pub const MAX_BAND: u8 = 250;

/// Which region game.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Form {
    Strict,
    Reach,
    /// Per region: strict where it wins every pose of the band, else reach
    /// (DESIGN 4: the reach form is for bands the UAV cannot turn in). The
    /// runtime's chains.
    Mixed,
}

impl Form {
    pub fn name(self) -> &'static str {
        match self {
            Form::Strict => "strict",
            Form::Reach => "reach",
            Form::Mixed => "mixed",
        }
    }

    /// The region games tried, in order.
    fn attempts(self) -> &'static [Form] {
        match self {
            Form::Strict => &[Form::Strict],
            Form::Reach => &[Form::Reach],
            Form::Mixed => &[Form::Strict, Form::Reach],
        }
    }
}

/// The band of DESIGN 4 of a cell for goal `goal`: 0 at the goal, else
/// `d / 3 + 1`.
pub fn initial_band(goal: Cell, cell: Cell) -> u8 {
    match goal.manhattan(cell) {
        0 => 0,
        d => (d / BAND_WIDTH + 1).min(u32::from(MAX_BAND)) as u8,
    }
}

/// The game of region `j` for the current bands (one per pose of Phi);
/// `form` is `Strict` or `Reach` (`Mixed` reads as `Reach`).
pub fn region_spec(
    map: &Map,
    poses: &Poses,
    goal: Cell,
    form: Form,
    bands: &[u8],
    j: u8,
) -> UavSpec {
    let band = |b: u8| poses.set_where(|p| bands[p] == b);
    let here = band(j);
    let inner = band(j - 1);
    let mut init = here.clone();
    if j == 1 {
        init |= inner.as_bitslice();
    }
    let guarantee = if j == 1 {
        Guarantee::AtGoal
    } else {
        Guarantee::InPoses(inner.clone())
    };
    let mut near = here.clone();
    near |= inner.as_bitslice();
    let (domain, confine) = match form {
        Form::Strict => (near, Vec::new()),
        Form::Reach | Form::Mixed => {
            if j == 1 {
                near |= band(2).as_bitslice();
            }
            (poses.set_where(|_| true), vec![(here, near)])
        }
    };
    UavSpec {
        goal,
        base: map.base(),
        water: WaterModel::Abstracted,
        domain,
        confine,
        init_poses: init,
        init_full_tank: false,
        env_init: false,
        guarantees: vec![guarantee],
    }
}

/// What happened to one region game.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RegionReport {
    pub j: u8,
    /// The game kept for the region (strict or reach).
    pub form: Form,
    pub realizable: bool,
    /// The band was opened by Algorithm 2, past DESIGN's outermost band.
    pub created: bool,
    /// States of the last game solved (poses of its domain).
    pub states: usize,
    pub winning_states: usize,
    /// Initial poses of the region after Algorithm 2.
    pub initial: usize,
    /// Poses moved out to the next band by Algorithm 2.
    pub moved_out: usize,
    pub solves: usize,
    pub time: Duration,
    /// For an unrealizable region: a lost initial pose and the guarantee.
    pub witness: Option<String>,
}

/// One region's controller: the move per pose of Phi, where it wins.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RegionStrategy {
    pub j: u8,
    pub form: Form,
    pub realizable: bool,
    pub actions: Vec<Option<Action>>,
}

/// A goal's chain of regions after Algorithm 2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainResult {
    pub goal: Cell,
    pub form: Form,
    /// Final band of each pose of Phi.
    pub bands: Vec<u8>,
    /// Region `j` at index `j - 1`.
    pub regions: Vec<RegionStrategy>,
    pub reports: Vec<RegionReport>,
}

impl ChainResult {
    pub fn realizable(&self) -> bool {
        self.regions.iter().all(|r| r.realizable)
    }
}

/// A region's last solve: strategy, states, winning states, initial poses, witness.
type Settled = (RegionStrategy, usize, usize, usize, Option<String>);

#[derive(Default)]
struct Slot {
    dirty: bool,
    solves: usize,
    moved_out: usize,
    time: Duration,
    last: Option<Settled>,
}

/// Runs Algorithm 2 for one goal and form (module doc).
pub fn synthesize_chain(
    map: &Map,
    poses: &Poses,
    goal: Cell,
    form: Form,
    clock: &dyn Clock,
) -> Result<ChainResult> {
    let mut bands: Vec<u8> = (0..poses.len())
        .map(|p| initial_band(goal, poses.cell(p)))
        .collect();
    let design_max = bands.iter().copied().max().unwrap_or(0);
    let mut max_band = design_max;
    // slots[j] for region j; index 0 unused.
    let mut slots: Vec<Slot> = (0..=max_band as usize + 1)
        .map(|j| Slot {
            dirty: j >= 1 && j <= max_band as usize,
            ..Slot::default()
        })
        .collect();
    while let Some(j) = (1..=max_band).find(|&j| slots[j as usize].dirty) {
        let ju = j as usize;
        slots[ju].dirty = false;
        let t0 = clock.now();
        let mut tried = None;
        for &f in form.attempts() {
            let spec = region_spec(map, poses, goal, f, &bands, j);
            let ug = spec.build(poses)?;
            let sol = solve(&ug.game);
            let wins = sol.winning_states(&ug.game);
            let init: Vec<usize> = (0..poses.len()).filter(|&p| spec.init_poses[p]).collect();
            let lost: Vec<usize> = init
                .iter()
                .copied()
                .filter(|&p| ug.state(p, Water(0)).is_none_or(|y| !wins[y]))
                .collect();
            slots[ju].solves += 1;
            let done = lost.is_empty();
            tried = Some((f, spec, ug, sol, wins, init, lost));
            if done {
                break;
            }
        }
        let Some((kept, spec, ug, sol, wins, init, lost)) = tried else {
            continue;
        };
        if !lost.is_empty() && lost.len() < init.len() && j < MAX_BAND {
            for &p in &lost {
                bands[p] = j + 1;
            }
            slots[ju].moved_out += lost.len();
            slots[ju].time += clock.now().saturating_sub(t0);
            if j == max_band {
                max_band += 1;
                slots.push(Slot::default());
            }
            // Games reading band j or j+1: j, j+1, j+2, and for the reach
            // form region 1, which may use band 2.
            for k in [ju, ju + 1, ju + 2] {
                if k <= max_band as usize {
                    slots[k].dirty = true;
                }
            }
            if form != Form::Strict && (j == 1 || j == 2) {
                slots[1].dirty = true;
            }
            continue;
        }
        let strat = Strategy::extract(&ug.game, &sol);
        let mut actions = vec![None; poses.len()];
        for p in ug.domain_poses() {
            actions[p] = strategy_action(poses, &ug, &sol, &strat, p, Water(0), 0)
                .map_err(|reason| crate::Error::Synthesis { goal, reason })?;
        }
        let witness = sol.witness().map(|w| {
            let (pose, _) = ug.decode(w.state);
            let (c, h) = poses.get(pose);
            format!(
                "pose {c} {h:?} with inputs {:?} loses {}",
                Inputs::from_index(w.input),
                spec.guarantees[0].name()
            )
        });
        let realizable = lost.is_empty();
        let strategy = RegionStrategy {
            j,
            form: kept,
            realizable,
            actions,
        };
        let states = ug.game.n_states();
        let winning = wins.count_ones();
        slots[ju].last = Some((strategy, states, winning, init.len(), witness));
        slots[ju].time += clock.now().saturating_sub(t0);
    }
    let mut regions = Vec::new();
    let mut reports = Vec::new();
    for j in 1..=max_band {
        let slot = &mut slots[j as usize];
        let (strategy, states, winning_states, initial, witness) =
            slot.last.take().ok_or_else(|| crate::Error::Synthesis {
                goal,
                reason: format!("region {j} was never settled"),
            })?;
        reports.push(RegionReport {
            j,
            form: strategy.form,
            realizable: strategy.realizable,
            created: j > design_max,
            states,
            winning_states,
            initial,
            moved_out: slot.moved_out,
            solves: slot.solves,
            time: slot.time,
            witness,
        });
        regions.push(strategy);
    }
    Ok(ChainResult {
        goal,
        form,
        bands,
        regions,
        reports,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::NoClock;
    use crate::test_util::ring_map;

    #[test]
    fn bands_follow_definition_six() {
        let g = Cell::new(4, 4);
        assert_eq!(initial_band(g, g), 0);
        assert_eq!(initial_band(g, Cell::new(5, 4)), 1);
        assert_eq!(initial_band(g, Cell::new(5, 5)), 1);
        assert_eq!(initial_band(g, Cell::new(6, 5)), 2);
        assert_eq!(initial_band(g, Cell::new(9, 4)), 2);
        assert_eq!(initial_band(g, Cell::new(9, 5)), 3);
    }

    #[test]
    fn every_region_on_the_ring_is_settled_by_algorithm_two() {
        let m = ring_map();
        let p = Poses::new(&m);
        for form in [Form::Strict, Form::Reach, Form::Mixed] {
            let c = synthesize_chain(&m, &p, Cell::new(2, 2), form, &NoClock).unwrap();
            assert_eq!(c.regions.len(), c.reports.len());
            // Every initial pose of a realizable region has a move.
            for r in c.regions.iter().filter(|r| r.realizable) {
                for pose in 0..p.len() {
                    let home = c.bands[pose] == r.j || (r.j == 1 && c.bands[pose] == 0);
                    if home {
                        assert!(
                            r.actions[pose].is_some(),
                            "{form:?} j={} {:?}",
                            r.j,
                            p.get(pose)
                        );
                    }
                }
            }
        }
    }
}
