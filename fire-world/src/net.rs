//! The world process over Zenoh: [`WorldNode`] in the fleet's one shell
//! (`fleet_runtime::shell`). Nothing here but wiring.

use crate::node::{FleetResult, WorldNode};
use fleet_runtime::shell::{ShellConfig, ShellError, run_blocking};

/// Runs the world process to its end; the result, or `None` if the run
/// never started (the reason is in the node's start error, returned as `Err`).
pub fn run(
    node: WorldNode,
    shell: &ShellConfig,
    watch_stdin: bool,
) -> Result<FleetResult, RunError> {
    let (node, ran) = run_blocking(node, shell, watch_stdin, "world");
    ran.map_err(RunError::Shell)?;
    if let Some(r) = node.result() {
        return Ok(r.clone());
    }
    Err(RunError::Start(
        node.start_error()
            .unwrap_or("the session ended before the run")
            .to_string(),
    ))
}

/// Why the world process did not produce a result.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Shell(ShellError),
    #[error("{0}")]
    Start(String),
}
