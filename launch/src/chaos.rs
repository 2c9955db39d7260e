//! `launch chaos`: many fleet missions under random faults, each checked
//! (after Jepsen and FoundationDB's simulation testing: a random fault
//! schedule per run, a checker of invariants, the seed that replays it).
//!
//! How it works: run i's seed is drawn from `--seed`; it is the mission's
//! seed and the seed of its fault schedule ([`draw_schedule`]): kills
//! (each followed by a restart, but half of the base's: then the drones
//! allocate to the end), freezes (SIGSTOP, SIGCONT up to 2 s
//! later), of any process, the world and the base included, at ticks
//! within the simulator's run of that mission. The fleet runs in-process
//! through [`crate::fleet::run()`] with the schedule as its `--faults` file.
//! Then, per run:
//!
//! - the mission ended (the world gave its result, not a timeout);
//! - its trace keeps every rule of the model at every tick
//!   ([`crate::invariants::check_trace`]);
//! - no process is left (no child of launch, not even a zombie) and no
//!   network namespace of this launch;
//! - where no UAV was offline or flew without its orders (`uavs_lost`,
//!   missed Moves and `moves_without_orders` all 0), the trace and the
//!   result equal `launch sim`'s.
//!
//! A frozen UAV outlives its lease (about 1 s) and is lost, then rejoins:
//! that run is not compared with the simulator (the fleet flew it with a
//! UAV missing), but every rule must still hold. A frozen or killed world
//! or base only pauses the lockstep mission.
//!
//! Each failing run's schedule is written, with the command that replays
//! it, to `--out`; the exit code is 1 if any run broke a rule.

use crate::fleet::faults::{self, Action, Fault, Target};
use crate::fleet::{FleetArgs, FleetReport};
use crate::sim;
use anyhow::{Context, Result};
use clap::Args;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The stream of the runs' seeds, and of each run's schedule.
const SEED_STREAM: u64 = 0xC4A0_5EED;
const SCHEDULE_STREAM: u64 = 0xC4A0_5C4E;

/// The longest freeze drawn, in ms.
pub const MAX_FREEZE_MS: u64 = 2000;

/// `launch chaos`'s flags.
#[derive(Debug, Clone, Args)]
pub struct ChaosArgs {
    /// Missions to run.
    #[arg(long, default_value_t = 10)]
    pub runs: u32,
    /// The seed of every run's seed (a run's seed is its mission's and its
    /// schedule's).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=i64::from(messages::UavId::MAX_FLEET)))]
    pub uavs: u16,
    #[arg(long, value_enum, default_value_t = base_station::Mode::Sync)]
    pub mode: base_station::Mode,
    /// Base replicas (each may be drawn for a fault, as any process).
    #[arg(long, value_name = "K", default_value_t = 1,
          value_parser = clap::value_parser!(u8).range(1..=i64::from(messages::node::MAX_BASES)))]
    pub bases: u8,
    /// The run ends at this state at the latest (default: the scenario's).
    #[arg(long)]
    pub max_ticks: Option<u32>,
    /// At most this many faults per run (each kill comes with its restart).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=20))]
    pub max_faults: u8,
    /// Where the failing runs' schedules, traces and logs go.
    #[arg(long, default_value = "chaos-failures", value_parser = folder)]
    pub out: PathBuf,
    /// Give a run up (a violation) after this many seconds.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..))]
    pub timeout_s: u64,
}

/// Run i's seed.
pub fn run_seed(seed: u64, run: u32) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(SEED_STREAM);
    let mut s = 0;
    for _ in 0..=run {
        s = rng.next_u64();
    }
    s
}

