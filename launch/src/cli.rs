//! The `launch` command line: the commands and their dispatch. Each
//! in-process command lives in its own module (`sim`, `experiments`,
//! `scenarios`); the fleet's, chaos's and the keys' in theirs.

mod experiments;
mod scenarios;
mod sim;

pub use experiments::{SweepArgs, Table2Args};
pub use scenarios::ScenariosArgs;
pub use sim::{ReplayArgs, SimArgs};

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

pub use fleet_runtime::process::out_file;

/// The pictures the figures are drawn as, by the file's extension.
pub const PICTURES: [&str; 4] = ["png", "jpg", "jpeg", "bmp"];

/// A picture a command will draw (`--figure`, `--plot`): an [`out_file`]
/// whose extension says a format the drawing writes.
pub fn picture(s: &str) -> Result<PathBuf, String> {
    let p = out_file(s)?;
    let ext = p.extension().map(|e| e.to_string_lossy().to_lowercase());
    match ext {
        Some(e) if PICTURES.contains(&e.as_str()) => Ok(p),
        _ => Err(format!("a picture is one of .{}", PICTURES.join(", ."))),
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "launch",
    version,
    about = "Run UAV firefighting missions: in-process, as a fleet of processes, or as experiments"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one mission in-process and print its result.
    Sim(SimArgs),
    /// Re-run a trace (`--trace`) or a recording (`--mcap`) and check
    /// that it matches, state by state.
    Replay(ReplayArgs),
    /// Reproduce the paper's Table II.
    Table2(Table2Args),
    /// Table II again for each value of one radio parameter: how the fleet
    /// copes as the links degrade.
    Sweep(SweepArgs),
    /// Show the scenarios' initial conditions.
    Scenarios(ScenariosArgs),
    /// Run one mission as a fleet of processes over Zenoh (the default
    /// command: S1 with 3 UAVs), with fault injection; see docs/fleet.md.
    Fleet(Box<crate::fleet::FleetArgs>),
    /// Run many fleet missions under random faults (kill, freeze, restart
    /// of any process) and check every rule; see docs/fleet.md.
    Chaos(crate::chaos::ChaosArgs),
    /// Make a fleet's key folder: a CA and a key and certificate per
    /// process (world, base, uav-0.., observer); see docs/security.md.
    Keys(crate::keys::KeysArgs),
    /// Run a host's Zenoh router (mutual TLS, the fleet's access control):
    /// the host's processes join it as clients; see docs/deploy.md.
    Router(fleet_runtime::net::config::RunCmd<fleet_runtime::router::RouterArgs>),
    /// Start one host's share of a fleet spread over machines, as a plan
    /// file describes it: its router and its processes; see docs/deploy.md.
    Host(crate::host::HostArgs),
}

/// Runs the command line; the exit code is 0 on success, 1 when a mission
/// or check failed, 2 on a usage or start-up error.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            return fleet_runtime::process::exit_refused(
                &e,
                "launch",
                "a subcommand is needed (see --help)",
            );
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("launch: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        // The README's main command: the default fleet (S1, 3 UAVs).
        None => crate::fleet::fleet_cmd(&crate::fleet::FleetArgs::default_fleet()),
        Some(Command::Fleet(a)) => crate::fleet::fleet_cmd(&a),
        Some(Command::Chaos(a)) => crate::chaos::chaos_cmd(&a),
        Some(Command::Keys(a)) => crate::keys::keys_cmd(&a),
        Some(Command::Host(a)) => crate::host::host_cmd(&a),
        Some(Command::Router(c)) => {
            fleet_runtime::shell::init_logging();
            fleet_runtime::router::run_router(&c.args, &c.zenoh)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Sim(a)) => sim::sim_cmd(&a),
        Some(Command::Replay(a)) => sim::replay_cmd(&a),
        Some(Command::Table2(a)) => experiments::table2_cmd(&a),
        Some(Command::Sweep(a)) => experiments::sweep_cmd(&a),
        Some(Command::Scenarios(a)) => scenarios::scenarios_cmd(&a),
    }
}
