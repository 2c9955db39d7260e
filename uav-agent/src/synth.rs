//! Synthesis of the controller families of a map, on every core.
//!
//! Games are independent: they are shared out to worker threads
//! ([`crate::work::par_map`]), and each result lands at its game's index, so
//! the output does not depend on the number of threads or on scheduling.

use crate::error::{Error, Result};
use crate::rh::{ChainResult, Form, synthesize_chain};
use crate::solver::{Solution, Strategy, solve};
pub use crate::spec::strategy_action;
use crate::spec::{Inputs, Poses, UavGame, UavSpec};
use crate::table::Packed;
pub use crate::work::{Clock, NoClock, Unwatched, Watch, par_map, par_map_watched, workers};
use messages::{Cell, Map, Water};
use serde::Serialize;

/// One line of the JSON report: one game.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct GameReport {
    /// `whole`, `rh-strict`, `rh-reach` or `rh` (the runtime's mixed chains).
    pub family: &'static str,
    /// `goal` for a goal's games, `base` for the refilling chain.
    pub chain: &'static str,
    pub goal: [u8; 2],
    /// Region `j` of a receding-horizon chain.
    pub region: Option<u8>,
    /// `whole`, `strict` or `reach`.
    pub form: &'static str,
    pub realizable: bool,
    /// System states of the game (poses, times water levels when tracked).
    pub states: usize,
    /// States winning whatever the inputs.
    pub winning_states: usize,
    pub micros: u64,
    /// Games solved for it (Algorithm 2 solves a region again when a band
    /// it reads changes; the mixed form tries strict, then reach).
    pub solves: usize,
    /// Region opened by Algorithm 2 beyond DESIGN's bands.
    pub created: bool,
    /// Region poses moved out to the next band by Algorithm 2.
    pub moved_out: usize,
    pub witness: Option<String>,
}

/// The whole-grid family: one game per flyable cell.
#[derive(Debug, Clone)]
pub struct WholeFamily {
    /// Per cell index: the goal's packed strategy, entry `pose * 5 + w`
    /// (the counter read from `w`), `None` for an unrealizable goal.
    pub tables: Vec<Option<Packed>>,
    pub reports: Vec<GameReport>,
}

/// The whole-grid game of one goal, solved, with its strategy.
pub fn solve_whole_goal(
    map: &Map,
    poses: &Poses,
    goal: Cell,
) -> Result<(UavGame, Solution, Strategy)> {
    let ug = UavSpec::whole_grid(map, poses, goal).build(poses)?;
    let sol = solve(&ug.game);
    let strat = Strategy::extract(&ug.game, &sol);
    Ok((ug, sol, strat))
}

/// The strategy's counter on every closed-loop state (DESIGN 8): heading for
/// the goal (guarantee 0) while there is water, for the base (guarantee 1,
/// GF w > 0) when the tank is empty. `verify` checks the runtime built on it.
pub fn counter_for(w: Water) -> usize {
    if w.0 > 0 { 0 } else { 1 }
}

/// The runtime table of one whole-grid goal, `None` when unrealizable.
pub fn whole_goal_table(map: &Map, poses: &Poses, goal: Cell) -> Result<Option<Packed>> {
    whole_goal(map, poses, goal, &NoClock).map(|(t, _)| t)
}

fn whole_goal(
    map: &Map,
    poses: &Poses,
    goal: Cell,
    clock: &dyn Clock,
) -> Result<(Option<Packed>, GameReport)> {
    let t0 = clock.now();
    let (ug, sol, strat) = solve_whole_goal(map, poses, goal)?;
    let levels = usize::from(Water::FULL.0) + 1;
    let table = if sol.realizable() {
        let mut actions = vec![None; poses.len() * levels];
        for pose in 0..poses.len() {
            for w in 0..levels {
                let w = Water(w as u8);
                actions[pose * levels + usize::from(w.0)] =
                    strategy_action(poses, &ug, &sol, &strat, pose, w, counter_for(w))
                        .map_err(|reason| Error::Synthesis { goal, reason })?;
            }
        }
        Some(Packed::from_actions(&actions))
    } else {
        None
    };
    let witness = sol.witness().map(|w| {
        let (pose, water) = ug.decode(w.state);
        let (c, h) = poses.get(pose);
        let why = match w.failure {
            crate::solver::Failure::Safety => "safety".to_string(),
            crate::solver::Failure::Guarantee(j) => ["GF(at goal)", "GF(w > 0)"]
                .get(j)
                .copied()
                .unwrap_or("a guarantee")
                .to_string(),
            crate::solver::Failure::Together => "the guarantees together".to_string(),
        };
        format!(
            "initial state {c} {h:?} w={} with inputs {:?} loses {why}",
            water.0,
            Inputs::from_index(w.input)
        )
    });
    let report = GameReport {
        family: "whole",
        chain: "goal",
        goal: [goal.x, goal.y],
        region: None,
        form: "whole",
        realizable: sol.realizable(),
        states: ug.game.n_states(),
        winning_states: sol.winning_states(&ug.game).count_ones(),
        micros: clock.now().saturating_sub(t0).as_micros() as u64,
        solves: 1,
        created: false,
        moved_out: 0,
        witness,
    };
    Ok((table, report))
}

