//! The `launch` command line.

use crate::figure::{self, FleetPoint, Snapshot};
use crate::sim::{self, Mission};
use crate::table2;
use anyhow::{Context, Result, bail};
use base_station::Mode;
use clap::{Args, Parser, Subcommand, ValueEnum};
use fire_world::trace::{self, Header};
use indicatif::{ProgressBar, ProgressStyle};
use messages::Scenario;
use messages::radio::{Latency, Outage, Radio, Ways};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;
use uav_agent::controllers::{ControllerKind, Controllers};

#[derive(Debug, Parser)]
#[command(
    name = "launch",
    version,
    about = "Run UAV firefighting missions: in-process, as a fleet of processes, or as experiments"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one mission in-process and print its result.
    Sim(SimArgs),
    /// Re-run a trace written by `sim --trace` and check that it matches.
    Replay {
        /// The trace file.
        file: PathBuf,
        /// Serve a live view of the replay on 127.0.0.1 (default: a free port).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::server::DEFAULT_ADDR)]
        view: Option<String>,
    },
    /// Reproduce the paper's Table II.
    Table2(Table2Args),
    /// Table II again for each value of one radio parameter: how the fleet
    /// copes as the links degrade.
    Sweep(SweepArgs),
    /// Show the scenarios' initial conditions.
    Scenarios(ScenariosArgs),
    /// Run one mission as a fleet of processes over Zenoh (the default
    /// command: S1 with 3 UAVs), with fault injection; see docs/fleet.md.
    Fleet(Box<crate::fleet::FleetArgs>),
    /// Run many fleet missions under random faults (kill, freeze, restart
    /// of any process) and check every rule; see docs/fleet.md.
    Chaos(crate::chaos::ChaosArgs),
    /// Make a fleet's key folder: a CA and a key and certificate per
    /// process (world, base, uav-0.., observer); see docs/security.md.
    Keys(crate::keys::KeysArgs),
}

/// `launch scenarios`: the six shipped scenarios, or a generated one.
#[derive(Debug, Clone, Args)]
pub struct ScenariosArgs {
    /// Draw the initial conditions into this PNG (like the paper's Fig. 9):
    /// the six shipped scenarios, or the generated one.
    #[arg(long)]
    pub figure: Option<PathBuf>,
    /// Generate a scenario on a square map of `--size` cells (a lake,
    /// ridges, the base on the border, `--fires` fires on forest).
    #[arg(long, requires_all = ["size", "fires"])]
    pub generate: bool,
    /// Side of the generated map (8..=64).
    #[arg(long, requires = "generate")]
    pub size: Option<u8>,
    /// Fires burning at state 0 in the generated scenario.
    #[arg(long, requires = "generate")]
    pub fires: Option<u16>,
    /// Seed of the generated scenario: the same seed gives the same file.
    #[arg(long, default_value_t = 0, requires = "generate")]
    pub seed: u64,
    /// Write the generated scenario here (default: standard output).
    #[arg(long, requires = "generate")]
    pub out: Option<PathBuf>,
}

/// The controller family a mission flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// One whole-grid GR(1) controller per goal.
    Whole,
    /// Receding-horizon region controllers (the paper's method).
    Rh,
}

impl ControllerArg {
    pub fn kind(self) -> ControllerKind {
        match self {
            ControllerArg::Whole => ControllerKind::Whole,
            ControllerArg::Rh => ControllerKind::Rh,
        }
    }

    pub fn name(self) -> &'static str {
        sim::controller_name(self.kind())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    Sync,
    Nonsync,
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Mode {
        match m {
            ModeArg::Sync => Mode::Sync,
            ModeArg::Nonsync => Mode::NonSync,
        }
    }
}

fn parse_mode(s: &str) -> Result<Mode> {
    match ModeArg::from_str(s, true) {
        Ok(m) => Ok(m.into()),
        Err(_) => bail!("unknown mode '{s}': use sync or nonsync"),
    }
}

