//! Integration and fault-injection tests of the fleet.
//!
//! Layout:
//! - [`bus`]: the fleet's node cores on an in-memory bus with a virtual
//!   clock (shuffled, duplicated, dropped samples), and [`bus::explore`],
//!   every delivery choice of a short mission enumerated: the protocol's
//!   tests without Zenoh (`cargo test -p fleet-tests --lib`).
//! - `tests/tests.rs`: the one integration-test binary, a module per
//!   subject (`tests/tests.rs` lists them): `support` (building and
//!   running `launch fleet` under a deadline, every process reaped), and
//!   the fleet's parity with the simulator, faults, supervision, base
//!   failover, the world's restart, security, network namespaces,
//!   recordings, the live view, the modules' layering and the vendored
//!   patch.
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
