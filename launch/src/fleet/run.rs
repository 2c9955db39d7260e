//! One fleet run: start the processes (`start`), follow the world's and
//! the base's lines while injecting the faults as their ticks come
//! (`Fleet::watch`), then let the processes stop and gather the report
//! (`Fleet::finish`).

use crate::fleet::args::{FleetArgs, check_args, make_net};
use crate::fleet::faults::{self, Fault, Injector, Target};
use crate::fleet::lines::Line;
use crate::fleet::plan::{self, Plan, Shared, TempFile};
use crate::fleet::report::{FaultLog, FleetError, FleetReport, ms};
use crate::fleet::role::Role;
use crate::fleet::supervisor::{Output, Supervisor};
use crate::fleet::world_log::{self, StateDir};
use crate::keys::RunKeys;
use crate::sim::Mission;
use crate::view::{LiveConfig, LiveView};
use base_station::node::BaseLine;
use fire_world::node::{FleetResult, WorldLine};
use messages::radio::Radio;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How long the loop waits for a line before it looks at the clock again.
const POLL: Duration = Duration::from_millis(50);

/// Runs one fleet to its end. Every child is stopped and reaped on every
/// path out (the supervisor's `Drop`), and then the namespaces of
/// `--netns`, if any, are deleted.
pub fn run(a: &FleetArgs, interrupted: &Arc<AtomicBool>) -> Result<FleetReport, FleetError> {
    let started = Instant::now();
    let (mut fleet, faults) = start(a, interrupted)?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        progress_bar()
    };
    let watched = fleet.watch(Injector::new(faults), interrupted, &bar);
    bar.finish_and_clear();
    let (tally, injector) = watched?;
    fleet.finish(tally, &injector, interrupted, started)
}

/// A host of a plan without the world (`launch host`): starts its share
/// and waits for its processes to end (each stops when the world's run
/// ends or the world is gone for good), then stops its router. The number
/// of processes that exited with an error.
pub fn run_share(a: &FleetArgs, interrupted: &Arc<AtomicBool>) -> Result<usize, FleetError> {
    let (mut fleet, _) = start(a, interrupted)?;
    let mut failed = 0;
    while fleet.sup.running_clients() > 0 {
        if interrupted.load(Ordering::Relaxed) {
            fleet.sup.stop_all();
            return Err(FleetError::Interrupted);
        }
        if let Some(Output::Exited(role, status)) = fleet.sup.next_output(POLL) {
            if !status.success() {
                tracing::warn!(who = role.name(), %status, "exited");
                failed += 1;
            }
        }
    }
    fleet.sup.stop_all();
    Ok(failed)
}

/// A started fleet: what lives as long as the run. The fields drop in
/// this order: the view, the processes (stopped and reaped), then the
/// files they read and the keys.
struct Fleet {
    view: Option<LiveView>,
    sup: Supervisor,
    /// The flags, the trace's path made absolute.
    a: FleetArgs,
    scenario: String,
    radio: Option<Radio>,
    plan: Plan,
    /// The world's durable log, for torn kills.
    log_file: Option<PathBuf>,
    spawned: Instant,
    _state: Option<StateDir>,
    _radio_file: Option<TempFile>,
    _controllers: TempFile,
    keys: RunKeys,
}

/// The loop's tallies.
#[derive(Debug, Default)]
struct Tally {
    /// The world said every peer is up.
    up: bool,
    startup_s: f64,
    last_tick: u32,
    result: Option<FleetResult>,
    faults: FaultLog,
    kills: KillClocks,
    /// When the newest world process was started, until its first frame.
    world_started_at: Option<Instant>,
    world_restart_ms: Vec<f64>,
    /// Per base replica killed and not yet handed over from: when.
    base_kills: Vec<(u8, Instant)>,
    /// Who the drones act on now, as their failover lines say.
    allocating: Option<uav_agent::node::Allocating>,
}

