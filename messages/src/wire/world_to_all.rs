//! World -> everyone: the tick frame that opens each tick (DESIGN 6).

use crate::model::types::{Cell, Intensity, Tick, UavId, UavState};
use crate::wire::versioned;
use serde::{Deserialize, Serialize};

/// The paper's StopSignal: an engine failure keeps it on until the UAV has
/// spent `stop_ticks` ticks landed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct StopSignal(pub bool);

impl StopSignal {
    /// DESIGN 8's "available to the base": not (StopSignal on and landed).
    /// A UAV still flying with StopSignal on is available; this is the one
    /// place the rule is written, for the world, the base and the radio.
    pub fn allows_allocation(self, landed: bool) -> bool {
        !(self.0 && landed)
    }
}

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

impl UavSense {
    /// The base may allocate this UAV: it is online and not landed by an
    /// engine failure ([`StopSignal::allows_allocation`]).
    pub fn is_available(&self) -> bool {
        self.online && self.stop_signal.allows_allocation(self.landed)
    }
}

/// A burning cell of the fire map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Burning {
    pub cell: Cell,
    pub intensity: Intensity,
}

/// A scenario's fire at state 0 burns as it was given.
impl From<&crate::model::scenario::InitialFire> for Burning {
    fn from(f: &crate::model::scenario::InitialFire) -> Burning {
        Burning {
            cell: f.cell,
            intensity: f.intensity,
        }
    }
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

/// Opens tick `tick` for one UAV: its own inputs, which is all a drone
/// acts on. Each drone gets its own, so a tick's bytes grow with the fleet
/// and not with its square; the whole [`WorldTick`] goes to the bases (and
/// to the drones only while they allocate for themselves).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavTick {
    pub wire_version: u16,
    pub tick: Tick,
    pub sense: UavSense,
    /// How many UAVs the fleet has (the drones' own allocation sizes its
    /// tables by it).
    pub fleet: u16,
    pub done: bool,
}

impl WorldTick {
    /// UAV `id`'s part of the frame, if the frame holds it.
    pub fn of_uav(&self, id: UavId) -> Option<UavTick> {
        let sense = *self.uavs.get(usize::from(id.0))?;
        Some(UavTick {
            wire_version: self.wire_version,
            tick: self.tick,
            sense,
            fleet: u16::try_from(self.uavs.len()).unwrap_or(u16::MAX),
            done: self.done,
        })
    }
}

versioned!(WorldTick, UavTick);
