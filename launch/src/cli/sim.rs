//! `launch sim` (one mission in-process) and `launch replay` (a trace run
//! again and compared line by line).

use crate::figure::{self, Snapshot};
use crate::mission::{MissionArgs, controllers, load_scenario, radio_summary};
use crate::recording::{RecordArgs, Recorder, serve_mission};
use crate::sim::{self, Mission, Report};
use anyhow::{Context, Result, bail};
use base_station::Mode;
use fire_world::trace::{self, Header};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use uav_agent::controllers::Controllers;

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Write the trace (JSON lines) to this file.
    #[arg(long, value_parser = crate::cli::out_file)]
    pub trace: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw time-lapse panels of the mission into this PNG.
    #[arg(long, value_parser = crate::cli::picture)]
    pub figure: Option<PathBuf>,
    /// States to draw, comma-separated (default: six spread over the run).
    #[arg(long, value_delimiter = ',')]
    pub panels: Vec<u32>,
    /// Serve a live view of the mission on 127.0.0.1 (default: a free
    /// port): play, pause, step, scrub; until ctrl-c.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::DEFAULT_ADDR)]
    pub view: Option<String>,
    /// Stop a base replica or a drone for good as the world opens this
    /// tick (`base@120`, `base-1@80`, `uav-2@50`; repeatable), as `launch
    /// fleet --kill` does.
    #[arg(long = "kill", value_name = "WHO@TICK")]
    pub kill: Vec<crate::fleet::faults::At>,
    #[command(flatten)]
    pub record: RecordArgs,
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The trace (JSON lines) or recording (MCAP) file.
    pub file: PathBuf,
    /// Serve a live view of the replay on 127.0.0.1 (default: a free port).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::DEFAULT_ADDR)]
    pub view: Option<String>,
    /// The scenario file, for a trace of a map given as a file (the
    /// trace names its scenario; S1..S6 need no file).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The replay's own states, as `sim` records them.
    #[command(flatten)]
    pub record: RecordArgs,
}

/// The processes `--kill` stops, checked against the mission.
fn stops(kill: &[crate::fleet::faults::At], m: &Mission) -> Result<Vec<sim::Stop>> {
    use crate::fleet::role::{Role, Size};
    use messages::node::Peer;
    let size = Size::new(m.uavs, m.bases);
    kill.iter()
        .map(|k| {
            let who = match k.target.within(size)? {
                Role::World => bail!(
                    "--kill world@{}: the simulator's world is the run itself; `launch fleet` kills the world's process",
                    k.at
                ),
                Role::Base(r) => Peer::Base(r),
                Role::Uav(id) => Peer::Uav(messages::UavId(id)),
                Role::Router(h) => bail!("--kill router-{h}@{}: the simulator has no routers", k.at),
            };
            Ok(sim::Stop { who, at: k.at })
        })
        .collect()
}

