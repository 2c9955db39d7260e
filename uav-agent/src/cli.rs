//! The `uav-agent` command line: `synthesize` and `check` (the `run`
//! subcommand of the UAV process joins [`Command`] with its issue).
//!
//! This is the shell: the only place that reads the wall clock (for the
//! timings it reports) and prints.

use crate::agent::{GoalLoop, checked_goals};
use crate::artifact;
use crate::controllers::{ControllerKind, Controllers, Tables, chain_tables};
use crate::error::{Error, Result};
use crate::rh::{Form, region_spec};
use crate::slugs::{self, Expected};
use crate::solver::solve;
use crate::spec::{Inputs, Poses, UavSpec};
use crate::synth::{
    Clock, GameReport, RhFamily, WholeFamily, par_map, synthesize_rh_watched,
    synthesize_whole_watched, workers,
};
use crate::verify::{Start, verify};
use clap::{Args, Parser, Subcommand, ValueEnum};
use messages::{Map, Scenario, Water};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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
#[derive(Debug, Args)]
pub struct RunCmd {
    #[command(flatten)]
    pub args: RunArgs,
    #[command(flatten)]
    pub zenoh: messages::net::config::ZenohArgs,
}

/// The UAV process's flags (without Zenoh's, so that `launch` can build
/// them with no `net` feature). [`RunArgs::to_args`] gives them back.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub process: messages::node::process::ProcessArgs,
    /// This UAV's id (0-based, below `--uavs`).
    #[arg(long)]
    pub id: u8,
    /// whole or rh.
    #[arg(long, default_value = "whole")]
    pub controller: String,
    /// Load the controllers from this artifact (`synthesize --out`)
    /// instead of synthesizing them at start-up.
    #[arg(long, value_name = "FILE")]
    pub controllers: Option<std::path::PathBuf>,
}

impl RunArgs {
    /// The flags as command-line arguments (after `run`).
    pub fn to_args(&self) -> Vec<String> {
        let mut v = self.process.to_args();
        v.extend([
            "--id".to_string(),
            self.id.to_string(),
            "--controller".into(),
            self.controller.clone(),
        ]);
        let controllers = self.controllers.as_ref().map(|p| p.display());
        messages::node::process::push_flag(&mut v, "--controllers", controllers);
        v
    }

    /// The controller family named by `--controller`.
    pub fn kind(&self) -> Result<crate::controllers::ControllerKind, String> {
        match self.controller.as_str() {
            "whole" => Ok(crate::controllers::ControllerKind::Whole),
            "rh" => Ok(crate::controllers::ControllerKind::Rh),
            other => Err(format!("unknown controller '{other}': use whole or rh")),
        }
    }

    /// The node, with its controllers loaded or synthesized.
    pub fn node(&self) -> Result<crate::node::UavNode, String> {
        let p = &self.process;
        if u16::from(self.id) >= p.uavs {
            return Err(format!("--id {} is not below --uavs {}", self.id, p.uavs));
        }
        let kind = self.kind()?;
        let s = p.scenario()?;
        // An agent holds only the goals it gets: read one at a time from the
        // artifact, or synthesized one at a time when there is none.
        let ctrl = match &self.controllers {
            Some(p) => crate::artifact::open_lazy(p, &s.map, kind).map_err(|e| e.to_string())?,
            None => crate::controllers::lazy_synthesized(&s.map, kind),
        };
        let mut cfg = crate::node::UavConfig::new(&p.run, messages::UavId(self.id));
        cfg.radio = p.link_model(s.map.base())?;
        Ok(crate::node::UavNode::new(cfg, crate::Agent::new(ctrl)))
    }
}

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

/// Controller families on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FamilyArg {
    /// One game per flyable goal cell.
    Whole,
    /// Receding-horizon regions, the paper's strict form.
    RhStrict,
    /// Receding-horizon regions, the reach form.
    RhReach,
    /// The runtime's receding-horizon chains: strict where it wins, else reach.
    Rh,
    /// All of the above.
    All,
}

#[derive(Debug, Args)]
pub struct SynthesizeArgs {
    /// Scenario name (S1..S6) or path to a scenario file; its map is used.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    #[arg(long, value_enum, default_value_t = FamilyArg::All)]
    pub family: FamilyArg,
    /// Check every runtime controller with the independent verifier.
    #[arg(long)]
    pub verify: bool,
    /// Write the controller artifact (whole-grid and receding-horizon tables).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write a JSON report with one entry per game.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Write every game as a slugs structured spec into DIR.
    #[arg(long, value_name = "DIR")]
    pub emit_slugs: Option<PathBuf>,
    /// Repeat synthesis (and verification) RUNS times and report medians.
    #[arg(long, value_name = "RUNS", num_args = 0..=1, default_missing_value = "9")]
    pub bench: Option<usize>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Reads the wall clock for the report's timings.
#[derive(Debug, Clone, Copy)]
struct WallClock(Instant);

impl Clock for WallClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
}

