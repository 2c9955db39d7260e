//! The flags every fleet process takes (feature `cli`): which run, which
//! map, how big the fleet is, the emulated radio, and how it is told to
//! stop. Each process crate flattens [`ProcessArgs`] into its own `RunArgs`
//! and adds what is its alone; [`ProcessArgs::to_args`] gives the flags
//! back, for `launch` to spawn a child with.

use crate::Scenario;
use crate::model::types::Cell;
use crate::radio::{LinkModel, Radio};
use std::path::PathBuf;

/// See the module doc.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct ProcessArgs {
    /// The run id: every key is under `fleet/<run>/`.
    #[arg(long)]
    pub run: String,
    /// S1..S6, or a path to a scenario .toml file.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    /// Number of UAVs (ids 0..N).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub uavs: u16,
    /// The emulated radio between the base and the drones (docs/radio.md).
    /// The base and the drones need its `seed` in the file (launch writes it).
    #[arg(long, value_name = "FILE")]
    pub radio: Option<PathBuf>,
    /// Treat end of file on stdin as a stop request (set by `launch`).
    #[arg(long)]
    pub watch_stdin: bool,
}

impl ProcessArgs {
    /// The flags as command-line arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = vec![
            "--run".to_string(),
            self.run.clone(),
            "--scenario".into(),
            self.scenario.clone(),
            "--uavs".into(),
            self.uavs.to_string(),
        ];
        if let Some(p) = &self.radio {
            v.push("--radio".into());
            v.push(p.display().to_string());
        }
        if self.watch_stdin {
            v.push("--watch-stdin".into());
        }
        v
    }

    /// The run id checked and the scenario loaded.
    pub fn scenario(&self) -> Result<Scenario, String> {
        crate::net::keys::check_run_id(&self.run).map_err(|e| e.to_string())?;
        Scenario::load(&self.scenario).map_err(|e| e.to_string())
    }

    /// The radio settings, read and checked, if `--radio` was given.
    pub fn radio_settings(&self) -> Result<Option<Radio>, String> {
        self.radio
            .as_deref()
            .map(|p| Radio::load(p).map_err(|e| e.to_string()))
            .transpose()
    }

    /// The radio as the base or a drone applies it (its file must give the
    /// seed), for a base at `base`.
    pub fn link_model(&self, base: Cell) -> Result<Option<LinkModel>, String> {
        match (self.radio_settings()?, &self.radio) {
            (Some(r), Some(p)) => r
                .link_model(base, &p.display().to_string())
                .map(Some)
                .map_err(|e| e.to_string()),
            _ => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        a: ProcessArgs,
    }

    #[test]
    fn the_flags_round_trip_and_are_checked() {
        let dir = std::env::temp_dir().join(format!("process-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (seeded, unseeded) = (dir.join("seeded.toml"), dir.join("unseeded.toml"));
        std::fs::write(&seeded, "seed = 4\n[latency]\nfixed = 1\n").unwrap();
        std::fs::write(&unseeded, "[latency]\nfixed = 1\n").unwrap();
        let a = ProcessArgs {
            run: "r-9".into(),
            scenario: "S2".into(),
            uavs: 5,
            radio: Some(seeded),
            watch_stdin: true,
        };
        let argv = std::iter::once("x".to_string()).chain(a.to_args());
        assert_eq!(Wrap::try_parse_from(argv).unwrap().a, a);
        assert_eq!(a.scenario().unwrap().name, "S2");
        let base = Cell::new(0, 4);
        let m = a.link_model(base).unwrap().unwrap();
        assert_eq!((m.seed, m.radio.latency.fixed, m.base), (4, 1, base));
        let no_seed = ProcessArgs {
            radio: Some(unseeded),
            ..a.clone()
        };
        assert_eq!(no_seed.radio_settings().unwrap().unwrap().seed, None);
        let e = no_seed.link_model(base).unwrap_err();
        assert!(e.contains("needs the radio's seed"), "{e}");
        let absent = ProcessArgs {
            radio: Some(dir.join("absent.toml")),
            ..a.clone()
        };
        assert!(absent.link_model(base).unwrap_err().contains("absent.toml"));
        let bad_run = ProcessArgs {
            run: "a b".into(),
            ..a.clone()
        };
        assert!(bad_run.scenario().is_err());
        let none = ProcessArgs { radio: None, ..a };
        assert_eq!(none.link_model(base), Ok(None));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