/// Which mission to run: the flags `launch sim` and `launch fleet` share,
/// so that the same flags give the same run in both.
#[derive(Debug, Clone, clap::Args)]
pub struct MissionArgs {
    /// S1..S6, or a path to a scenario .toml file.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    /// Number of UAVs (0..=256; the fleet needs at least 1).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(0..=256))]
    pub uavs: u16,
    #[arg(long, value_enum, default_value_t = ModeArg::Sync)]
    pub mode: ModeArg,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Engine failure probability per flying UAV per tick (default: the scenario's).
    #[arg(long)]
    pub p_fail: Option<f64>,
    /// Ticks a failed UAV stays landed (default: the scenario's).
    #[arg(long)]
    pub stop_ticks: Option<u32>,
    /// The run ends at this state at the latest (default: the scenario's).
    #[arg(long)]
    pub max_ticks: Option<u32>,
    #[arg(long, value_enum, default_value_t = ControllerArg::Whole)]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub radio: RadioArgs,
    #[command(flatten)]
    pub cache: uav_agent::cache::CacheArgs,
}

impl MissionArgs {
    /// The mission these flags describe: the scenario loaded, its
    /// parameters overridden and checked, the radio read.
    pub fn mission(&self) -> Result<Mission> {
        let s = load_scenario(&self.scenario)?
            .with_overrides(self.p_fail, self.stop_ticks, self.max_ticks)
            .map_err(anyhow::Error::msg)?;
        let mut m = Mission::new(s, self.uavs, self.mode.into(), self.seed);
        m.radio = self.radio.radio()?;
        Ok(m)
    }
}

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
}

/// Emulated radio links between the base and each drone.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RadioArgs {
    /// Radio settings from a TOML file (see docs/radio.md); the flags below
    /// override its values.
    #[arg(long, value_name = "FILE.toml")]
    pub radio: Option<PathBuf>,
    /// Range model: no loss within R0 cells of the base, all lost beyond R1.
    #[arg(long, value_name = "R0,R1")]
    pub radio_range: Option<String>,
    /// Loss probability on every link, in range or not.
    #[arg(long, value_name = "P")]
    pub radio_loss: Option<f64>,
    /// Latency in ticks: fixed plus a uniform jitter.
    #[arg(long, value_name = "FIXED,JITTER")]
    pub radio_latency: Option<String>,
    /// An outage from tick A to tick B (inclusive), of every link or of one
    /// drone's (A-B:UAV); repeatable.
    #[arg(long, value_name = "A-B[:UAV]")]
    pub radio_outage: Vec<String>,
    /// At most N messages per link, direction and tick.
    #[arg(long, value_name = "N")]
    pub radio_per_tick: Option<u32>,
    /// Seed of the radio's draws (default: the run's seed).
    #[arg(long)]
    pub radio_seed: Option<u64>,
}

fn pair<T: std::str::FromStr>(flag: &str, s: &str) -> Result<(T, T)> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [a, b] => match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            _ => bail!("--{flag} '{s}': expected two numbers, e.g. 3,7"),
        },
        _ => bail!("--{flag} '{s}': expected two numbers separated by a comma"),
    }
}

impl RadioArgs {
    /// The radio these flags describe, or none when no flag was given.
    pub fn radio(&self) -> Result<Option<Radio>> {
        let any = self.radio.is_some()
            || self.radio_range.is_some()
            || self.radio_loss.is_some()
            || self.radio_latency.is_some()
            || !self.radio_outage.is_empty()
            || self.radio_per_tick.is_some()
            || self.radio_seed.is_some();
        if !any {
            return Ok(None);
        }
        let mut r = match &self.radio {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                Radio::parse(&text, &p.display().to_string())?
            }
            None => Radio::perfect(),
        };
        if let Some(s) = &self.radio_range {
            let (r0, r1): (f64, f64) = pair("radio-range", s)?;
            r.range.reliable = Some(r0);
            r.range.lost = Some(r1);
        }
        if let Some(p) = self.radio_loss {
            r.range.base_loss = p;
        }
        if let Some(s) = &self.radio_latency {
            let (fixed, jitter): (u32, u32) = pair("radio-latency", s)?;
            r.latency = Latency { fixed, jitter };
        }
        for o in &self.radio_outage {
            let (span, uav) =
                match o.split_once(':') {
                    Some((a, u)) => (
                        a,
                        Some(u.trim().parse::<u8>().with_context(|| {
                            format!("--radio-outage '{o}': '{u}' is not a UAV id")
                        })?),
                    ),
                    None => (o.as_str(), None),
                };
            let Some((a, b)) = span.split_once('-') else {
                bail!("--radio-outage '{o}': expected A-B or A-B:UAV, e.g. 200-260");
            };
            let (from, to) = match (a.trim().parse(), b.trim().parse()) {
                (Ok(a), Ok(b)) => (a, b),
                _ => bail!("--radio-outage '{o}': ticks must be whole numbers"),
            };
            r.outages.push(Outage {
                from,
                to,
                uav,
                ways: Ways::Both,
            });
        }
        if let Some(n) = self.radio_per_tick {
            r.per_tick = Some(n);
        }
        if let Some(seed) = self.radio_seed {
            r.seed = Some(seed);
        }
        r.validate()?;
        Ok(Some(r))
    }
}

