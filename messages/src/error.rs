//! Errors of the shared vocabulary.

use std::path::PathBuf;

/// A sample's bytes could not be turned into the message expected on its key.
///
/// Expected in normal operation (a foreign or desynced peer): callers log it,
/// count it and drop the sample.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    /// postcard could not read a value of the expected type.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A value was read but bytes were left over: a peer speaking another layout.
    #[error("{0} trailing byte(s) after the message")]
    TrailingBytes(usize),
    /// The message carries a wire version this build does not speak.
    #[error("wire version {found}, expected {expected}")]
    Version { found: u16, expected: u16 },
}

/// A scenario file that cannot be used, with where and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or has a wrong or unknown key.
    #[error("{origin}:{line}: {message}")]
    Syntax {
        origin: String,
        line: usize,
        message: String,
    },
    /// The file parses but describes an impossible world.
    #[error("{origin}:{line}: {message}")]
    Invalid {
        origin: String,
        line: usize,
        message: String,
    },
    /// Neither a shipped scenario name nor a readable file.
    #[error("unknown scenario '{0}': give S1..S6 or a path to a .toml file")]
    Unknown(String),
}
