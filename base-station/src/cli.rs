//! The `base-station` command line. `allocate` runs one allocation and shows
//! why each UAV went where it did: the clusters (members, centroid,
//! priority, share) and each UAV's goal with the costs it chose from. `run`
//! (feature `net`) is the base-station process of a fleet over Zenoh.
//!
//! Exit codes (STYLE 2): 0 = done, 1 = the output could not be written,
//! 2 = bad input, reported as one line on stderr.

use crate::assign::{Allocation, Assignment, Mode, UavReport, allocate};
use crate::error::{Error, Result};
use clap::{Args, Parser, Subcommand};
use messages::wire::world_to_all::Burning;
use messages::{Cell, Intensity, Map, Scenario, UavId};
use serde::Serialize;
use std::ffi::OsString;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::process::ExitCode;

/// The command line of the `base-station` binary.
#[derive(Debug, Parser)]
#[command(
    name = "base-station",
    version,
    about = "The fleet's base station: clusters the fires and gives each UAV a goal (DESIGN 5)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Allocate once and show why: clusters, shares and each UAV's costs.
    Allocate(AllocateArgs),
    /// The base-station process of a fleet over Zenoh (docs/fleet.md).
    #[cfg(feature = "net")]
    Run(RunCmd),
}

/// `base-station run`: the process's flags and its Zenoh flags.
#[cfg(feature = "net")]
pub type RunCmd = fleet_runtime::net::config::RunCmd<RunArgs>;

/// The base process's flags (without Zenoh's, so that `launch` can build
/// them with no `net` feature). [`RunArgs::to_args`] gives them back.
#[derive(Debug, Clone, PartialEq, Eq, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub process: fleet_runtime::process::ProcessArgs,
    /// How a cluster's UAVs are given fires.
    #[arg(long, value_enum, default_value_t = Mode::Sync)]
    pub mode: Mode,
    /// This process's replica number k (identity `base-k`): every replica
    /// sends the same orders, so any may die while another lives.
    #[arg(long, default_value_t = 0,
          value_parser = clap::value_parser!(u8).range(0..i64::from(fleet_runtime::net::acl::MAX_BASES)))]
    pub replica: u8,
}

impl RunArgs {
    /// The flags as command-line arguments (after `run`).
    pub fn to_args(&self) -> Vec<String> {
        let mut v = self.process.to_args();
        v.extend(["--mode".to_string(), self.mode.name().to_string()]);
        v.extend(["--replica".to_string(), self.replica.to_string()]);
        v
    }

    /// The base core's configuration.
    pub fn config(&self) -> Result<crate::node::BaseConfig> {
        let p = &self.process;
        let s = p.scenario().map_err(Error::Input)?;
        let radio = p.link_model(s.map.base()).map_err(Error::Input)?;
        Ok(crate::node::BaseConfig {
            radio,
            replica: self.replica,
            record: p.recorded,
            ..crate::node::BaseConfig::new(s.map, self.mode, p.uavs)
        })
    }
}

/// `base-station run`: exit code 0 after the run's end or a stop request,
/// 2 for bad flags or a session that could not start.
#[cfg(feature = "net")]
fn run_process(cmd: &RunCmd, err: &mut dyn Write) -> u8 {
    fleet_runtime::shell::init_logging();
    let cfg = match cmd.args.config() {
        Ok(c) => c,
        Err(e) => {
            let _ = writeln!(err, "base-station: {e}");
            return 2;
        }
    };
    let node = crate::node::BaseNode::new(cfg);
    let shell = fleet_runtime::shell::ShellConfig::of_process(
        &cmd.zenoh,
        fleet_runtime::net::acl::Role::Base(cmd.args.replica),
        &cmd.args.process,
    );
    match crate::net::run(node, &shell, cmd.args.process.watch_stdin) {
        Ok(()) => 0,
        Err(e) => {
            let _ = writeln!(err, "base-station: {e}");
            2
        }
    }
}

#[derive(Debug, Args)]
#[command(after_help = "\
FIRES: entries 'x,y,I' separated by ';', I = L, M or H (or 1, 2, 3).
  Each must be a forest cell of the map, given once.
