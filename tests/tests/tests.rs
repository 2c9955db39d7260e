//! The fleet's integration tests: one binary (STYLE 12), real processes
//! over Zenoh on loopback (and, as root, across network namespaces), every
//! wait bounded and every process reaped.
//!
//! Each test runs `launch fleet` (and `launch sim` where it compares), with
//! its artefacts (logs, traces) in `target/fleet-tests/<test name>/`.

mod base_failover;
mod faults;
mod layering;
mod lockstep_parity;
mod netns;
mod recording;
mod security;
mod supervision;
mod support;
mod vendored_patch;
mod view;
mod world_restart;