/// Per UAV: when it was killed, until the world says it is lost, and until
/// the base re-allocates without it. Two clocks, because either may notice
/// first (each watches the UAV's liveliness token on its own).
#[derive(Debug, Default)]
struct KillClocks {
    unseen: Vec<Option<Instant>>,
    unallocated: Vec<Option<Instant>>,
}

impl KillClocks {
    fn new(uavs: u16) -> KillClocks {
        let none = vec![None; usize::from(uavs)];
        KillClocks {
            unseen: none.clone(),
            unallocated: none,
        }
    }

    fn killed(&mut self, uav: u16, at: Instant) {
        if let (Some(a), Some(b)) = (
            self.unseen.get_mut(usize::from(uav)),
            self.unallocated.get_mut(usize::from(uav)),
        ) {
            (*a, *b) = (Some(at), Some(at));
        }
    }

    /// The time from its kill to the world's "lost", once per kill.
    fn lost(&mut self, uav: u16, now: Instant) -> Option<Duration> {
        since(&mut self.unseen, uav, now)
    }

    /// The time from its kill to the base's first allocation without it,
    /// once per kill.
    fn reallocated(&mut self, uav: u16, now: Instant) -> Option<Duration> {
        since(&mut self.unallocated, uav, now)
    }
}

/// The time since `uav`'s clock in `clocks` started, which it stops.
fn since(clocks: &mut [Option<Instant>], uav: u16, now: Instant) -> Option<Duration> {
    let at = clocks.get_mut(usize::from(uav))?.take()?;
    Some(now.duration_since(at))
}

/// Checks the flags, makes what the processes share (keys, controllers,
/// radio settings, the world's state folder), and starts them all.
fn start(a: &FleetArgs, interrupted: &Arc<AtomicBool>) -> Result<(Fleet, Vec<Fault>), FleetError> {
    let (mission, scenario_arg, faults) = check_args(a).map_err(FleetError::Start)?;
    let dir = plan::bin_dir().map_err(FleetError::Start)?;
    let run_id = a.run_id.clone().unwrap_or_else(plan::fresh_run_id);
    fleet_runtime::net::keys::check_run_id(&run_id).map_err(|e| FleetError::Start(e.into()))?;
    // Every credential checked (or made) before anything starts.
    let size = (a.mission.uavs, a.mission.bases, a.hosts());
    let keys = match (&a.share, a.keys.as_deref()) {
        // A host of a plan holds the certificates of its own processes.
        (Some(s), Some(dir)) => RunKeys::given_for(dir, s.roles.iter().map(|r| r.identity())),
        _ => RunKeys::prepare(a.insecure, a.keys.as_deref(), &run_id, size),
    }
    .map_err(FleetError::Start)?;
    if let Some(d) = keys.dir() {
        tracing::info!(keys = %d.display(), "the fleet's links are mutual TLS with access control");
    }
    let a = with_absolute_trace(a)?;
    let (controllers, ctrl_path) = synthesize(&a, &mission, &run_id, interrupted)?;
    // A progress line per tick when a fault waits for its tick; else one in
    // ten is plenty for the eye and keeps launch off the CPU the fleet uses.
    let every = if faults.is_empty() { 10 } else { 1 };
    // One settings file for every process, the seed resolved: the base and
    // the drones do not know the run's seed, and must take its draws.
    let radio = mission.radio.as_ref().map(|r| r.resolved(mission.seed));
    let radio_file = write_radio_file(radio.as_ref(), &run_id)?;
    let state = StateDir::make(a.state_dir.as_deref(), a.no_world_log, &run_id)
        .map_err(FleetError::Start)?;
    let files = Shared {
        controllers: &ctrl_path,
        radio: radio_file.as_ref().map(|f| f.0.as_path()),
        state_dir: state.as_ref().map(StateDir::path),
    };
    let plan = plan::plan(&a, &run_id, &scenario_arg, &files, every);
    let view_bound = a
        .view
        .as_deref()
        .map(crate::view::bind)
        .transpose()
        .map_err(FleetError::Start)?;
    let mut sup = make_supervisor(&dir, &a, &keys)?;
    let recorder = open_recorder(&a, &mission).map_err(FleetError::Start)?;
    let mut view = if view_bound.is_some() || recorder.is_some() {
        let browsers = view_bound.as_ref().map(crate::view::Bound::browsers);
        let cfg = view_config(&mission, &run_id, &sup, radio.clone(), &keys, a.tick_ms);
        let sink = recorder.map(|r| Box::new(r) as crate::view::Sink);
        let v = crate::view::start_live(view_bound, cfg, sink).map_err(FleetError::Start)?;
        if let (true, Some(b)) = (a.view_wait, browsers) {
            wait_for_browser(b, interrupted)?;
        }
        Some(v)
    } else {
        None
    };
    let spawned = Instant::now();
    // The whole fleet, or this host's share of a plan.
    let roles: Vec<Role> = match &a.share {
        Some(s) => s.roles.clone(),
        None => a.size().roles().collect(),
    };
    for role in roles {
        sup.spawn(role, plan.of(role)).map_err(FleetError::Start)?;
    }
    if let Some(v) = &mut view {
        v.watch();
    }
    let log_file = state
        .as_ref()
        .map(|s| s.path().join(fire_world::log::LOG_FILE));
    let fleet = Fleet {
        view,
        sup,
        scenario: mission.scenario.name.clone(),
        radio,
        plan,
        log_file,
        spawned,
        _state: state,
        _radio_file: radio_file,
        _controllers: controllers,
        keys,
        a,
    };
    Ok((fleet, faults))
}

