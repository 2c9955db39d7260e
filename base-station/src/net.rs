//! The base process over Zenoh: [`BaseNode`] in the fleet's one shell
//! (`fleet_runtime::shell`). Nothing here but wiring.

use crate::node::BaseNode;
use fleet_runtime::shell::{ShellConfig, ShellError, run_blocking};

/// Runs the base process until the world's last frame or a stop request.
pub fn run(node: BaseNode, shell: &ShellConfig, watch_stdin: bool) -> Result<(), ShellError> {
    run_blocking(node, shell, watch_stdin, "base").1
}
