//! `launch scenarios`: the six shipped scenarios' initial conditions, or a
//! generated scenario written out.

use crate::figure::{self, Snapshot};
use anyhow::{Context, Result};
use messages::Scenario;
use messages::model::generate;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `launch scenarios`: the six shipped scenarios, or a generated one.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenariosArgs {
    /// Draw the initial conditions into this PNG (like the paper's Fig. 9):
    /// the six shipped scenarios, or the generated one.
    #[arg(long, value_parser = crate::cli::picture)]
    pub figure: Option<PathBuf>,
    /// Generate a scenario on a square map of `--size` cells (a lake,
    /// ridges, the base on the border, `--fires` fires on forest).
    #[arg(long, requires_all = ["size", "fires"])]
    pub generate: bool,
    /// Side of the generated map (8..=64).
    #[arg(long, requires = "generate")]
    pub size: Option<u8>,
    /// Fires burning at state 0 in the generated scenario.
    #[arg(long, requires = "generate", value_parser = clap::value_parser!(u16).range(1..))]
    pub fires: Option<u16>,
    /// Seed of the generated scenario: the same seed gives the same file.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0,
        requires = "generate"
    )]
    pub seed: u64,
    /// Write the generated scenario here (default: standard output).
    #[arg(long, requires = "generate", value_parser = crate::cli::out_file)]
    pub out: Option<PathBuf>,
}

pub fn scenarios_cmd(a: &ScenariosArgs) -> Result<ExitCode> {
    if let (true, Some(side), Some(fires)) = (a.generate, a.size, a.fires) {
        let s = generate_one(a, side, fires)?;
        if let Some(path) = &a.figure {
            let panels = vec![(s.name.clone(), initial(&s))];
            figure::draw_panels(path, &s.map, &s.description, &panels)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    let all = Scenario::all_builtin();
    for s in &all {
        let fires: Vec<String> = s
            .fires
            .iter()
            .map(|f| format!("{} {}", f.cell, f.intensity))
            .collect();
        println!("{}: {} ({})", s.name, fires.join(", "), s.description);
    }
    if let Some(path) = &a.figure {
        let panels: Vec<(String, Snapshot)> =
            all.iter().map(|s| (s.name.clone(), initial(s))).collect();
        figure::draw_panels(
            path,
            &all[0].map,
            "Initial conditions of the six scenarios",
            &panels,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// The generated scenario, written to `--out` (with a line about it on
/// stderr) or to stdout.
fn generate_one(a: &ScenariosArgs, side: u8, fires: u16) -> Result<Scenario> {
    let spec = generate::Spec {
        side,
        fires,
        seed: a.seed,
    };
    let s = generate::generate(spec)?;
    let text = generate::to_toml(&s);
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
    Ok(s)
}

/// A scenario's state 0, as a figure panel.
fn initial(s: &Scenario) -> Snapshot {
    let fires: Vec<_> = s.fires.iter().map(|f| (f.cell, f.intensity)).collect();
    Snapshot::initial(&s.map, &fires)
}

/// Writes a file so that a reader never sees half of it: a temporary file
/// beside it, then a rename.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