#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The radio parameter to vary.
    #[arg(long, value_enum)]
    pub over: crate::sweep::Over,
    /// Its values, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub values: Vec<f64>,
    #[command(flatten)]
    pub table: Table2Args,
}

#[derive(Debug, clap::Args)]
pub struct Table2Args {
    /// Runs per scenario and mode.
    #[arg(long, default_value_t = 100)]
    pub runs: u32,
    /// Scenarios, comma-separated (names or paths).
    #[arg(
        long,
        alias = "scenario",
        value_delimiter = ',',
        default_value = "S1,S2,S3,S4,S5,S6"
    )]
    pub scenarios: Vec<String>,
    /// Modes, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "sync,nonsync")]
    pub modes: Vec<String>,
    /// Largest fleet tried.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub max_uavs: u8,
    #[arg(long, value_enum, default_value_t = ControllerArg::Whole)]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub cache: uav_agent::cache::CacheArgs,
    /// Write the table as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the table as Markdown.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Plot minimum fleet size per scenario and mode beside the paper's.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the rows as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub radio: RadioArgs,
}

/// Runs the command line; the exit code is 0 on success, 1 when a mission
/// or check failed, 2 on a usage or start-up error.
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            return messages::node::process::exit_refused(
                &e,
                "launch",
                "a subcommand is needed (see --help)",
            );
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("launch: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn controllers(
    map: &messages::Map,
    c: ControllerArg,
    cache: &uav_agent::cache::CacheArgs,
) -> Result<Arc<Controllers>> {
    crate::synthesis::controllers(map, c.kind(), cache)
        .with_context(|| format!("synthesizing the {} controllers", c.name()))
}

fn load_scenario(name: &str) -> Result<Scenario> {
    Ok(Scenario::load(name)?)
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        // The README's main command: the default fleet (S1, 3 UAVs).
        None => crate::fleet::fleet_cmd(&crate::fleet::FleetArgs::default_fleet()),
        Some(Command::Fleet(a)) => crate::fleet::fleet_cmd(&a),
        Some(Command::Chaos(a)) => crate::chaos::chaos_cmd(&a),
        Some(Command::Keys(a)) => crate::keys::keys_cmd(&a),
        Some(Command::Sim(a)) => sim_cmd(&a),
        Some(Command::Replay { file, view }) => replay_cmd(&file, view.as_deref()),
        Some(Command::Table2(a)) => table2_cmd(&a),
        Some(Command::Sweep(a)) => sweep_cmd(&a),
        Some(Command::Scenarios(a)) => scenarios_cmd(&a),
    }
}

