//! Runs missions in-process, spawns the local fleet, runs the experiments.
//!
//! Layout:
//! - [`sim`]: the in-process simulator (DESIGN 6, 8), driving the cores of
//!   `fire-world`, `base-station` and `uav-agent` with no Zenoh.
//! - [`invariants`]: the properties checked on every simulated tick.
//! - [`table2`]: the paper's Table II experiment (DESIGN 7).
//! - [`sweep`]: Table II over degrading radio links.
//! - [`cli`]: the `launch` command line.
//! - [`mission`]: the flags that say which mission to run, shared by the
//!   in-process commands and the fleet.
//! - [`netns`]: network namespaces, veth links, nftables loss and tbf caps
//!   for fleets across hosts (root only).
//! - [`seeds`]: how an experiment run's seed is derived (DESIGN 7).
//! - [`fleet`]: `launch fleet`, the fleet as processes over Zenoh, with
//!   its supervisor and fault injection (docs/fleet.md).
//! - [`chaos`]: `launch chaos`, many fleet missions under random fault
//!   schedules, each checked against the model and the simulator.
//! - [`keys`]: `launch keys`, and the key folder of a fleet run.
//! - [`figure`]: PNG pictures of missions, scenarios and Table II.
//! - [`view`]: the live view (`--view`): a page on loopback showing a
//!   mission as it goes, with `/state` as JSON.
//! - [`recording`]: the same states in Foxglove's formats: an MCAP file
//!   (`--mcap`), a live WebSocket server (`--foxglove`), read back by
//!   `launch replay`.

pub mod chaos;
pub mod cli;
pub mod figure;
pub mod fleet;
pub mod host;
pub mod invariants;
pub mod keys;
pub mod mission;
pub mod netns;
pub mod recording;
pub mod seeds;
pub mod sim;
pub mod sweep;
pub mod synthesis;
pub mod table2;
pub mod view;
