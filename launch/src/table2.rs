//! Table II (DESIGN 7): for each scenario, mode and run, the minimum number
//! of UAVs that succeeds, and the mission time and fuel left at that N.
//!
//! Run r of scenario s in mode m tries N = 1, 2, ... up to `max_uavs`, each N
//! with its own seed [`run_seed`]`(s, m, r, N)`; the first success counts, as
//! in the paper. Runs are independent, so they are spread over all cores;
//! the table is the same on any machine because each run's result depends
//! only on its seeds.

use crate::seeds::run_seed;
use crate::sim::{self, Mission};
use anyhow::Result;
use base_station::Mode;
use messages::Scenario;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;
use uav_agent::controllers::Controllers;

/// One row of the paper's Table II: scenario, then (Sync, NonSync) pairs of
/// mean minimum N, mean time (s) and mean fuel left.
pub type PaperRow = (&'static str, [f64; 2], [f64; 2], [f64; 2]);

/// The paper's Table II.
pub const PAPER: [PaperRow; 6] = [
    ("S1", [2.95, 2.96], [3871.0, 4345.0], [274.6, 273.3]),
    ("S2", [2.04, 2.10], [1911.0, 1518.0], [291.1, 293.6]),
    ("S3", [2.04, 2.08], [11933.0, 11170.0], [156.3, 169.0]),
    ("S4", [2.31, 2.30], [10225.0, 10221.0], [166.5, 165.3]),
    ("S5", [4.00, 4.05], [8642.0, 8431.0], [200.8, 200.0]),
    ("S6", [4.72, 4.68], [7500.0, 7463.0], [120.4, 122.1]),
];

/// The paper's row for a scenario name and mode, if it has one.
pub fn paper_row(scenario: &str, mode: Mode) -> Option<(f64, f64, f64)> {
    let k = usize::from(mode == Mode::NonSync);
    PAPER
        .iter()
        .find(|(s, ..)| *s == scenario)
        .map(|(_, n, t, f)| (n[k], t[k], f[k]))
}

/// What one run found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RunResult {
    pub run: u32,
    /// The first N that succeeded, if any did.
    pub min_uavs: Option<u8>,
    pub ticks: u32,
    pub fuel: u32,
    /// UAV-ticks simulated over all the N tried.
    pub uav_ticks: u64,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    pub mode: &'static str,
    pub runs: u32,
    pub mean_min_uavs: f64,
    pub std_min_uavs: f64,
    pub mean_time_s: f64,
    pub mean_fuel: f64,
    /// Runs with no success up to `max_uavs`: left out of the means.
    pub no_success: u32,
    /// For N = 1..=max_uavs, the share of runs whose minimum is N.
    pub min_share: Vec<f64>,
    /// For N = 1..=max_uavs, the share of runs that succeeded with N or fewer.
    pub success_by: Vec<f64>,
    pub paper: Option<(f64, f64, f64)>,
}

