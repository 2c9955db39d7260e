//! The sans-I/O agent core: no clock, no RNG, a few table lookups per tick.
//!
//! An [`Agent`] owns the runtime memory of one UAV (the receding-horizon
//! region in use) and a shared handle on the map's [`Controllers`]. Each
//! tick it turns the world's sense, the base's goal and DropWater into the
//! [`Move`] for the world, by [`Controllers::step`].
//!
//! Also here: the closed loops handed to the verifier, for the runtime
//! ([`GoalLoop`]) and for a raw GR(1) strategy with its counter
//! ([`StrategyLoop`]), and [`verify_controllers`], which checks every goal.

use crate::controllers::{Controllers, Memory, goal_cells};
use crate::error::{Error, Result};
use crate::solver::Strategy;
use crate::spec::{Inputs, Poses, UavGame};
use crate::synth::par_map;
use crate::verify::{ClosedLoop, Start, Verified, verify};
use fleet_runtime::DroneRadio;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::UavSense;
use messages::{Cell, Tick, UavState};
use std::sync::Arc;

/// One UAV's controller runtime.
#[derive(Debug, Clone)]
pub struct Agent {
    ctrl: Arc<Controllers>,
    memory: Memory,
}

impl Agent {
    pub fn new(ctrl: Arc<Controllers>) -> Agent {
        Agent {
            ctrl,
            memory: Memory::default(),
        }
    }

    pub fn controllers(&self) -> &Arc<Controllers> {
        &self.ctrl
    }

    /// The region in use (receding horizon), for logs and tests.
    pub fn memory(&self) -> Memory {
        self.memory
    }

    /// The move for tick `tick` (DESIGN 8): `sense` is the UAV's state and
    /// inputs at state `tick`, `goal` and `drop_water` the base's orders.
    pub fn decide(
        &mut self,
        tick: Tick,
        sense: &UavSense,
        goal: Option<Cell>,
        drop_water: bool,
    ) -> Move {
        let inputs = Inputs {
            stop: sense.stop_signal.0,
            fire: sense.fire.0,
            drop: drop_water,
        };
        let step = self.ctrl.step(self.memory, inputs, sense.state, goal);
        self.memory = step.memory;
        Move {
            wire_version: messages::WIRE_VERSION,
            tick,
            uav: sense.uav,
            next: step.next,
            dropped: step.dropped,
        }
    }

    /// The move for tick `tick` over an emulated radio: on the
    /// newest orders `link` has let through by `tick`, telling the link
    /// where the UAV went (DESIGN 8's "entered since assigned"). Returns the
    /// move and the orders it acted on. The simulator and the UAV process
    /// both take this one path.
    pub fn decide_over(
        &mut self,
        link: &mut DroneRadio,
        tick: Tick,
        sense: &UavSense,
        stale_after: u32,
    ) -> (Move, Option<Cell>, bool) {
        let (goal, drop_water) = link.orders(tick, stale_after);
        let mv = self.decide(tick, sense, goal, drop_water);
        link.moved(sense.state.cell, mv.next.cell);
        (mv, goal, drop_water)
    }
}

/// The runtime steering to one goal, as a closed loop.
#[derive(Debug, Clone, Copy)]
pub struct GoalLoop<'a> {
    pub ctrl: &'a Controllers,
    pub goal: Cell,
}

impl ClosedLoop for GoalLoop<'_> {
    type Memory = Memory;

    fn initial_memory(&self) -> Memory {
        Memory::default()
    }

    fn step(
        &self,
        memory: Memory,
        inputs: Inputs,
        state: UavState,
    ) -> Option<(UavState, bool, Memory)> {
        let s = self.ctrl.step(memory, inputs, state, Some(self.goal));
        Some((s.next, s.dropped, s.memory))
    }
}

/// A whole-grid game's own strategy, with its counter as memory (starting
/// at guarantee 0, GF at goal).
#[derive(Debug, Clone, Copy)]
pub struct StrategyLoop<'a> {
    pub poses: &'a Poses,
    pub game: &'a UavGame,
    pub strategy: &'a Strategy,
}

impl ClosedLoop for StrategyLoop<'_> {
    type Memory = usize;

    fn initial_memory(&self) -> usize {
        0
    }

    fn step(
        &self,
        counter: usize,
        inputs: Inputs,
        state: UavState,
    ) -> Option<(UavState, bool, usize)> {
        let pose = self.poses.find(state.cell, state.heading)?;
        let p = self.game.position(inputs, pose, state.water)?;
        let (y, counter) = self.strategy.next(p, counter)?;
        let (pose2, water) = self.game.decode(y);
        let (cell, heading) = self.poses.get(pose2);
        let dropped = water < state.water;
        Some((
            UavState {
                cell,
                heading,
                water,
            },
            dropped,
            counter,
        ))
    }
}

/// What checking every goal of a runtime found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checked {
    pub goals: usize,
    pub nodes: usize,
    pub transitions: usize,
}

/// Verifies the runtime for every goal it supports, from every pose of
/// Phi with every water level and input.
pub fn verify_controllers(ctrl: &Controllers, workers: usize) -> Result<Checked> {
    let goals = checked_goals(ctrl);
    let results: Vec<std::result::Result<Verified, (Cell, String)>> =
        par_map(&goals, workers, |&goal| {
            verify(
                ctrl.map(),
                goal,
                &GoalLoop { ctrl, goal },
                Start::Everywhere,
            )
            .map_err(|v| (goal, v.to_string()))
        });
    let mut checked = Checked {
        goals: 0,
        nodes: 0,
        transitions: 0,
    };
    for r in results {
        let v = r.map_err(|(goal, reason)| Error::Verification { goal, reason })?;
        checked.goals += 1;
        checked.nodes += v.nodes;
        checked.transitions += v.transitions;
    }
    Ok(checked)
}

/// Which goals a kind of runtime is checked for (every supported one).
pub fn checked_goals(ctrl: &Controllers) -> Vec<Cell> {
    goal_cells(ctrl.map(), ctrl.kind())
        .into_iter()
        .filter(|&g| ctrl.supports(g))
        .collect()
}
