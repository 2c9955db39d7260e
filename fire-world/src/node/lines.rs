//! What the world prints on stdout for the supervisor: one JSON line each
//! (docs/fleet.md, "World output").

use crate::log::MoveCounts;
use crate::outcome::Outcome;
use serde::{Deserialize, Serialize};

/// One JSON line of the world on stdout (docs/fleet.md, "World output").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum WorldLine {
    /// Every peer is up; tick 0 opens.
    Started { uavs: u16 },
    /// State `tick` was published.
    Progress {
        tick: u32,
        burning: u32,
        fuel: u32,
        uavs_alive: u16,
    },
    /// UAV `uav`'s token went away while the world was at `tick`.
    Lost { uav: u16, tick: u32 },
    /// UAV `uav`'s token came back.
    Rejoined { uav: u16, tick: u32 },
    /// The base's token went away / came back.
    Base { present: bool, tick: u32 },
    /// The run ended (or was stopped): the result.
    Result(Box<FleetResult>),
    /// The run could not start.
    Error { message: String },
    /// This world was started again from its log: state `tick` is re-made
    /// (`restarts` so far, this one included); `dropped` bytes of a torn
    /// last record were cut off.
    Resumed {
        tick: u32,
        restarts: u32,
        dropped: u64,
    },
}

/// The result of a fleet run: the simulator's keys, plus the fleet's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetResult {
    #[serde(flatten)]
    pub outcome: Outcome,
    /// Times a UAV's token went away during the run.
    pub uavs_lost: u32,
    /// UAVs online at the last state.
    #[serde(default)]
    pub online: u16,
    #[serde(flatten)]
    pub moves: MoveCounts,
    /// The run was stopped before its end.
    pub stopped: bool,
    /// Wall-clock figures: ticks per second from tick 0 to the end, and the
    /// time from publishing a frame to having every Move (lockstep).
    pub ticks_per_s: f64,
    pub tick_latency_p50_us: u64,
    pub tick_latency_p99_us: u64,
    /// Times the world was started again from its log during the run (the
    /// figures above are then of the last world process).
    #[serde(default)]
    pub world_restarts: u32,
}