/// The flags with `--trace` made absolute: the world writes the trace from
/// its own folder.
fn with_absolute_trace(a: &FleetArgs) -> Result<FleetArgs, FleetError> {
    let mut a = a.clone();
    if let Some(t) = &a.trace {
        let abs = if t.is_absolute() {
            t.clone()
        } else {
            std::env::current_dir()
                .map_err(|e| FleetError::Start(e.into()))?
                .join(t)
        };
        // Refused here, in one line, rather than by the world once every
        // process is starting (each then says it was stopped).
        if let Some(dir) = fleet_runtime::process::missing_folder(&abs) {
            return Err(FleetError::Start(anyhow::anyhow!(
                "trace file {}: no folder {}",
                abs.display(),
                dir.display()
            )));
        }
        a.trace = Some(abs);
    }
    Ok(a)
}

/// Writes the resolved radio settings, if any, to the run's settings file.
fn write_radio_file(radio: Option<&Radio>, run_id: &str) -> Result<Option<TempFile>, FleetError> {
    match radio {
        Some(r) => {
            let f = TempFile(std::env::temp_dir().join(format!("{run_id}.radio.toml")));
            std::fs::write(&f.0, r.to_toml()).map_err(|e| {
                FleetError::Start(anyhow::anyhow!("writing {}: {e}", f.0.display()))
            })?;
            Ok(Some(f))
        }
        None => Ok(None),
    }
}

/// The supervisor of the run's processes, with the run's credentials.
fn make_supervisor(dir: &Path, a: &FleetArgs, keys: &RunKeys) -> Result<Supervisor, FleetError> {
    let net = make_net(a).map_err(FleetError::Start)?;
    let mut sup = Supervisor::new(dir, a.size(), a.log_dir.clone(), a.connect.clone(), net)
        .map_err(FleetError::Start)?;
    if let Some(s) = &a.share {
        sup.place(s.placement.clone(), s.router_ports.clone());
    }
    sup.secure_with(keys.child_flags(), keys.dir().is_some());
    Ok(sup)
}

