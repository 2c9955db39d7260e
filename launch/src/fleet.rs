//! `launch fleet`: the fleet as processes over Zenoh (DESIGN 6,
//! docs/fleet.md), supervised, with fault injection.
//!
//! How it works: launch reserves one loopback port per process, spawns
//! `fire-world run`, `base-station run` and N `uav-agent run` (found next
//! to its own executable, or in `FLEET_BIN_DIR`), each listening on its own
//! port and connecting to the ports it talks to: the base to the world, a
//! UAV to the world and the base (UAVs never talk to each other). It reads the JSON lines the world and the base write on stdout
//! (progress, losses, the result), draws a progress line, and injects the
//! faults asked for when the world reaches their tick: kill -9, and restart
//! with the same id and port. The processes are supervised by
//! [`supervisor`]: stop request, SIGTERM, SIGKILL, every child reaped.
//!
//! With `--netns` (root only) the processes run across network namespaces
//! joined by lossy, rate-capped links instead of on loopback ([`net`],
//! [`crate::netns`]): real links, as across hosts.
//!
//! Nothing here knows a rule of the mission: the result is the world's.

pub mod faults;
pub mod net;
pub mod radio_merge;
pub mod supervisor;

pub use faults::{Fault, Target};

use crate::fleet::net::Net;
use crate::fleet::supervisor::{Output, Role, Supervisor};
use crate::sim::Mission;
use anyhow::{Context, Result, bail};
use clap::Args;
use fire_world::node::{FleetResult, WorldLine};
use messages::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The binaries a fleet runs, looked for next to `launch` itself.
pub const BINARIES: [&str; 3] = ["fire-world", "base-station", "uav-agent"];

/// Overrides the folder the binaries are looked for in.
pub const BIN_DIR_ENV: &str = "FLEET_BIN_DIR";

/// `launch fleet`'s flags.
#[derive(Debug, Clone, Args)]
pub struct FleetArgs {
    /// The mission: the same flags as `launch sim`, and the same run.
    #[command(flatten)]
    pub mission: crate::cli::MissionArgs,
    /// Paced mode: a tick every T ms, missed Moves counted per UAV
    /// (default: lockstep, the same run as `launch sim`).
    #[arg(long, value_name = "T")]
    pub tick_ms: Option<u64>,
    /// Kill a process (-9) when the world reaches a tick: uav:ID@TICK,
    /// base@TICK or world@TICK. Repeatable.
    #[arg(long, value_name = "WHO@TICK")]
    pub kill: Vec<String>,
    /// Start a killed process again at a tick: uav:ID@TICK, base@TICK or
    /// world@TICK (the world resumes from its log). Repeatable.
    #[arg(long, value_name = "WHO@TICK")]
    pub restart: Vec<String>,
    /// Freeze a process (SIGSTOP, then SIGCONT after MS): WHO@TICK:MS. Repeatable.
    #[arg(long, value_name = "WHO@TICK:MS")]
    pub freeze: Vec<String>,
    /// Replay a fault schedule (TOML, as `launch chaos` writes them; see
    /// docs/fleet.md), with any --kill/--restart/--freeze.
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    /// The folder of the world's durable log (default: a fresh temporary
    /// one, removed at the end). Must not hold a log already.
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    /// Run the world without its log (it cannot then be restarted).
    #[arg(long)]
    pub no_world_log: bool,
    /// No progress line (for callers with their own, e.g. `launch chaos`).
    #[arg(skip)]
    pub quiet: bool,
    /// Write the trace (JSON lines, as `launch sim --trace`) to this file.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also print the benchmark figures (tick rate and latency, memory per
    /// agent, time from a kill to the base's re-allocation).
    #[arg(long)]
    pub bench: bool,
    /// Write each process's log (stderr) into this folder instead of the terminal.
    #[arg(long)]
    pub log_dir: Option<PathBuf>,
    /// Give up if the fleet is not up this many seconds after its processes
    /// are started (synthesis before that does not count).
    #[arg(long, default_value_t = 120)]
    pub start_timeout_s: u64,
    /// Give up (exit 1) if the run has not ended this many seconds after its
    /// processes are started.
    #[arg(long, default_value_t = 3600)]
    pub timeout_s: u64,
    /// The run id (every key is under fleet/<run>/); default: a fresh one.
    #[arg(long)]
    pub run_id: Option<String>,
    /// An endpoint every process also connects to (Zenoh syntax, e.g. a
    /// router or a monitor: tls/127.0.0.1:7447, or tcp/ with --insecure).
    /// Repeatable. Not with --netns.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Run across network namespaces (root only): the world and the base in
    /// a hub namespace, each UAV in its own, each joined to the hub by a veth
    /// link with random loss (--netns-loss) and an optional rate cap
    /// (--netns-rate). The namespaces are deleted when the run ends.
    #[arg(long)]
    pub netns: bool,
    /// With --netns: percent of packets each UAV's link drops at random, each
    /// way (0..=100) [default: 5].
    #[arg(long, value_name = "PCT", value_parser = clap::value_parser!(u8).range(0..=100))]
    pub netns_loss: Option<u8>,
    /// With --netns: cap each UAV's link at this rate (tc syntax: 1mbit,
    /// 500kbit) [default: no cap].
    #[arg(long, value_name = "RATE")]
    pub netns_rate: Option<String>,
    /// A provisioned key folder (`launch keys`); default: a fresh one per
    /// run, in $TMPDIR/<run-id>.keys, removed at the end.
    #[arg(long, value_name = "DIR", conflicts_with = "insecure")]
    pub keys: Option<PathBuf>,
    /// Plain TCP links, no certificates, no access control (for plain
    /// Zenoh tools; see docs/security.md).
    #[arg(long)]
    pub insecure: bool,
    /// Serve a live view of the run on 127.0.0.1 (default: a free port),
    /// read over Zenoh as a subscriber only. Not with --netns.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::server::DEFAULT_ADDR)]
    pub view: Option<String>,
}

