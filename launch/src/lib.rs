//! Runs missions in-process, spawns the local fleet, runs the experiments.
//!
//! Layout (the public modules are what the tests and the binary name; the
//! rest is the command line's own):
//! - [`sim`]: the in-process simulator (DESIGN 6, 8), driving the cores of
//!   `fire-world`, `base-station` and `uav-agent` with no Zenoh.
//! - [`invariants`]: the properties checked on every simulated tick.
//! - [`cli`]: the `launch` command line.
//! - [`netns`]: network namespaces, veth links, nftables loss and tbf caps
//!   for fleets across hosts (root only).
//! - `table2`: the paper's Table II experiment (DESIGN 7).
//! - `sweep`: Table II over degrading radio links.
//! - `mission`: the flags that say which mission to run, shared by the
//!   in-process commands and the fleet.
//! - `synthesis`: where the controllers come from (the cache), with a
//!   progress bar and a stop on ctrl-c while synthesis runs.
//! - `seeds`: how an experiment run's seed is derived (DESIGN 7).
//! - `fleet`: `launch fleet`, the fleet as processes over Zenoh, with
//!   its supervisor and fault injection (docs/fleet.md).
//! - `host`: `launch host`, one machine's share of a fleet over hosts
//!   (docs/deploy.md).
//! - `chaos`: `launch chaos`, many fleet missions under random fault
//!   schedules, each checked against the model and the simulator.
//! - `keys`: `launch keys`, and the key folder of a fleet run.
//! - `figure`: PNG pictures of missions, scenarios and Table II.
//! - `view`: the live view (`--view`): a page on loopback showing a
//!   mission as it goes, with `/state` as JSON.
//! - `recording`: the same states in Foxglove's formats: an MCAP file
//!   (`--mcap`), a live WebSocket server (`--foxglove`), read back by
//!   `launch replay`.

mod chaos;
pub mod cli;
mod figure;
mod fleet;
mod host;
pub mod invariants;
mod keys;
mod mission;
pub mod netns;
mod recording;
mod seeds;
pub mod sim;
mod sweep;
mod synthesis;
mod table2;
mod view;