fn sim_cmd(a: &SimArgs) -> Result<ExitCode> {
    let mut m = a.mission.mission()?;
    let view = a
        .view
        .as_deref()
        .map(crate::view::server::bind)
        .transpose()?;
    m.trace = a.trace.is_some();
    let ctrl = controllers(&m.scenario.map, a.mission.controller, &a.mission.cache)?;
    if a.figure.is_some() {
        m.snapshots = if a.panels.is_empty() {
            // A first pass finds the length of the run; the run is a pure
            // function of its inputs, so the second pass is the same run.
            let mut probe = m.clone();
            probe.check = false;
            let t = sim::run(&probe, &ctrl)?.outcome.ticks;
            (0..6).map(|k| t * k / 5).collect()
        } else {
            a.panels.clone()
        };
    }
    let (rep, frames) = crate::view::timeline::run(&m, &ctrl, view.is_some())?;
    if let (Some(path), Some(text)) = (&a.trace, &rep.trace) {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.figure {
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
        figure::draw_panels(path, &m.scenario.map, &title, &panels)?;
    }
    let o = &rep.outcome;
    let mut out = std::io::stdout().lock();
    if a.json {
        let mut v = serde_json::to_value(o)?;
        if let (Some(r), Some(obj)) = (&rep.radio, v.as_object_mut()) {
            obj.insert("radio".into(), serde_json::to_value(r)?);
        }
        writeln!(out, "{v}")?;
    } else {
        let line = o.human_line(&m.scenario.name, m.uavs, m.mode.name(), m.seed);
        writeln!(out, "{line}")?;
        if let Some(r) = &rep.radio {
            writeln!(out, "{}", radio_summary(r))?;
        }
    }
    drop(out);
    if let Some(bound) = view {
        crate::view::serve_timeline(bound, view_map(&m, "sim"), frames)?;
    }
    Ok(ExitCode::from(u8::from(!o.success)))
}

/// One line of a run's radio counts, for people.
pub fn radio_summary(r: &messages::radio::RadioReport) -> String {
    let (sent, lost, late, stale) = r.links.iter().fold((0, 0, 0, 0), |acc, l| {
        (
            acc.0 + l.down.sent + l.up.sent,
            acc.1 + l.down.lost + l.up.lost,
            acc.2 + l.down.late + l.up.late,
            acc.3 + l.stale_ticks,
        )
    });
    format!(
        "radio: {sent} messages sent, {lost} lost, {late} late; {stale} UAV-ticks on a goal older than {} ticks",
        r.stale_after
    )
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

fn replay_cmd(file: &std::path::Path, view: Option<&str>) -> Result<ExitCode> {
    let view = view.map(crate::view::server::bind).transpose()?;
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let first = text.lines().next().unwrap_or_default();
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
    let mut s = load_scenario(&h.scenario)?;
    s.params.p_fail = h.p_fail;
    s.params.stop_ticks = h.stop_ticks;
    s.params.max_ticks = h.max_ticks;
    let c = match sim::controller_kind(&h.controller) {
        Some(ControllerKind::Whole) => ControllerArg::Whole,
        Some(ControllerKind::Rh) => ControllerArg::Rh,
        None => bail!("unknown controller '{}' in the trace header", h.controller),
    };
    let mode = parse_mode(&h.mode)?;
    let mut m = Mission::new(s, h.uavs, mode, h.seed);
    m.radio = h.radio.clone();
    m.trace = true;
    let (rep, frames) = crate::view::timeline::run(
        &m,
        &controllers(&m.scenario.map, c, &uav_agent::cache::CacheArgs::default())?,
        view.is_some(),
    )?;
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
        crate::view::serve_timeline(bound, view_map(&m, "replay"), frames)?;
    }
    Ok(code)
}

/// The experiment's configuration and controllers from the table flags.
fn table2_setup(a: &Table2Args) -> Result<(table2::Config, Arc<Controllers>)> {
    let scenarios: Vec<Scenario> = a
        .scenarios
        .iter()
        .map(|s| load_scenario(s))
        .collect::<Result<_>>()?;
    let modes: Vec<Mode> = a
        .modes
        .iter()
        .map(|m| parse_mode(m))
        .collect::<Result<_>>()?;
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let map = &scenarios[0].map;
    if scenarios.iter().any(|s| &s.map != map) {
        bail!("an experiment runs scenarios of one map at a time");
    }
    let ctrl = controllers(map, a.controller, &a.cache)?;
    Ok((
        table2::Config {
            runs: a.runs,
            scenarios,
            modes,
            max_uavs: a.max_uavs,
            radio: a.radio.radio()?,
        },
        ctrl,
    ))
}

/// A table file opens with the command that made it, so it can be made again.
fn made_with(table: &str) -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!(
        "Made with `launch {}` ({}).\n\n{table}",
        args.join(" "),
        env!("CARGO_PKG_VERSION")
    )
}

fn progress_bar(total: u64) -> ProgressBar {
    ProgressBar::new(total).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
            .expect("the template is valid"),
    )
}