/// The controllers are synthesized once, here, and loaded by every agent:
/// 50 agents synthesizing the same tables on 2 cores would take minutes.
/// They come from the controller cache when it holds them; each agent then
/// reads only the goals it gets from that file.
fn synthesize(
    a: &FleetArgs,
    mission: &Mission,
    run_id: &str,
    interrupted: &Arc<AtomicBool>,
) -> Result<(TempFile, PathBuf), FleetError> {
    let file = TempFile(std::env::temp_dir().join(format!("{run_id}.controllers")));
    match crate::synthesis::fleet_controllers(
        &mission.scenario.map,
        a.mission.controller,
        &a.mission.cache,
        Arc::clone(interrupted),
        &file.0,
    ) {
        Ok((_, path)) => Ok((file, path)),
        Err(uav_agent::Error::Cancelled) => Err(FleetError::Interrupted),
        Err(e) => Err(FleetError::Start(anyhow::anyhow!(
            "synthesizing the controllers: {e}"
        ))),
    }
}

impl Fleet {
    /// Follows the run to the world's result, injecting the faults.
    fn watch(
        &mut self,
        mut injector: Injector,
        interrupted: &AtomicBool,
        bar: &indicatif::ProgressBar,
    ) -> Result<(Tally, Injector), FleetError> {
        let mut t = Tally {
            kills: KillClocks::new(self.a.mission.uavs),
            ..Tally::default()
        };
        // From the spawn, not from launch's own start: synthesizing a large
        // map's controllers first may take minutes, and is no fleet start-up.
        let start_deadline = self.spawned + Duration::from_secs(self.a.start_timeout_s);
        let run_deadline = self.spawned + Duration::from_secs(self.a.timeout_s);
        while t.result.is_none() {
            if interrupted.load(Ordering::Relaxed) {
                bar.finish_and_clear();
                self.sup.stop_all();
                return Err(FleetError::Interrupted);
            }
            let now = Instant::now();
            if !t.up && now > start_deadline {
                return Err(FleetError::Start(anyhow::anyhow!(
                    "the fleet did not come up within {} s",
                    self.a.start_timeout_s
                )));
            }
            if now > run_deadline {
                return Err(FleetError::Run(format!(
                    "the run did not end within {} s (at tick {})",
                    self.a.timeout_s, t.last_tick
                )));
            }
            for d in injector.due(None, now) {
                let tick = t.last_tick;
                self.inject(&mut t, d, tick)?;
            }
            match self.sup.next_output(POLL) {
                None => {}
                Some(Output::Line(Line::World(w))) => {
                    self.on_world(&mut t, &mut injector, bar, w)?;
                }
                Some(Output::Line(Line::Base(b))) => self.on_base(&mut t, b),
                Some(Output::Line(Line::Failover(f))) => self.on_failover(&mut t, f),
                Some(Output::Line(..)) => {}
                Some(Output::Exited(Role::World, status)) if t.result.is_none() => {
                    let msg = format!(
                        "fire-world exited ({status}) before the end of the run{}",
                        self.sup.exit_cause(Role::World)
                    );
                    return Err(if t.up {
                        FleetError::Run(msg)
                    } else {
                        FleetError::Start(anyhow::anyhow!(msg))
                    });
                }
                Some(Output::Exited(role, status)) if !t.up => {
                    return Err(FleetError::Start(anyhow::anyhow!(
                        "{} exited ({status}) while the fleet was starting{}",
                        role.name(),
                        self.sup.exit_cause(role)
                    )));
                }
                Some(Output::Exited(..)) => {}
            }
        }
        Ok((t, injector))
    }

