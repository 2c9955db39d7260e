//! Errors of the `fire-world` command line.

/// What stops the `fire-world` binary before or after a run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scenario named or its file cannot be used.
    #[error(transparent)]
    Scenario(#[from] messages::ScenarioError),
    /// The command line is wrong (one line, from clap).
    #[error("{0}")]
    Usage(String),
    /// Writing the result to stdout failed.
    #[error("cannot write the result: {0}")]
    Output(#[from] std::io::Error),
}

pub type Result<T> = std::result::Result<T, Error>;
