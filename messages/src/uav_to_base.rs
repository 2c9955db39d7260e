//! UAV -> base: telemetry, what the drone says of itself over the radio.
//! The base allocates from the newest telemetry it has (DESIGN 6, issue 7).

use crate::types::{Cell, Tick, UavId, UavState};
use crate::wire::versioned;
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
