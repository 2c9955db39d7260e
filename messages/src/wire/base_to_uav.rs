//! Base -> one UAV: its orders for a tick (DESIGN 5, 6): the goal and the
//! DropWater input, in one message.

use crate::model::types::{Cell, Tick, UavId};
use crate::wire::versioned;
use serde::{Deserialize, Serialize};

/// What a base replica sends one UAV each tick: both of its orders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Orders {
    pub wire_version: u16,
    pub tick: Tick,
    pub uav: UavId,
    /// The cell the UAV's controller steers to (the base when there is no
    /// fire).
    pub goal: Cell,
    /// The paper's DropWater: drop on entering the goal.
    pub drop_water: bool,
}

impl Orders {
    /// The two orders it carries. A drone holds (and an emulated radio
    /// decides the fate of) each on its own (docs/radio.md).
    pub fn split(&self) -> (Goal, DropWater) {
        let goal = Goal {
            tick: self.tick,
            uav: self.uav,
            cell: self.goal,
        };
        let drop = DropWater {
            tick: self.tick,
            uav: self.uav,
            on: self.drop_water,
        };
        (goal, drop)
    }
}

/// The goal order of a tick (one half of [`Orders`], never on the wire
/// alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Goal {
    pub tick: Tick,
    pub uav: UavId,
    pub cell: Cell,
}

/// The DropWater order of a tick (the other half of [`Orders`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DropWater {
    pub tick: Tick,
    pub uav: UavId,
    pub on: bool,
}

versioned!(Orders);