/// One row of the summary table.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyRow {
    pub family: &'static str,
    pub games: usize,
    pub realizable: usize,
    pub unrealizable: Vec<String>,
    pub winning_states: usize,
    pub synth_ms: f64,
    pub verify_ms: Option<f64>,
    /// Goals whose runtime passed the verifier, of those checked.
    pub verified: Option<(usize, usize)>,
    pub artifact_bytes: usize,
}

#[derive(Debug, Serialize)]
struct Report<'a> {
    scenario: &'a str,
    map_checksum: String,
    threads: usize,
    runs: usize,
    families: &'a [FamilyRow],
    games: Vec<&'a GameReport>,
}

enum Made {
    Whole(WholeFamily),
    Rh(RhFamily),
}

impl Made {
    fn reports(&self) -> &[GameReport] {
        match self {
            Made::Whole(w) => &w.reports,
            Made::Rh(r) => &r.reports,
        }
    }

    fn tables(&self, map: &Map) -> (ControllerKind, Tables) {
        match self {
            Made::Whole(w) => (
                ControllerKind::Whole,
                Tables {
                    whole: Some(w.tables.clone()),
                    rh: None,
                },
            ),
            Made::Rh(r) => (
                ControllerKind::Rh,
                Tables {
                    whole: None,
                    rh: Some(chain_tables(map, r)),
                },
            ),
        }
    }
}

fn median(mut v: Vec<Duration>) -> f64 {
    v.sort();
    v.get(v.len() / 2).map_or(0.0, |d| d.as_secs_f64() * 1e3)
}

