//! The sans-I/O contract between a fleet process's core and its shell
//! (STYLE 4, after stateright's `Actor`).
//!
//! A process core (`fire_world::node::WorldNode`, `base_station::node::BaseNode`,
//! `uav_agent::node::UavNode`) is a plain state machine: it is handed one
//! [`Event`] at a time, with the shell's clock reading, and *records*
//! [`Command`]s instead of doing I/O. The Zenoh shell (`shell`, feature
//! `net`) turns samples, liveliness changes, timers and stop requests into
//! events and carries out the commands; the node cores' unit tests drive the
//! same cores with no Zenoh at all, dropping, duplicating and reordering
//! messages at will.
//!
//! These types never cross the wire: they live here only because every
//! process crate and the shell share them, and processes depend on
//! `messages` alone.
//!
//! Also here: [`process`] (feature `cli`), the flags every fleet process
//! takes, and [`shell`] (feature `net`), the one tokio + Zenoh shell.

#[cfg(feature = "cli")]
pub mod process;
#[cfg(feature = "net")]
pub mod shell;

use std::time::Duration;

/// How long the base or a drone waits for a world whose token has gone
/// away before it stops (each keeps its memory meanwhile): a world restarts
/// from its log in about a second; past this bound it is not coming back,
/// and a process without a world has nothing to do. One bound for both, so
/// that neither gives up on a restarting world before the other.
pub const WORLD_WAIT: Duration = Duration::from_secs(30);

/// How long a process waits for its [`Node::announce_after`] token before
/// it declares its own anyway: a drone started while the base is down
/// joins after this. Long against the links of a 200-process fleet coming
/// up on 2 cores (seconds), short against the world's wait for its fleet.
pub const ANNOUNCE_WAIT: Duration = Duration::from_secs(10);

/// Something that happened to a process. `now` (the argument of
/// [`Node::on_event`]) is the shell's monotonic clock since start-up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// The shell is up: session open, subscribers and token declared.
    Start,
    /// A sample arrived on one of the node's subscriptions.
    Sample { key: String, bytes: Vec<u8> },
    /// A liveliness token appeared (`present`) or went away.
    Liveliness { key: String, present: bool },
    /// The timer set by the last [`Command::SetTimer`] is due.
    Timer,
    /// The process was asked to stop (stdin closed, SIGINT or SIGTERM).
    StopRequested,
}

/// Something a core wants done.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// Put `bytes` on `key` (best effort: Zenoh may drop it silently while a
    /// link is down, so every protocol message is re-sent until answered).
    Publish { key: String, bytes: Vec<u8> },
    /// Wake the core with [`Event::Timer`] at `at` on the shell's clock;
    /// replaces any timer set before.
    SetTimer { at: Duration },
    /// One line for the supervisor on stdout (no newline).
    Stdout(String),
    /// Text appended to the trace file, if the process writes one.
    Trace(String),
    /// The core is done: the shell undeclares, closes the session, returns.
    Finish,
    /// Bytes appended to the file at `path` (created if need be), written
    /// with one `write` before the next command runs: a durable log's
    /// record, which must be on file before the message it vouches for
    /// goes out.
    Append {
        path: std::path::PathBuf,
        bytes: Vec<u8>,
    },
}

/// A process core driven by the shell.
pub trait Node {
    /// The liveliness token this process holds for its life.
    fn token(&self) -> String;
    /// Key expressions of the samples it wants.
    fn subscriptions(&self) -> Vec<String>;
    /// Key expression of the liveliness tokens it watches (with history).
    fn liveliness(&self) -> String;
    /// A token (one of those it watches) to see before declaring its own,
    /// for at most [`ANNOUNCE_WAIT`]; none by default. A drone names its
    /// base's: the world starts on every drone's token, so it then starts
    /// on drones whose link to the base is up, and none of them hears the
    /// first frame before its base (which would be a Move decided without
    /// orders, and the lockstep lost).
    fn announce_after(&self) -> Option<String> {
        None
    }
    /// Handles one event at shell time `now`, appending commands to `out`.
    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>);
    /// What a live view may show of this process now: a key and its sample
    /// (none by default). The shell asks at most every [`VIEW_EVERY`] of
    /// its clock, and once more when the core finishes; nothing of the
    /// protocol depends on it.
    fn view(&self) -> Option<(String, Vec<u8>)> {
        None
    }
}

/// How often a process offers its [`Node::view`] at most: a browser
/// redraws ten times a second.
pub const VIEW_EVERY: Duration = Duration::from_millis(100);
