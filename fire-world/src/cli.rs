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
    /// The world process of a fleet over Zenoh (docs/fleet.md).
    #[cfg(feature = "net")]
    Run(Box<RunCmd>),
}

/// The base's modes, as `--mode` takes them and the trace header names
/// them (`base_station::Mode::name`).
pub const MODES: [&str; 2] = ["sync", "nonsync"];

/// The controller families, as `--controller` takes them and the trace
/// header names them (`uav_agent::controllers::ControllerKind::flag`).
pub const CONTROLLERS: [&str; 2] = ["whole", "rh"];

/// `fire-world run`: the process's flags and its Zenoh flags.
#[cfg(feature = "net")]
pub type RunCmd = fleet_runtime::net::config::RunCmd<RunArgs>;

/// The world process's flags (without Zenoh's, so that `launch` can build
/// them with no `net` feature). [`RunArgs::to_args`] gives them back.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct RunArgs {
    /// `--radio` here only names the radio in the trace header: the world's
    /// frames are not radioed.
    #[command(flatten)]
    pub process: fleet_runtime::process::ProcessArgs,
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    pub seed: u64,
    /// The base's mode and the agents' controller, as written in the trace header.
    #[arg(long, default_value = "sync", value_parser = clap::builder::PossibleValuesParser::new(MODES))]
    pub mode: String,
    #[arg(long, default_value = "whole", value_parser = clap::builder::PossibleValuesParser::new(CONTROLLERS))]
    pub controller: String,
    #[command(flatten)]
    pub overrides: messages::Overrides,
    /// Paced mode: a tick every this many ms (default: lockstep).
    #[arg(long)]
    pub tick_ms: Option<u64>,
    /// Write the trace (JSON lines, as `launch sim --trace`) to this file.
    #[arg(long)]
    pub trace: Option<std::path::PathBuf>,
    /// How long to wait for the base and every UAV before tick 0.
    #[arg(long, default_value_t = 60_000)]
    pub start_timeout_ms: u64,
    /// A progress line on stdout every this many ticks (0: none).
    #[arg(long, default_value_t = 1)]
    pub progress_every: u32,
    /// Base replicas to wait for before tick 0.
    #[arg(long, default_value_t = 1,
          value_parser = clap::value_parser!(u8).range(1..=i64::from(messages::node::MAX_BASES)))]
    pub bases: u8,
    /// Keep the durable log of closed ticks in this folder (`world.log`);
    /// a world started with a log there resumes from its last closed tick.
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<std::path::PathBuf>,
}

impl RunArgs {
    /// The flags as command-line arguments (after `run`).
    pub fn to_args(&self) -> Vec<String> {
        use fleet_runtime::process::{push_flag, push_pairs};
        let mut v = self.process.to_args();
        push_pairs(
            &mut v,
            [
                ("--seed", self.seed.to_string()),
                ("--mode", self.mode.clone()),
                ("--controller", self.controller.clone()),
                ("--start-timeout-ms", self.start_timeout_ms.to_string()),
                ("--progress-every", self.progress_every.to_string()),
                ("--bases", self.bases.to_string()),
            ],
        );
        fleet_runtime::process::push_overrides(&self.overrides, &mut v);
        push_flag(&mut v, "--tick-ms", self.tick_ms);
        push_flag(&mut v, "--trace", self.trace.as_ref().map(|p| p.display()));
        let state_dir = self.state_dir.as_ref().map(|p| p.display());
        push_flag(&mut v, "--state-dir", state_dir);
        v
    }

    /// The scenario with the overrides applied, checked.
    pub fn scenario(&self) -> Result<Scenario> {
        Scenario::load(&self.process.scenario)?
            .with_overrides(&self.overrides)
            .map_err(Error::Usage)
    }

    /// The world core's configuration.
    pub fn config(&self) -> Result<crate::node::WorldConfig> {
        let p = &self.process;
        fleet_runtime::net::keys::check_run_id(&p.run).map_err(|e| Error::Usage(e.to_string()))?;
        if self.tick_ms == Some(0) {
            return Err(Error::Usage("--tick-ms must be at least 1".into()));
        }
        let mut c = crate::node::WorldConfig::new(&p.run, self.scenario()?, p.uavs, self.seed);
        c.mode = self.mode.clone();
        c.controller = self.controller.clone();
        c.trace = self.trace.is_some();
        c.tick_ms = self.tick_ms;
        c.start_timeout = std::time::Duration::from_millis(self.start_timeout_ms);
        c.progress_every = self.progress_every;
        c.bases = self.bases;
        c.record = p.recorded;
        c.radio = p
            .radio_settings()
            .map_err(Error::Usage)?
            .map(|r| r.resolved(self.seed));
        Ok(c)
    }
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
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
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
    let args: Vec<T> = args.into_iter().collect();
    #[cfg(feature = "net")]
    if let Ok(Cli {
        command: Command::Run(cmd),
    }) = Cli::try_parse_from(args.clone())
    {
        return run_process(&cmd);
    }
    main_other(args)
}

