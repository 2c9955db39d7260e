//! Integration and fault-injection tests of the fleet.
//!
//! Layout:
//! - `tests/tests.rs`: the one integration-test binary; its modules
//!   `support` (building and running `launch fleet` under a deadline, every
//!   process reaped), `lockstep_parity`, `faults` and `supervision`.
//! - `src/bin/garbage.rs`: a fixture that publishes malformed bytes and
//!   illegal Moves on every key of a fleet.
//!
//! The library itself is empty: nothing here is needed by the product.