UAVS: entries separated by ';', UAV ids 0, 1, ... in the order given:
  'x,y'              an available UAV at (x,y) with no goal;
  'x,y,gx,gy'        the same, flying to the goal (gx,gy);
  then, optionally, the words
  'entered'          it has entered that goal since it was assigned
                     (no switching penalty);
  'landed'           landed by an engine failure: not available, keeps
                     its goal.
Example:
  base-station allocate --fires '2,7,H;6,6,M;5,2,M' --uavs '0,4;1,5,2,7' --mode nonsync")]
pub struct AllocateArgs {
    /// Burning cells, e.g. '2,7,H;6,6,M' (default: the scenario's fires).
    #[arg(long)]
    pub fires: Option<String>,
    /// The UAVs, e.g. '0,4;1,5,2,7,entered;3,3,landed' (see below).
    #[arg(long)]
    pub uavs: String,
    /// sync or nonsync.
    #[arg(long, default_value = "sync")]
    pub mode: String,
    /// A scenario, S1..S6 or a .toml file: its map, and its fires unless
    /// --fires is given (default: the default map of DESIGN 1).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command line with the process's stdout and stderr.
pub fn main(args: impl IntoIterator<Item = OsString>) -> ExitCode {
    // Unlocked handles: a lock held for the whole run would block every
    // other thread that logs (Zenoh's included) on its first line, and
    // with it the process.
    let code = run(args, &mut io::stdout(), &mut io::stderr());
    ExitCode::from(code)
}

/// Runs the command line, writing to `out` and `err`; returns the exit code.
pub fn run(
    args: impl IntoIterator<Item = OsString>,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let no_command = "a subcommand is needed: allocate (see --help)";
            return match fleet_runtime::process::refused(&e, no_command) {
                Ok(text) => u8::from(out.write_all(text.as_bytes()).is_err()),
                Err(line) => {
                    let _ = writeln!(err, "base-station: {line}");
                    2
                }
            };
        }
    };
    let text = match &cli.command {
        Command::Allocate(a) => allocate_command(a),
        #[cfg(feature = "net")]
        Command::Run(cmd) => return run_process(cmd, err),
    };
    match text {
        Ok(text) => match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
            Ok(()) => 0,
            // A reader that stopped early (`| head`) is not a failure.
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => 0,
            Err(e) => {
                let _ = writeln!(err, "base-station: cannot write the output: {e}");
                1
            }
        },
        Err(e) => {
            let _ = writeln!(err, "base-station: {e}");
            2
        }
    }
}

/// The JSON document of `allocate --json`.
#[derive(Debug, Serialize)]
struct JsonOutput<'a> {
    width: u8,
    height: u8,
    base: Cell,
    #[serde(flatten)]
    allocation: &'a Allocation,
}

fn allocate_command(a: &AllocateArgs) -> Result<String> {
    let mode: Mode = a.mode.parse()?;
    let (map, scenario_fires) = match &a.scenario {
        None => (Map::default_map(), Vec::new()),
        Some(name) => {
            let s = Scenario::load(name).map_err(|e| Error::Input(e.to_string()))?;
            let fires = s.fires.iter().map(Burning::from).collect();
            (s.map, fires)
        }
    };
    let fires = match &a.fires {
        Some(text) => parse_fires(text)?,
        None => scenario_fires,
    };
    let uavs = parse_uavs(&a.uavs)?;
    let allocation = allocate(&map, &fires, &uavs, mode)?;
    if a.json {
        let doc = JsonOutput {
            width: map.width(),
            height: map.height(),
            base: map.base(),
            allocation: &allocation,
        };
        let mut s = serde_json::to_string_pretty(&doc)
            .map_err(|e| Error::Input(format!("cannot write JSON: {e}")))?;
        s.push('\n');
        Ok(s)
    } else {
        Ok(table(&map, &fires, &allocation))
    }
}

/// Non-empty `;`-separated entries, trimmed.
fn entries(text: &str) -> impl Iterator<Item = &str> {
    text.split(';').map(str::trim).filter(|e| !e.is_empty())
}

