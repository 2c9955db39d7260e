//! The fleet on Zenoh: what every process agrees on before a byte moves.
//!
//! - [`keys`]: one function per Zenoh key expression, every key under a run id.
//! - [`acl`]: the fleet's roles, the one table of who may put, subscribe to
//!   and hold liveliness on which key, and Zenoh's access control built from it.
//! - `security` (feature `keys`): the fleet CA and per-role certificates
//!   (made with rcgen), checked before Zenoh starts.
//! - `config` (feature `net`): the Zenoh flags and configuration every
//!   process shares; the only place Zenoh's JSON5 configuration keys are
//!   written.
//! - `denials` (feature `net`): counts what Zenoh's access control refused.

pub mod acl;
#[cfg(feature = "net")]
pub mod config;
#[cfg(feature = "net")]
pub mod denials;
pub mod keys;
#[cfg(feature = "keys")]
pub mod security;