/// A run's fault schedule: 1..=`max` faults at ticks below 3/4 of `ticks`
/// (the simulator's length of the mission), each on a process drawn among
/// the world, the base replicas and the UAVs. A kill is followed 1..=20
/// ticks later by a restart, but for half of the bases' kills, which are
/// for good (a third of the world's kills tear its log's last record);
/// a freeze lasts 100..=2000 ms. With one base, the draws are those of
/// every earlier version.
pub fn draw_schedule(seed: u64, size: crate::fleet::role::Size, ticks: u32, max: u8) -> Vec<Fault> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(SCHEDULE_STREAM);
    let last = (ticks * 3 / 4).max(2);
    let n = rng.random_range(1..=max);
    let mut out = Vec::new();
    for _ in 0..n {
        let bases = u32::from(size.bases);
        let who = rng.random_range(0..u32::from(size.uavs) + 1 + bases);
        let target = match who {
            0 => Target::World,
            i if i <= bases => Target::Base((i - 1) as u8),
            i => Target::Uav((i - 1 - bases) as u16),
        };
        let at = rng.random_range(1..last);
        if rng.random_bool(0.5) {
            let torn = target == Target::World && rng.random_ratio(1, 3);
            out.push(Fault {
                target,
                at,
                action: Action::Kill { torn },
            });
            let delay = rng.random_range(1..=20);
            // Half of the base's kills are for good: the drones allocate
            // from then on.
            if !matches!(target, Target::Base(_)) || rng.random_bool(0.5) {
                out.push(Fault {
                    target,
                    at: at + delay,
                    action: Action::Restart,
                });
            }
        } else {
            out.push(Fault {
                target,
                at,
                action: Action::Freeze {
                    ms: rng.random_range(100..=MAX_FREEZE_MS),
                },
            });
        }
    }
    faults::sort(&mut out);
    out
}

/// What one run gave.
#[derive(Debug, Clone, Default)]
pub struct RunVerdict {
    pub seed: u64,
    pub faults: Vec<Fault>,
    pub ended: bool,
    /// Compared with `launch sim` (no UAV offline), and equal.
    pub compared: bool,
    pub equal: bool,
    pub violations: Vec<String>,
}

/// A folder chaos writes into (made if need be): not a file.
fn folder(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if p.exists() && !p.is_dir() {
        return Err(format!("{s} is a file, not a folder"));
    }
    Ok(p)
}

/// Runs one chaos mission and checks it (see the module doc). `dir` is the
/// run's own folder (schedule, trace, logs).
pub fn one_run(
    a: &ChaosArgs,
    run: u32,
    dir: &Path,
    interrupted: &Arc<AtomicBool>,
) -> Result<RunVerdict> {
    let seed = run_seed(a.seed, run);
    let mut fleet = FleetArgs::default_fleet();
    fleet.mission.scenario = a.scenario.clone();
    fleet.mission.uavs = a.uavs;
    fleet.mission.mode = a.mode;
    fleet.mission.bases = a.bases;
    fleet.mission.seed = seed;
    fleet.mission.overrides.max_ticks = a.max_ticks;
    let mut m = fleet.mission.mission()?;
    m.trace = true;
    m.check = true;
    let ctrl = uav_agent::controllers::controllers_for(&m.scenario.map, fleet.mission.controller)
        .context("synthesizing the controllers")?;
    let want = sim::run(&m, &ctrl).map_err(|v| anyhow::anyhow!("the simulator: {v}"))?;
    let size = crate::fleet::role::Size::new(a.uavs, a.bases);
    let schedule = draw_schedule(seed, size, want.outcome.ticks, a.max_faults);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("schedule.toml");
    std::fs::write(&file, faults::to_toml(&schedule))
        .with_context(|| format!("writing {}", file.display()))?;
    let trace = dir.join("trace.jsonl");
    fleet.faults = Some(file);
    fleet.trace = Some(trace.clone());
    fleet.log_dir = Some(dir.join("logs"));
    fleet.quiet = true;
    fleet.timeout_s = a.timeout_s;
    let mut v = RunVerdict {
        seed,
        faults: schedule,
        ..RunVerdict::default()
    };
    let report = crate::fleet::run(&fleet, interrupted);
    if interrupted.load(Ordering::Relaxed) {
        anyhow::bail!("interrupted");
    }
    v.violations.extend(leftovers());
    let report: FleetReport = match report {
        Ok(r) => r,
        Err(e) => {
            v.violations.push(format!("the mission did not end: {e}"));
            return Ok(v);
        }
    };
    let text = std::fs::read_to_string(&trace).unwrap_or_default();
    match crate::invariants::check_trace(&text, &m.scenario) {
        Ok(c) if c.ended && !report.result.stopped => v.ended = true,
        Ok(c) => v.violations.push(format!(
            "the mission did not end (trace stops at state {})",
            c.ticks
        )),
        Err(e) => v.violations.push(format!("rule broken: {e}")),
    }
    // Every tick's orders are the allocation of its frame: whoever
    // allocated (a replica, the drones), a drone that heard two sources'
    // orders of one tick found them equal.
    if report.allocation.divergences > 0 {
        v.violations.push(format!(
            "{} orders differed from another source's of their tick",
            report.allocation.divergences
        ));
    }
    let r = &report.result;
    let offline = r.uavs_lost > 0
        || r.moves.missed_per_uav.iter().any(|&m| m > 0)
        || report.moves_without_orders > 0;
    if !offline {
        v.compared = true;
        let same_trace = want.trace.as_deref() == Some(text.as_str());
        let same_result = r.outcome == fire_world::Outcome { ..want.outcome };
        v.equal = same_trace && same_result;
        if !same_trace {
            let at = fire_world::trace::first_mismatch(want.trace.as_deref().unwrap_or(""), &text);
            v.violations.push(format!(
                "no UAV was offline, yet the trace differs from launch sim's: {at:?}"
            ));
        } else if !same_result {
            v.violations
                .push("no UAV was offline, yet the result differs from launch sim's".into());
        }
    }
    Ok(v)
}