/// Runs the command line; `Ok(false)` when a verification failed.
pub fn run(cli: Cli) -> Result<bool> {
    match cli.command {
        Command::Synthesize(args) => synthesize_cmd(&args),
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

fn synthesize_cmd(args: &SynthesizeArgs) -> Result<bool> {
    let scenario = Scenario::load(&args.scenario)?;
    let map = scenario.map;
    let poses = Poses::new(&map);
    let threads = args.threads.unwrap_or_else(workers).max(1);
    let runs = args.bench.unwrap_or(1).max(1);
    let families: Vec<FamilyArg> = match args.family {
        FamilyArg::All => vec![
            FamilyArg::Whole,
            FamilyArg::RhStrict,
            FamilyArg::RhReach,
            FamilyArg::Rh,
        ],
        f => vec![f],
    };
    let mut rows = Vec::new();
    let mut made = Vec::new();
    let mut all_ok = true;
    // Ctrl-c or SIGTERM stops synthesis between goals (exit 130 or 143).
    let stop = crate::watch::Stop::install().map_err(|e| Error::Config(e.to_string()))?;
    for fam in families {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let clock = WallClock(Instant::now());
            let watch = crate::watch::Progress::new(
                format!("synthesizing {}", family_name(fam)),
                Some(stop.clone()),
            );
            let made = match fam {
                FamilyArg::Whole => {
                    synthesize_whole_watched(&map, &poses, &clock, threads, &watch).map(Made::Whole)
                }
                FamilyArg::RhStrict => {
                    synthesize_rh_watched(&map, &poses, Form::Strict, &clock, threads, &watch)
                        .map(Made::Rh)
                }
                FamilyArg::RhReach => {
                    synthesize_rh_watched(&map, &poses, Form::Reach, &clock, threads, &watch)
                        .map(Made::Rh)
                }
                FamilyArg::Rh | FamilyArg::All => {
                    synthesize_rh_watched(&map, &poses, Form::Mixed, &clock, threads, &watch)
                        .map(Made::Rh)
                }
            };
            watch.finish();
            let m = match made {
                Err(Error::Cancelled) => {
                    eprintln!("uav-agent: interrupted; synthesis stopped, nothing written");
                    std::process::exit(i32::from(stop.exit_code()));
                }
                r => r?,
            };
            times.push(clock.now());
            last = Some(m);
        }
        let m = last.ok_or_else(|| Error::Config("no synthesis run".into()))?;
        let (kind, tables) = m.tables(&map);
        let artifact_bytes = artifact::to_bytes(&map, &tables).len();
        let reports = m.reports();
        let unrealizable: Vec<String> = reports
            .iter()
            .filter(|r| !r.realizable)
            .map(|r| match r.region {
                Some(j) => format!(
                    "{}({},{}) W{j}{}",
                    if r.chain == "base" { "base " } else { "" },
                    r.goal[0],
                    r.goal[1],
                    if r.created { "*" } else { "" }
                ),
                None => format!("({},{})", r.goal[0], r.goal[1]),
            })
            .collect();
        let (mut verify_ms, mut verified) = (None, None);
        if args.verify {
            let ctrl = Controllers::new(map.clone(), kind, tables.clone()).map_err(|reason| {
                Error::Synthesis {
                    goal: map.base(),
                    reason,
                }
            })?;
            let mut vtimes = Vec::new();
            let mut passed = (0, 0);
            for _ in 0..runs {
                let t0 = Instant::now();
                passed = verify_all(&ctrl, threads);
                vtimes.push(t0.elapsed());
            }
            // A family whose games are all realizable must pass everywhere.
            if unrealizable.is_empty() && passed.0 != passed.1 {
                all_ok = false;
            }
            verify_ms = Some(median(vtimes));
            verified = Some(passed);
        }
        rows.push(FamilyRow {
            family: family_name(fam),
            games: reports.len(),
            realizable: reports.iter().filter(|r| r.realizable).count(),
            unrealizable,
            winning_states: reports.iter().map(|r| r.winning_states).sum(),
            synth_ms: median(times),
            verify_ms,
            verified,
            artifact_bytes,
        });
        made.push((fam, m));
    }
    stop.release();
    print_table(&rows, runs, threads);
    if args.bench.is_some() {
        for (f, m) in &made {
            if matches!(f, FamilyArg::Whole | FamilyArg::Rh) {
                let (kind, tables) = m.tables(&map);
                let ctrl = Controllers::new(map.clone(), kind, tables).map_err(|reason| {
                    Error::Synthesis {
                        goal: map.base(),
                        reason,
                    }
                })?;
                let (steps, ns) = time_steps(&ctrl, &poses);
                println!(
                    "decide ({}): {ns:.1} ns per step over {steps} steps",
                    family_name(*f)
                );
            }
        }
    }
    if let Some(path) = &args.out {
        let tables = artifact_tables(&map, &made);
        let bytes = artifact::save(path, &map, &tables)?;
        println!("artifact: {} ({bytes} bytes)", path.display());
    }
    if let Some(dir) = &args.emit_slugs {
        let n = emit_slugs(dir, &map, &poses, &made, threads)?;
        println!("slugs: {n} specs in {}", dir.display());
    }
    if let Some(path) = &args.report {
        let report = Report {
            scenario: &scenario.name,
            map_checksum: format!("{:016x}", artifact::map_checksum(&map)),
            threads,
            runs,
            families: &rows,
            games: made.iter().flat_map(|(_, m)| m.reports()).collect(),
        };
        let text =
            serde_json::to_string_pretty(&report).map_err(|e| Error::Config(e.to_string()))?;
        std::fs::write(path, text).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        println!("report: {}", path.display());
    }
    Ok(all_ok)
}

/// Times `Controllers::step` (what `Agent::decide` does) over every goal,
/// pose and water level, with inputs cycling: (steps, ns per step).
fn time_steps(ctrl: &Controllers, poses: &Poses) -> (usize, f64) {
    let goals = checked_goals(ctrl);
    let mut steps = 0usize;
    let mut sink = 0u64;
    let t0 = Instant::now();
    for round in 0..20 {
        for &g in &goals {
            for p in 0..poses.len() {
                let (cell, heading) = poses.get(p);
                let mut s = messages::UavState {
                    cell,
                    heading,
                    water: Water((p % 5) as u8),
                };
                let mut mem = crate::controllers::Memory::default();
                for k in 0..8 {
                    let st = ctrl.step(mem, Inputs::from_index((k + round) % 8), s, Some(g));
                    (s, mem) = (st.next, st.memory);
                    sink = sink.wrapping_add(u64::from(s.cell.x));
                    steps += 1;
                }
            }
        }
    }
    let ns = t0.elapsed().as_secs_f64() * 1e9 / steps.max(1) as f64;
    std::hint::black_box(sink);
    (steps, ns)
}

fn family_name(f: FamilyArg) -> &'static str {
    match f {
        FamilyArg::Whole => "whole",
        FamilyArg::RhStrict => "rh-strict",
        FamilyArg::RhReach => "rh-reach",
        FamilyArg::Rh | FamilyArg::All => "rh",
    }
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

/// The artifact holds the whole-grid tables and the runtime's chains (the
/// mixed ones if made, else reach, else strict).
fn artifact_tables(map: &Map, made: &[(FamilyArg, Made)]) -> Tables {
    let mut tables = Tables {
        whole: None,
        rh: None,
    };
    for pick in [FamilyArg::RhStrict, FamilyArg::RhReach, FamilyArg::Rh] {
        for (f, m) in made {
            if let (true, Made::Rh(r)) = (*f == pick, m) {
                tables.rh = Some(chain_tables(map, r));
            }
        }
    }
    for (_, m) in made {
        if let Made::Whole(w) = m {
            tables.whole = Some(w.tables.clone());
        }
    }
    tables
}

fn print_table(rows: &[FamilyRow], runs: usize, threads: usize) {
    println!(
        "{:<10} {:>6} {:>11} {:>13} {:>15} {:>9} {:>10} {:>9} {:>15}",
        "family",
        "games",
        "realizable",
        "unrealizable",
        "winning states",
        "synth ms",
        "verified",
        "verify ms",
        "artifact bytes"
    );
    for r in rows {
        let verified = r
            .verified
            .map_or("-".to_string(), |(a, b)| format!("{a}/{b}"));
        let vms = r.verify_ms.map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "{:<10} {:>6} {:>11} {:>13} {:>15} {:>9.1} {:>10} {:>9} {:>15}",
            r.family,
            r.games,
            r.realizable,
            r.unrealizable.len(),
            r.winning_states,
            r.synth_ms,
            verified,
            vms,
            r.artifact_bytes
        );
    }
    if runs > 1 {
        println!("(times: median of {runs} runs, {threads} threads)");
    } else {
        println!("(times: one run, {threads} threads)");
    }
    for r in rows.iter().filter(|r| !r.unrealizable.is_empty()) {
        println!(
            "{} unrealizable ({}, * = band opened by Algorithm 2): {}",
            r.family,
            r.unrealizable.len(),
            r.unrealizable.join(", ")
        );
    }
}