fn coordinate(token: &str, flag: &str, entry: &str) -> Result<u8> {
    token.trim().parse::<u8>().map_err(|_| {
        Error::Input(format!(
            "bad {flag} entry '{entry}': '{}' is not a cell coordinate (0 to 255)",
            token.trim()
        ))
    })
}

/// `"2,7,H;6,6,M"` -> fires.
pub fn parse_fires(text: &str) -> Result<Vec<Burning>> {
    entries(text)
        .map(|entry| {
            let parts: Vec<&str> = entry.split(',').collect();
            let [x, y, i] = parts.as_slice() else {
                return Err(Error::Input(format!(
                    "bad --fires entry '{entry}': expected x,y,intensity such as 2,7,H"
                )));
            };
            let intensity = Intensity::parse(i).ok_or_else(|| {
                Error::Input(format!(
                    "bad --fires entry '{entry}': unknown intensity '{}' (use L, M or H)",
                    i.trim()
                ))
            })?;
            Ok(Burning {
                cell: Cell::new(
                    coordinate(x, "--fires", entry)?,
                    coordinate(y, "--fires", entry)?,
                ),
                intensity,
            })
        })
        .collect()
}

/// `"0,4;1,5,2,7,entered;3,3,landed"` -> reports, ids in the order given.
pub fn parse_uavs(text: &str) -> Result<Vec<UavReport>> {
    let list: Vec<&str> = entries(text).collect();
    if list.is_empty() {
        return Err(Error::Input(
            "--uavs names no UAV: give one x,y (or x,y,goalx,goaly) per UAV, ';' between".into(),
        ));
    }
    if list.len() > usize::from(UavId::MAX_FLEET) {
        return Err(Error::TooManyUavs { count: list.len() });
    }
    list.iter()
        .enumerate()
        .map(|(id, entry)| {
            let bad = |why: &str| {
                Error::Input(format!(
                    "bad --uavs entry '{entry}': {why} (expected x,y or x,y,goalx,goaly, then optionally entered, landed)"
                ))
            };
            let tokens: Vec<&str> = entry.split(',').map(str::trim).collect();
            let n_numbers = tokens
                .iter()
                .take_while(|t| t.starts_with(|c: char| c.is_ascii_digit() || c == '-'))
                .count();
            let mut nums = Vec::with_capacity(n_numbers);
            for t in &tokens[..n_numbers] {
                nums.push(coordinate(t, "--uavs", entry)?);
            }
            // A word where a coordinate should be is that coordinate's error.
            if let Some(t) = tokens[n_numbers..]
                .first()
                .filter(|_| n_numbers < 2)
                .filter(|t| !matches!(t.to_ascii_lowercase().as_str(), "entered" | "landed"))
            {
                coordinate(t, "--uavs", entry)?;
            }
            let mut r = match nums.as_slice() {
                [x, y] => UavReport::new(UavId(id as u16), Cell::new(*x, *y)),
                [x, y, gx, gy] => UavReport::new(UavId(id as u16), Cell::new(*x, *y))
                    .with_goal(Cell::new(*gx, *gy), false),
                _ => return Err(bad(&format!("{} numbers", nums.len()))),
            };
            for flag in &tokens[n_numbers..] {
                match flag.to_ascii_lowercase().as_str() {
                    "entered" if r.goal.is_some() => r.entered_goal = true,
                    "entered" => return Err(bad("'entered' needs a goal")),
                    "landed" => r.available = false,
                    other => return Err(bad(&format!("unknown word '{other}'"))),
                }
            }
            Ok(r)
        })
        .collect()
}

/// The readable form of an allocation: a heading line, the clusters, the
/// orders.
fn table(map: &Map, fires: &[Burning], a: &Allocation) -> String {
    let mut s = String::new();
    let available = a.assignments.iter().filter(|x| x.available).count();
    let _ = writeln!(
        s,
        "mode {}, map {}x{} with the base at {}, {} fire(s), {} UAV(s) ({available} available)",
        a.mode,
        map.width(),
        map.height(),
        map.base(),
        fires.len(),
        a.assignments.len(),
    );
    clusters_table(&mut s, fires.len(), a);
    orders_table(&mut s, a);
    s
}

