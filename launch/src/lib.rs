//! Runs missions in-process, spawns the local fleet, runs the experiments.
//!
//! Layout:
//! - [`sim`]: the in-process simulator (DESIGN 6, 8), driving the cores of
//!   `fire-world`, `base-station` and `uav-agent` with no Zenoh.
//! - [`invariants`]: the properties checked on every simulated tick.
//! - [`seeds`]: how an experiment run's seed is derived (DESIGN 7).
//! - [`figure`]: PNG pictures of missions, scenarios and Table II.

pub mod cli;
pub mod figure;
pub mod invariants;
pub mod seeds;
pub mod sim;
