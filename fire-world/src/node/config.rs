//! The world process's configuration, and the mission it names in the
//! trace header and the log.

use super::MAX_REFUSALS;
use crate::trace::Header;
use messages::Scenario;
use messages::node::{MOVE_WAIT, START_TIMEOUT, WORLD_RESUME_WAIT, resend_for};
use std::path::PathBuf;
use std::time::Duration;

/// The world process's configuration.
#[derive(Debug, Clone)]
pub struct WorldConfig {
    pub run: String,
    pub scenario: Scenario,
    pub uavs: u16,
    pub seed: u64,
    /// Names written in the trace header (the base's mode, the agents'
    /// controller family), as `launch sim` writes them.
    pub mode: String,
    pub controller: String,
    /// Write the trace (as `Effect::Trace`).
    pub trace: bool,
    /// Paced mode: a tick every this many ms. `None` = lockstep.
    pub tick_ms: Option<u64>,
    /// Base replicas whose tokens tick 0 waits for (all of them, so that
    /// none misses the start; a resumed world waits for one).
    pub bases: u8,
    pub start_timeout: Duration,
    pub resend: Duration,
    pub move_wait: Duration,
    pub max_refusals: u32,
    /// A progress line every this many ticks (0 = none).
    pub progress_every: u32,
    /// The radio the base and drones emulate, for the trace header (the
    /// world's frames are not radioed: they are the drones' own senses).
    pub radio: Option<messages::radio::Radio>,
    /// The log file to append every closed tick to (none: no log).
    pub log: Option<PathBuf>,
    /// See [`WORLD_RESUME_WAIT`].
    pub resume_wait: Duration,
    /// End the run at the first state from which success is impossible
    /// (fuel below `min_fuel`: fuel never rises), as `launch sim`'s
    /// experiments do: that state is traced and the result given, but its
    /// frame is not sent and the world does not linger. Off by default: the
    /// fleet runs to the end.
    pub stop_when_lost: bool,
    /// A recorder watches: every state goes to it, in batches
    /// ([`messages::node::Batch`]).
    pub record: bool,
}

impl WorldConfig {
    /// DESIGN's defaults: lockstep, waiting for everyone, a progress line per tick.
    pub fn new(run: &str, scenario: Scenario, uavs: u16, seed: u64) -> WorldConfig {
        WorldConfig {
            run: run.to_string(),
            scenario,
            uavs,
            seed,
            mode: "sync".into(),
            controller: "whole".into(),
            trace: false,
            tick_ms: None,
            bases: 1,
            start_timeout: START_TIMEOUT,
            resend: resend_for(uavs),
            move_wait: messages::node::scaled(MOVE_WAIT, uavs),
            max_refusals: MAX_REFUSALS,
            progress_every: 1,
            radio: None,
            log: None,
            resume_wait: WORLD_RESUME_WAIT,
            stop_when_lost: false,
            record: false,
        }
    }

    /// The mission as the log's header names it: the trace header's JSON.
    pub fn mission(&self) -> String {
        self.header().json()
    }

    /// The trace header, the same as `launch sim` writes for this mission.
    pub fn header(&self) -> Header {
        Header::new(
            &self.scenario,
            self.uavs,
            &self.mode,
            self.seed,
            &self.controller,
            self.radio.clone(),
        )
    }
}
