//! Errors of the synthesizer, the artifact and the CLI.

use messages::Cell;
use std::path::PathBuf;

/// Everything that can go wrong in this crate, named by what failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A game that cannot be built (too large, a move to no state).
    #[error("game: {0}")]
    Game(String),
    /// The scenario named on the command line could not be loaded.
    #[error(transparent)]
    Scenario(#[from] messages::ScenarioError),
    /// A file could not be read or written. The io error is in the
    /// message, and so not also its source (a chain would say it twice).
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A controller artifact that is not ours, is damaged, or is of another version.
    #[error("artifact {path}: {reason}")]
    Artifact { path: PathBuf, reason: String },
    /// A controller artifact made for another map.
    #[error(
        "artifact {path} was made for another map (map checksum {found:016x}, this map {expected:016x})"
    )]
    WrongMap {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    /// The family asked for is not in the artifact.
    #[error("artifact {path} holds no {family} controllers")]
    MissingFamily { path: PathBuf, family: &'static str },
    /// A synthesized strategy that the runtime tables cannot hold.
    #[error("synthesis for goal {goal}: {reason}")]
    Synthesis { goal: Cell, reason: String },
    /// A controller the verifier rejected.
    #[error("verification of goal {goal}: {reason}")]
    Verification { goal: Cell, reason: String },
    /// Synthesis stopped on request (ctrl-c or SIGTERM) before it finished.
    #[error("synthesis cancelled")]
    Cancelled,
    /// The command line stopped on a signal before it finished; the exit
    /// code the shell expects for it (130 for SIGINT, 143 for SIGTERM).
    #[error("interrupted; synthesis stopped, nothing written")]
    Interrupted(u8),
    /// Bad command-line input not caught by the parser.
    #[error("{0}")]
    Config(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_io_error_is_said_once_even_through_an_error_chain() {
        let e = Error::Io {
            path: "/dev/null".into(),
            error: std::io::Error::from(std::io::ErrorKind::AlreadyExists),
        };
        assert_eq!(e.to_string(), "/dev/null: entity already exists");
        // A reader of the chain (anyhow's `{:#}`) finds nothing more to add.
        assert!(std::error::Error::source(&e).is_none());
    }
}
