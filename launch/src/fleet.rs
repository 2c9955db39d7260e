//! `launch fleet`: the fleet as processes over Zenoh (DESIGN 6,
//! docs/fleet.md), supervised, with fault injection.
//!
//! How it works: launch reserves one loopback port per process, spawns
//! `fire-world run`, `base-station run` and N `uav-agent run` (found next
//! to its own executable, or in `FLEET_BIN_DIR`), each listening on its own
//! port and connecting to the ports of those it talks to ([`net`]): the
//! base to the world and every UAV, a UAV to the world and the base (UAVs
//! never talk to each other). It reads the JSON lines every process writes
//! on stdout ([`lines`]: the world's progress, losses and result, the
//! base's re-allocations, each process's last counts), draws a progress
//! line, and injects the faults asked for when the world reaches their
//! tick ([`faults`]): kill -9, freeze, and restart with the same id and
//! port. The processes are supervised by [`supervisor`]: stop request,
//! SIGTERM, SIGKILL, every child reaped.
//!
//! With `--netns` (root only) the processes run across network namespaces
//! joined by lossy, rate-capped links instead of on loopback ([`net`],
//! [`crate::netns`]): real links, as across hosts.
//!
//! Nothing here knows a rule of the mission: the result is the world's.
//!
//! Layout: [`args`] (the flags and their checks), [`plan`] (the children's
//! command lines and shared files), [`mod@run`] (one run, start to report),
//! [`report`], [`role`] (who the processes are, their ports),
//! [`world_log`] (the folder of the world's log).

pub mod args;
pub mod faults;
pub mod lines;
pub mod net;
pub mod plan;
pub mod report;
pub mod role;
pub mod run;
pub mod supervisor;
pub mod world_log;

pub use args::FleetArgs;
pub use plan::bin_dir;
pub use report::{FleetError, FleetReport};
pub use run::run;

use anyhow::{Context, Result};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The whole command: run, print, exit code (0 success, 1 failed mission,
/// 2 usage or start-up error, 130 interrupted).
pub fn fleet_cmd(a: &FleetArgs) -> Result<ExitCode> {
    match run(a, &interrupt_flag()?) {
        Ok(rep) => {
            report::print_report(a, &rep)?;
            Ok(ExitCode::from(u8::from(!rep.result.outcome.success)))
        }
        Err(e) => Ok(exit_on(e)),
    }
}

/// Set by the first ctrl-c or SIGTERM: the run stops its processes.
pub fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&interrupted))
            .context("installing the ctrl-c handler")?;
    }
    Ok(interrupted)
}

/// A run that did not end with a result: its one line, and the exit code
/// (2 start-up, 130 interrupted, 1 during the run).
pub fn exit_on(e: FleetError) -> ExitCode {
    match e {
        FleetError::Start(e) => {
            eprintln!("launch: {e:#}");
            ExitCode::from(2)
        }
        FleetError::Interrupted => {
            eprintln!("launch: interrupted; every process stopped");
            ExitCode::from(130)
        }
        FleetError::Run(e) => {
            eprintln!("launch: {e}");
            ExitCode::from(1)
        }
    }
}