/// Packets dropped per UAV link with `--netns` and no `--netns-loss`.
pub const DEFAULT_NETNS_LOSS: u8 = 5;

impl FleetArgs {
    /// The base's mode as the processes and the report spell it.
    pub fn mode_name(&self) -> &'static str {
        base_station::Mode::from(self.mission.mode).name()
    }

    /// The flags of `launch` with no arguments: S1, 3 UAVs, lockstep.
    pub fn default_fleet() -> FleetArgs {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            a: FleetArgs,
        }
        <Wrap as clap::Parser>::try_parse_from(["fleet"])
            .expect("the defaults parse")
            .a
    }
}

/// Where the process binaries are: `FLEET_BIN_DIR`, else next to this executable.
pub fn bin_dir() -> Result<PathBuf> {
    let dir = match std::env::var_os(BIN_DIR_ENV) {
        Some(d) => PathBuf::from(d),
        None => std::env::current_exe()
            .context("finding launch's own executable")?
            .parent()
            .map(Path::to_path_buf)
            .context("launch's executable has no folder")?,
    };
    for b in BINARIES {
        if !dir.join(b).is_file() {
            bail!(
                "{} not found in {} (set {BIN_DIR_ENV} or run `cargo build` first: \
                 the fleet needs the fire-world, base-station and uav-agent binaries)",
                b,
                dir.display()
            );
        }
    }
    Ok(dir)
}

/// What a fleet run gives: the world's result and what launch measured.
#[derive(Debug, Clone, Serialize)]
pub struct FleetReport {
    #[serde(flatten)]
    pub result: FleetResult,
    pub scenario: String,
    pub uavs: u16,
    pub mode: String,
    pub seed: u64,
    /// Faults injected: "kill uav:2@300 (at tick 301)".
    pub injected: Vec<String>,
    /// Per UAV kill: ms from kill -9 to the world's "lost", and to the
    /// base's first allocation without it.
    pub detect_ms: Vec<f64>,
    pub realloc_ms: Vec<f64>,
    /// UAV tokens that came back during the run, and base tokens lost.
    pub rejoined: u32,
    pub base_lost: u32,
    /// Malformed samples the base and the UAVs dropped (the world's are
    /// in `malformed`).
    pub malformed_base: u64,
    pub malformed_uavs: u64,
    /// Largest peak resident memory of a UAV agent process, in kB (0 if unknown).
    pub peak_rss_kb_agent: u64,
    /// Messages the processes' Zenoh access control refused, summed over
    /// the processes that exited (one killed with -9 writes no count).
    pub denied: u64,
    /// Wall-clock seconds of the run, start-up included.
    pub wall_s: f64,
    /// The network it ran on: "loopback", "netns loss 5% rate 1mbit".
    pub net: String,
    /// Moves the UAVs decided without their tick's orders (a base gone or
    /// silent past `GOAL_WAIT`), and with a radio, telemetry the base gave
    /// up waiting for: waits that ran out. While both are 0 and no process
    /// was lost, a lockstep run is the simulator's run.
    pub moves_without_orders: u64,
    pub telemetry_given_up: u64,
    /// Per world restart: ms from starting the new world process to its
    /// first frame (log read, replayed, peers back).
    pub world_restart_ms: Vec<f64>,
    /// The emulated radio's counts per link (docs/radio.md), when there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radio: Option<messages::radio::RadioReport>,
    /// "mtls+acl" (every link mutual TLS, Zenoh access control in every
    /// process) or "none" (`--insecure`).
    pub security: String,
    /// Seconds from the first process started to the world's start (every
    /// process up and linked to those it talks to: the handshakes included).
    pub startup_s: f64,
}

