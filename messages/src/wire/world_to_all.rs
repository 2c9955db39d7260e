//! World -> everyone: the tick frame that opens each tick (DESIGN 6).

use crate::model::types::{Cell, Intensity, Tick, UavId, UavState};
use crate::wire::versioned;
use serde::{Deserialize, Serialize};

/// The paper's StopSignal: an engine failure keeps it on until the UAV has
/// spent `stop_ticks` ticks landed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct StopSignal(pub bool);

/// The paper's Fire input: the UAV's cell is burning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct Fire(pub bool);

/// What the world tells one UAV (and the base) about it at state `t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavSense {
    pub uav: UavId,
    pub state: UavState,
    pub stop_signal: StopSignal,
    pub fire: Fire,
    /// The UAV's last tick was a Stop.
    pub landed: bool,
    /// The world hears this UAV's agent (its liveliness token is present).
    /// Always true in-process; an offline UAV holds its state and the base
    /// allocates without it (DESIGN 6).
    pub online: bool,
}

/// A burning cell of the fire map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Burning {
    pub cell: Cell,
    pub intensity: Intensity,
}

/// Opens tick `tick`: the world's state `tick`, every UAV's inputs and the
/// fire map. `done` means the run ended at this state and no Move is wanted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldTick {
    pub wire_version: u16,
    pub tick: Tick,
    pub uavs: Vec<UavSense>,
    pub burning: Vec<Burning>,
    /// Fuel left in all forest cells.
    pub fuel: u32,
    pub done: bool,
}

versioned!(WorldTick);