/// How the fires were clustered, then one row per cluster.
fn clusters_table(s: &mut String, n_fires: usize, a: &Allocation) {
    match &a.elbow {
        _ if a.clusters.is_empty() => {
            let _ = writeln!(s, "clusters: none, no fire burns");
        }
        None => {
            let _ = writeln!(s, "clusters: 3 fires or fewer, one cluster each");
        }
        Some(e) => {
            let avg: Vec<String> = e
                .sse_avg(n_fires)
                .iter()
                .map(|v| format!("{v:.2}"))
                .collect();
            let _ = writeln!(
                s,
                "clusters: elbow at k = {} from SSE_avg(k) = {} for k = 1..{}",
                e.k_opt,
                avg.join(" "),
                e.sse2.len()
            );
        }
    }
    if a.clusters.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "  {:>2}  {:>8}  {:>5}  {:<10}  {:<8}  fires",
        "#", "priority", "share", "centroid", "UAVs"
    );
    for (i, c) in a.clusters.iter().enumerate() {
        let uavs: Vec<String> = c.uavs.iter().map(|u| u.to_string()).collect();
        let uavs = if uavs.is_empty() {
            "-".to_string()
        } else {
            uavs.join(",")
        };
        let members: Vec<String> = c
            .members
            .iter()
            .map(|f| format!("{}{}", f.cell, f.intensity))
            .collect();
        let _ = writeln!(
            s,
            "  {i:>2}  {:>8}  {:>5}  {:<10}  {:<8}  {}",
            c.priority,
            c.share,
            c.centroid.to_string(),
            uavs,
            members.join(" ")
        );
    }
}

/// One row per UAV: where it is, its goal and DropWater, and why.
fn orders_table(s: &mut String, a: &Allocation) {
    let _ = writeln!(s, "orders:");
    let _ = writeln!(
        s,
        "  {:>3}  {:<7}  {:<7}  {:<4}  {:<7}  why",
        "uav", "at", "goal", "drop", "cluster"
    );
    for x in &a.assignments {
        let cluster = x.reason.cluster.map_or("-".to_string(), |c| c.to_string());
        let _ = writeln!(
            s,
            "  {:>3}  {:<7}  {:<7}  {:<4}  {:<7}  {}",
            x.uav.0,
            x.cell.to_string(),
            x.goal.to_string(),
            if x.drop_water { "on" } else { "off" },
            cluster,
            why(x, a.clusters.is_empty())
        );
    }
}

fn why(x: &Assignment, no_fire: bool) -> String {
    if !x.available {
        return "landed: keeps its goal and DropWater".into();
    }
    if no_fire {
        return "no fire: back to the base".into();
    }
    if let Some(leader) = x.reason.follows {
        return format!("follows UAV {leader} (sync)");
    }
    let costs: Vec<String> = x
        .reason
        .candidates
        .iter()
        .map(|c| format!("{} {}", c.fire, g(c.cost40)))
        .collect();
    format!(
        "least cost g (DESIGN 5) of {}{}",
        costs.join(", "),
        if x.reason.penalty {
            " (switching penalty on)"
        } else {
            ""
        }
    )
}

