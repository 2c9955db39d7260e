//! `launch sim` (one mission in-process) and `launch replay` (a trace run
//! again and compared line by line).

use crate::figure::{self, Snapshot};
use crate::mission::{MissionArgs, controllers, load_scenario, radio_summary};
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
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw time-lapse panels of the mission into this PNG.
    #[arg(long)]
    pub figure: Option<PathBuf>,
    /// States to draw, comma-separated (default: six spread over the run).
    #[arg(long, value_delimiter = ',')]
    pub panels: Vec<u32>,
    /// Serve a live view of the mission on 127.0.0.1 (default: a free
    /// port): play, pause, step, scrub; until ctrl-c.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::server::DEFAULT_ADDR)]
    pub view: Option<String>,
    /// Stop a base replica or a drone for good as the world opens this
    /// tick (`base@120`, `base-1@80`, `uav-2@50`; repeatable), as `launch
    /// fleet --kill` does.
    #[arg(long = "kill", value_name = "WHO@TICK")]
    pub kill: Vec<crate::fleet::faults::At>,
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
    let view = a
        .view
        .as_deref()
        .map(crate::view::server::bind)
        .transpose()?;
    m.trace = a.trace.is_some();
    let ctrl = controllers(&m.scenario.map, a.mission.controller, &a.mission.cache)?;
    if a.figure.is_some() {
        m.snapshots = panel_ticks(&m, &ctrl, &a.panels)?;
    }
    let (rep, frames) = crate::view::timeline::run(&m, &ctrl, view.is_some())?;
    if let (Some(path), Some(text)) = (&a.trace, &rep.trace) {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.figure {
        draw_mission(path, &m, &rep)?;
    }
    print_result(&m, &rep, a.json)?;
    if let Some(bound) = view {
        crate::view::serve_timeline(
            bound,
            view_map(&m, "sim"),
            frames,
            crate::view::timeline::events(&m, &rep),
        )?;
    }
    Ok(ExitCode::from(u8::from(!rep.outcome.success)))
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
fn view_map(m: &Mission, source: &'static str) -> crate::view::state::MapView {
    crate::view::state::MapView::new(
        &m.scenario.map,
        &m.scenario.name,
        source,
        m.uavs,
        m.mode,
        m.seed,
        m.radio.is_some(),
    )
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
    let mut s = trace_scenario(file, &h.scenario, scenario)?;
    s.params.p_fail = h.p_fail;
    s.params.stop_ticks = h.stop_ticks;
    s.params.max_ticks = h.max_ticks;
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

pub fn replay_cmd(file: &Path, view: Option<&str>, scenario: Option<&Path>) -> Result<ExitCode> {
    let view = view.map(crate::view::server::bind).transpose()?;
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let (m, kind) = header_mission(file, text.lines().next().unwrap_or_default(), scenario)?;
    let ctrl = controllers(
        &m.scenario.map,
        kind,
        &uav_agent::cache::CacheArgs::default(),
    )?;
    let (rep, frames) = crate::view::timeline::run(&m, &ctrl, view.is_some())?;
    let again = rep.trace.unwrap_or_default();
    let code = match trace::first_mismatch(&text, &again) {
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
    };
    if let Some(bound) = view {
        crate::view::serve_timeline(bound, view_map(&m, "replay"), frames, Vec::new())?;
    }
    Ok(code)
}