impl Row {
    /// The means as the tables print them: `N (sd)`, time and fuel, each
    /// `-` when no run succeeded.
    pub fn means_shown(&self) -> (String, String, String) {
        (
            format!(
                "{} ({})",
                fmt_opt(self.mean_min_uavs, 2),
                fmt_opt(self.std_min_uavs, 2)
            ),
            fmt_opt(self.mean_time_s, 0),
            fmt_opt(self.mean_fuel, 1),
        )
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Config {
    pub runs: u32,
    pub scenarios: Vec<Scenario>,
    pub modes: Vec<Mode>,
    pub max_uavs: u8,
    /// Emulated radio links for every mission (none: a perfect link).
    pub radio: Option<messages::radio::Radio>,
}

/// One run: N = 1.. until the first success.
pub fn one_run(
    scenario: &Scenario,
    mode: Mode,
    run: u32,
    max_uavs: u8,
    radio: Option<&messages::radio::Radio>,
    controllers: &Arc<Controllers>,
) -> Result<RunResult> {
    let mut uav_ticks = 0;
    for n in 1..=max_uavs {
        let mut m = Mission::new(
            scenario.clone(),
            u16::from(n),
            mode,
            run_seed(&scenario.name, mode.name(), run, n),
        );
        m.stop_when_lost = true;
        m.radio = radio.cloned();
        let rep = sim::run(&m, controllers)?;
        uav_ticks += rep.uav_ticks;
        if rep.outcome.success {
            return Ok(RunResult {
                run,
                min_uavs: Some(n),
                ticks: rep.outcome.ticks,
                fuel: rep.outcome.fuel,
                uav_ticks,
            });
        }
    }
    Ok(RunResult {
        run,
        min_uavs: None,
        ticks: 0,
        fuel: 0,
        uav_ticks,
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Summarises the runs of one scenario and mode.
pub fn summarise(scenario: &str, mode: Mode, max_uavs: u8, runs: &[RunResult]) -> Row {
    let ok: Vec<&RunResult> = runs.iter().filter(|r| r.min_uavs.is_some()).collect();
    let ns: Vec<f64> = ok
        .iter()
        .filter_map(|r| r.min_uavs)
        .map(f64::from)
        .collect();
    let m = mean(&ns);
    let std = if ns.len() > 1 {
        (ns.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (ns.len() - 1) as f64).sqrt()
    } else {
        0.0
    };
    let total = runs.len().max(1) as f64;
    let min_share: Vec<f64> = (1..=max_uavs)
        .map(|n| runs.iter().filter(|r| r.min_uavs == Some(n)).count() as f64 / total)
        .collect();
    let success_by = min_share
        .iter()
        .scan(0.0, |acc, x| {
            *acc += x;
            Some(*acc)
        })
        .collect();
    Row {
        scenario: scenario.to_string(),
        mode: mode.name(),
        runs: runs.len() as u32,
        mean_min_uavs: m,
        std_min_uavs: std,
        mean_time_s: mean(
            &ok.iter()
                .map(|r| f64::from(r.ticks) * f64::from(messages::Tick::SECONDS))
                .collect::<Vec<_>>(),
        ),
        mean_fuel: mean(&ok.iter().map(|r| f64::from(r.fuel)).collect::<Vec<_>>()),
        no_success: (runs.len() - ok.len()) as u32,
        min_share,
        success_by,
        paper: paper_row(scenario, mode),
    }
}

/// The whole table. `progress` is called once per finished run.
pub fn run(
    cfg: &Config,
    controllers: &Arc<Controllers>,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<Row>, u64)> {
    let jobs: Vec<(usize, Mode, u32)> = (0..cfg.scenarios.len())
        .flat_map(|s| {
            cfg.modes
                .iter()
                .flat_map(move |&m| (1..=cfg.runs).map(move |r| (s, m, r)))
        })
        .collect();
    let results: Vec<Result<RunResult>> = jobs
        .par_iter()
        .map(|&(s, m, r)| {
            let out = one_run(
                &cfg.scenarios[s],
                m,
                r,
                cfg.max_uavs,
                cfg.radio.as_ref(),
                controllers,
            );
            progress();
            out
        })
        .collect();
    let mut rows = Vec::new();
    let mut uav_ticks = 0;
    let mut it = results.into_iter();
    for s in &cfg.scenarios {
        for &m in &cfg.modes {
            let runs: Vec<RunResult> =
                it.by_ref().take(cfg.runs as usize).collect::<Result<_>>()?;
            uav_ticks += runs.iter().map(|r| r.uav_ticks).sum::<u64>();
            rows.push(summarise(&s.name, m, cfg.max_uavs, &runs));
        }
    }
    Ok((rows, uav_ticks))
}

/// `x` with `digits` decimals, or `-` for the mean of no runs.
fn fmt_opt(x: f64, digits: usize) -> String {
    if x.is_nan() {
        "-".into()
    } else {
        format!("{x:.digits$}")
    }
}

/// The table as Markdown, ours beside the paper's, then the share of runs
/// that succeeded with N UAVs or fewer, for each N.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| scenario | mode | min N (sd) | paper N | time s | paper time s | fuel | paper fuel | no success |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (pn, pt, pf) = r
            .paper
            .map_or(("-".into(), "-".into(), "-".into()), |(n, t, f)| {
                (format!("{n:.2}"), format!("{t:.0}"), format!("{f:.1}"))
            });
        let (n, t, f) = r.means_shown();
        s.push_str(&format!(
            "| {} | {} | {n} | {pn} | {t} | {pt} | {f} | {pf} | {} |\n",
            r.scenario, r.mode, r.no_success
        ));
    }
    let max = rows.iter().map(|r| r.success_by.len()).max().unwrap_or(0);
    if max > 0 {
        s.push_str("\nShare of runs that succeeded with N UAVs or fewer:\n\n| scenario | mode |");
        for n in 1..=max {
            s.push_str(&format!(" N={n} |"));
        }
        s.push_str("\n|---|---|");
        s.push_str(&"---|".repeat(max));
        s.push('\n');
        for r in rows {
            s.push_str(&format!("| {} | {} |", r.scenario, r.mode));
            for x in &r.success_by {
                s.push_str(&format!(" {:.0}% |", x * 100.0));
            }
            s.push('\n');
        }
    }
    s
}

/// The table as CSV, one row per scenario and mode, with the shares per N.
pub fn csv(rows: &[Row]) -> String {
    let max = rows.first().map_or(0, |r| r.min_share.len());
    let mut s = String::from(
        "scenario,mode,runs,mean_min_uavs,std_min_uavs,mean_time_s,mean_fuel,no_success,paper_min_uavs,paper_time_s,paper_fuel",
    );
    for n in 1..=max {
        s.push_str(&format!(",min_is_{n}"));
    }
    s.push('\n');
    for r in rows {
        let (pn, pt, pf) = r.paper.map_or(
            (String::new(), String::new(), String::new()),
            |(n, t, f)| (n.to_string(), t.to_string(), f.to_string()),
        );
        s.push_str(&format!(
            "{},{},{},{:.4},{:.4},{:.1},{:.2},{},{},{},{}",
            r.scenario,
            r.mode,
            r.runs,
            r.mean_min_uavs,
            r.std_min_uavs,
            r.mean_time_s,
            r.mean_fuel,
            r.no_success,
            pn,
            pt,
            pf
        ));
        for x in &r.min_share {
            s.push_str(&format!(",{x:.3}"));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(run: u32, n: Option<u8>, ticks: u32, fuel: u32) -> RunResult {
        RunResult {
            run,
            min_uavs: n,
            ticks,
            fuel,
            uav_ticks: 0,
        }
    }

    #[test]
    fn summaries_leave_failed_runs_out_of_the_means() {
        // Minimums 2, 3, 4 and one failure: mean 3, sample sd 1; times
        // 100, 200, 300 ticks = 300, 600, 900 s, mean 600 s; fuel mean 200.
        let runs = [
            r(1, Some(2), 100, 100),
            r(2, Some(3), 200, 200),
            r(3, Some(4), 300, 300),
            r(4, None, 0, 0),
        ];
        let row = summarise("S1", Mode::Sync, 5, &runs);
        assert_eq!(row.mean_min_uavs, 3.0);
        assert_eq!(row.std_min_uavs, 1.0);
        assert_eq!(row.mean_time_s, 600.0);
        assert_eq!(row.mean_fuel, 200.0);
        assert_eq!(row.no_success, 1);
        assert_eq!(row.min_share, vec![0.0, 0.25, 0.25, 0.25, 0.0]);
        assert_eq!(row.success_by, vec![0.0, 0.25, 0.5, 0.75, 0.75]);
        assert_eq!(row.paper, Some((2.95, 3871.0, 274.6)));
    }

    #[test]
    fn the_markdown_rows_show_the_means_and_a_dash_for_none() {
        let ok = summarise("S1", Mode::Sync, 3, &[r(1, Some(2), 100, 150)]);
        let none = summarise("S9", Mode::NonSync, 3, &[r(1, None, 0, 0)]);
        let md = markdown(&[ok, none]);
        let want = "| S1 | sync | 2.00 (0.00) | 2.95 | 300 | 3871 | 150.0 | 274.6 | 0 |\n";
        assert!(md.contains(want), "{md}");
        assert!(md.contains("| S9 | nonsync | - (0.00) | - | - | - | - | - | 1 |\n"));
    }
}
