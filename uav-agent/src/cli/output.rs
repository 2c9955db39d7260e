//! What `uav-agent synthesize` writes: the summary table, the JSON report
//! and the slugs specs; and the families it writes them of ([`FamilyArg`],
//! [`Made`]), which `synthesize` makes. The lower of the two modules: it
//! uses nothing of `synthesize`.

use crate::error::Result;
use crate::rh::region_spec;
use crate::slugs::{self, Expected};
use crate::solver::solve;
use crate::spec::{Inputs, Poses, UavSpec};
use crate::synth::{GameReport, RhFamily, WholeFamily};
use crate::work::par_map;
use clap::ValueEnum;
use messages::{Map, Water};
use serde::Serialize;
use std::path::{Path, PathBuf};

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

/// A family's name in the table, the report and the slugs folders.
pub(super) fn family_name(f: FamilyArg) -> &'static str {
    match f {
        FamilyArg::Whole => "whole",
        FamilyArg::RhStrict => "rh-strict",
        FamilyArg::RhReach => "rh-reach",
        FamilyArg::Rh | FamilyArg::All => "rh",
    }
}

/// A family as synthesis made it.
pub(super) enum Made {
    Whole(WholeFamily),
    Rh(RhFamily),
}

impl Made {
    pub(super) fn reports(&self) -> &[GameReport] {
        match self {
            Made::Whole(w) => &w.reports,
            Made::Rh(r) => &r.reports,
        }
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
pub(super) struct Report<'a> {
    pub(super) scenario: &'a str,
    pub(super) map_checksum: String,
    pub(super) threads: usize,
    pub(super) runs: usize,
    pub(super) families: &'a [FamilyRow],
    pub(super) games: Vec<&'a GameReport>,
}

pub(super) fn print_table(rows: &[FamilyRow], runs: usize, threads: usize) {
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
pub(super) fn emit_slugs(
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