pub fn sim_cmd(a: &SimArgs) -> Result<ExitCode> {
    let mut m = a.mission.mission()?;
    m.stops = stops(&a.kill, &m)?;
    let (view, live) = servers(a.view.as_deref(), &a.record)?;
    m.trace = a.trace.is_some();
    let mcap = open_mcap(&a.record, &m, a.mission.controller, "sim")?;
    let ctrl = controllers(&m.scenario.map, a.mission.controller, &a.mission.cache)?;
    if a.figure.is_some() {
        m.snapshots = panel_ticks(&m, &ctrl, &a.panels)?;
    }
    let (rep, frames) = crate::view::run_timeline(&m, &ctrl, view.is_some() || a.record.any())?;
    if let (Some(path), Some(text)) = (&a.trace, &rep.trace) {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.figure {
        draw_mission(path, &m, &rep)?;
    }
    let shown = Shown {
        map: view_map(&m, "sim"),
        header: sim::header(&m, a.mission.controller),
        events: crate::view::timeline_events(&m, &rep),
        frames,
    };
    shown.record(mcap)?;
    print_result(&m, &rep, a.json)?;
    shown.serve(view, live)?;
    Ok(ExitCode::from(u8::from(!rep.outcome.success)))
}

/// An in-process mission's states, for the page, a recording and Foxglove.
struct Shown {
    map: crate::view::MapView,
    header: Header,
    frames: Vec<crate::view::Frame>,
    events: Vec<crate::view::EventView>,
}

/// The page's address bound (`--view`) and Foxglove's checked
/// (`--foxglove`), before the mission runs.
fn servers(
    view: Option<&str>,
    record: &RecordArgs,
) -> Result<(Option<crate::view::Bound>, Option<std::net::SocketAddr>)> {
    let live = record.live_addr()?;
    let view = view.map(crate::view::bind).transpose()?;
    Ok((view, live))
}

/// The MCAP file `--mcap` asks for, created before the mission runs (a
/// path that cannot be written is an error then, not after the run).
fn open_mcap(
    record: &RecordArgs,
    m: &Mission,
    kind: uav_agent::ControllerKind,
    source: &'static str,
) -> Result<Option<Recorder>> {
    record
        .mcap
        .as_deref()
        .map(|path| {
            Recorder::open(
                Some(path),
                None,
                &view_map(m, source),
                &sim::header(m, kind),
            )
        })
        .transpose()
}

impl Shown {
    /// Writes the states to the MCAP file, if there is one.
    fn record(&self, mcap: Option<Recorder>) -> Result<()> {
        let Some(mut r) = mcap else { return Ok(()) };
        r.mission(&self.frames, &self.events);
        let w = r.close()?;
        if let Some(path) = w.path {
            eprintln!("launch: recorded {} states to {}", w.states, path.display());
        }
        Ok(())
    }

    /// Serves the states on the live view (`--view`) and to Foxglove
    /// (`--foxglove`), as asked, until ctrl-c.
    fn serve(
        self,
        view: Option<crate::view::Bound>,
        live: Option<std::net::SocketAddr>,
    ) -> Result<()> {
        let Some(addr) = live else {
            return match view {
                Some(bound) => {
                    crate::view::serve_timeline(bound, self.map, self.frames, self.events)
                }
                None => Ok(()),
            };
        };
        crate::synthesis::handle_signals_here();
        let stop = crate::fleet::interrupt_flag()?;
        let play = || {
            serve_mission(
                addr,
                &self.map,
                &self.header,
                &self.frames,
                &self.events,
                &stop,
            )
        };
        let Some(bound) = view else {
            return play();
        };
        std::thread::scope(|s| {
            let foxglove = s.spawn(play);
            let page = crate::view::serve_timeline(
                bound,
                self.map.clone(),
                self.frames.clone(),
                self.events.clone(),
            );
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            let played = foxglove
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("the Foxglove server panicked")));
            page.and(played)
        })
    }
}

/// The states a figure shows: those asked for, else six spread over the run.
fn panel_ticks(m: &Mission, ctrl: &Arc<Controllers>, asked: &[u32]) -> Result<Vec<u32>> {
    if !asked.is_empty() {
        return Ok(asked.to_vec());
    }
    // A first pass finds the length of the run; the run is a pure function
    // of its inputs, so the second pass is the same run.
    let mut probe = m.clone();
    probe.check = false;
    let t = sim::run(&probe, ctrl)?.outcome.ticks;
    Ok((0..6).map(|k| t * k / 5).collect())
}

fn draw_mission(path: &Path, m: &Mission, rep: &Report) -> Result<()> {
    let panels: Vec<(String, Snapshot)> = rep
        .snapshots
        .iter()
        .map(|s| (format!("t = {} ({} s)", s.tick, s.tick * 3), s.clone()))
        .collect();
    let title = format!(
        "{}: {} UAVs, {}, seed {}: {}",
        m.scenario.name,
        m.uavs,
        m.mode.name(),
        m.seed,
        if rep.outcome.success {
            "success"
        } else {
            "failure"
        }
    );
    figure::draw_panels(path, &m.scenario.map, &title, &panels)
}