fn sweep_cmd(a: &SweepArgs) -> Result<ExitCode> {
    if a.values.is_empty() {
        bail!("--values needs at least one value");
    }
    let (cfg, ctrl) = table2_setup(&a.table)?;
    let total =
        u64::from(cfg.runs) * (cfg.scenarios.len() * cfg.modes.len() * a.values.len()) as u64;
    let bar = progress_bar(total);
    let started = Instant::now();
    let (points, uav_ticks) = crate::sweep::run(&cfg, a.over, &a.values, &ctrl, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let md = crate::sweep::markdown(&points);
    if a.table.json {
        println!("{}", serde_json::to_string_pretty(&points)?);
    } else {
        print!("{md}");
        println!(
            "{total} runs in {secs:.1} s, {:.1} M UAV-ticks/s",
            uav_ticks as f64 / secs / 1e6
        );
    }
    if let Some(p) = &a.table.markdown {
        std::fs::write(p, made_with(&md)).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.table.plot {
        let mut fleet: Vec<figure::SweepLine> = Vec::new();
        let mut fuel: Vec<figure::SweepLine> = Vec::new();
        for (i, r) in points[0].rows.iter().enumerate() {
            let label = format!("{} {}", r.scenario, r.mode);
            let pick = |f: &dyn Fn(&table2::Row) -> f64| -> Vec<(f64, f64)> {
                points.iter().map(|pt| (pt.value, f(&pt.rows[i]))).collect()
            };
            fleet.push(figure::SweepLine {
                label: label.clone(),
                points: pick(&|r| r.mean_min_uavs),
            });
            fuel.push(figure::SweepLine {
                label,
                points: pick(&|r| r.mean_fuel),
            });
        }
        let x_desc = match a.over {
            crate::sweep::Over::Loss => "loss probability per message",
            crate::sweep::Over::Range => "reliable range R (cells; all lost beyond R + 3)",
            crate::sweep::Over::Latency => "latency (ticks)",
        };
        figure::draw_sweep_plot(
            p,
            &format!("Degrading radio links, {} runs per point", cfg.runs),
            x_desc,
            &fleet,
            &fuel,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

fn table2_cmd(a: &Table2Args) -> Result<ExitCode> {
    let (cfg, ctrl) = table2_setup(a)?;
    let total = u64::from(a.runs) * (cfg.scenarios.len() * cfg.modes.len()) as u64;
    let bar = progress_bar(total);
    let started = Instant::now();
    let (rows, uav_ticks) = table2::run(&cfg, &ctrl, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let md = table2::markdown(&rows);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{md}");
        println!(
            "{} runs in {:.1} s, {:.1} M UAV-ticks/s",
            total,
            secs,
            uav_ticks as f64 / secs / 1e6
        );
    }
    if let Some(p) = &a.markdown {
        std::fs::write(p, made_with(&md)).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.csv {
        std::fs::write(p, table2::csv(&rows))
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.plot {
        let points: Vec<FleetPoint> = rows
            .iter()
            .map(|r| FleetPoint {
                scenario: r.scenario.clone(),
                mode: r.mode.to_string(),
                mean: r.mean_min_uavs,
                std: r.std_min_uavs,
                paper: r.paper.map(|p| p.0),
            })
            .collect();
        figure::draw_fleet_plot(
            p,
            &format!("Minimum fleet size, {} runs per scenario and mode", a.runs),
            &points,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

fn scenarios_cmd(a: &ScenariosArgs) -> Result<ExitCode> {
    let figure_path = a.figure.clone();
    let all = if let (true, Some(side), Some(fires)) = (a.generate, a.size, a.fires) {
        let spec = messages::model::generate::Spec {
            side,
            fires,
            seed: a.seed,
        };
        let s = messages::model::generate::generate(spec)?;
        let text = messages::model::generate::to_toml(&s);
        match &a.out {
            Some(path) => {
                write_atomically(path, text.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
                eprintln!(
                    "{}: {}x{} map, {} forest cells, {} fires, fuel {}",
                    path.display(),
                    side,
                    side,
                    s.map.forest_cells().count(),
                    s.fires.len(),
                    s.map.total_fuel()
                );
            }
            None => print!("{text}"),
        }
        vec![s]
    } else {
        Scenario::all_builtin()
    };
    if a.generate {
        if let Some(path) = figure_path {
            let s = &all[0];
            let fires: Vec<_> = s.fires.iter().map(|f| (f.cell, f.intensity)).collect();
            let panels = vec![(s.name.clone(), Snapshot::initial(&s.map, &fires))];
            figure::draw_panels(&path, &s.map, &s.description, &panels)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    for s in &all {
        let fires: Vec<String> = s
            .fires
            .iter()
            .map(|f| format!("{} {}", f.cell, f.intensity))
            .collect();
        println!("{}: {} ({})", s.name, fires.join(", "), s.description);
    }
    if let Some(path) = figure_path {
        let panels: Vec<(String, Snapshot)> = all
            .iter()
            .map(|s| {
                let fires: Vec<_> = s.fires.iter().map(|f| (f.cell, f.intensity)).collect();
                (s.name.clone(), Snapshot::initial(&s.map, &fires))
            })
            .collect();
        figure::draw_panels(
            &path,
            &all[0].map,
            "Initial conditions of the six scenarios",
            &panels,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes a file so that a reader never sees half of it: a temporary file
/// beside it, then a rename.
fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
