//! The flags every fleet process takes (feature `cli`): which run, which
//! map, how big the fleet is, the emulated radio, and how it is told to
//! stop. Each process crate flattens [`ProcessArgs`] into its own `RunArgs`
//! and adds what is its alone; [`ProcessArgs::to_args`] gives the flags
//! back, for `launch` to spawn a child with (and [`push_overrides`]
//! the scenario overrides').
//!
//! Also here: what every fleet binary does with a command line clap refused
//! ([`refused`], [`exit_refused`]): help and version are output (exit 0),
//! anything else is one line on stderr (exit 2, STYLE 2); and the check of
//! a file a command will write ([`out_file`]).

use messages::model::types::Cell;
use messages::radio::{LinkModel, Radio};
use messages::{Overrides, Scenario};
use std::path::PathBuf;

/// See the module doc.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct ProcessArgs {
    /// The run id: every key is under `fleet/<run>/`.
    #[arg(long)]
    pub run: String,
    /// S1..S6, or a path to a scenario .toml file.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    /// Number of UAVs (ids 0..N).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=i64::from(messages::UavId::MAX_FLEET)))]
    pub uavs: u16,
    /// The emulated radio between the base and the drones (docs/radio.md).
    /// The base and the drones need its `seed` in the file (launch writes it).
    #[arg(long, value_name = "FILE")]
    pub radio: Option<PathBuf>,
    /// Treat end of file on stdin as a stop request (set by `launch`).
    #[arg(long)]
    pub watch_stdin: bool,
    /// A recorder watches the run (launch's `--mcap`, `--foxglove`): the
    /// world and the base send their views (the state, the goals) on every
    /// tick, not ten times a second, and the world opens tick 0 only once
    /// the recorder is subscribed, so that it sees every state.
    #[arg(long)]
    pub recorded: bool,
}

impl ProcessArgs {
    /// The flags `launch` gives every process of a fleet: stop on end of
    /// stdin, since launch holds every child's stdin.
    pub fn launched(run: &str, scenario: &str, uavs: u16, radio: Option<PathBuf>) -> ProcessArgs {
        ProcessArgs {
            run: run.to_string(),
            scenario: scenario.to_string(),
            uavs,
            radio,
            watch_stdin: true,
            recorded: false,
        }
    }

    /// The flags as command-line arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        push_pairs(
            &mut v,
            [
                ("--run", self.run.clone()),
                ("--scenario", self.scenario.clone()),
                ("--uavs", self.uavs.to_string()),
            ],
        );
        push_flag(&mut v, "--radio", self.radio.as_ref().map(|p| p.display()));
        if self.watch_stdin {
            v.push("--watch-stdin".into());
        }
        if self.recorded {
            v.push("--recorded".into());
        }
        v
    }

    /// The run id checked and the scenario loaded.
    pub fn scenario(&self) -> Result<Scenario, String> {
        crate::net::keys::check_run_id(&self.run).map_err(|e| e.to_string())?;
        Scenario::load(&self.scenario).map_err(|e| e.to_string())
    }

    /// The radio settings, read and checked, if `--radio` was given.
    pub fn radio_settings(&self) -> Result<Option<Radio>, String> {
        self.radio
            .as_deref()
            .map(|p| Radio::load(p).map_err(|e| e.to_string()))
            .transpose()
    }

    /// The radio as the base or a drone applies it (its file must give the
    /// seed), for a base at `base`.
    pub fn link_model(&self, base: Cell) -> Result<Option<LinkModel>, String> {
        match (self.radio_settings()?, &self.radio) {
            (Some(r), Some(p)) => r
                .link_model(base, &p.display().to_string())
                .map(Some)
                .map_err(|e| e.to_string()),
            _ => Ok(None),
        }
    }
}

/// A file a command will write (`--csv`, `--trace`, `--out`, `--report`)
/// as a clap value parser: its folder must exist, so that a slip is refused
/// when the flag is read, not after the work is done.
pub fn out_file(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    match missing_folder(&p) {
        Some(d) => Err(format!("no folder {}", d.display())),
        None if p.is_dir() => Err(format!("{s} is a folder, not a file")),
        None => Ok(p),
    }
}

/// The folder a file to write would go in, if it does not exist.
pub fn missing_folder(file: &std::path::Path) -> Option<&std::path::Path> {
    file.parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.is_dir())
}

/// Appends the scenario overrides given in `o` to `args`, as command-line
/// arguments: here, beside the other flags a process is given back with
/// (the model that defines them knows no command lines).
pub fn push_overrides(o: &Overrides, args: &mut Vec<String>) {
    push_flag(args, "--p-fail", o.p_fail);
    push_flag(args, "--stop-ticks", o.stop_ticks);
    push_flag(args, "--max-ticks", o.max_ticks);
}

/// Appends `flag value` to `args` when there is a value: an optional flag
/// of a `to_args`.
pub fn push_flag(args: &mut Vec<String>, flag: &str, value: Option<impl std::fmt::Display>) {
    if let Some(x) = value {
        args.push(flag.to_string());
        args.push(x.to_string());
    }
}

/// Appends each `flag value` pair to `args`: the flags a `to_args`
/// always writes.
pub fn push_pairs<const N: usize>(args: &mut Vec<String>, pairs: [(&str, String); N]) {
    for (flag, value) in pairs {
        args.push(flag.to_string());
        args.push(value);
    }
}

