//! The UAV process over Zenoh: [`UavNode`] in the fleet's one shell
//! (`fleet_runtime::shell`). Nothing here but wiring.

use crate::error::{Error, Result};
use crate::node::UavNode;
use crate::run_args::RunArgs;
use fleet_runtime::shell::{ShellConfig, run_blocking};

/// Runs the UAV process until the world's last frame or a stop request.
/// Bad flags, controllers that cannot be had, or no session are errors
/// (exit code 2).
pub fn run_process(args: &RunArgs, zenoh: &fleet_runtime::net::config::ZenohArgs) -> Result<()> {
    fleet_runtime::shell::init_logging();
    let node: UavNode = args.node().map_err(Error::Config)?;
    let role = fleet_runtime::net::acl::Role::Uav(messages::UavId(args.id));
    let shell = ShellConfig::of_process(zenoh, role, &args.process);
    run_blocking(node, &shell, args.process.watch_stdin, "uav")
        .1
        .map_err(|e| Error::Config(e.to_string()))
}