/// Why a fleet did not give a result.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// Bad flags, missing binaries, a fleet that did not come up: exit 2.
    #[error("{0:#}")]
    Start(anyhow::Error),
    /// ctrl-c or SIGTERM.
    #[error("interrupted")]
    Interrupted,
    /// The run went on past `--timeout-s`, or the world died.
    #[error("{0}")]
    Run(String),
}

/// The whole command: run, print, exit code (0 success, 1 failed mission,
/// 2 usage or start-up error, 130 interrupted).
pub fn fleet_cmd(a: &FleetArgs) -> Result<ExitCode> {
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&interrupted))
            .context("installing the ctrl-c handler")?;
    }
    match run(a, &interrupted) {
        Ok(rep) => {
            print_report(a, &rep)?;
            Ok(ExitCode::from(u8::from(!rep.result.outcome.success)))
        }
        Err(FleetError::Start(e)) => {
            eprintln!("launch: {e:#}");
            Ok(ExitCode::from(2))
        }
        Err(FleetError::Interrupted) => {
            eprintln!("launch: interrupted; every process stopped");
            Ok(ExitCode::from(130))
        }
        Err(FleetError::Run(e)) => {
            eprintln!("launch: {e}");
            Ok(ExitCode::from(1))
        }
    }
}

fn print_report(a: &FleetArgs, rep: &FleetReport) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let o = &rep.result.outcome;
    if a.json {
        writeln!(out, "{}", serde_json::to_string(rep)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "{} with {} UAVs ({}, seed {}): {} after {} ticks ({} s); fuel {} left, {} drops, {} put out, {} burnt out, at most {} burning, {} engine failures; {} UAV(s) lost, {} refused moves",
        rep.scenario,
        rep.uavs,
        rep.mode,
        rep.seed,
        if o.success { "success" } else { "failure" },
        o.ticks,
        o.time_s,
        o.fuel,
        o.drops,
        o.extinguished,
        o.burnt_out,
        o.max_burning,
        o.engine_failures,
        rep.result.uavs_lost,
        o.faults
    )?;
    if let Some(r) = &rep.radio {
        writeln!(out, "{}", crate::cli::radio_summary(r))?;
    }
    if rep.denied > 0 {
        writeln!(
            out,
            "access control: {} messages denied (each process's log names the subjects)",
            rep.denied
        )?;
    }
    if a.bench {
        writeln!(
            out,
            "bench: {:.0} ticks/s, tick latency p50 {} us p99 {} us, peak memory per agent {:.1} MB, kill to lost {:?} ms, kill to re-allocation {:?} ms, wall {:.1} s",
            rep.result.ticks_per_s,
            rep.result.tick_latency_p50_us,
            rep.result.tick_latency_p99_us,
            rep.peak_rss_kb_agent as f64 / 1024.0,
            rep.detect_ms,
            rep.realloc_ms,
            rep.wall_s
        )?;
    }
    Ok(())
}

/// A fresh run id: process id and clock, so two fleets never share keys.
fn fresh_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("f{}-{nanos:x}", std::process::id())
}

/// The children's command lines (without Zenoh flags), built from the
/// process crates' own flag structs.
struct Plan {
    world: Vec<String>,
    base: Vec<String>,
    uav: Vec<Vec<String>>,
}

/// The files the children read: the controllers and, with a radio, its
/// settings with the seed written in.
struct Shared<'a> {
    controllers: &'a Path,
    radio: Option<&'a Path>,
    state_dir: Option<&'a Path>,
}

