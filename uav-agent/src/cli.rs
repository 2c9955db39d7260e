//! The `uav-agent` command line: `synthesize`, `check` and (with `net`)
//! `run`, the UAV process.
//!
//! This is the shell: the only place that reads the wall clock (for the
//! timings it reports) and prints.
//!
//! Layout: `synthesize` makes the families and their reports, `output`
//! (below it: it uses nothing of `synthesize`) names the families and
//! prints the summary table and writes the slugs specs.

mod output;
mod synthesize;

pub use crate::run_args::RunArgs;
pub use output::{FamilyArg, FamilyRow};
pub use synthesize::SynthesizeArgs;

use crate::agent::{GoalLoop, checked_goals};
use crate::artifact;
use crate::controllers::{ControllerKind, Controllers};
use crate::error::Result;
use crate::verify::{Start, verify};
use crate::work::{par_map, workers};
use clap::{Args, Parser, Subcommand};
use messages::Scenario;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Parser)]
#[command(
    name = "uav-agent",
    version,
    about = "GR(1) controllers of the UAV fleet (DESIGN 4, 8)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Synthesize (and optionally verify, save, export) the controllers of a scenario's map.
    Synthesize(SynthesizeArgs),
    /// Load a controller artifact for a scenario's map and verify it.
    Check(CheckArgs),
    /// The UAV process of a fleet over Zenoh (docs/fleet.md).
    #[cfg(feature = "net")]
    Run(RunCmd),
}

/// `uav-agent run`: the process's flags and its Zenoh flags.
#[cfg(feature = "net")]
pub type RunCmd = fleet_runtime::net::config::RunCmd<RunArgs>;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The artifact written by `synthesize --out`.
    #[arg(long, value_name = "FILE")]
    pub artifact: PathBuf,
    /// Scenario name (S1..S6) or path; the artifact must be for its map.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    /// Which controllers of the artifact to check.
    #[arg(long, value_enum, default_value_t = ControllerKind::Whole)]
    pub controller: ControllerKind,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs the command line; `Ok(false)` when a verification failed.
pub fn run(cli: Cli) -> Result<bool> {
    match cli.command {
        Command::Synthesize(args) => synthesize::synthesize_cmd(&args),
        Command::Check(args) => check_cmd(&args),
        #[cfg(feature = "net")]
        Command::Run(cmd) => crate::net::run_process(&cmd.args, &cmd.zenoh).map(|()| true),
    }
}

fn check_cmd(args: &CheckArgs) -> Result<bool> {
    let map = Scenario::load(&args.scenario)?.map;
    let ctrl = artifact::load(&args.artifact, &map, args.controller)?;
    let threads = args.threads.unwrap_or_else(workers).max(1);
    let t0 = Instant::now();
    let (ok, of) = verify_all(&ctrl, threads);
    let bytes = std::fs::metadata(&args.artifact).map_or(0, |m| m.len());
    println!(
        "{} ({bytes} bytes): {} controllers; verified {ok}/{of} goals in {:.1} ms",
        args.artifact.display(),
        ctrl.kind().name(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    Ok(ok == of)
}

/// (goals passed, goals checked) for one runtime.
fn verify_all(ctrl: &Controllers, threads: usize) -> (usize, usize) {
    let goals = checked_goals(ctrl);
    let ok = par_map(&goals, threads, |&goal| {
        verify(
            ctrl.map(),
            goal,
            &GoalLoop { ctrl, goal },
            Start::Everywhere,
        )
        .is_ok()
    });
    (ok.iter().filter(|&&b| b).count(), goals.len())
}