    fn on_world(
        &mut self,
        t: &mut Tally,
        injector: &mut Injector,
        bar: &indicatif::ProgressBar,
        w: WorldLine,
    ) -> Result<(), FleetError> {
        match w {
            WorldLine::Started { .. } => {
                t.up = true;
                t.startup_s = self.spawned.elapsed().as_secs_f64();
            }
            WorldLine::Progress {
                tick,
                burning,
                fuel,
                uavs_alive,
            } => {
                t.last_tick = tick;
                if let Some(s) = t.world_started_at.take() {
                    t.world_restart_ms.push(ms(s.elapsed()));
                }
                let allocating = t
                    .allocating
                    .map_or_else(|| format!("{} base(s)", self.a.mission.bases), |a| a.name());
                bar.set_message(format!(
                    "tick {tick}, {burning} burning, fuel {fuel}, UAVs alive {uavs_alive}/{}, \
                     orders from {allocating}, security {}",
                    self.a.mission.uavs,
                    self.keys.name()
                ));
                for d in injector.due(Some(tick), Instant::now()) {
                    self.inject(t, d, tick)?;
                    if let (Some(v), Some(what)) = (&self.view, t.faults.injected.last()) {
                        v.event(tick, what.clone(), true);
                    }
                }
            }
            WorldLine::Lost { uav, tick } => {
                self.event(tick, format!("UAV {uav} lost"), true);
                if let Some(d) = t.kills.lost(uav, Instant::now()) {
                    t.faults.detect_ms.push(ms(d));
                }
            }
            WorldLine::Result(r) => {
                let end = if r.outcome.success {
                    "success"
                } else {
                    "failure"
                };
                self.event(r.outcome.ticks, format!("mission ended: {end}"), false);
                t.result = Some(*r);
            }
            WorldLine::Error { message } => {
                return Err(FleetError::Start(anyhow::anyhow!("fire-world: {message}")));
            }
            WorldLine::Rejoined { uav, tick } => {
                self.event(tick, format!("UAV {uav} rejoined"), false);
                t.faults.rejoined += 1;
            }
            WorldLine::Resumed { .. } => {}
            WorldLine::Base { present, tick } => {
                let what = if present { "base present" } else { "base lost" };
                self.event(tick, what.to_string(), !present);
                t.faults.base_lost += u32::from(!present);
            }
        }
        Ok(())
    }

    fn on_base(&self, t: &mut Tally, b: BaseLine) {
        let BaseLine::Reallocated { offline, tick } = b else {
            return;
        };
        self.event(
            tick,
            format!("base re-allocated without {offline:?}"),
            false,
        );
        for id in offline {
            if let Some(d) = t.kills.reallocated(id, Instant::now()) {
                t.faults.realloc_ms.push(ms(d));
            }
        }
    }

    /// A drone acts on another source's orders: the first such line of a
    /// hand-over times it from the kill of the replica handed over from.
    fn on_failover(&self, t: &mut Tally, f: uav_agent::node::FailoverLine) {
        if t.allocating == Some(f.to) {
            return;
        }
        t.allocating = Some(f.to);
        self.event(
            f.tick,
            format!("orders from {} (was {})", f.to.name(), f.from.name()),
            false,
        );
        if let uav_agent::node::Allocating::Base(k) = f.from {
            if let Some(i) = t.base_kills.iter().position(|&(b, _)| b == k) {
                let (_, at) = t.base_kills.remove(i);
                t.faults.failover_ms.push(ms(at.elapsed()));
            }
        }
    }

    /// Shows an event on the live view, if there is one.
    fn event(&self, tick: u32, what: String, fault: bool) {
        if let Some(v) = &self.view {
            v.event(tick, what, fault);
        }
    }