fn plan(a: &FleetArgs, run: &str, scenario_arg: &str, files: &Shared, every: u32) -> Plan {
    // What every process is told alike.
    let process = messages::node::process::ProcessArgs {
        run: run.to_string(),
        scenario: scenario_arg.to_string(),
        uavs: a.mission.uavs,
        radio: files.radio.map(Path::to_path_buf),
        watch_stdin: true,
    };
    let world = fire_world::cli::RunArgs {
        process: process.clone(),
        seed: a.mission.seed,
        mode: a.mode_name().to_string(),
        controller: a.mission.controller.name().to_string(),
        p_fail: a.mission.p_fail,
        stop_ticks: a.mission.stop_ticks,
        max_ticks: a.mission.max_ticks,
        tick_ms: a.tick_ms,
        trace: a.trace.clone(),
        start_timeout_ms: a.start_timeout_s * 1000,
        progress_every: every,
        state_dir: files.state_dir.map(Path::to_path_buf),
    };
    let base = base_station::cli::RunArgs {
        process: process.clone(),
        mode: a.mode_name().to_string(),
    };
    let with_run = |args: Vec<String>| std::iter::once("run".to_string()).chain(args).collect();
    let uav = messages::UavId::fleet(a.mission.uavs)
        .map(|messages::UavId(id)| {
            with_run(
                uav_agent::cli::RunArgs {
                    process: process.clone(),
                    id,
                    controller: a.mission.controller.name().to_string(),
                    controllers: Some(files.controllers.to_path_buf()),
                }
                .to_args(),
            )
        })
        .collect();
    Plan {
        world: with_run(world.to_args()),
        base: with_run(base.to_args()),
        uav,
    }
}

/// The checked mission (as `launch sim` would run it), the scenario as the
/// children are to be given it, and the faults in tick order.
fn check_args(a: &FleetArgs) -> Result<(Mission, String, Vec<Fault>)> {
    if a.mission.uavs == 0 {
        bail!("--uavs 0: a fleet needs at least one UAV process");
    }
    if a.tick_ms == Some(0) {
        bail!("--tick-ms must be at least 1");
    }
    if !a.netns {
        if a.netns_loss.is_some() {
            bail!("--netns-loss needs --netns");
        }
        if a.netns_rate.is_some() {
            bail!("--netns-rate needs --netns");
        }
    } else {
        if a.view.is_some() {
            bail!("--view cannot be used with --netns: the fleet is not on this host's loopback");
        }
        if let Some(e) = a.connect.first() {
            bail!(
                "--connect {e} cannot be used with --netns: the processes run in their own \
                 network namespaces, from where no other endpoint is reachable"
            );
        }
        if a.netns_rate.as_deref().is_some_and(|r| r.trim().is_empty()) {
            bail!("--netns-rate is empty: give a tc rate such as 1mbit");
        }
    }
    if !a.insecure {
        if let Some(e) = a.connect.iter().find(|e| !e.starts_with("tls/")) {
            bail!("--connect {e}: a secure fleet links over tls/ only (or run with --insecure)");
        }
    }
    let mission = a.mission.mission()?;
    let name = &a.mission.scenario;
    // Children may run in another folder: a scenario file goes by its full path.
    let scenario_arg = if Scenario::builtin(name).is_some() {
        name.clone()
    } else {
        std::fs::canonicalize(name)
            .with_context(|| format!("resolving {name}"))?
            .display()
            .to_string()
    };
    let faults = faults::from_args(a)?;
    Ok((mission, scenario_arg, faults))
}

/// The network of a run: loopback, or (`--netns`) a fresh [`crate::netns::Topology`].
fn make_net(a: &FleetArgs) -> Result<Net> {
    if !a.netns {
        return Ok(Net::Loopback);
    }
    if let Some(why) = crate::netns::unavailable() {
        bail!("--netns cannot be used here: {why}");
    }
    let spec = crate::netns::Spec {
        drones: a.mission.uavs,
        loss_percent: a.netns_loss.unwrap_or(DEFAULT_NETNS_LOSS),
        rate: a.netns_rate.clone(),
    };
    let topology =
        crate::netns::Topology::create(&spec).context("making the network namespaces")?;
    Ok(Net::Netns { topology, spec })
}