fn print_result(m: &Mission, rep: &Report, json: bool) -> Result<()> {
    let o = &rep.outcome;
    let mut out = std::io::stdout().lock();
    if json {
        let mut v = serde_json::to_value(o)?;
        if let Some(obj) = v.as_object_mut() {
            obj.insert("online".into(), rep.online.into());
            if let Some(r) = &rep.radio {
                obj.insert("radio".into(), serde_json::to_value(r)?);
            }
            obj.insert("allocation".into(), serde_json::to_value(&rep.allocation)?);
        }
        writeln!(out, "{v}")?;
    } else {
        let line = o.human_line(&m.scenario.name, m.uavs, m.mode.name(), m.seed);
        writeln!(out, "{line}")?;
        if let Some(r) = &rep.radio {
            writeln!(out, "{}", radio_summary(r))?;
        }
        if let Some(line) = rep.allocation.summary() {
            writeln!(out, "{line}")?;
        }
    }
    Ok(())
}

/// The scenario a trace names: built in, or the file given for it (which
/// must carry that name).
fn trace_scenario(trace: &Path, name: &str, file: Option<&Path>) -> Result<messages::Scenario> {
    let Some(file) = file else {
        if messages::Scenario::builtin(name).is_none() {
            bail!(
                "{}: the trace is of scenario '{name}', which is not built in: give its file with --scenario FILE",
                trace.display()
            );
        }
        return load_scenario(name);
    };
    let s = load_scenario(&file.display().to_string())?;
    if s.name != name {
        bail!(
            "{}: the trace is of scenario '{name}', but {} is '{}'",
            trace.display(),
            file.display(),
            s.name
        );
    }
    Ok(s)
}

/// The map and run the live view shows for an in-process mission.
fn view_map(m: &Mission, source: &'static str) -> crate::view::MapView {
    crate::view::MapView::of_mission(m, source)
}

/// The mission a trace's header describes; its map from `scenario` when
/// the trace's scenario is not built in.
fn header_mission(
    file: &Path,
    first: &str,
    scenario: Option<&Path>,
) -> Result<(Mission, uav_agent::ControllerKind)> {
    let h: Header = serde_json::from_str(first)
        .with_context(|| format!("{}:1: not a trace header", file.display()))?;
    if h.trace != trace::TRACE_VERSION {
        bail!(
            "{}: trace version {}, this build reads {}",
            file.display(),
            h.trace,
            trace::TRACE_VERSION
        );
    }
    // A header's values are checked as the flags that wrote them were: a
    // value no run could have had is a damaged header, not a mismatch.
    let bad = |why: String| anyhow::anyhow!("{}:1: a header no run writes: {why}", file.display());
    let s = trace_scenario(file, &h.scenario, scenario)?
        .with_overrides(&h.overrides())
        .map_err(bad)?;
    if !(1..=messages::UavId::MAX_FLEET).contains(&h.uavs) {
        return Err(bad(format!(
            "{} UAVs (1 to {})",
            h.uavs,
            messages::UavId::MAX_FLEET
        )));
    }
    if let Some(r) = &h.radio {
        r.validate().map_err(|e| bad(e.to_string()))?;
    }
    let Some(kind) = sim::controller_kind(&h.controller) else {
        bail!("unknown controller '{}' in the trace header", h.controller);
    };
    let Ok(mode) = <Mode as clap::ValueEnum>::from_str(&h.mode, true) else {
        bail!("unknown mode '{}': use sync or nonsync", h.mode);
    };
    let mut m = Mission::new(s, h.uavs, mode, h.seed);
    m.radio = h.radio;
    m.trace = true;
    Ok((m, kind))
}

