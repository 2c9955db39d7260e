//! What a fleet's processes are started with: the binaries, the run id,
//! the files they share, and each one's command line, built from the
//! process crates' own flag structs.

use crate::fleet::args::FleetArgs;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// The binaries a fleet runs, looked for next to `launch` itself.
pub const BINARIES: [&str; 3] = ["fire-world", "base-station", "uav-agent"];

/// Overrides the folder the binaries are looked for in.
pub const BIN_DIR_ENV: &str = "FLEET_BIN_DIR";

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

/// A fresh run id: process id and clock, so two fleets never share keys.
pub fn fresh_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("f{}-{nanos:x}", std::process::id())
}

/// The children's command lines (without Zenoh flags), built from the
/// process crates' own flag structs.
#[derive(Debug)]
pub struct Plan {
    pub world: Vec<String>,
    /// One per base replica.
    pub bases: Vec<Vec<String>>,
    pub uav: Vec<Vec<String>>,
    /// One per host (none peer to peer): `launch router ...`.
    pub routers: Vec<Vec<String>>,
}

impl Plan {
    /// The command line of a process.
    pub fn of(&self, role: crate::fleet::role::Role) -> &[String] {
        use crate::fleet::role::Role;
        match role {
            Role::World => &self.world,
            Role::Base(k) => &self.bases[usize::from(k)],
            Role::Uav(i) => &self.uav[usize::from(i)],
            Role::Router(h) => &self.routers[usize::from(h)],
        }
    }
}

/// The files the children read: the controllers and, with a radio, its
/// settings with the seed written in.
#[derive(Debug)]
pub struct Shared<'a> {
    pub controllers: &'a Path,
    pub radio: Option<&'a Path>,
    pub state_dir: Option<&'a Path>,
}

pub fn plan(a: &FleetArgs, run: &str, scenario_arg: &str, files: &Shared, every: u32) -> Plan {
    // What every process is told alike.
    let process = fleet_runtime::process::ProcessArgs {
        // A recording needs every state and every tick's goals.
        recorded: a.record.any(),
        ..fleet_runtime::process::ProcessArgs::launched(
            run,
            scenario_arg,
            a.mission.uavs,
            files.radio.map(Path::to_path_buf),
        )
    };
    let world = fire_world::cli::RunArgs {
        process: process.clone(),
        seed: a.mission.seed,
        mode: a.mode_name().to_string(),
        controller: a.mission.controller.flag(),
        overrides: a.mission.overrides,
        tick_ms: a.tick_ms,
        trace: a.trace.clone(),
        start_timeout_ms: a.start_timeout_s * 1000,
        progress_every: every,
        bases: a.mission.bases,
        state_dir: files.state_dir.map(Path::to_path_buf),
    };
    let with_run = |args: Vec<String>| std::iter::once("run".to_string()).chain(args).collect();
    let bases = (0..a.mission.bases)
        .map(|replica| {
            with_run(
                base_station::cli::RunArgs {
                    process: process.clone(),
                    mode: a.mission.mode,
                    replica,
                }
                .to_args(),
            )
        })
        .collect();
    let uav = messages::UavId::fleet(a.mission.uavs)
        .map(|messages::UavId(id)| {
            with_run(
                uav_agent::cli::RunArgs {
                    process: process.clone(),
                    id,
                    controller: a.mission.controller,
                    mode: a.mission.mode,
                    controllers: Some(files.controllers.to_path_buf()),
                }
                .to_args(),
            )
        })
        .collect();
    let routers = (0..a.hosts())
        .map(|host| {
            let r = fleet_runtime::router::RouterArgs {
                run: run.to_string(),
                uavs: a.mission.uavs,
                host,
                watch_stdin: true,
            };
            std::iter::once("router".to_string())
                .chain(r.to_args())
                .collect()
        })
        .collect();
    Plan {
        world: with_run(world.to_args()),
        bases,
        uav,
        routers,
    }
}

/// A file removed when the run is over, however it ends.
#[derive(Debug)]
pub struct TempFile(pub PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[cfg(test)]
mod tests {
    /// The world's `--mode` and `--controller` take every mode and family
    /// launch passes it, spelt as the trace header and the simulator
    /// spell them.
    #[test]
    fn the_world_takes_every_mode_and_family_by_their_names() {
        use clap::ValueEnum;
        let modes: Vec<&str> = [base_station::Mode::Sync, base_station::Mode::NonSync]
            .map(|m| m.name())
            .to_vec();
        assert_eq!(modes, fire_world::cli::MODES);
        let families: Vec<String> = uav_agent::controllers::ControllerKind::value_variants()
            .iter()
            .map(|k| k.flag())
            .collect();
        assert_eq!(families, fire_world::cli::CONTROLLERS);
    }
}