    /// Carries out a fault (or a thaw) that is due at world tick `tick`.
    fn inject(&mut self, t: &mut Tally, due: faults::Due, tick: u32) -> Result<(), FleetError> {
        let f = match due {
            faults::Due::Thaw(who) => {
                tracing::info!(who = who.name(), "thawed");
                self.sup.thaw(who);
                return Ok(());
            }
            faults::Due::Fault(f) => f,
        };
        let role = f.target;
        tracing::info!(fault = f.describe(), tick, "fault injected");
        match f.action {
            faults::Action::Kill { torn } => {
                // Timed from just before the signal: kill and reap take a moment.
                match f.target {
                    Target::Uav(i) => t.kills.killed(i, Instant::now()),
                    Target::Base(k) => {
                        t.base_kills.retain(|&(b, _)| b != k);
                        t.base_kills.push((k, Instant::now()));
                    }
                    Target::World | Target::Router(_) => {}
                }
                self.sup.kill(role);
                if let (true, Some(path)) = (torn, &self.log_file) {
                    world_log::tear_log(path).map_err(|e| FleetError::Run(format!("{e:#}")))?;
                }
            }
            faults::Action::Restart => {
                let args = self.plan.of(f.target);
                self.sup
                    .restart(role, args)
                    .map_err(|e| FleetError::Run(format!("{e:#}")))?;
                if f.target == Target::World {
                    t.world_started_at = Some(Instant::now());
                }
            }
            faults::Action::Freeze { .. } => self.sup.freeze(role),
        }
        t.faults
            .injected
            .push(format!("{} (at tick {tick})", f.describe()));
        Ok(())
    }

    /// Lets the processes stop on the run's end, stops what is left, and
    /// gathers the report.
    fn finish(
        mut self,
        t: Tally,
        injector: &Injector,
        interrupted: &AtomicBool,
        started: Instant,
    ) -> Result<FleetReport, FleetError> {
        // The world re-sends its last frame until the others have seen it and
        // gone (at most its 2 s linger): let them, so each stops on the run's
        // end and says so, then stop whatever is left.
        let linger = Instant::now() + Duration::from_secs(4);
        while Instant::now() < linger {
            if interrupted.load(Ordering::Relaxed) {
                break;
            }
            if let Some(Output::Exited(Role::World, _)) = self.sup.next_output(POLL) {
                break;
            }
        }
        let recorded = match self.view.take().and_then(LiveView::finish) {
            Some(Ok(w)) => Some(crate::fleet::report::Recorded {
                states: w.states,
                missed: w.missed,
                mcap: w.path,
            }),
            Some(Err(e)) => return Err(FleetError::Run(format!("{e:#}"))),
            None => None,
        };
        let mut result = t.result.expect("the loop ends with a result");
        for who in injector.pending_thaws() {
            self.sup.thaw(who);
        }
        let peak = self.sup.stop_all();
        let (malformed_base, malformed_uavs) = self.sup.malformed();
        // The world's core counts refused Moves; its shell, bytes that did
        // not decode: the report's `malformed` is both.
        result.moves.malformed += u32::try_from(self.sup.malformed_world()).unwrap_or(u32::MAX);
        let radio = self
            .radio
            .as_ref()
            .map(|r| self.sup.radio(self.a.mission.uavs, r.stale_after()));
        if let (Some(r), Some(path)) = (&radio, &self.a.trace) {
            append_radio_line(r, path)?;
        }
        let (moves_without_orders, telemetry_given_up) = self.sup.waits_expired();
        Ok(FleetReport {
            result,
            scenario: self.scenario.clone(),
            uavs: self.a.mission.uavs,
            bases: self.a.mission.bases,
            mode: self.a.mode_name().to_string(),
            seed: self.a.mission.seed,
            faults: t.faults,
            malformed_base,
            malformed_uavs,
            peak_rss_kb_agent: peak,
            denied: self.sup.denied(),
            wall_s: started.elapsed().as_secs_f64(),
            net: crate::fleet::net::describe_links(&self.sup.net().describe(), self.a.hosts()),
            moves_without_orders,
            telemetry_given_up,
            world_restart_ms: t.world_restart_ms,
            radio,
            security: self.keys.name().to_string(),
            startup_s: t.startup_s,
            allocation: self.sup.allocation(),
            traffic: self.sup.traffic(),
            recorded,
        })
    }
}

