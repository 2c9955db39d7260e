//! `uav-agent synthesize`: each family asked for, timed over `--bench`
//! runs, optionally verified, then saved, exported and reported.

use super::output::{FamilyArg, FamilyRow, Made, Report, emit_slugs, family_name, print_table};
use super::verify_all;
use crate::agent::checked_goals;
use crate::artifact;
use crate::controllers::{ControllerKind, Controllers, Tables, chain_tables};
use crate::error::{Error, Result};
use crate::rh::Form;
use crate::spec::{Inputs, Poses};
use crate::synth::{Clock, synthesize_rh_watched, synthesize_whole_watched, workers};
use clap::Args;
use messages::{Map, Scenario, Water};
use std::path::PathBuf;
use std::time::{Duration, Instant};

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
    #[arg(long, value_name = "FILE", value_parser = fleet_runtime::process::out_file)]
    pub out: Option<PathBuf>,
    /// Write a JSON report with one entry per game.
    #[arg(long, value_name = "FILE.json", value_parser = fleet_runtime::process::out_file)]
    pub report: Option<PathBuf>,
    /// Write every game as a slugs structured spec into DIR.
    #[arg(long, value_name = "DIR")]
    pub emit_slugs: Option<PathBuf>,
    /// Repeat synthesis (and verification) RUNS times and report medians.
    #[arg(long, value_name = "RUNS", num_args = 0..=1, default_missing_value = "9",
          value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub bench: Option<u16>,
    /// Worker threads (default: every core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub threads: Option<u16>,
}

/// Reads the wall clock for the report's timings.
#[derive(Debug, Clone, Copy)]
struct WallClock(Instant);

impl Clock for WallClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
}

impl Made {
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

pub(super) fn synthesize_cmd(args: &SynthesizeArgs) -> Result<bool> {
    let scenario = Scenario::load(&args.scenario)?;
    let map = scenario.map;
    let poses = Poses::new(&map);
    let threads = args.threads.map_or_else(workers, usize::from);
    let runs = args.bench.map_or(1, usize::from);
    let mut rows = Vec::new();
    let mut made = Vec::new();
    let mut all_ok = true;
    // Ctrl-c or SIGTERM stops synthesis between goals (exit 130 or 143).
    let stop = crate::watch::Stop::install().map_err(|e| Error::Config(e.to_string()))?;
    for fam in families_of(args.family) {
        let (m, times) = synthesize_timed(fam, &map, &poses, threads, runs, &stop)?;
        let (kind, tables) = m.tables(&map);
        let artifact_bytes = artifact::to_bytes(&map, &tables).len();
        let reports = m.reports();
        let unrealizable = unrealizable_labels(reports);
        let (mut verify_ms, mut verified) = (None, None);
        if args.verify {
            let (ms, passed) = verify_timed(&map, kind, &tables, threads, runs)?;
            // A family whose games are all realizable must pass everywhere.
            if unrealizable.is_empty() && passed.0 != passed.1 {
                all_ok = false;
            }
            verify_ms = Some(ms);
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
        print_decide_times(&map, &poses, &made)?;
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
        write_report(path, &report)?;
    }
    Ok(all_ok)
}

/// The families `--family` stands for, in the order they are made.
fn families_of(arg: FamilyArg) -> Vec<FamilyArg> {
    match arg {
        FamilyArg::All => vec![
            FamilyArg::Whole,
            FamilyArg::RhStrict,
            FamilyArg::RhReach,
            FamilyArg::Rh,
        ],
        f => vec![f],
    }
}

/// Synthesizes `fam` `runs` times: the last result and each run's time.
fn synthesize_timed(
    fam: FamilyArg,
    map: &Map,
    poses: &Poses,
    threads: usize,
    runs: usize,
    stop: &crate::watch::Stop,
) -> Result<(Made, Vec<Duration>)> {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs {
        let clock = WallClock(Instant::now());
        let watch = crate::watch::Progress::new(
            format!("synthesizing {}", family_name(fam)),
            Some(stop.clone()),
        );
        let made = synthesize_family(fam, map, poses, &clock, threads, &watch);
        watch.finish();
        let m = match made {
            Err(Error::Cancelled) => return Err(Error::Interrupted(stop.exit_code())),
            r => r?,
        };
        times.push(clock.now());
        last = Some(m);
    }
    let m = last.ok_or_else(|| Error::Config("no synthesis run".into()))?;
    Ok((m, times))
}

/// One synthesis of `fam`, watched for progress and cancellation.
fn synthesize_family(
    fam: FamilyArg,
    map: &Map,
    poses: &Poses,
    clock: &WallClock,
    threads: usize,
    watch: &crate::watch::Progress,
) -> Result<Made> {
    match fam {
        FamilyArg::Whole => {
            synthesize_whole_watched(map, poses, clock, threads, watch).map(Made::Whole)
        }
        FamilyArg::RhStrict => {
            synthesize_rh_watched(map, poses, Form::Strict, clock, threads, watch).map(Made::Rh)
        }
        FamilyArg::RhReach => {
            synthesize_rh_watched(map, poses, Form::Reach, clock, threads, watch).map(Made::Rh)
        }
        FamilyArg::Rh | FamilyArg::All => {
            synthesize_rh_watched(map, poses, Form::Mixed, clock, threads, watch).map(Made::Rh)
        }
    }
}

/// The table's label for each unrealizable game: `base (x,y) Wj*` for a
/// base-chain region (`*` if created), `(x,y) Wj` for other regions, and
/// `(x,y)` for a whole-grid goal.
fn unrealizable_labels(reports: &[crate::synth::GameReport]) -> Vec<String> {
    reports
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
        .collect()
}

/// The runtime controllers for one family's tables.
fn controllers_for(map: &Map, kind: ControllerKind, tables: Tables) -> Result<Controllers> {
    Controllers::new(map.clone(), kind, tables).map_err(|reason| Error::Synthesis {
        goal: map.base(),
        reason,
    })
}

/// Verifies the family's runtime `runs` times: (median ms, (passed, checked)).
fn verify_timed(
    map: &Map,
    kind: ControllerKind,
    tables: &Tables,
    threads: usize,
    runs: usize,
) -> Result<(f64, (usize, usize))> {
    let ctrl = controllers_for(map, kind, tables.clone())?;
    let mut vtimes = Vec::new();
    let mut passed = (0, 0);
    for _ in 0..runs {
        let t0 = Instant::now();
        passed = verify_all(&ctrl, threads);
        vtimes.push(t0.elapsed());
    }
    Ok((median(vtimes), passed))
}

/// With `--bench`: the cost of one runtime step for the families the
/// agent can fly (whole-grid and the runtime's chains).
fn print_decide_times(map: &Map, poses: &Poses, made: &[(FamilyArg, Made)]) -> Result<()> {
    for (f, m) in made {
        if matches!(f, FamilyArg::Whole | FamilyArg::Rh) {
            let (kind, tables) = m.tables(map);
            let ctrl = controllers_for(map, kind, tables)?;
            let (steps, ns) = time_steps(&ctrl, poses);
            println!(
                "decide ({}): {ns:.1} ns per step over {steps} steps",
                family_name(*f)
            );
        }
    }
    Ok(())
}

/// Writes the JSON report to `path`.
fn write_report(path: &std::path::Path, report: &Report<'_>) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::Config(e.to_string()))?;
    std::fs::write(path, text).map_err(|error| Error::Io {
        path: path.to_path_buf(),
        error,
    })?;
    println!("report: {}", path.display());
    Ok(())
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