/// Children of this process still there (zombies too), and network
/// namespaces of this launch still there.
fn leftovers() -> Vec<String> {
    let me = std::process::id().to_string();
    let mut out = Vec::new();
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for e in dir.flatten() {
            let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
                continue;
            };
            // pid (comm) state ppid ...: comm may hold spaces, so split after ')'.
            let Some((head, rest)) = stat.rsplit_once(')') else {
                continue;
            };
            let mut f = rest.split_whitespace();
            let (state, ppid) = (f.next(), f.next());
            if ppid == Some(me.as_str()) {
                out.push(format!(
                    "a process is left: {}) state {}",
                    head.trim(),
                    state.unwrap_or("?")
                ));
            }
        }
    }
    let prefix = format!("uavf{me}x");
    if let Ok(dir) = std::fs::read_dir("/run/netns") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with(&prefix) {
                out.push(format!("a network namespace is left: {name}"));
            }
        }
    }
    out
}

/// The replay command of a run.
pub fn replay_command(a: &ChaosArgs, v: &RunVerdict, schedule: &Path) -> String {
    let mut cmd = format!(
        "launch fleet --scenario {} --uavs {} --mode {} --seed {} --faults {}",
        a.scenario,
        a.uavs,
        a.mode.name(),
        v.seed,
        schedule.display()
    );
    if let Some(t) = a.max_ticks {
        cmd.push_str(&format!(" --max-ticks {t}"));
    }
    cmd
}

