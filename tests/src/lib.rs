//! Integration and fault-injection tests of the fleet.
//!
//! Layout:
//! - [`bus`]: the fleet's node cores on an in-memory bus with a virtual
//!   clock (shuffled, duplicated, dropped samples), and [`bus::explore`],
//!   every delivery choice of a short mission enumerated: the protocol's
//!   tests without Zenoh (`cargo test -p fleet-tests --lib`).
//! - `tests/tests.rs`: the one integration-test binary; its modules
//!   `support` (building and running `launch fleet` under a deadline, every
//!   process reaped), `lockstep_parity`, `faults` and `supervision`.
//! - `src/bin/garbage.rs`: a fixture that publishes malformed bytes and
//!   illegal Moves on every key of a fleet; `src/bin/replay.rs` records a
//!   fleet's messages and sends them again into a later run. [`fixture`]:
//!   what they share.
//! - [`trace_frames`]: a trace's frames, for runs that differ only in
//!   their radio's header and counts.
//!
//! Nothing here is needed by the product.

pub mod bus;
pub mod fixture;
pub mod trace_frames;