/// Synthesizes every whole-grid game of `map`.
pub fn synthesize_whole(
    map: &Map,
    poses: &Poses,
    clock: &dyn Clock,
    workers: usize,
) -> Result<WholeFamily> {
    synthesize_whole_watched(map, poses, clock, workers, &Unwatched)
}

/// [`synthesize_whole`], watched (progress and cancellation).
pub fn synthesize_whole_watched(
    map: &Map,
    poses: &Poses,
    clock: &dyn Clock,
    workers: usize,
    watch: &dyn Watch,
) -> Result<WholeFamily> {
    let goals: Vec<Cell> = map.cells().filter(|&c| map.is_flyable(c)).collect();
    let results = par_map_watched(&goals, workers, watch, |&g| {
        whole_goal(map, poses, g, clock)
    })?;
    let mut tables = vec![None; map.cell_count()];
    let mut reports = Vec::with_capacity(goals.len());
    for (g, r) in goals.iter().zip(results) {
        let (table, report) = r?;
        tables[map.index(*g)] = table;
        reports.push(report);
    }
    Ok(WholeFamily { tables, reports })
}

/// One receding-horizon form for a map: a chain per forest goal, then the
/// base's chain for refilling.
#[derive(Debug, Clone)]
pub struct RhFamily {
    pub form: Form,
    pub chains: Vec<ChainResult>,
    pub reports: Vec<GameReport>,
}

/// The goals that get a chain: the forest cells, then the base.
pub fn chain_goals(map: &Map) -> Vec<Cell> {
    let mut goals: Vec<Cell> = map.forest_cells().collect();
    goals.push(map.base());
    goals
}

/// Synthesizes every chain of one form (Algorithm 2 per chain).
pub fn synthesize_rh(
    map: &Map,
    poses: &Poses,
    form: Form,
    clock: &dyn Clock,
    workers: usize,
) -> Result<RhFamily> {
    synthesize_rh_watched(map, poses, form, clock, workers, &Unwatched)
}

/// [`synthesize_rh`], watched (progress and cancellation).
pub fn synthesize_rh_watched(
    map: &Map,
    poses: &Poses,
    form: Form,
    clock: &dyn Clock,
    workers: usize,
    watch: &dyn Watch,
) -> Result<RhFamily> {
    let goals = chain_goals(map);
    let results = par_map_watched(&goals, workers, watch, |&g| {
        synthesize_chain(poses, g, form, clock)
    })?;
    let family = match form {
        Form::Strict => "rh-strict",
        Form::Reach => "rh-reach",
        Form::Mixed => "rh",
    };
    let mut chains = Vec::with_capacity(goals.len());
    let mut reports = Vec::new();
    for r in results {
        let chain = r?;
        let which = if chain.goal == map.base() {
            "base"
        } else {
            "goal"
        };
        for rep in &chain.reports {
            reports.push(GameReport {
                family,
                chain: which,
                goal: [chain.goal.x, chain.goal.y],
                region: Some(rep.j),
                form: rep.form.name(),
                realizable: rep.realizable,
                states: rep.states,
                winning_states: rep.winning_states,
                micros: rep.time.as_micros() as u64,
                solves: rep.solves,
                created: rep.created,
                moved_out: rep.moved_out,
                witness: rep.witness.clone(),
            });
        }
        chains.push(chain);
    }
    Ok(RhFamily {
        form,
        chains,
        reports,
    })
}
