//! The fleet's shared vocabulary: what every process agrees on.
//!
//! Layout, one folder a part:
//! - [`model`]: the world every process reasons about: newtypes for cells,
//!   headings, water, ids, ticks and intensities (DESIGN 1-3), the grid and
//!   its move function and viable set Phi, scenario files and the six
//!   shipped scenarios (DESIGN 7), scenarios generated from a seed.
//! - [`wire`]: the only `encode` / `decode` of the workspace (postcard),
//!   [`WIRE_VERSION`], and the messages, one module per direction of flow
//!   (DESIGN 6), plus the samples a live view reads.
//! - [`radio`]: the emulated base-drone radio links, a pure delivery function.
//! - [`net`]: the Zenoh side: one function per key expression, the fleet's
//!   roles and its one access-control table, the fleet CA and certificates
//!   (feature `keys`), the Zenoh configuration and the denial counter
//!   (feature `net`).
//! - [`node`]: the sans-I/O `Event` / `Command` / `Node` contract of the
//!   fleet's process cores (always built), the flags every fleet process
//!   takes (feature `cli`) and the one tokio + Zenoh shell that runs a `Node`
//!   in each process binary (feature `net`).
//!
//! This crate does no I/O beyond reading a scenario file a user names.

pub mod error;
pub mod model;
pub mod net;
pub mod node;
pub mod radio;
pub mod wire;

pub use error::{DecodeError, ScenarioError};
pub use model::map::{Map, Terrain, Viable};
pub use model::scenario::{Overrides, Params, Scenario};
pub use model::types::{Action, Cell, Heading, Intensity, Tick, UavId, UavState, Water};
pub use wire::{WIRE_VERSION, decode, encode};
