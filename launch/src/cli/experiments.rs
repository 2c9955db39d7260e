//! `launch table2` (the paper's Table II) and `launch sweep` (the table
//! again for each value of one radio parameter).

use crate::figure::{self, FleetPoint};
use crate::mission::{RadioArgs, controllers, load_scenario};
use crate::sweep::{self, Over};
use crate::table2::{self, Row};
use anyhow::{Context, Result, bail};
use base_station::Mode;
use indicatif::{ProgressBar, ProgressStyle};
use messages::Scenario;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;
use uav_agent::controllers::{ControllerKind, Controllers};

#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The radio parameter to vary.
    #[arg(long, value_enum)]
    pub over: Over,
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
    #[arg(
        long,
        value_enum,
        ignore_case = true,
        value_delimiter = ',',
        default_value = "sync,nonsync"
    )]
    pub modes: Vec<Mode>,
    /// Largest fleet tried.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub max_uavs: u8,
    #[arg(long, value_enum, default_value_t = ControllerKind::Whole)]
    pub controller: ControllerKind,
    #[command(flatten)]
    pub cache: uav_agent::cache::CacheArgs,
    /// Write the table as CSV.
    #[arg(long, value_parser = crate::cli::out_file)]
    pub csv: Option<PathBuf>,
    /// Write the table as Markdown.
    #[arg(long, value_parser = crate::cli::out_file)]
    pub markdown: Option<PathBuf>,
    /// Plot minimum fleet size per scenario and mode beside the paper's.
    #[arg(long, value_parser = crate::cli::picture)]
    pub plot: Option<PathBuf>,
    /// Print the rows as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub radio: RadioArgs,
}

/// The first item whose key an earlier item has too.
fn first_repeat<T, K: PartialEq>(items: &[T], key: impl Fn(&T) -> K) -> Option<&T> {
    items
        .iter()
        .enumerate()
        .find(|(i, t)| items[..*i].iter().any(|u| key(u) == key(t)))
        .map(|(_, t)| t)
}

/// The experiment's configuration and controllers from the table flags.
fn table2_setup(a: &Table2Args) -> Result<(table2::Config, Arc<Controllers>)> {
    let scenarios: Vec<Scenario> = a
        .scenarios
        .iter()
        .map(|s| load_scenario(s))
        .collect::<Result<_>>()?;
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    // A scenario or mode given twice would be run twice and shown once.
    if let Some(s) = first_repeat(&scenarios, |s| s.name.clone()) {
        bail!("--scenarios names {} twice", s.name);
    }
    if let Some(m) = first_repeat(&a.modes, |m| *m) {
        bail!("--modes names {} twice", m.name());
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
            modes: a.modes.clone(),
            max_uavs: a.max_uavs,
            radio: a.radio.radio()?,
        },
        ctrl,
    ))
}

/// Runs `total` missions under a progress bar; returns what `work` gave
/// and the seconds it took.
fn with_progress<T>(
    total: u64,
    work: impl FnOnce(&(dyn Fn() + Sync)) -> Result<T>,
) -> Result<(T, f64)> {
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
            .expect("the template is valid"),
    );
    let started = Instant::now();
    let out = work(&|| bar.inc(1))?;
    bar.finish_and_clear();
    Ok((out, started.elapsed().as_secs_f64()))
}

/// The table in Markdown on stdout (or `json` instead), then the speed.
fn print_table(
    md: &str,
    json: Option<serde_json::Result<String>>,
    total: u64,
    secs: f64,
    uav_ticks: u64,
) -> Result<()> {
    match json {
        Some(j) => println!("{}", j?),
        None => {
            print!("{md}");
            println!(
                "{total} runs in {secs:.1} s, {:.1} M UAV-ticks/s",
                uav_ticks as f64 / secs / 1e6
            );
        }
    }
    Ok(())
}

/// Writes a table file, opening with the command that made it so that it
/// can be made again.
fn write_markdown(path: &Path, table: &str) -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let text = format!(
        "Made with `launch {}` ({}).\n\n{table}",
        args.join(" "),
        env!("CARGO_PKG_VERSION")
    );
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

pub fn sweep_cmd(a: &SweepArgs) -> Result<ExitCode> {
    if a.values.is_empty() {
        bail!("--values needs at least one value");
    }
    let (cfg, ctrl) = table2_setup(&a.table)?;
    let total =
        u64::from(cfg.runs) * (cfg.scenarios.len() * cfg.modes.len() * a.values.len()) as u64;
    let ((points, uav_ticks), secs) = with_progress(total, |tick| {
        sweep::run(&cfg, a.over, &a.values, &ctrl, tick)
    })?;
    let md = sweep::markdown(&points);
    let json = a.table.json.then(|| serde_json::to_string_pretty(&points));
    print_table(&md, json, total, secs, uav_ticks)?;
    if let Some(p) = &a.table.markdown {
        write_markdown(p, &md)?;
    }
    if let Some(p) = &a.table.plot {
        draw_sweep(p, a.over, cfg.runs, &points)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Minimum fleet size and fuel left against the swept value, one line per
/// scenario and mode.
fn draw_sweep(path: &Path, over: Over, runs: u32, points: &[sweep::Point]) -> Result<()> {
    let mut fleet: Vec<figure::SweepLine> = Vec::new();
    let mut fuel: Vec<figure::SweepLine> = Vec::new();
    for (i, r) in points[0].rows.iter().enumerate() {
        let label = format!("{} {}", r.scenario, r.mode);
        let pick = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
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
    figure::draw_sweep_plot(
        path,
        &format!("Degrading radio links, {runs} runs per point"),
        over.axis(),
        &fleet,
        &fuel,
    )
}

pub fn table2_cmd(a: &Table2Args) -> Result<ExitCode> {
    let (cfg, ctrl) = table2_setup(a)?;
    let total = u64::from(a.runs) * (cfg.scenarios.len() * cfg.modes.len()) as u64;
    let ((rows, uav_ticks), secs) = with_progress(total, |tick| table2::run(&cfg, &ctrl, tick))?;
    let md = table2::markdown(&rows);
    let json = a.json.then(|| serde_json::to_string_pretty(&rows));
    print_table(&md, json, total, secs, uav_ticks)?;
    if let Some(p) = &a.markdown {
        write_markdown(p, &md)?;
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

#[cfg(test)]
mod tests {
    use super::first_repeat;

    #[test]
    fn the_first_repeat_is_the_later_of_two_equal_keys() {
        let items = [(1, 'a'), (2, 'b'), (1, 'c'), (2, 'd')];
        assert_eq!(first_repeat(&items, |i| i.0), Some(&(1, 'c')));
        assert_eq!(first_repeat(&items, |i| i.1), None);
        assert_eq!(first_repeat::<(u8, char), u8>(&[], |i| i.0), None);
    }
}
