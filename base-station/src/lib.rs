//! The base station: which UAV flies to which fire (DESIGN 5, with the exact
//! tie and rounding rules of DESIGN 8; the tick frame of DESIGN 8 and the
//! process picture of DESIGN 6 say when it runs).
//!
//! It owns the paper's allocation half: K-means of the burning cells
//! (Manhattan distance, median centroids, maximin seeding, elbow), the
//! share-out of the available UAVs by cluster priority, and the cost (14)
//! with its switching penalty in Sync or NonSync mode. Everything is a pure
//! function of its input, in exact integer arithmetic; nothing here does
//! I/O or reads a clock.
//!
//! Layout:
//! - [`kmeans`]: maximin seeding, Lloyd's loop, doubled centroids ([`Centroid`]).
//! - `cluster`: the elbow, the "three fires or fewer" rule, priority
//!   order ([`Clusters`]).
//! - [`share`]: Hamilton apportionment with the donor rule.
//! - [`cost`]: `40 g(f, x)` as an exact integer.
//! - `assign`: taking the nearest UAVs, Sync / NonSync picks, and the pure
//!   entry point [`allocate`], which also explains its answer.
//! - `base`: [`Base`], the stateful core the simulator and the process
//!   drive each tick: per-UAV goals and "entered" flags, the cluster cache,
//!   snapshot / restore.
//! - [`node`]: [`node::BaseNode`], the base process's sans-I/O core (orders
//!   per tick, re-sends, restart from telemetry; docs/fleet.md).
//! - `net` (feature `net`): the base process over Zenoh, a thin shell.
//! - [`cli`]: the `base-station` command line (`allocate`, and `run` with `net`).
//! - `error`: [`Error`] and [`Result`].
//!
//! How it works, on scenario S1 with two UAVs: three fires or fewer are a
//! cluster each; (2,7) H has the highest priority (3), then (5,2) M and
//! (6,6) M tie at 2 and the lower centroid x goes first. Two UAVs for three
//! clusters: one each to the first two. (2,7) takes the UAV nearest to it,
//! UAV 1 at (1,5) (3 cells, against 5 for UAV 0), and (5,2) gets UAV 0.
//!
//! ```
//! use base_station::{allocate, Mode, UavReport};
//! use messages::{wire::world_to_all::Burning, Cell, Intensity, Map, UavId};
//!
//! let fire = |x, y, intensity| Burning { cell: Cell::new(x, y), intensity };
//! let fires = [
//!     fire(2, 7, Intensity::High),
//!     fire(6, 6, Intensity::Medium),
//!     fire(5, 2, Intensity::Medium),
//! ];
//! let uavs = [
//!     UavReport::new(UavId(0), Cell::new(0, 4)),
//!     UavReport::new(UavId(1), Cell::new(1, 5)),
//! ];
//! let a = allocate(&Map::default_map(), &fires, &uavs, Mode::Sync)?;
//! let goals: Vec<Cell> = a.orders().iter().map(|o| o.goal).collect();
//! assert_eq!(goals, [Cell::new(5, 2), Cell::new(2, 7)]);
//! assert!(a.orders().iter().all(|o| o.drop_water));
//! assert_eq!(a.clusters[2].share, 0); // (6,6) waits for a third UAV
//! # Ok::<(), base_station::Error>(())
//! ```
//!
//! The simulator keeps a [`Base`] and calls [`Base::on_tick`] with each
//! frame of the world; it caches the clusters per burning set.

mod assign;
mod base;
pub mod cli;
mod cluster;
pub mod cost;
mod error;
mod heard;
pub mod kmeans;
#[cfg(feature = "net")]
pub mod net;
pub mod node;
pub mod share;

#[cfg(test)]
mod test_util;

pub use assign::{
    Allocation, Assignment, Candidate, ClusterReport, Mode, Order, Reason, UavReport, allocate,
};
pub use base::{Base, BaseSnapshot, CLUSTER_CACHE_CAPACITY, CacheStats, UavMemory};
pub use cluster::{Cluster, Clusters, Elbow};
pub use error::{Error, Result};
pub use heard::Heard;
pub use kmeans::Centroid;
