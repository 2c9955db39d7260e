//! `uav-agent`: parse, run, map the outcome to an exit code (0 ok, 1 a
//! verification failed, 2 bad input or startup error).

use clap::Parser;
use std::process::ExitCode;
use uav_agent::cli::{Cli, run};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let no_command = "no command given (see --help)";
            return fleet_runtime::process::exit_refused(&e, "uav-agent", no_command);
        }
    };
    match run(cli) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e @ uav_agent::Error::Interrupted(code)) => {
            eprintln!("uav-agent: {e}");
            ExitCode::from(code)
        }
        Err(e) => {
            eprintln!("uav-agent: {e}");
            ExitCode::from(2)
        }
    }
}
