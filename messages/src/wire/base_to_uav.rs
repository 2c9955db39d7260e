//! Base -> one UAV: its goal and its DropWater input for a tick (DESIGN 5, 6).

use crate::model::types::{Cell, Tick, UavId};
use crate::wire::versioned;
use serde::{Deserialize, Serialize};

/// The cell the UAV's controller steers to (the base when there is no fire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Goal {
    pub wire_version: u16,
    pub tick: Tick,
    pub uav: UavId,
    pub cell: Cell,
}

/// The paper's DropWater: drop on entering the goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropWater {
    pub wire_version: u16,
    pub tick: Tick,
    pub uav: UavId,
    pub on: bool,
}

versioned!(Goal, DropWater);
