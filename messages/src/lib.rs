//! The fleet's shared vocabulary: what every process agrees on.
//!
//! Layout:
//! - [`types`]: newtypes for cells, headings, water, ids, ticks and fire
//!   intensities (DESIGN 1-3).
//! - [`map`]: the grid, its terrain, the move function of Definition 7 and the
//!   viable set Phi (DESIGN 1, 3).
//! - [`scenario`]: scenario files in TOML, the six shipped scenarios S1..S6
//!   (DESIGN 7) and their validation.
//! - [`generate`]: scenarios on maps of any side, drawn from a seed.
//! - [`wire`]: the only `encode` / `decode` of the workspace (postcard) and
//!   [`WIRE_VERSION`].
//! - [`world_to_all`], [`base_to_uav`], [`uav_to_world`], [`uav_to_base`]:
//!   the messages, one module per direction of flow (DESIGN 6).
//! - [`radio`]: the emulated base-drone radio links, a pure delivery function.
//! - [`keys`]: one function per Zenoh key expression, every key under a run id.
//! - [`acl`]: the fleet's roles, the one table of who may put, subscribe to
//!   and hold liveliness on which key, and Zenoh's access control built from it.
//! - `security` (feature `keys`): the fleet CA and per-role certificates
//!   (made with rcgen), checked before Zenoh starts.
//! - `net` (feature `net`): the Zenoh flags and configuration every process
//!   shares; the only place Zenoh's JSON5 configuration keys are written.
//! - [`node`]: the sans-I/O `Event` / `Command` / `Node` contract of the
//!   fleet's process cores (no I/O, always built).
//! - `process` (feature `cli`): the flags every fleet process takes.
//! - `shell` (feature `net`): the one tokio + Zenoh shell that runs a
//!   `Node` in each process binary, stop requests, log set-up; `denials`
//!   counts what Zenoh's access control refused.
//!
//! This crate does no I/O beyond reading a scenario file a user names.

pub mod acl;
pub mod base_to_uav;
#[cfg(feature = "net")]
pub mod denials;
pub mod error;
pub mod generate;
pub mod keys;
pub mod map;
#[cfg(feature = "net")]
pub mod net;
pub mod node;
#[cfg(feature = "cli")]
pub mod process;
pub mod radio;
pub mod scenario;
#[cfg(feature = "keys")]
pub mod security;
#[cfg(feature = "net")]
pub mod shell;
pub mod types;
pub mod uav_to_base;
pub mod uav_to_world;
pub mod view;
pub mod wire;
pub mod world_to_all;

pub use error::{DecodeError, ScenarioError};
pub use map::{Map, Terrain, Viable};
pub use scenario::{Params, Scenario};
pub use types::{Action, Cell, Heading, Intensity, Tick, UavId, UavState, Water};
pub use wire::{WIRE_VERSION, decode, encode};
