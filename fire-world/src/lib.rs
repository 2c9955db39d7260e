//! The wildfire and the world step: a pure, deterministic state machine.
//!
//! This crate owns the physics and the clock of a run: fuel and fire in every
//! cell, what each UAV is and may do, engine failures, and the authoritative
//! tick. It implements DESIGN 2 (fire, Table I), the world side of DESIGN 3
//! (UAV moves, water, engine failures, StopSignal), the validation of
//! DESIGN 6 and the exact tick order of DESIGN 8. The model and the core
//! do no I/O and read no clock (the log's file and the Zenoh shell are the
//! crate's only I/O): the same seed gives the same run, in the
//! multi-process fleet and in the in-process simulator alike. It knows
//! nothing of clustering or of GR(1).
//!
//! Layout:
//! - `fire`: the fire model: per-cell fuel and state, growth with snapshot
//!   spread, drops and extinguishing.
//! - `uav`: what the world tracks per UAV (StopSignal, landing count,
//!   counters) and the seeded engine-failure generator ([`ENGINE_STREAM`]).
//! - `validate`: the move validator and its typed refusal [`MoveRefused`].
//! - `world`: [`World`], the tick API shared by fleet and simulator.
//! - `outcome`: [`Outcome`], a run's report (serde, stable key names).
//! - [`trace`]: the JSON-lines trace of a run, written the same way by the
//!   simulator and by the fleet's world process.
//! - [`log`]: the world's durable log (checksummed records, torn tail
//!   dropped), from which a killed world resumes.
//! - [`node`]: [`node::WorldNode`], the world process's sans-I/O core: the
//!   lockstep clock and fault handling of DESIGN 6 (docs/fleet.md).
//! - `net` (feature `net`): the world process over Zenoh, a thin shell.
//! - [`cli`]: the `fire-world` command line (`burn`, and `run` with `net`).
//! - `error`: the crate's [`Error`].
//!
//! How it works: tick `t` reads state `t` and writes state `t + 1` in two
//! calls. [`World::begin_tick`] draws the engine failures (step 1) and
//! returns the tick frame of state `t`; the base allocates (step 2) outside;
//! [`World::apply`] takes one optional Move per UAV and does the moves and
//! drops, the extinguishing, the growth and spread and the end check (steps
//! 3 to 6). The model choices DESIGN leaves open are in `docs/fire-world.md`.

pub mod cli;
mod error;
mod fire;
pub mod log;
#[cfg(feature = "net")]
pub mod net;
pub mod node;
mod outcome;
pub mod trace;
mod uav;
mod validate;
mod world;

#[cfg(test)]
mod test_util;

pub use error::{Error, Result};
pub use fire::{CellState, Forest};
pub use outcome::Outcome;
pub use uav::{ENGINE_STREAM, EngineFailures, UavStatus};
pub use validate::{MoveRefused, WaterRule};
pub use world::{Refusal, StepReport, World};
