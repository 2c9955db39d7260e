//! The report of one run (DESIGN 8, "Report fields of a run").

use serde::{Deserialize, Serialize};

/// How a run ended. Serialized with these exact key names (the experiments'
/// JSON and the `burn` command print it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Outcome {
    /// No cell burning and `fuel >= min_fuel`.
    pub success: bool,
    /// The final state T.
    pub ticks: u32,
    /// Mission time, 3 T seconds.
    pub time_s: u64,
    /// Fuel left in all forest cells.
    pub fuel: u32,
    /// Drop actions (on fire or not).
    pub drops: u32,
    /// Cells put out by water at the end.
    pub extinguished: u32,
    /// Cells burnt out at the end.
    pub burnt_out: u32,
    /// Most cells burning at once over states 0..=T.
    pub max_burning: u32,
    pub engine_failures: u32,
    /// Refused moves.
    pub faults: u32,
}