/// The recorder `--mcap` and `--foxglove` ask for: the file created, the
/// server listening, before any process starts.
fn open_recorder(
    a: &FleetArgs,
    mission: &Mission,
) -> anyhow::Result<Option<crate::recording::Recorder>> {
    if !a.record.any() {
        return Ok(None);
    }
    let map = crate::view::MapView::of_mission(mission, "fleet");
    let header = crate::sim::header(mission, a.mission.controller);
    crate::recording::Recorder::open(
        a.record.mcap.as_deref(),
        a.record.live_addr()?,
        &map,
        &header,
    )
    .map(Some)
}

/// The trace ends with the links' counts, as `launch sim`'s does.
fn append_radio_line(r: &messages::radio::RadioReport, path: &Path) -> Result<(), FleetError> {
    let mut line = String::new();
    fire_world::trace::radio_line(r, &mut line);
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()))
        .map_err(|e| {
            FleetError::Run(format!(
                "appending the radio counts to {}: {e}",
                path.display()
            ))
        })
}

/// Waits until a browser has opened the page's event stream (`--view-wait`).
fn wait_for_browser(
    browsers: tokio::sync::watch::Receiver<u32>,
    interrupted: &AtomicBool,
) -> Result<(), FleetError> {
    eprintln!("launch: waiting for a browser on the live view (--view-wait)");
    while *browsers.borrow() == 0 {
        if interrupted.load(Ordering::Relaxed) {
            return Err(FleetError::Interrupted);
        }
        std::thread::sleep(POLL);
    }
    Ok(())
}

/// The live view's knowledge of the run: it connects to the world's and
/// the base's endpoints (the frames and the goals are theirs), or to host
/// 0's router.
fn view_config(
    mission: &Mission,
    run_id: &str,
    sup: &Supervisor,
    radio: Option<Radio>,
    keys: &RunKeys,
    tick_ms: Option<u64>,
) -> LiveConfig {
    let p = sup.ports();
    let scheme = if keys.dir().is_some() { "tls" } else { "tcp" };
    LiveConfig {
        run: run_id.to_string(),
        map: mission.scenario.map.clone(),
        scenario: mission.scenario.name.clone(),
        uavs: mission.uavs,
        mode: mission.mode,
        seed: mission.seed,
        radio,
        zenoh: fleet_runtime::net::config::ZenohArgs {
            // Over hosts, a client of host 0's router, as the world is.
            connect: match p.routers.first() {
                Some(router) => vec![format!("{scheme}/127.0.0.1:{router}")],
                None => std::iter::once(&p.world)
                    .chain(&p.bases)
                    .map(|port| format!("{scheme}/127.0.0.1:{port}"))
                    .collect(),
            },
            client: !p.routers.is_empty(),
            keys: keys.dir().map(Path::to_path_buf),
            insecure: keys.dir().is_none(),
            ..fleet_runtime::net::config::ZenohArgs::default()
        },
        publish_every: crate::view::publish_every(tick_ms),
    }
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

    #[test]
    fn a_kill_is_timed_once_to_the_loss_and_once_to_the_reallocation_in_either_order() {
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let mut k = KillClocks::new(3);
        k.killed(1, t0);
        k.killed(2, t0);
        // UAV 1: the world first; UAV 2: the base first.
        assert_eq!(k.lost(1, ms(40)), Some(Duration::from_millis(40)));
        assert_eq!(k.reallocated(1, ms(90)), Some(Duration::from_millis(90)));
        assert_eq!(k.reallocated(2, ms(30)), Some(Duration::from_millis(30)));
        assert_eq!(k.lost(2, ms(70)), Some(Duration::from_millis(70)));
        // Once per kill; a UAV never killed, or out of range, has no time.
        assert_eq!(k.lost(1, ms(100)), None);
        assert_eq!(k.reallocated(2, ms(100)), None);
        assert_eq!(k.lost(0, ms(100)), None);
        assert_eq!(k.lost(7, ms(100)), None);
        k.killed(7, t0);
        // Killed again after a restart: timed again from the new kill.
        k.killed(1, ms(500));
        assert_eq!(k.lost(1, ms(560)), Some(Duration::from_millis(60)));
    }
}
