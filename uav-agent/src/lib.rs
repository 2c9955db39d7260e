//! The UAV controller runtime and the GR(1) synthesizer of DESIGN 4 and 8,
//! with an independent verifier. See `docs/synthesis.md` for the spec, the
//! two controller families, Algorithm 2 as built here and the numbers.
//!
//! Layout:
//! - [`solver`]: a general explicit-state GR(1) game solver (winning region
//!   by the Piterman-Pnueli-Sa'ar fixpoint over `bitvec` sets, ranked
//!   attractors, counter strategies, witnesses of unrealizability).
//! - [`spec`]: the UAV specification of DESIGN 4 as a game, for any map and
//!   goal; Phi's dense pose index; the water rule.
//! - [`rh`]: receding-horizon bands, region games (strict, reach, mixed)
//!   and Algorithm 2; a region game is solved on poses (`rh/pose_game.rs`:
//!   its environment can only delay, so it is a one-player Buchi game, with
//!   the general solver's moves).
//! - [`synth`]: the families of a map (whole grid, receding horizon), on
//!   every core, deterministic; per-game reports.
//! - `work`: how synthesis runs: on a rayon pool, in item order, watched
//!   for progress and cancellation, timed by a clock passed in.
//! - `table`: bit-packed move tables.
//! - [`controllers`]: the runtime of DESIGN 8 over those tables (one pure
//!   `step`), [`controllers_for`].
//! - [`agent`]: the sans-I/O [`Agent`] (one per UAV) and the closed loops
//!   handed to the verifier.
//! - [`verify`]: the independent closed-loop verifier (safety on every
//!   transition, fair cycles by SCC).
//! - [`artifact`]: the controller file (postcard, checksums, map check).
//! - `slugs`: export of any game as a slugs structured spec.
//! - [`node`]: [`node::UavNode`], the UAV process's sans-I/O core: orders
//!   per tick, re-sends, flying on without the base (docs/fleet.md).
//! - `net` (feature `net`): the UAV process over Zenoh, a thin shell.
//! - `run_args`: the UAV process's flags (also built by `launch`).
//! - [`cli`]: the `uav-agent` command line (and `run` with `net`).

pub mod agent;
pub mod artifact;
pub mod cache;
pub mod cli;
pub mod controllers;
mod error;
#[cfg(feature = "net")]
pub mod net;
pub mod node;
pub mod rh;
mod run_args;
mod slugs;
pub mod solver;
pub mod spec;
pub mod synth;
mod table;
pub mod verify;
pub mod watch;
mod work;

#[cfg(test)]
mod default_map_tests;
#[cfg(test)]
mod scaling_tests;
#[cfg(test)]
pub(crate) mod test_util;

pub use agent::Agent;
pub use controllers::{ControllerKind, Controllers, controllers_for};
pub use error::{Error, Result};
