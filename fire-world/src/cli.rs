//! The `fire-world` command line: parsing, running and printing, so that
//! `main.rs` only forwards its arguments.
//!
//! Exit codes (STYLE 2): 0 = ok, 2 = a bad command line or scenario. Every
//! error is one line on stderr; nothing here panics on user input.

use crate::error::{Error, Result};
use crate::outcome::Outcome;
use crate::world::World;
use clap::{Args, Parser, Subcommand};
use messages::Scenario;
use std::ffi::OsString;
use std::io::Write;
use std::process::ExitCode;

/// The fire world of the UAV fleet.
#[derive(Debug, Parser)]
#[command(name = "fire-world", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Let a scenario burn with no UAVs until the end and report how it went.
    Burn(BurnArgs),
}

#[derive(Debug, Args)]
pub struct BurnArgs {
    /// S1..S6, or a path to a scenario .toml file.
    #[arg(long)]
    pub scenario: String,
    /// Print the outcome as one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Seed of the run's random streams (with no UAVs nothing is drawn).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs a scenario with no UAVs to its end.
pub fn burn(scenario: &Scenario, seed: u64) -> Outcome {
    let mut world = World::new(scenario, 0, seed);
    while !world.is_done() {
        world.begin_tick();
        world.apply(&[]);
    }
    world.outcome()
}

/// The whole program: parse `args`, run, print; returns the exit code.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let stdout = std::io::stdout();
    match run(args, &mut stdout.lock()) {
        Ok(()) => ExitCode::SUCCESS,
        // A closed pipe (`fire-world burn ... | head`) is not a failure.
        Err(Error::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fire-world: {e}");
            ExitCode::from(2)
        }
    }
}

/// Parses `args` and runs the command, writing its result to `out`.
pub fn run<I, T>(args: I, out: &mut impl Write) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => return usage(e, out),
    };
    match cli.command {
        Command::Burn(a) => {
            let scenario = Scenario::load(&a.scenario)?;
            let outcome = burn(&scenario, a.seed);
            if a.json {
                let json = serde_json::to_string(&outcome)
                    .expect("an Outcome of plain numbers and bools always serializes");
                writeln!(out, "{json}")?;
            } else {
                writeln!(out, "{}", summary(&scenario, &outcome))?;
            }
        }
    }
    Ok(())
}

/// Help and version go to `out`; any other clap error becomes one line.
fn usage(e: clap::Error, out: &mut impl Write) -> Result<()> {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            write!(out, "{e}")?;
            Ok(())
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => Err(Error::Usage(
            "no command given (try 'fire-world burn --scenario S1', or --help)".into(),
        )),
        _ => {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("bad command line");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            Err(Error::Usage(format!("{first} (see --help)")))
        }
    }
}

/// One human line about a burn.
pub fn summary(scenario: &Scenario, o: &Outcome) -> String {
    let verdict = if o.success {
        "success".to_string()
    } else if o.fuel < scenario.params.min_fuel {
        format!("failed: fuel {} < {}", o.fuel, scenario.params.min_fuel)
    } else {
        "failed: still burning at max_ticks".to_string()
    };
    format!(
        "{}: no UAVs, ended at tick {} ({} s); {} of {} forest cells burnt out, \
         fuel left {} of {}, at most {} burning at once; {verdict}",
        scenario.name,
        o.ticks,
        o.time_s,
        o.burnt_out,
        scenario.map.forest_cells().count(),
        o.fuel,
        scenario.map.total_fuel(),
        o.max_burning,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_to_string(args: &[&str]) -> Result<String> {
        let mut out = Vec::new();
        run(args, &mut out)?;
        Ok(String::from_utf8(out).expect("utf-8 output"))
    }

    #[test]
    fn burn_json_has_every_outcome_key() {
        let text = run_to_string(&["fire-world", "burn", "--scenario", "s2", "--json"]).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut expected = [
            "success",
            "ticks",
            "time_s",
            "fuel",
            "drops",
            "extinguished",
            "burnt_out",
            "max_burning",
            "engine_failures",
            "faults",
        ];
        expected.sort_unstable();
        assert_eq!(keys, expected);
        assert_eq!(v["burnt_out"], 50);
        assert_eq!(v["time_s"].as_u64(), v["ticks"].as_u64().map(|t| 3 * t));
    }

    #[test]
    fn a_bad_flag_is_one_usage_line() {
        let e = run_to_string(&["fire-world", "burn", "--scenari", "S1"]).unwrap_err();
        let line = e.to_string();
        assert!(matches!(e, Error::Usage(_)));
        assert!(!line.contains('\n'), "{line}");
        assert!(line.contains("--scenari"), "{line}");
        let e = run_to_string(&["fire-world"]).unwrap_err();
        assert!(e.to_string().contains("no command"));
    }

    #[test]
    fn an_unknown_scenario_name_says_what_to_give() {
        let e = run_to_string(&["fire-world", "burn", "--scenario", "S9"]).unwrap_err();
        assert!(e.to_string().contains("S1..S6"), "{e}");
    }

    #[test]
    fn the_summary_names_scenario_and_verdict() {
        let text = run_to_string(&["fire-world", "burn", "--scenario", "S1"]).unwrap();
        assert!(text.starts_with("S1: no UAVs, ended at tick "), "{text}");
        assert!(text.contains("50 of 50 forest cells burnt out"), "{text}");
        assert!(text.contains("failed: fuel 0 < 84"), "{text}");
    }
}
