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
    // Not a `source`: the message already says it, and printers of error
    // chains (anyhow's `{:#}`) would say it twice on the line.
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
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

/// The line (from 1) of byte `offset` of `text`: where an error in a TOML
/// file (a scenario, radio settings) says it is.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of a TOML syntax or schema error in `text` (1 when toml gives
/// no position): every TOML file a user writes (a scenario, radio
/// settings, a plan, a fault schedule) has its errors said at a line.
pub fn toml_line(text: &str, e: &toml::de::Error) -> usize {
    e.span().map_or(1, |s| line_of(text, s.start))
}

/// A TOML error as "line N: message", for a file whose caller names it.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    format!("line {}: {}", toml_line(text, e), e.message())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_count_from_one_and_an_offset_past_the_end_is_the_last() {
        let text = "a = 1\nb = 2\n\nc = x\n";
        assert_eq!(line_of(text, 0), 1);
        assert_eq!(line_of(text, 5), 1);
        assert_eq!(line_of(text, 6), 2);
        assert_eq!(line_of(text, text.find('c').unwrap()), 4);
        assert_eq!(line_of(text, 999), 5);
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        assert_eq!(toml_line(text, &e), 4);
        assert_eq!(toml_error(text, &e), format!("line 4: {}", e.message()));
    }
}
