//! Where `launch` gets its controllers: the controller cache, with a
//! progress bar and a stop on ctrl-c or SIGTERM while synthesis runs.

use anyhow::Result;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use uav_agent::cache::{self, CacheArgs};
use uav_agent::controllers::{ControllerKind, Controllers};
use uav_agent::watch::{Progress, Stop};

/// The stops released after synthesis: their signals have their default
/// effect again, until a caller that handles them itself re-arms them.
static RELEASED: std::sync::Mutex<Vec<Stop>> = std::sync::Mutex::new(Vec::new());

/// From now on ctrl-c and SIGTERM are the caller's to handle (the live
/// view's server waits for them): no released stop ends the process first.
pub fn handle_signals_here() {
    for s in RELEASED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .iter()
    {
        s.rearm();
    }
}

/// Exits the process the way the shell reports a signal (130 or 143).
fn exit_cancelled(stop: &Stop) -> ! {
    eprintln!("launch: interrupted; synthesis stopped, nothing cached");
    std::process::exit(i32::from(stop.exit_code()))
}

/// The controllers of `kind` for `map`, made at most once per process and
/// taken from the cache when it holds them. A signal during synthesis ends
/// the process (exit 130 or 143) with no cache entry written.
pub fn controllers(
    map: &messages::Map,
    kind: ControllerKind,
    flags: &CacheArgs,
) -> Result<Arc<Controllers>> {
    if let Some(c) = uav_agent::controllers::made_before(map, kind) {
        return Ok(c);
    }
    let stop = Stop::install()?;
    let watch = Progress::new(
        format!("synthesizing {} controllers", kind.name()),
        Some(stop.clone()),
    );
    let made = cache::controllers(
        map,
        kind,
        flags.dir().as_deref(),
        uav_agent::synth::workers(),
        &watch,
    );
    watch.finish();
    stop.release();
    RELEASED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .push(stop.clone());
    let (c, outcome) = match made {
        Err(uav_agent::Error::Cancelled) => exit_cancelled(&stop),
        r => r?,
    };
    if let Some(line) = outcome.notice() {
        eprintln!("launch: {line}");
    }
    Ok(uav_agent::controllers::keep(map, kind, c))
}

/// For `launch fleet`: the controllers and the artifact file the agents
/// read (the cache entry, or `fallback` written when the cache is off).
/// Stops when `interrupted` is set (the fleet's own signal flag).
pub fn fleet_controllers(
    map: &messages::Map,
    kind: ControllerKind,
    flags: &CacheArgs,
    interrupted: Arc<AtomicBool>,
    fallback: &std::path::Path,
) -> Result<(Arc<Controllers>, std::path::PathBuf), uav_agent::Error> {
    let watch = Progress::new(format!("synthesizing {} controllers", kind.name()), None)
        .with_flag(interrupted);
    let (c, outcome) = cache::controllers(
        map,
        kind,
        flags.dir().as_deref(),
        uav_agent::synth::workers(),
        &watch,
    )?;
    watch.finish();
    if let Some(line) = outcome.notice() {
        eprintln!("launch: {line}");
    }
    let path = match outcome.path() {
        Some(p) => p.to_path_buf(),
        None => {
            uav_agent::artifact::save(fallback, map, &c.tables())?;
            fallback.to_path_buf()
        }
    };
    Ok((c, path))
}
