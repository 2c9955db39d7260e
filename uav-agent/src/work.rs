//! How synthesis work is run: shared out on worker threads (rayon), watched
//! for progress and cancellation, and timed by a clock the caller passes in.
//! Used by the families ([`crate::synth`]), Algorithm 2 ([`crate::rh`]) and
//! the verifier's runs.

use crate::error::{Error, Result};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Where synthesis reads the time for its reports. The library never reads
/// the wall clock itself; the CLI passes one in.
pub trait Clock: Sync {
    fn now(&self) -> Duration;
}

/// A clock that always reads zero (tests, and callers that need no times).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now(&self) -> Duration {
        Duration::ZERO
    }
}

/// What watches a long synthesis: told of each goal done, asked between
/// goals whether to stop. A stop makes synthesis return
/// [`Error::Cancelled`] within one goal's time, with nothing half made.
pub trait Watch: Sync {
    /// `done` of `total` goals are synthesized.
    fn progress(&self, done: usize, total: usize);
    fn cancelled(&self) -> bool;
}

/// Watches nothing and never stops.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwatched;

impl Watch for Unwatched {
    fn progress(&self, _: usize, _: usize) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// `f` over `items` on `workers` threads, results in item order; stops
/// between items when `watch` says so.
pub fn par_map_watched<T: Sync, R: Send>(
    items: &[T],
    workers: usize,
    watch: &dyn Watch,
    f: impl Fn(&T) -> R + Sync,
) -> Result<Vec<R>> {
    let done = AtomicUsize::new(0);
    let total = items.len();
    let out = par_map(items, workers, |item| {
        if watch.cancelled() {
            return None;
        }
        let r = f(item);
        watch.progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        Some(r)
    });
    if watch.cancelled() {
        return Err(Error::Cancelled);
    }
    out.into_iter().map(|r| r.ok_or(Error::Cancelled)).collect()
}

/// Worker threads: every core the machine offers, up to a sane bound.
pub fn workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(16))
}

/// `f` over `items` on `workers` threads (a rayon pool of that size),
/// results in item order whatever the scheduling. A panic in `f` is raised
/// again on the caller's thread.
pub fn par_map<T: Sync, R: Send>(
    items: &[T],
    workers: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    if workers <= 1 || items.len() <= 1 {
        return items.iter().map(&f).collect();
    }
    match rayon::ThreadPoolBuilder::new()
        .num_threads(workers.min(items.len()))
        .build()
    {
        Ok(pool) => pool.install(|| items.par_iter().map(&f).collect()),
        // No threads to be had: the same results, on this one.
        Err(_) => items.iter().map(&f).collect(),
    }
}