/// Runs one fleet to its end. Every child is stopped and reaped on every
/// path out (the supervisor's `Drop`), and then the namespaces of
/// `--netns`, if any, are deleted.
pub fn run(a: &FleetArgs, interrupted: &Arc<AtomicBool>) -> Result<FleetReport, FleetError> {
    let started = Instant::now();
    let (mission, scenario_arg, faults) = check_args(a).map_err(FleetError::Start)?;
    let scenario = &mission.scenario;
    let dir = bin_dir().map_err(FleetError::Start)?;
    let run_id = a.run_id.clone().unwrap_or_else(fresh_run_id);
    messages::net::keys::check_run_id(&run_id).map_err(|e| FleetError::Start(e.into()))?;
    // Every credential checked (or made) before anything starts.
    let keys =
        crate::keys::RunKeys::prepare(a.insecure, a.keys.as_deref(), &run_id, a.mission.uavs)
            .map_err(FleetError::Start)?;
    if let Some(d) = keys.dir() {
        tracing::info!(keys = %d.display(), "the fleet's links are mutual TLS with access control");
    }
    let mut a = a.clone();
    if let Some(t) = &a.trace {
        // The world writes it, from its own folder.
        let abs = if t.is_absolute() {
            t.clone()
        } else {
            std::env::current_dir()
                .map_err(|e| FleetError::Start(e.into()))?
                .join(t)
        };
        a.trace = Some(abs);
    }
    // The controllers are synthesized once, here, and loaded by every agent:
    // 50 agents synthesizing the same tables on 2 cores would take minutes.
    // They come from the controller cache when it holds them; each agent
    // then reads only the goals it gets from that file.
    let ctrl_file = TempFile(std::env::temp_dir().join(format!("{run_id}.controllers")));
    let (_, ctrl_path) = match crate::synthesis::fleet_controllers(
        &scenario.map,
        a.mission.controller.kind(),
        &a.mission.cache,
        Arc::clone(interrupted),
        &ctrl_file.0,
    ) {
        Err(uav_agent::Error::Cancelled) => return Err(FleetError::Interrupted),
        r => {
            r.map_err(|e| FleetError::Start(anyhow::anyhow!("synthesizing the controllers: {e}")))?
        }
    };
    // A progress line per tick when a fault waits for its tick; else one in
    // ten is plenty for the eye and keeps launch off the CPU the fleet uses.
    let every = if faults.is_empty() { 10 } else { 1 };
    // One settings file for every process, the seed resolved: the base and
    // the drones do not know the run's seed, and must take its draws.
    let radio = mission.radio.as_ref().map(|r| r.resolved(mission.seed));
    let radio_file = match &radio {
        Some(r) => {
            let f = TempFile(std::env::temp_dir().join(format!("{run_id}.radio.toml")));
            std::fs::write(&f.0, r.to_toml()).map_err(|e| {
                FleetError::Start(anyhow::anyhow!("writing {}: {e}", f.0.display()))
            })?;
            Some(f)
        }
        None => None,
    };
    let state = faults::StateDir::make(&a, &run_id).map_err(FleetError::Start)?;
    let files = Shared {
        controllers: &ctrl_path,
        radio: radio_file.as_ref().map(|f| f.0.as_path()),
        state_dir: state.as_ref().map(faults::StateDir::path),
    };
    let plan = plan(&a, &run_id, &scenario_arg, &files, every);
    let view_bound = a
        .view
        .as_deref()
        .map(crate::view::server::bind)
        .transpose()
        .map_err(FleetError::Start)?;
    let net = make_net(&a).map_err(FleetError::Start)?;
    let mut sup = Supervisor::new(
        &dir,
        a.mission.uavs,
        a.log_dir.clone(),
        a.connect.clone(),
        net,
    )
    .map_err(FleetError::Start)?;
    sup.secure_with(keys.child_flags(), keys.dir().is_some());
    let spawned = Instant::now();
    let mut startup_s = 0.0;
    sup.spawn(Role::World, &plan.world)
        .map_err(FleetError::Start)?;
    sup.spawn(Role::Base, &plan.base)
        .map_err(FleetError::Start)?;
    for (i, args) in plan.uav.iter().enumerate() {
        sup.spawn(Role::Uav(i as u8), args)
            .map_err(FleetError::Start)?;
    }
    let view = match view_bound {
        Some(b) => Some(
            crate::view::live::start(
                b,
                view_config(&mission, &run_id, &sup, radio.clone(), &keys),
            )
            .map_err(FleetError::Start)?,
        ),
        None => None,
    };
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        progress_bar()
    };
    let mut injector = faults::Injector::new(faults);
    let mut world_restart_ms = Vec::new();
    let mut world_started_at: Option<Instant> = None;
    let log_file = state
        .as_ref()
        .map(|s| s.path().join(fire_world::log::LOG_FILE));
    let mut injected = Vec::new();
    let mut killed_at: Vec<Option<Instant>> = vec![None; usize::from(a.mission.uavs)];
    let mut detect_ms = Vec::new();
    let mut realloc_ms = Vec::new();
    let mut up = false;
    let mut result: Option<FleetResult> = None;
    // From the spawn, not from launch's own start: synthesizing a large
    // map's controllers first may take minutes, and is no fleet start-up.
    let start_deadline = spawned + Duration::from_secs(a.start_timeout_s);
    let run_deadline = spawned + Duration::from_secs(a.timeout_s);
    let mut last_tick = 0u32;
    let (mut rejoined, mut base_lost) = (0u32, 0u32);
    while result.is_none() {
        if interrupted.load(Ordering::Relaxed) {
            bar.finish_and_clear();
            sup.stop_all();
            return Err(FleetError::Interrupted);
        }
        let now = Instant::now();
        if !up && now > start_deadline {
            bar.finish_and_clear();
            return Err(FleetError::Start(anyhow::anyhow!(
                "the fleet did not come up within {} s",
                a.start_timeout_s
            )));
        }
        if now > run_deadline {
            bar.finish_and_clear();
            return Err(FleetError::Run(format!(
                "the run did not end within {} s (at tick {last_tick})",
                a.timeout_s
            )));
        }
        for d in injector.due(None, now) {
            inject(
                &mut sup,
                d,
                &plan,
                last_tick,
                &mut killed_at,
                &mut injected,
                log_file.as_deref(),
                &mut world_started_at,
            )
            .map_err(|e| FleetError::Run(format!("{e:#}")))?;
        }
        let Some(out) = sup.next_output(Duration::from_millis(50)) else {
            continue;
        };
        match out {
            Output::Line(Role::World, line) => {
                let Ok(w) = serde_json::from_str::<WorldLine>(&line) else {
                    continue;
                };
                match w {
                    WorldLine::Started { .. } => {
                        up = true;
                        startup_s = spawned.elapsed().as_secs_f64();
                    }
                    WorldLine::Progress {
                        tick,
                        burning,
                        fuel,
                        uavs_alive,
                    } => {
                        last_tick = tick;
                        if let Some(t) = world_started_at.take() {
                            world_restart_ms.push(ms(t.elapsed()));
                        }
                        bar.set_message(format!(
                            "tick {tick}, {burning} burning, fuel {fuel}, UAVs alive {uavs_alive}/{}, security {}",
                            a.mission.uavs,
                            keys.name()
                        ));
                        for d in injector.due(Some(tick), Instant::now()) {
                            inject(
                                &mut sup,
                                d,
                                &plan,
                                tick,
                                &mut killed_at,
                                &mut injected,
                                log_file.as_deref(),
                                &mut world_started_at,
                            )
                            .map_err(|e| FleetError::Run(format!("{e:#}")))?;
                            if let (Some(v), Some(what)) = (&view, injected.last()) {
                                v.event(tick, what.clone(), true);
                            }
                        }
                    }
                    WorldLine::Lost { uav, tick } => {
                        if let Some(v) = &view {
                            v.event(tick, format!("UAV {uav} lost"), true);
                        }
                        if let Some(t) = killed_at.get(usize::from(uav)).copied().flatten() {
                            detect_ms.push(ms(t.elapsed()));
                        }
                    }
                    WorldLine::Result(r) => {
                        if let Some(v) = &view {
                            let end = if r.outcome.success {
                                "success"
                            } else {
                                "failure"
                            };
                            v.event(r.outcome.ticks, format!("mission ended: {end}"), false);
                        }
                        result = Some(*r);
                    }
                    WorldLine::Error { message } => {
                        bar.finish_and_clear();
                        return Err(FleetError::Start(anyhow::anyhow!("fire-world: {message}")));
                    }
                    WorldLine::Rejoined { uav, tick } => {
                        if let Some(v) = &view {
                            v.event(tick, format!("UAV {uav} rejoined"), false);
                        }
                        rejoined += 1;
                    }
                    WorldLine::Resumed { .. } => {}
                    WorldLine::Base { present, tick } => {
                        if let Some(v) = &view {
                            let what = if present { "base present" } else { "base lost" };
                            v.event(tick, what, !present);
                        }
                        base_lost += u32::from(!present);
                    }
                }
            }
            Output::Line(Role::Base, line) => {
                let Ok(b) = serde_json::from_str::<base_station::node::BaseLine>(&line) else {
                    continue;
                };
                if let (Some(v), base_station::node::BaseLine::Reallocated { offline, tick }) =
                    (&view, &b)
                {
                    v.event(
                        *tick,
                        format!("base re-allocated without {offline:?}"),
                        false,
                    );
                }
                if let base_station::node::BaseLine::Reallocated { offline, .. } = b {
                    for id in offline {
                        if let Some(t) = killed_at.get_mut(usize::from(id)).and_then(Option::take) {
                            realloc_ms.push(ms(t.elapsed()));
                        }
                    }
                }
            }
            Output::Line(Role::Uav(_), _) => {}
            Output::Exited(Role::World, status) => {
                if result.is_none() {
                    bar.finish_and_clear();
                    let msg = format!("fire-world exited ({status}) before the end of the run");
                    return Err(if up {
                        FleetError::Run(msg)
                    } else {
                        FleetError::Start(anyhow::anyhow!(msg))
                    });
                }
            }
            Output::Exited(role, status) => {
                if !up {
                    bar.finish_and_clear();
                    return Err(FleetError::Start(anyhow::anyhow!(
                        "{} exited ({status}) while the fleet was starting",
                        role.name()
                    )));
                }
            }
        }
    }
    // The world re-sends its last frame until the others have seen it and
    // gone (at most its 2 s linger): let them, so each stops on the run's
    // end and says so, then stop whatever is left.
    let linger = Instant::now() + Duration::from_secs(4);
    while Instant::now() < linger {
        if interrupted.load(Ordering::Relaxed) {
            break;
        }
        if let Some(Output::Exited(Role::World, _)) = sup.next_output(Duration::from_millis(50)) {
            break;
        }
    }
    bar.finish_and_clear();
    drop(view);
    let result = result.expect("the loop ends with a result");
    for t in injector.pending_thaws() {
        sup.thaw(t.role());
    }
    let peak = sup.stop_all();
    let (malformed_base, malformed_uavs) = sup.malformed();
    let radio = radio.map(|r| sup.radio(a.mission.uavs, r.stale_after()));
    if let (Some(r), Some(path)) = (&radio, &a.trace) {
        // The trace ends with the links' counts, as `launch sim`'s does.
        let mut line = String::new();
        fire_world::trace::radio_line(r, &mut line);
        let appended = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()));
        if let Err(e) = appended {
            return Err(FleetError::Run(format!(
                "appending the radio counts to {}: {e}",
                path.display()
            )));
        }
    }
    Ok(FleetReport {
        result,
        scenario: scenario.name.clone(),
        uavs: a.mission.uavs,
        mode: a.mode_name().to_string(),
        seed: a.mission.seed,
        injected,
        detect_ms,
        realloc_ms,
        rejoined,
        base_lost,
        malformed_base,
        malformed_uavs,
        peak_rss_kb_agent: peak,
        denied: sup.denied(),
        wall_s: started.elapsed().as_secs_f64(),
        net: sup.net().describe(),
        moves_without_orders: sup.waits_expired().0,
        telemetry_given_up: sup.waits_expired().1,
        world_restart_ms,
        radio,
        security: keys.name().to_string(),
        startup_s,
    })
}