/// The whole command: runs, table, failing schedules, exit code.
pub fn chaos_cmd(a: &ChaosArgs) -> Result<ExitCode> {
    if a.runs == 0 {
        eprintln!("launch: --runs must be at least 1");
        return Ok(ExitCode::from(2));
    }
    if let Err(e) = crate::fleet::bin_dir() {
        eprintln!("launch: {e:#}");
        return Ok(ExitCode::from(2));
    }
    if let Err(e) = messages::Scenario::load(&a.scenario) {
        eprintln!("launch: {e}");
        return Ok(ExitCode::from(2));
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&interrupted))
            .context("installing the ctrl-c handler")?;
    }
    let work = std::env::temp_dir().join(format!("chaos-{}", std::process::id()));
    let bar = indicatif::ProgressBar::new(u64::from(a.runs));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} runs {elapsed} {msg}")
            .expect("the template is valid"),
    );
    let mut verdicts = Vec::new();
    for i in 0..a.runs {
        let dir = work.join(format!("run-{i}"));
        let v = match one_run(a, i, &dir, &interrupted) {
            Ok(v) => v,
            Err(e) if interrupted.load(Ordering::Relaxed) => {
                bar.finish_and_clear();
                let _ = std::fs::remove_dir_all(&work);
                eprintln!("launch: interrupted after {i} runs ({e})");
                return Ok(ExitCode::from(130));
            }
            Err(e) => {
                bar.finish_and_clear();
                let _ = std::fs::remove_dir_all(&work);
                eprintln!("launch: chaos run {i}: {e:#}");
                return Ok(ExitCode::from(2));
            }
        };
        if !v.violations.is_empty() {
            let kept = keep_failure(a, i, &v, &dir)?;
            bar.suspend(|| {
                eprintln!("run {i} (seed {}): {}", v.seed, v.violations.join("; "));
                eprintln!("  replay: {kept}");
            });
        }
        let _ = std::fs::remove_dir_all(&dir);
        verdicts.push(v);
        let bad = verdicts.iter().filter(|v| !v.violations.is_empty()).count();
        bar.set_message(format!("{bad} with violations"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let _ = std::fs::remove_dir_all(&work);
    let mut out = std::io::stdout().lock();
    write!(out, "{}", table(&verdicts))?;
    let bad = verdicts.iter().any(|v| !v.violations.is_empty());
    Ok(ExitCode::from(u8::from(bad)))
}

/// Copies a failing run's schedule (with its replay command), trace and
/// logs to `--out`; returns the replay command.
fn keep_failure(a: &ChaosArgs, run: u32, v: &RunVerdict, dir: &Path) -> Result<String> {
    let to = a.out.join(format!("run-{run}-seed-{}", v.seed));
    std::fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
    let schedule =
        std::path::absolute(to.join("schedule.toml")).unwrap_or(to.join("schedule.toml"));
    let cmd = replay_command(a, v, &schedule);
    let mut text = format!("# replay: {cmd}\n");
    for why in &v.violations {
        text.push_str(&format!("# {}\n", why.replace('\n', " ")));
    }
    text.push_str(&faults::to_toml(&v.faults));
    std::fs::write(&schedule, text).with_context(|| format!("writing {}", schedule.display()))?;
    let _ = std::fs::copy(dir.join("trace.jsonl"), to.join("trace.jsonl"));
    if let Ok(logs) = std::fs::read_dir(dir.join("logs")) {
        for e in logs.flatten() {
            let _ = std::fs::copy(e.path(), to.join(e.file_name()));
        }
    }
    Ok(cmd)
}

/// The summary table.
pub fn table(v: &[RunVerdict]) -> String {
    let mut kinds: BTreeMap<String, u32> = BTreeMap::new();
    for f in v.iter().flat_map(|v| &v.faults) {
        let who = match f.target {
            Target::World => "world",
            Target::Base(_) => "base",
            Target::Uav(_) => "uav",
            Target::Router(_) => "router",
        };
        *kinds.entry(format!("{} {who}", f.kind())).or_default() += 1;
    }
    let faults: Vec<String> = kinds.iter().map(|(k, n)| format!("{k}: {n}")).collect();
    let row = |k: &str, val: String| format!("{k:<28} {val}\n");
    let mut s = String::new();
    s.push_str(&row("runs", v.len().to_string()));
    s.push_str(&row(
        "faults",
        format!(
            "{} ({})",
            v.iter().map(|v| v.faults.len()).sum::<usize>(),
            faults.join(", ")
        ),
    ));
    s.push_str(&row(
        "missions ended",
        format!("{}/{}", v.iter().filter(|v| v.ended).count(), v.len()),
    ));
    let compared = v.iter().filter(|v| v.compared).count();
    s.push_str(&row(
        "equal to launch sim",
        format!(
            "{}/{compared} (runs with no UAV offline)",
            v.iter().filter(|v| v.compared && v.equal).count()
        ),
    ));
    s.push_str(&row(
        "violations",
        format!(
            "{} in {} run(s)",
            v.iter().map(|v| v.violations.len()).sum::<usize>(),
            v.iter().filter(|v| !v.violations.is_empty()).count()
        ),
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::role::Size;

    fn three() -> Size {
        Size::new(3, 1)
    }

    #[test]
    fn a_seed_gives_its_schedule_and_every_kill_is_restarted() {
        let a = draw_schedule(run_seed(7, 3), three(), 300, 3);
        assert_eq!(a, draw_schedule(run_seed(7, 3), three(), 300, 3));
        assert_ne!(run_seed(7, 3), run_seed(7, 4));
        let mut kinds = BTreeMap::new();
        let mut kills_for_good = 0u32;
        for r in 0..200 {
            let s = draw_schedule(run_seed(1, r), three(), 300, 3);
            assert!(!s.is_empty() && s.len() <= 6);
            for f in &s {
                assert!(f.at >= 1 && f.at < 225 + 21, "{f:?}");
                *kinds
                    .entry(f.describe().split(' ').next().map(String::from))
                    .or_insert(0) += 1;
                if let Action::Kill { .. } = f.action {
                    let restarted = s.iter().any(|g| {
                        g.target == f.target && g.action == Action::Restart && g.at > f.at
                    });
                    assert!(restarted || f.target == Target::Base(0), "{s:?}");
                    kills_for_good += u32::from(!restarted);
                }
                if let Action::Freeze { ms } = f.action {
                    assert!((100..=MAX_FREEZE_MS).contains(&ms));
                }
            }
            // The schedule file replays the same faults.
            assert_eq!(
                faults::parse_toml(&faults::to_toml(&s), three()).unwrap(),
                s
            );
        }
        // Every kind of fault, of every kind of process, comes up, and the
        // base is killed for good in some runs.
        assert_eq!(kinds.len(), 3, "{kinds:?}");
        assert!(kills_for_good > 0);
        let all: Vec<Fault> = (0..200)
            .flat_map(|r| draw_schedule(run_seed(1, r), three(), 300, 3))
            .collect();
        for t in [
            Target::World,
            Target::Base(0),
            Target::Uav(0),
            Target::Uav(2),
        ] {
            assert!(all.iter().any(|f| f.target == t), "{t:?}");
        }
        assert!(all.iter().any(|f| f.action == Action::Kill { torn: true }));
        // With two replicas both are drawn, and some killed for good.
        let two = Size::new(3, 2);
        let all: Vec<Vec<Fault>> = (0..200)
            .map(|r| draw_schedule(run_seed(1, r), two, 300, 3))
            .collect();
        for k in [0, 1] {
            let of_k = |f: &&Fault| f.target == Target::Base(k);
            assert!(all.iter().flatten().any(|f| of_k(&f)), "base-{k}");
            let for_good = all.iter().any(|s| {
                s.iter()
                    .filter(of_k)
                    .any(|f| matches!(f.action, Action::Kill { .. }))
                    && !s.iter().filter(of_k).any(|f| f.action == Action::Restart)
            });
            assert!(for_good, "base-{k} killed for good somewhere");
        }
    }

    #[test]
    fn the_table_counts_faults_runs_and_violations() {
        let f = |target, action| Fault {
            target,
            at: 5,
            action,
        };
        let v = vec![
            RunVerdict {
                faults: vec![
                    f(Target::World, Action::Kill { torn: false }),
                    f(Target::World, Action::Restart),
                ],
                ended: true,
                compared: true,
                equal: true,
                ..RunVerdict::default()
            },
            RunVerdict {
                faults: vec![f(Target::Uav(1), Action::Freeze { ms: 900 })],
                ended: false,
                violations: vec!["x".into()],
                ..RunVerdict::default()
            },
        ];
        let t = table(&v);
        assert!(t.contains("runs                         2"), "{t}");
        assert!(
            t.contains("3 (freeze uav: 1, kill world: 1, restart world: 1)"),
            "{t}"
        );
        assert!(t.contains("missions ended               1/2"), "{t}");
        assert!(t.contains("1/1 (runs with no UAV offline)"), "{t}");
        assert!(t.contains("1 in 1 run(s)"), "{t}");
    }
}