/// Writes every game of the made families as structured slugs.
fn emit_slugs(
    dir: &Path,
    map: &Map,
    poses: &Poses,
    made: &[(FamilyArg, Made)],
    threads: usize,
) -> Result<usize> {
    let mut jobs: Vec<(PathBuf, String, UavSpec, String)> = Vec::new();
    for (f, m) in made {
        let sub = dir.join(family_name(*f));
        match m {
            Made::Whole(_) => {
                for goal in map.cells().filter(|&c| map.is_flyable(c)) {
                    let spec = UavSpec::whole_grid(map, poses, goal);
                    let name = format!("goal_{}_{}.structuredslugs", goal.x, goal.y);
                    jobs.push((
                        sub.clone(),
                        name,
                        spec,
                        format!("whole-grid game, goal {goal}"),
                    ));
                }
            }
            Made::Rh(r) => {
                for c in &r.chains {
                    let chain = if c.goal == map.base() { "base" } else { "goal" };
                    for reg in &c.regions {
                        let spec =
                            region_spec(map, poses, c.goal, reg.form, &c.bands, reg.j, reg.range);
                        let name = format!(
                            "{chain}_{}_{}_W{}.structuredslugs",
                            c.goal.x, c.goal.y, reg.j
                        );
                        let title = format!(
                            "receding-horizon region W{} of {chain} {} ({} form, bands after Algorithm 2)",
                            reg.j,
                            c.goal,
                            reg.form.name()
                        );
                        jobs.push((sub.clone(), name, spec, title));
                    }
                }
            }
        }
    }
    let results = par_map(&jobs, threads, |(sub, name, spec, title)| -> Result<()> {
        let ug = spec.build(poses)?;
        let sol = solve(&ug.game);
        let wins = sol.winning_states(&ug.game);
        let levels: Vec<Water> = if spec.init_full_tank && ug.water_levels() > 1 {
            vec![Water::FULL]
        } else {
            (0..ug.water_levels()).map(|w| Water(w as u8)).collect()
        };
        let any_start = (0..poses.len()).filter(|&p| spec.init_poses[p]).all(|p| {
            levels.iter().all(|&w| {
                Inputs::all().all(|i| ug.position(i, p, w).is_some_and(|q| sol.winning()[q]))
            })
        });
        let expected = Expected {
            realizable: sol.realizable(),
            realizable_any_start: any_start,
            winning_states: wins.count_ones(),
            states: ug.game.n_states(),
        };
        slugs::write(
            sub,
            name,
            &slugs::spec_text(map, poses, spec, title, &expected),
        )
    });
    let n = results.len();
    results.into_iter().collect::<Result<Vec<()>>>()?;
    Ok(n)
}