/// Parses `args` (flags only, no program name) as the flags `A`: how a
/// process reads back what [`ProcessArgs::to_args`] and its own `to_args`
/// wrote, in the round-trip tests of each process's flags.
pub fn parse_flags<A: clap::Args + clap::FromArgMatches>(
    args: impl IntoIterator<Item = String>,
) -> Result<A, clap::Error> {
    let cmd = A::augment_args(clap::Command::new("flags").no_binary_name(true));
    A::from_arg_matches(&cmd.try_get_matches_from(args)?)
}

/// A command line clap refused: `Ok` with the help or version text for
/// stdout (exit 0), or `Err` with the one line to print on stderr (exit 2),
/// without the program's prefix. clap's own message runs to several lines
/// (usage, tips); its first line names the bad flag or value and is kept.
/// `no_command` is the line for a command line with no subcommand at all.
pub fn refused(e: &clap::Error, no_command: &str) -> Result<String, String> {
    use clap::error::ErrorKind;
    let text = e.render().to_string();
    if !e.use_stderr() {
        let nl = if text.ends_with('\n') { "" } else { "\n" };
        return Ok(format!("{text}{nl}"));
    }
    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        return Err(no_command.to_string());
    }
    let mut lines = text.lines().skip_while(|l| l.trim().is_empty());
    let first = lines.next().unwrap_or("bad command line");
    let first = first.strip_prefix("error: ").unwrap_or(first);
    // "the following required arguments were not provided:" lists them
    // on the lines below: keep them, on the same line.
    let listed: Vec<&str> = if first.ends_with(':') {
        lines
            .take_while(|l| l.starts_with(' ') && !l.trim().is_empty())
            .map(str::trim)
            .collect()
    } else {
        Vec::new()
    };
    if listed.is_empty() {
        Err(format!("{first} (see --help)"))
    } else {
        Err(format!("{first} {} (see --help)", listed.join(", ")))
    }
}

/// [`refused`] printed on the process's stdout or stderr as
/// `<prefix>: <line>`; the exit code to end with.
pub fn exit_refused(e: &clap::Error, prefix: &str, no_command: &str) -> std::process::ExitCode {
    use std::io::Write;
    match refused(e, no_command) {
        Ok(text) => {
            let _ = std::io::stdout().write_all(text.as_bytes());
            std::process::ExitCode::SUCCESS
        }
        Err(line) => {
            eprintln!("{prefix}: {line}");
            std::process::ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    #[command(name = "prog", version = "1.2")]
    struct Prog {
        #[command(subcommand)]
        cmd: Sub,
    }

    #[derive(clap::Subcommand, Debug)]
    enum Sub {
        Go {
            #[arg(long)]
            n: u8,
            #[arg(long, requires = "n")]
            loud: bool,
        },
    }

    fn refusal(args: &[&str]) -> Result<String, String> {
        let e = Prog::try_parse_from(args).unwrap_err();
        refused(&e, "no command given (see --help)")
    }

    #[test]
    fn a_refused_command_line_is_help_or_one_line() {
        assert_eq!(refusal(&["prog", "--version"]), Ok("prog 1.2\n".into()));
        let help = refusal(&["prog", "--help"]).unwrap();
        assert!(
            help.contains("Usage: prog") && help.ends_with('\n'),
            "{help}"
        );
        assert_eq!(
            refusal(&["prog", "go", "--n", "300"]),
            Err("invalid value '300' for '--n <N>': 300 is not in 0..=255 (see --help)".into())
        );
        assert_eq!(
            refusal(&["prog", "go", "--loud"]),
            Err("the following required arguments were not provided: --n <N> (see --help)".into())
        );
        assert_eq!(
            refusal(&["prog", "go", "--m"]),
            Err("unexpected argument '--m' found (see --help)".into())
        );
        assert_eq!(
            refusal(&["prog"]),
            Err("no command given (see --help)".into())
        );
    }

    #[test]
    fn the_overrides_round_trip() {
        let given = Overrides {
            p_fail: Some(0.25),
            stop_ticks: Some(7),
            max_ticks: None,
        };
        for o in [given, Overrides::default()] {
            let mut v = Vec::new();
            push_overrides(&o, &mut v);
            assert_eq!(parse_flags::<Overrides>(v).unwrap(), o);
        }
    }

    #[test]
    fn the_flags_round_trip_and_are_checked() {
        let dir = std::env::temp_dir().join(format!("process-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (seeded, unseeded) = (dir.join("seeded.toml"), dir.join("unseeded.toml"));
        std::fs::write(&seeded, "seed = 4\n[latency]\nfixed = 1\n").unwrap();
        std::fs::write(&unseeded, "[latency]\nfixed = 1\n").unwrap();
        let a = ProcessArgs::launched("r-9", "S2", 5, Some(seeded));
        assert_eq!(parse_flags::<ProcessArgs>(a.to_args()).unwrap(), a);
        assert_eq!(a.scenario().unwrap().name, "S2");
        let base = Cell::new(0, 4);
        let m = a.link_model(base).unwrap().unwrap();
        assert_eq!((m.seed, m.radio.latency.fixed, m.base), (4, 1, base));
        let no_seed = ProcessArgs {
            radio: Some(unseeded),
            ..a.clone()
        };
        assert_eq!(no_seed.radio_settings().unwrap().unwrap().seed, None);
        let e = no_seed.link_model(base).unwrap_err();
        assert!(e.contains("needs the radio's seed"), "{e}");
        let absent = ProcessArgs {
            radio: Some(dir.join("absent.toml")),
            ..a.clone()
        };
        assert!(absent.link_model(base).unwrap_err().contains("absent.toml"));
        let bad_run = ProcessArgs {
            run: "a b".into(),
            ..a.clone()
        };
        assert!(bad_run.scenario().is_err());
        let none = ProcessArgs { radio: None, ..a };
        assert_eq!(none.link_model(base), Ok(None));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
