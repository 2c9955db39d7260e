//! What the misbehaving fixture binaries (`garbage`, `replay`) share: the
//! fleet they join, and how they run in the fleet's shell.

use messages::net::config::{Identity, ZenohArgs};
use messages::node::Node;
use messages::node::shell::{ShellConfig, run_blocking};
use std::process::ExitCode;

/// The fleet a fixture joins.
#[derive(Debug, clap::Args)]
pub struct FleetArgs {
    #[arg(long)]
    pub run: String,
    #[arg(long)]
    pub uavs: u8,
    /// Stop when stdin closes (as the fleet's processes do).
    #[arg(long)]
    pub watch_stdin: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// The liveliness token of fixture `name` in run `run`: a key under the
/// run's, which no fleet process declares.
pub fn token(run: &str, name: &str) -> String {
    format!(
        "{}/{name}",
        messages::net::keys::everything(run).trim_end_matches("/**")
    )
}

/// Runs `node` as process `name` of the fleet with `identity` to its end:
/// exit 0, or 2 with one line saying why.
pub fn run<N: Node>(node: &mut N, fleet: &FleetArgs, identity: Identity, name: &str) -> ExitCode {
    let shell = ShellConfig {
        zenoh: fleet.zenoh.clone(),
        identity,
        trace: None,
    };
    match run_blocking(node, &shell, fleet.watch_stdin, name) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(2)
        }
    }
}
