//! UAV -> world: the move it makes at a tick (DESIGN 6).

use crate::model::types::{Tick, UavId, UavState};
use crate::wire::versioned;
use serde::{Deserialize, Serialize};

/// The UAV's next state for tick `tick` and whether it dropped water on
/// entering it. The world validates it against DESIGN 3 before applying it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Move {
    pub wire_version: u16,
    pub tick: Tick,
    pub uav: UavId,
    pub next: UavState,
    pub dropped: bool,
}

versioned!(Move);
