//! The world every process reasons about, with no I/O but reading a
//! scenario file a user names.
//!
//! - [`types`]: newtypes for cells, headings, water, ids, ticks and fire
//!   intensities (DESIGN 1-3).
//! - [`map`]: the grid, its terrain, the move function of Definition 7 and
//!   the viable set Phi (DESIGN 1, 3).
//! - [`scenario`]: scenario files in TOML, the six shipped scenarios S1..S6
//!   (DESIGN 7) and their validation.
//! - [`generate`]: scenarios on maps of any side, drawn from a seed.

pub mod generate;
pub mod map;
pub mod scenario;
pub mod types;
