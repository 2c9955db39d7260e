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

impl Outcome {
    /// The run's result for people, on one line: `S1 with 3 UAVs (sync,
    /// seed 1): success after 1234 ticks (3702 s); fuel ...`. The simulator
    /// and the fleet print it (the fleet adds its own counts after a `;`).
    pub fn human_line(&self, scenario: &str, uavs: u16, mode: &str, seed: u64) -> String {
        format!(
            "{scenario} with {uavs} UAVs ({mode}, seed {seed}): {} after {} ticks ({} s); \
             fuel {} left, {} drops, {} put out, {} burnt out, at most {} burning, \
             {} engine failures",
            if self.success { "success" } else { "failure" },
            self.ticks,
            self.time_s,
            self.fuel,
            self.drops,
            self.extinguished,
            self.burnt_out,
            self.max_burning,
            self.engine_failures
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_human_line_is_pinned() {
        let o = Outcome {
            success: true,
            ticks: 1234,
            time_s: 3702,
            fuel: 281,
            drops: 90,
            extinguished: 3,
            burnt_out: 2,
            max_burning: 5,
            engine_failures: 1,
            faults: 0,
        };
        assert_eq!(
            o.human_line("S1", 3, "sync", 7),
            "S1 with 3 UAVs (sync, seed 7): success after 1234 ticks (3702 s); fuel 281 left, \
             90 drops, 3 put out, 2 burnt out, at most 5 burning, 1 engine failures"
        );
    }
}
