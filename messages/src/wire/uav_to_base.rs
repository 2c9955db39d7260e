//! UAV -> base: telemetry, what the drone says of itself over the radio.
//! The base allocates from the newest telemetry it has (DESIGN 6).

use crate::model::types::{Cell, Tick, UavId, UavState};
use crate::wire::versioned;
use crate::wire::world_to_all::{StopSignal, UavSense};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Telemetry {
    pub wire_version: u16,
    pub tick: Tick,
    pub uav: UavId,
    pub state: UavState,
    /// The goal the UAV is flying to, if it has one.
    pub goal: Option<Cell>,
    /// It has entered that goal since it was assigned (DESIGN 8).
    pub entered_goal: bool,
    pub stop_signal: bool,
    pub landed: bool,
}

versioned!(Telemetry);

impl Telemetry {
    /// Not landed by an engine failure, as the drone reports itself
    /// ([`StopSignal::allows_allocation`]).
    pub fn is_available(&self) -> bool {
        StopSignal(self.stop_signal).allows_allocation(self.landed)
    }
}

/// The drone's side of "entered its goal since it was assigned" (DESIGN 8),
/// which its telemetry reports: cleared when a *different* goal cell is
/// taken (the same cell again is no new assignment), set by a tick that
/// changed the UAV's cell into the goal (a Stop keeps the cell; every other
/// action changes it). The one place this rule is coded: the drones keep
/// it, and the base infers the same from the world's frames with it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GoalMemory {
    goal: Option<Cell>,
    entered: bool,
}

impl GoalMemory {
    /// The memory as it was saved: `goal`, entered since assigned or not.
    pub fn resume(goal: Option<Cell>, entered: bool) -> GoalMemory {
        GoalMemory { goal, entered }
    }

    /// The goal flown to, if any.
    pub fn goal(&self) -> Option<Cell> {
        self.goal
    }

    /// Entered since it was assigned.
    pub fn entered(&self) -> bool {
        self.entered
    }

    /// The drone takes `cell` as its goal.
    pub fn assign(&mut self, cell: Cell) {
        if self.goal != Some(cell) {
            self.entered = false;
        }
        self.goal = Some(cell);
    }

    /// The UAV went from `from` to `to` in one tick: it entered `to`
    /// if it changed cell (a Stop never does; every other action does) and
    /// `to` is its goal.
    pub fn moved(&mut self, from: Cell, to: Cell) {
        if from != to && self.goal == Some(to) {
            self.entered = true;
        }
    }

    /// The telemetry of state `sense` at `tick`.
    pub fn telemetry(&self, tick: Tick, sense: &UavSense) -> Telemetry {
        Telemetry {
            wire_version: crate::WIRE_VERSION,
            tick,
            uav: sense.uav,
            state: sense.state,
            goal: self.goal,
            entered_goal: self.entered,
            stop_signal: sense.stop_signal.0,
            landed: sense.landed,
        }
    }
}
