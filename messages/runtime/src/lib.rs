//! What runs a fleet core as a process, beside the vocabulary in
//! `messages`:
//! - [`shell`] (feature `net`): the one tokio + Zenoh runner of a
//!   [`messages::node::Host`], and the exit line every process writes;
//! - [`process`] (feature `cli`): the flags every fleet process takes;
//! - [`net`]: one function per Zenoh key expression ([`net::keys`]), the
//!   fleet's roles and its one access-control table ([`net::acl`]), the
//!   fleet CA and certificates (feature `keys`), the Zenoh configuration and
//!   the denial counter (feature `net`);
//! - [`router`] (feature `net`): a host's Zenoh router, which its
//!   processes join as clients;
//! - [`radio`]: both ends of the emulated radio links, as a drone and the
//!   base hold them (the cores use them in-process too).

pub mod net;
#[cfg(feature = "cli")]
pub mod process;
pub mod radio;
#[cfg(feature = "net")]
pub mod router;
#[cfg(feature = "net")]
pub mod shell;

pub use net::acl::Role;
pub use radio::{BaseRadio, DroneRadio, Inbox};