/// `fire-world run`: the world process. Exit code 0 = mission success,
/// 1 = mission failed or stopped, 2 = bad flags or the fleet did not start.
#[cfg(feature = "net")]
fn run_process(cmd: &RunCmd) -> ExitCode {
    fleet_runtime::shell::init_logging();
    let cfg = match cmd.args.config() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("fire-world: {e}");
            return ExitCode::from(2);
        }
    };
    let node = match &cmd.args.state_dir {
        None => Ok(crate::node::WorldNode::new(cfg)),
        Some(dir) => open_log(dir, cfg),
    };
    let node = match node {
        Ok(n) => n,
        Err(e) => {
            eprintln!("fire-world: {e}");
            return ExitCode::from(2);
        }
    };
    let shell = fleet_runtime::shell::ShellConfig {
        trace: cmd.args.trace.clone(),
        // The recorder is waited for as long as the fleet is.
        wait_for_recorder: cmd
            .args
            .process
            .recorded
            .then(|| std::time::Duration::from_millis(cmd.args.start_timeout_ms)),
        ..fleet_runtime::shell::ShellConfig::of_process(
            &cmd.zenoh,
            fleet_runtime::net::acl::Role::World,
            &cmd.args.process,
        )
    };
    match crate::net::run(node, &shell, cmd.args.process.watch_stdin) {
        Ok(r) if r.outcome.success && !r.stopped => ExitCode::SUCCESS,
        Ok(_) => ExitCode::from(1),
        Err(e) => {
            eprintln!("fire-world: {e}");
            ExitCode::from(2)
        }
    }
}

/// The world of `cfg`, resumed from the log in `dir` if it holds one.
#[cfg(feature = "net")]
fn open_log(
    dir: &std::path::Path,
    mut cfg: crate::node::WorldConfig,
) -> std::result::Result<crate::node::WorldNode, String> {
    let (path, recovered) =
        crate::log::recover(dir).map_err(|e| format!("the log in {}: {e}", dir.display()))?;
    if let Some(why) = recovered.torn {
        tracing::warn!(
            dropped = recovered.dropped,
            ?why,
            "the log's last record was torn: dropped, its tick is played again"
        );
    }
    cfg.log = Some(path.clone());
    crate::node::WorldNode::resume(cfg, &recovered)
        .map_err(|e| format!("cannot resume from {}: {e}", path.display()))
}

fn main_other<I, T>(args: I) -> ExitCode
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
        #[cfg(feature = "net")]
        Command::Run(_) => return Err(Error::Usage("run is handled by main".into())),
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
    let text = refused(&e).map_err(Error::Usage)?;
    out.write_all(text.as_bytes())?;
    Ok(())
}

/// `fleet_runtime::process::refused`, with the values a flag takes on
/// the line of a value it does not (clap lists them on a line of their
/// own, which the one line would lose).
fn refused(e: &clap::Error) -> std::result::Result<String, String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    fleet_runtime::process::refused(
        e,
        "no command given (try 'fire-world burn --scenario S1', or --help)",
    )
    .map_err(|line| {
        let valid = match e.get(ContextKind::ValidValue) {
            Some(ContextValue::Strings(v)) if e.kind() == ErrorKind::InvalidValue => v.join(", "),
            _ => return line,
        };
        let head = line.strip_suffix(" (see --help)").unwrap_or(&line);
        format!("{head}: one of {valid} (see --help)")
    })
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
    fn run_args_round_trip_through_the_parser() {
        let a = RunArgs {
            process: fleet_runtime::process::ProcessArgs::launched("r-1", "S3", 7, None),
            seed: 9,
            mode: "nonsync".into(),
            controller: "rh".into(),
            overrides: messages::Overrides {
                p_fail: Some(0.0),
                stop_ticks: Some(4),
                max_ticks: Some(300),
            },
            tick_ms: Some(20),
            trace: Some("/tmp/x.jsonl".into()),
            start_timeout_ms: 1234,
            progress_every: 5,
            bases: 3,
            state_dir: Some("/tmp/state".into()),
        };
        let back = fleet_runtime::process::parse_flags::<RunArgs>(a.to_args());
        assert_eq!(back.unwrap(), a);
        let c = a.config().unwrap();
        assert_eq!((c.scenario.params.max_ticks, c.tick_ms), (300, Some(20)));
        assert_eq!(c.bases, 3);
        let mut bad = a.clone();
        bad.process.run = "a/b".into();
        assert!(bad.config().is_err());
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
    fn a_mode_of_no_base_is_one_line_naming_the_modes() {
        use fleet_runtime::process::parse_flags;
        let flags = |mode: &str| ["--run", "r", "--mode", mode].map(String::from);
        let e = parse_flags::<RunArgs>(flags("banana")).unwrap_err();
        let line = refused(&e).unwrap_err();
        assert_eq!(
            line,
            "invalid value 'banana' for '--mode <MODE>': one of sync, nonsync (see --help)"
        );
        for m in MODES {
            assert_eq!(parse_flags::<RunArgs>(flags(m)).unwrap().mode, m);
        }
        let with = |c: &str| {
            flags("sync")
                .into_iter()
                .chain(["--controller".into(), c.into()])
        };
        let e = parse_flags::<RunArgs>(with("bogus")).unwrap_err();
        assert_eq!(
            refused(&e).unwrap_err(),
            "invalid value 'bogus' for '--controller <CONTROLLER>': one of whole, rh (see --help)"
        );
        for c in CONTROLLERS {
            assert_eq!(parse_flags::<RunArgs>(with(c)).unwrap().controller, c);
        }
        // Other refusals are as every fleet process words them.
        let e = parse_flags::<RunArgs>(flags("sync").into_iter().chain(["--x".into()]));
        let line = refused(&e.unwrap_err()).unwrap_err();
        assert_eq!(line, "unexpected argument '--x' found (see --help)");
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