/// The live view's knowledge of the run: it connects to the world's and
/// the base's endpoints (the frames and the goals are theirs).
fn view_config(
    mission: &Mission,
    run_id: &str,
    sup: &Supervisor,
    radio: Option<messages::radio::Radio>,
    keys: &crate::keys::RunKeys,
) -> crate::view::live::LiveConfig {
    let p = sup.ports();
    let scheme = if keys.dir().is_some() { "tls" } else { "tcp" };
    crate::view::live::LiveConfig {
        run: run_id.to_string(),
        map: mission.scenario.map.clone(),
        scenario: mission.scenario.name.clone(),
        uavs: mission.uavs,
        mode: mission.mode,
        seed: mission.seed,
        radio,
        zenoh: messages::net::config::ZenohArgs {
            connect: [p.world, p.base]
                .iter()
                .map(|port| format!("{scheme}/127.0.0.1:{port}"))
                .collect(),
            keys: keys.dir().map(Path::to_path_buf),
            insecure: keys.dir().is_none(),
            ..messages::net::config::ZenohArgs::default()
        },
    }
}

/// A file removed when the run is over, however it ends.
struct TempFile(PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn ms(d: Duration) -> f64 {
    (d.as_secs_f64() * 1e4).round() / 10.0
}

// The loop's own tallies, passed one by one: a struct for one caller
// would only rename them.
#[allow(clippy::too_many_arguments)]
fn inject(
    sup: &mut Supervisor,
    due: faults::Due,
    plan: &Plan,
    tick: u32,
    killed_at: &mut [Option<Instant>],
    injected: &mut Vec<String>,
    log_file: Option<&Path>,
    world_started_at: &mut Option<Instant>,
) -> Result<()> {
    let f = match due {
        faults::Due::Thaw(t) => {
            tracing::info!(who = t.name(), "thawed");
            sup.thaw(t.role());
            return Ok(());
        }
        faults::Due::Fault(f) => f,
    };
    let role = f.target.role();
    let args = match f.target {
        Target::World => &plan.world,
        Target::Base => &plan.base,
        Target::Uav(i) => &plan.uav[usize::from(i)],
    };
    tracing::info!(fault = f.describe(), tick, "fault injected");
    match f.action {
        faults::Action::Kill { torn } => {
            // Timed from just before the signal: kill and reap take a moment.
            if let Target::Uav(i) = f.target {
                killed_at[usize::from(i)] = Some(Instant::now());
            }
            sup.kill(role);
            if let (true, Some(path)) = (torn, log_file) {
                faults::tear_log(path)?;
            }
        }
        faults::Action::Restart => {
            sup.restart(role, args)?;
            if f.target == Target::World {
                *world_started_at = Some(Instant::now());
            }
        }
        faults::Action::Freeze { .. } => sup.freeze(role),
    }
    injected.push(format!("{} (at tick {tick})", f.describe()));
    Ok(())
}

fn progress_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .expect("the template is valid"),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    bar.set_message("starting the fleet");
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(extra: &[&str]) -> Result<FleetArgs, clap::Error> {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            a: FleetArgs,
        }
        let argv = std::iter::once("fleet").chain(extra.iter().copied());
        <Wrap as clap::Parser>::try_parse_from(argv).map(|w| w.a)
    }

    fn refusal(extra: &[&str]) -> String {
        let a = parse(extra).expect("the flags parse");
        format!("{:#}", check_args(&a).expect_err("refused"))
    }

    #[test]
    fn netns_flags_parse_and_check() {
        let a = parse(&["--netns", "--netns-loss", "10", "--netns-rate", "1mbit"]).unwrap();
        assert!(a.netns);
        assert_eq!(a.netns_loss, Some(10));
        assert_eq!(a.netns_rate.as_deref(), Some("1mbit"));
        assert!(check_args(&a).is_ok());
        let d = FleetArgs::default_fleet();
        assert!(!d.netns && d.netns_loss.is_none() && d.netns_rate.is_none());
    }

    #[test]
    fn a_loss_over_100_percent_is_refused_by_the_parser() {
        assert!(parse(&["--netns", "--netns-loss", "101"]).is_err());
        assert!(parse(&["--netns", "--netns-loss", "-1"]).is_err());
        assert!(parse(&["--netns", "--netns-loss", "100"]).is_ok());
    }

    #[test]
    fn netns_options_without_netns_are_refused() {
        assert!(refusal(&["--netns-loss", "5"]).contains("--netns-loss needs --netns"));
        assert!(refusal(&["--netns-rate", "1mbit"]).contains("--netns-rate needs --netns"));
    }

    #[test]
    fn extra_endpoints_are_refused_with_netns() {
        let e = refusal(&["--netns", "--connect", "tcp/127.0.0.1:7447"]);
        assert!(
            e.contains("--connect tcp/127.0.0.1:7447 cannot be used with --netns"),
            "{e}"
        );
        assert!(refusal(&["--netns", "--netns-rate", " "]).contains("empty"));
    }

    #[test]
    fn without_netns_the_network_is_loopback() {
        let net = make_net(&FleetArgs::default_fleet()).unwrap();
        assert!(matches!(net, Net::Loopback));
        assert_eq!(net.describe(), "loopback");
    }

    #[test]
    fn netns_makes_one_namespace_per_uav_and_a_hub_and_says_so() {
        let mut a = parse(&["--netns", "--uavs", "2", "--netns-rate", "1mbit"]).unwrap();
        if let Some(why) = crate::netns::unavailable() {
            let e = format!("{:#}", make_net(&a).expect_err("refused"));
            assert!(e.contains(&why), "{e}");
            eprintln!("skipped: {why}");
            return;
        }
        let net = make_net(&a).unwrap();
        assert_eq!(net.describe(), "netns loss 5% rate 1mbit");
        let hub = net.namespace(Role::World).unwrap().to_string();
        assert_eq!(net.namespace(Role::Base), Some(hub.as_str()));
        let d1 = net.namespace(Role::Uav(1)).unwrap().to_string();
        assert_ne!(hub, d1);
        assert!(crate::netns::exists(&hub) && crate::netns::exists(&d1));
        drop(net);
        assert!(!crate::netns::exists(&hub) && !crate::netns::exists(&d1));
        // A rate tc does not understand is its error, reported as such.
        a.netns_rate = Some("fast".into());
        let e = format!("{:#}", make_net(&a).expect_err("refused"));
        assert!(e.contains("making the network namespaces"), "{e}");
    }
}