pub fn replay_cmd(a: &ReplayArgs) -> Result<ExitCode> {
    let (view, live) = servers(a.view.as_deref(), &a.record)?;
    let file = a.file.as_path();
    // A recording (by its magic) or a trace; either way its header line.
    let source = if crate::recording::read::is_mcap(file) {
        Replayed::Recording(Box::new(crate::recording::read::read(file)?))
    } else {
        // Capped per line and per file: a device or a wrong file is an error.
        Replayed::Trace(crate::recording::read::trace(file)?)
    };
    let line = match &source {
        Replayed::Recording(r) => r.header.json(),
        Replayed::Trace(t) => t.lines().next().unwrap_or_default().to_string(),
    };
    let (m, kind) = header_mission(file, &line, a.scenario.as_deref())?;
    let mcap = open_mcap(&a.record, &m, kind, "replay")?;
    let ctrl = controllers(
        &m.scenario.map,
        kind,
        &uav_agent::cache::CacheArgs::default(),
    )?;
    let record = view.is_some() || a.record.any() || matches!(source, Replayed::Recording(_));
    let (rep, frames) = crate::view::run_timeline(&m, &ctrl, record)?;
    let code = match &source {
        Replayed::Recording(r) => compare_recording(file, r, &frames, m.scenario.map.width()),
        Replayed::Trace(text) => {
            compare_trace(file, text, rep.trace.as_deref().unwrap_or_default())
        }
    };
    let shown = Shown {
        map: view_map(&m, "replay"),
        header: sim::header(&m, kind),
        events: Vec::new(),
        frames,
    };
    shown.record(mcap)?;
    shown.serve(view, live)?;
    Ok(code)
}

/// What `replay` re-runs.
enum Replayed {
    Recording(Box<crate::recording::read::Recording>),
    Trace(String),
}

/// A trace against its replay, line by line.
fn compare_trace(file: &Path, text: &str, again: &str) -> ExitCode {
    // Blank lines an editor left at the end are no part of the trace.
    let text = text.trim_end();
    match trace::first_mismatch(text, again) {
        None => {
            println!(
                "{}: replayed {} lines, identical",
                file.display(),
                text.lines().count()
            );
            ExitCode::SUCCESS
        }
        Some(mm) => {
            println!(
                "{}:{}: the replay differs\n  trace:  {}\n  replay: {}",
                file.display(),
                mm.line,
                mm.expected.as_deref().unwrap_or("<end of trace>"),
                mm.found.as_deref().unwrap_or("<end of replay>")
            );
            ExitCode::from(1)
        }
    }
}

/// A recording against its replay, state by state: the first tick whose
/// cells or UAVs differ, or where one of the two ends first.
fn compare_recording(
    file: &Path,
    r: &crate::recording::read::Recording,
    frames: &[crate::view::Frame],
    width: u8,
) -> ExitCode {
    use crate::recording::read::State;
    let again: Vec<State> = frames.iter().map(State::of).collect();
    let mut pairs = r.states.iter().zip(&again);
    if let Some((tick, why)) = pairs.find_map(|(a, b)| {
        if a.tick != b.tick {
            return Some((a.tick.min(b.tick), "a state is missing".to_string()));
        }
        a.differs(b, width).map(|d| (a.tick, d))
    }) {
        println!(
            "{}: tick {tick}: the replay differs\n  {why}",
            file.display()
        );
        return ExitCode::from(1);
    }
    if r.states.len() != again.len() {
        let end = |s: &[State]| s.last().map_or(0, |s| s.tick);
        println!(
            "{}: the recording ends at tick {}, the replay at tick {}",
            file.display(),
            end(&r.states),
            end(&again)
        );
        return ExitCode::from(1);
    }
    println!(
        "{}: replayed {} states ({}), identical",
        file.display(),
        again.len(),
        r.origin()
    );
    ExitCode::SUCCESS
}
