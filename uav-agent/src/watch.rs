//! The shell's watch over a long synthesis: a progress bar (goals done, of
//! how many) on stderr once the work has taken a second, and a stop on
//! ctrl-c or SIGTERM, checked between goals.
//!
//! [`Stop::install`] catches SIGINT and SIGTERM while synthesis runs; after
//! [`Stop::release`] a signal has its default effect again (the process
//! ends), so a command is never left deaf to ctrl-c.

use crate::work::Watch;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The signal flags of one process.
#[derive(Debug, Clone)]
pub struct Stop {
    /// The signal that arrived (0: none yet).
    signal: Arc<AtomicUsize>,
    /// Once set, a signal takes its default action instead.
    released: Arc<AtomicBool>,
}

impl Stop {
    /// Catches SIGINT and SIGTERM until [`Stop::release`].
    pub fn install() -> std::io::Result<Stop> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let stop = Stop {
            signal: Arc::new(AtomicUsize::new(0)),
            released: Arc::new(AtomicBool::new(false)),
        };
        for sig in [SIGINT, SIGTERM] {
            signal_hook::flag::register_conditional_default(sig, Arc::clone(&stop.released))?;
            signal_hook::flag::register_usize(sig, Arc::clone(&stop.signal), sig as usize)?;
        }
        Ok(stop)
    }

    /// A stop that no signal sets (tests, or a caller with its own flag).
    pub fn never() -> Stop {
        Stop {
            signal: Arc::new(AtomicUsize::new(0)),
            released: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Whether a signal has arrived.
    pub fn stopped(&self) -> bool {
        self.signal.load(Ordering::Relaxed) != 0
    }

    /// The shell's exit code for the signal that arrived: 130 for SIGINT,
    /// 143 for SIGTERM (128 + the signal number).
    pub fn exit_code(&self) -> u8 {
        match self.signal.load(Ordering::Relaxed) {
            0 => 130,
            s => (128 + s).min(255) as u8,
        }
    }

    /// From now on a signal ends the process as it would by default.
    pub fn release(&self) {
        self.released.store(true, Ordering::Relaxed);
    }

    /// Catches the signals again (into this stop's flag) after a release,
    /// for a caller that handles them itself from then on (a server that
    /// stops on ctrl-c): the default effect would end the process first.
    pub fn rearm(&self) {
        self.released.store(false, Ordering::Relaxed);
    }
}

/// A [`Watch`] with a progress bar, stopped by a [`Stop`] or by a flag.
#[derive(Debug)]
pub struct Progress {
    label: String,
    started: Instant,
    stop: Option<Stop>,
    flag: Option<Arc<AtomicBool>>,
    bar: Mutex<Option<indicatif::ProgressBar>>,
}

impl Progress {
    /// A bar labelled `label` (e.g. "synthesizing rh controllers").
    pub fn new(label: impl Into<String>, stop: Option<Stop>) -> Progress {
        Progress {
            label: label.into(),
            started: Instant::now(),
            stop,
            flag: None,
            bar: Mutex::new(None),
        }
    }

    /// Also stops when `flag` is set (a caller's own signal flag).
    pub fn with_flag(mut self, flag: Arc<AtomicBool>) -> Progress {
        self.flag = Some(flag);
        self
    }

    /// Clears the bar, if it was shown.
    pub fn finish(&self) {
        let bar = self
            .bar
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(b) = bar.as_ref() {
            b.finish_and_clear();
        }
    }
}

impl Watch for Progress {
    fn progress(&self, done: usize, total: usize) {
        if self.started.elapsed() < Duration::from_secs(1) {
            return;
        }
        let mut bar = self
            .bar
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let b = bar.get_or_insert_with(|| {
            // indicatif draws on stderr, and not at all when it is no terminal.
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:30}] {pos}/{len} goals, {elapsed}, ~{eta} left",
                )
                .expect("the template is valid")
                .progress_chars("=> "),
            );
            b.set_message(self.label.clone());
            b
        });
        b.set_position(done as u64);
    }

    fn cancelled(&self) -> bool {
        self.stop.as_ref().is_some_and(Stop::stopped)
            || self
                .flag
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