/// g(f, x) from its exact 40 g (a multiple of 1/40: at most 3 decimals).
fn g(cost40: i64) -> String {
    let text = format!("{:.3}", cost40 as f64 / 40.0);
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cost_is_said_in_g_exactly() {
        assert_eq!(g(28), "0.7");
        assert_eq!(g(-48), "-1.2");
        assert_eq!(g(1), "0.025");
        assert_eq!(g(-40), "-1");
        assert_eq!(g(0), "0");
    }

    #[test]
    fn run_args_round_trip_through_the_parser() {
        let dir = std::env::temp_dir().join(format!("base-cli-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let radio = dir.join("radio.toml");
        std::fs::write(&radio, "seed = 4\n[latency]\nfixed = 1\n").unwrap();
        let a = RunArgs {
            process: fleet_runtime::process::ProcessArgs::launched("r-2", "S4", 5, Some(radio)),
            mode: Mode::NonSync,
            replica: 3,
        };
        let back = fleet_runtime::process::parse_flags::<RunArgs>(a.to_args());
        assert_eq!(back.unwrap(), a);
        let c = a.config().unwrap();
        assert_eq!((c.mode, c.uavs, c.replica), (Mode::NonSync, 5, 3));
        assert_eq!(
            c.radio.map(|r| (r.seed, r.radio.latency.fixed)),
            Some((4, 1))
        );
        // A radio file that cannot be read is the base's error too (the
        // runtime's tests go through each reason).
        let _ = std::fs::remove_dir_all(&dir);
        let e = a.config().unwrap_err();
        assert!(e.to_string().contains("radio.toml"), "{e}");
        let often = a
            .to_args()
            .into_iter()
            .map(|s| if s == "nonsync" { "often".into() } else { s });
        let e = fleet_runtime::process::parse_flags::<RunArgs>(often).unwrap_err();
        assert!(e.to_string().contains("'often'"), "{e}");
    }

    fn run_args(args: &[&str]) -> (u8, String, String) {
        let mut out = Vec::new();
        let mut err = Vec::new();
        let all = std::iter::once("base-station")
            .chain(args.iter().copied())
            .map(OsString::from);
        let code = run(all, &mut out, &mut err);
        (
            code,
            String::from_utf8(out).unwrap(),
            String::from_utf8(err).unwrap(),
        )
    }

    #[test]
    fn uav_specs_read_goals_and_flags() {
        let u = parse_uavs("0,4; 1,5,2,7,entered ;3,3,landed;").unwrap();
        assert_eq!(u.len(), 3);
        assert_eq!(
            (u[1].goal, u[1].entered_goal),
            (Some(Cell::new(2, 7)), true)
        );
        assert!(!u[2].available && u[2].goal.is_none());
        assert_eq!(u[2].uav, UavId(2));
    }

    #[test]
    fn bad_specs_say_which_entry_and_why() {
        let e = |s: &str| parse_uavs(s).unwrap_err().to_string();
        assert!(e("1").contains("'1': 1 numbers"), "{}", e("1"));
        assert!(e("1,2,entered").contains("'entered' needs a goal"));
        assert!(e("1,2,fly").contains("unknown word 'fly'"));
        assert!(e("1,-2").contains("'-2' is not a cell coordinate"));
        assert!(
            e("a,b").contains("'a' is not a cell coordinate"),
            "{}",
            e("a,b")
        );
        for empty in ["", ";", " ; "] {
            assert!(e(empty).starts_with("--uavs names no UAV"), "{}", e(empty));
        }
        let f = |s: &str| parse_fires(s).unwrap_err().to_string();
        assert_eq!(
            f("2,7"),
            "bad --fires entry '2,7': expected x,y,intensity such as 2,7,H"
        );
        assert!(f("2,7,X").contains("unknown intensity 'X'"));
        assert!(f("2,a,H").contains("'a' is not a cell coordinate"));
    }

    #[test]
    fn every_bad_input_is_one_line_and_exit_two() {
        for args in [
            &["allocate", "--fires", "2,7", "--uavs", "0,4"][..],
            &["allocate", "--fires", "3,6,H", "--uavs", "0,4"],
            &[
                "allocate", "--fires", "2,7,H", "--uavs", "0,4", "--mode", "fast",
            ],
            &["allocate", "--uavs", "0,4", "--scenario", "S9"],
            &["allocate", "--fires", "2,7,H"],
            &["allocate", "--bogus"],
            &[],
        ] {
            let (code, out, err) = run_args(args);
            assert_eq!(code, 2, "{args:?}");
            assert!(out.is_empty(), "{args:?}");
            assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
            assert!(err.starts_with("base-station: "), "{err}");
        }
    }

    #[test]
    fn a_scenario_gives_map_and_fires() {
        let (code, out, _) = run_args(&[
            "allocate",
            "--scenario",
            "S6",
            "--uavs",
            "0,4;0,4;0,4;0,4;0,4",
        ]);
        assert_eq!(code, 0);
        assert!(out.contains("5 fire(s), 5 UAV(s)"), "{out}");
        assert!(out.contains("elbow"), "{out}");
    }
}
