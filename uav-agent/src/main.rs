//! `uav-agent`: parse, run, map the outcome to an exit code (0 ok, 1 a
//! verification failed, 2 bad input or startup error).

use clap::Parser;
use std::process::ExitCode;
use uav_agent::cli::{Cli, run};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's first line, which names the bad flag or value.
            let text = e.render().to_string();
            let line = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("bad arguments");
            eprintln!(
                "uav-agent: {} (see --help)",
                line.trim_start_matches("error: ")
            );
            return ExitCode::from(2);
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
