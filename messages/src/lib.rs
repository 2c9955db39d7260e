//! The fleet's shared vocabulary: what every process agrees on.
//!
//! Layout, one folder a part:
//! - [`model`]: the world every process reasons about: newtypes for cells,
//!   headings, water, ids, ticks and intensities (DESIGN 1-3), the grid and
//!   its move function and viable set Phi, scenario files and the six
//!   shipped scenarios (DESIGN 7), scenarios generated from a seed.
//! - [`wire`]: the messages' codec (postcard), [`WIRE_VERSION`], and the
//!   messages, one module per direction of flow (DESIGN 6), plus the
//!   samples a live view reads.
//! - [`radio`]: the emulated base-drone radio links, a pure delivery function.
//! - [`node`]: the typed, sans-I/O contract of the fleet's process cores
//!   (`Node`, its `Event`s and `Command`s, the topics), the [`node::Host`]
//!   every runner holds a core in, the in-process [`node::bus`] that runs a
//!   whole fleet's cores, and the protocol's waits.
//!
//! What runs a core as a process (the Zenoh shell, its configuration, the
//! keys, access control, denials and the radio's ends) is the crate
//! `fleet-runtime`, nested in this folder (`runtime/`). This crate does no
//! I/O beyond reading a scenario or radio file a user names.

mod error;
pub mod model;
pub mod node;
pub mod radio;
pub mod wire;

pub use error::{DecodeError, ScenarioError, toml_error, toml_line};
pub use model::map::{Map, Terrain, Viable};
pub use model::scenario::{MAX_INPUT_BYTES, Overrides, Params, Scenario, read_input};
pub use model::types::{Action, Cell, Heading, Intensity, Tick, UavId, UavState, Water};
pub use wire::{WIRE_VERSION, decode, encode};
