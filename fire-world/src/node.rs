//! The world process's core: the lockstep clock of DESIGN 6, sans I/O.
//!
//! How it works: [`WorldNode`] owns a [`World`] and drives it from events
//! (see `messages::node`). It waits (bounded) for the base's and every
//! UAV's liveliness token, then opens tick 0. Each tick it publishes the
//! frame of state t and collects one valid Move per slot (the slot is the
//! sender's key `uav/<i>/move`). A tick closes when every UAV that is
//! online has a valid Move, or is held; then the world applies the moves
//! and opens the next tick. Everything is idempotent by tick number:
//!
//! - the frame is re-published every `resend` until the tick closes
//!   (Zenoh drops puts silently while a link is down);
//! - a Move for an earlier tick is a harmless duplicate: counted, ignored;
//! - a second Move for a slot that already has one is ignored;
//! - an invalid Move (wrong tick, wrong sender, illegal, water rule) is
//!   refused with its reason, counted as a fault of the slot, and the world
//!   keeps waiting for a valid one, so a forged Move cannot pre-empt the
//!   real agent's; after `max_refusals` refusals of Moves for this tick and
//!   slot, or `move_wait` without a valid Move from a live UAV, the slot
//!   holds;
//! - bytes that do not decode are counted and dropped.
//!
//! The world is the authority on who is online: a UAV whose token goes
//! away is lost (not waited for; shown offline in the next frames, so the
//! base allocates without it); a token that comes back brings it online
//! again at its last state. Paced mode (`tick_ms`) closes a tick at its
//! deadline instead, counting a missed tick for each live UAV without a
//! valid Move.
//!
//! With a log (`WorldConfig::log`, [`crate::log`]) the world appends each
//! closed tick's Moves before it publishes the next frame (a write-ahead
//! log), and [`WorldNode::resume`] re-creates a killed world from it: the
//! world, its engine-failure stream and its counters exactly as they were
//! after the last closed tick; the trace is written again from state 0. A
//! resumed world waits (at most `resume_wait`) for the base and the UAVs
//! that were online, then re-opens the tick that was open: the base and
//! the drones answer it from their caches, or afresh if they never saw it.
//!
//! The node writes the trace (the header and `trace::frame_lines`, as the
//! simulator does) and JSON lines for the supervisor on stdout: see
//! [`WorldLine`] and docs/fleet.md.
//!
//! Layout: this file is the clock (start, open, close, finish a tick, the
//! timer); `config` the [`WorldConfig`] and the mission it names; `inbox`
//! what arrives (Moves checked, liveliness); `resume` the restart from the
//! log; `lines` the stdout lines; `tests` the core under faults.

mod config;
mod inbox;
mod lines;
mod resume;

pub use config::WorldConfig;
pub use lines::{FleetResult, WorldLine};
pub use resume::ResumeError;
use resume::Resumed;

use crate::log::{self, Counters, Entry, LogHeader, TickEntry};
use crate::trace;
use crate::world::World;
use messages::node::{Command, Event, Node};
use messages::wire::uav_to_world::Move;
use messages::wire::view::WorldView;
use messages::wire::world_to_all::WorldTick;
use messages::{Tick, UavId, WIRE_VERSION, encode, net::keys};
use std::time::Duration;

/// How often a frame is re-published while its tick is open. Long against
/// a lockstep tick on loopback (about a millisecond), so it costs nothing
/// when no message is lost; short against the lease, so a message lost
/// while a link was down costs at most this much.
pub const RESEND: Duration = Duration::from_millis(100);

/// How long the world waits for the base and every UAV before tick 0:
/// 50 debug-built agent processes starting on 2 cores take several seconds.
pub const START_TIMEOUT: Duration = Duration::from_secs(60);

/// Lockstep: how long a live UAV may take to send a valid Move before it
/// holds for that tick. A frozen process loses its token after about one
/// lease (1 s), so this only bounds a live but stuck agent.
pub const MOVE_WAIT: Duration = Duration::from_secs(5);

/// Refusals in one tick, of Moves for that tick and slot, after which the
/// slot holds: an agent that keeps sending an invalid Move (its re-sends
/// every `RESEND`) costs the fleet 1.6 s, not `MOVE_WAIT` per tick.
pub const MAX_REFUSALS: u32 = 16;

/// How long a world resumed from its log waits for the base and the UAVs
/// that were online before it re-opens its tick without them. Their tokens
/// come with the subscription's history, within milliseconds when they are
/// up; a peer that is down too is not waited for long.
pub const RESUME_WAIT: Duration = Duration::from_secs(5);

/// After the last frame, how long it is re-sent while peers are still up.
pub const LINGER: Duration = Duration::from_secs(2);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Waiting,
    Ticking,
    Lingering { until: Duration },
    Finished,
}

/// The world process's core (see the module doc).
#[derive(Debug)]
pub struct WorldNode {
    cfg: WorldConfig,
    world: World,
    phase: Phase,
    /// Tokens present now, by slot; and the base's.
    online: Vec<bool>,
    base_present: bool,
    frame: WorldTick,
    frame_bytes: Vec<u8>,
    tick_key: String,
    /// This tick: valid Moves, refusals, held slots.
    moves: Vec<Option<Move>>,
    refusals: Vec<u32>,
    held: Vec<bool>,
    opened_at: Duration,
    last_sent: Duration,
    started_at: Duration,
    /// Counters for the result (and the log).
    counters: Counters,
    latencies_us: Vec<u32>,
    first_tick_at: Option<Duration>,
    result: Option<FleetResult>,
    start_error: Option<String>,
    /// Set when resumed from a log: who to wait for, what to say at start.
    resumed: Option<Resumed>,
    /// The tick this process opened first (ticks per second count from it).
    first_tick: u32,
}

impl WorldNode {
    pub fn new(cfg: WorldConfig) -> WorldNode {
        let n = usize::from(cfg.uavs);
        let mut world = World::new(&cfg.scenario, cfg.uavs, cfg.seed);
        for i in UavId::fleet(cfg.uavs) {
            world.set_online(i, false);
        }
        WorldNode {
            tick_key: keys::tick(&cfg.run),
            world,
            phase: Phase::Waiting,
            online: vec![false; n],
            base_present: false,
            frame: WorldTick {
                wire_version: WIRE_VERSION,
                tick: Tick(0),
                uavs: Vec::with_capacity(n),
                burning: Vec::new(),
                fuel: 0,
                done: false,
            },
            frame_bytes: Vec::new(),
            moves: vec![None; n],
            refusals: vec![0; n],
            held: vec![false; n],
            opened_at: Duration::ZERO,
            last_sent: Duration::ZERO,
            started_at: Duration::ZERO,
            counters: Counters::new(cfg.uavs),
            latencies_us: Vec::new(),
            first_tick_at: None,
            result: None,
            start_error: None,
            resumed: None,
            first_tick: 0,
            cfg,
        }
    }

    /// Times this world was started again from its log, this one included.
    pub fn restarts(&self) -> u32 {
        self.counters.restarts
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The result, once the run has ended or was stopped.
    pub fn result(&self) -> Option<&FleetResult> {
        self.result.as_ref()
    }

    /// Why the run could not start, if it could not.
    pub fn start_error(&self) -> Option<&str> {
        self.start_error.as_deref()
    }

    pub fn is_finished(&self) -> bool {
        self.phase == Phase::Finished
    }

    fn alive_count(&self) -> u8 {
        self.online.iter().filter(|&&o| o).count() as u8
    }

    /// The run cannot start: said on stdout, kept for [`WorldNode::start_error`].
    fn start_failed(&mut self, message: String, out: &mut Vec<Command>) {
        Self::line(
            out,
            &WorldLine::Error {
                message: message.clone(),
            },
        );
        self.start_error = Some(message);
    }

    fn line(out: &mut Vec<Command>, line: &WorldLine) {
        let text = serde_json::to_string(line).expect("world lines are plain data");
        out.push(Command::Stdout(text));
    }

    fn everyone_here(&self) -> bool {
        let uavs = match &self.resumed {
            Some(r) => (0..self.online.len()).all(|i| self.online[i] || !r.expect[i]),
            None => self.online.iter().all(|&o| o),
        };
        uavs && (self.base_present || !self.cfg.wait_for_base)
    }

    fn start(&mut self, now: Duration, out: &mut Vec<Command>) {
        self.phase = Phase::Ticking;
        self.first_tick_at = Some(now);
        self.first_tick = self.world.tick().0;
        Self::line(
            out,
            &WorldLine::Started {
                uavs: self.cfg.uavs,
            },
        );
        if let Some(r) = self.resumed.as_mut() {
            // The trace file was made anew: states 0..T again, then on.
            if self.cfg.trace {
                out.push(Command::Trace(std::mem::take(&mut r.trace)));
            }
        } else if self.cfg.trace {
            out.push(Command::Trace(self.cfg.header().line()));
        }
        self.open_tick(now, out);
    }

    /// Opens the current tick: step (1), publish the frame, trace it.
    fn open_tick(&mut self, now: Duration, out: &mut Vec<Command>) {
        self.world.begin_tick_into(&mut self.frame);
        self.frame_bytes = encode(&self.frame);
        out.push(Command::Publish {
            key: self.tick_key.clone(),
            bytes: self.frame_bytes.clone(),
        });
        if self.cfg.trace {
            let mut text = String::new();
            trace::frame_lines(&self.frame, &mut text);
            out.push(Command::Trace(text));
        }
        let t = self.frame.tick.0;
        if self.cfg.progress_every > 0 && (t % self.cfg.progress_every == 0 || self.frame.done) {
            Self::line(
                out,
                &WorldLine::Progress {
                    tick: t,
                    burning: self.frame.burning.len() as u32,
                    fuel: self.frame.fuel,
                    uavs_alive: self.alive_count(),
                },
            );
        }
        self.moves.iter_mut().for_each(|m| *m = None);
        self.refusals.iter_mut().for_each(|r| *r = 0);
        self.held.iter_mut().for_each(|h| *h = false);
        self.opened_at = now;
        self.last_sent = now;
        if self.frame.done {
            self.finish_run(now, false, out);
            self.phase = Phase::Lingering {
                until: now + LINGER,
            };
            out.push(Command::SetTimer {
                at: now + self.cfg.resend,
            });
            return;
        }
        let mut at = now + self.cfg.resend;
        if let Some(ms) = self.cfg.tick_ms {
            at = at.min(now + Duration::from_millis(ms));
        }
        out.push(Command::SetTimer { at });
        // A fleet whose every UAV is gone still ticks: the fire goes on.
        self.maybe_close(now, out);
    }

    /// Lockstep: closes the tick when every live slot has a Move or holds.
    fn maybe_close(&mut self, now: Duration, out: &mut Vec<Command>) {
        if self.phase != Phase::Ticking || self.cfg.tick_ms.is_some() {
            return;
        }
        let ready = (0..self.online.len())
            .all(|i| self.moves[i].is_some() || self.held[i] || !self.online[i]);
        if ready {
            self.close_tick(now, out);
        }
    }

    fn close_tick(&mut self, now: Duration, out: &mut Vec<Command>) {
        let elapsed = now.saturating_sub(self.opened_at);
        self.latencies_us
            .push(u32::try_from(elapsed.as_micros()).unwrap_or(u32::MAX));
        for i in 0..self.moves.len() {
            if self.moves[i].is_none() && self.online[i] {
                self.counters.moves.missed_per_uav[i] += 1;
                tracing::warn!(
                    uav = i,
                    tick = self.frame.tick.0,
                    "no valid move: the uav holds"
                );
            }
        }
        let tick = self.frame.tick.0;
        let report = self.world.apply(&self.moves);
        if let Some(path) = &self.cfg.log {
            // Before the next frame goes out: a frame seen is a tick logged.
            let entry = Entry::Tick(TickEntry {
                tick,
                moves: self.moves.clone(),
                online: self.frame.uavs.iter().map(|u| u.online).collect(),
                counters: self.counters.clone(),
            });
            out.push(Command::Append {
                path: path.clone(),
                bytes: log::frame(&entry),
            });
        }
        for r in &report.refused {
            // Moves were validated on arrival; this would be a bug.
            tracing::error!(uav = %r.uav, tick = self.frame.tick.0, reason = %r.reason, "move refused at apply");
        }
        self.open_tick(now, out);
    }

    fn finish_run(&mut self, now: Duration, stopped: bool, out: &mut Vec<Command>) {
        let mut outcome = self.world.outcome();
        outcome.faults = self.counters.moves.faults_per_uav.iter().sum();
        let mut lat = self.latencies_us.clone();
        lat.sort_unstable();
        let pct = |p: usize| -> u64 {
            if lat.is_empty() {
                0
            } else {
                u64::from(lat[((lat.len() - 1) * p) / 100])
            }
        };
        let secs = self
            .first_tick_at
            .map_or(0.0, |t0| now.saturating_sub(t0).as_secs_f64());
        let result = FleetResult {
            outcome,
            uavs_lost: self.counters.uavs_lost,
            moves: self.counters.moves.clone(),
            stopped,
            ticks_per_s: if secs > 0.0 {
                f64::from(self.world.tick().0.saturating_sub(self.first_tick)) / secs
            } else {
                0.0
            },
            tick_latency_p50_us: pct(50),
            tick_latency_p99_us: pct(99),
            world_restarts: self.counters.restarts,
        };
        tracing::info!(
            ticks = result.outcome.ticks,
            success = result.outcome.success,
            faults = result.outcome.faults,
            uavs_lost = result.uavs_lost,
            "run ended"
        );
        Self::line(out, &WorldLine::Result(Box::new(result.clone())));
        self.result = Some(result);
    }

    fn peers_up(&self) -> bool {
        self.base_present || self.online.iter().any(|&o| o)
    }

    fn finish(&mut self, out: &mut Vec<Command>) {
        self.phase = Phase::Finished;
        out.push(Command::Finish);
    }

    fn on_timer(&mut self, now: Duration, out: &mut Vec<Command>) {
        match self.phase {
            Phase::Waiting => {
                if self.resumed.is_some()
                    && now.saturating_sub(self.started_at) >= self.cfg.resume_wait
                {
                    tracing::warn!(
                        tick = self.world.tick().0,
                        "not every peer is back: resuming without them"
                    );
                    self.start(now, out);
                } else if now.saturating_sub(self.started_at) >= self.cfg.start_timeout {
                    let missing: Vec<String> = self
                        .online
                        .iter()
                        .enumerate()
                        .filter(|(_, o)| !**o)
                        .map(|(i, _)| format!("uav {i}"))
                        .chain(
                            (!self.base_present && self.cfg.wait_for_base).then(|| "base".into()),
                        )
                        .collect();
                    let message = format!(
                        "not every process came up within {} s: missing {}",
                        self.cfg.start_timeout.as_secs(),
                        missing.join(", ")
                    );
                    tracing::error!(%message, "start-up failed");
                    self.start_failed(message, out);
                    self.finish(out);
                } else {
                    out.push(Command::SetTimer {
                        at: now + self.cfg.resend,
                    });
                }
            }
            Phase::Ticking => {
                if let Some(ms) = self.cfg.tick_ms {
                    if now >= self.opened_at + Duration::from_millis(ms) {
                        self.close_tick(now, out);
                        return;
                    }
                } else if now.saturating_sub(self.opened_at) >= self.cfg.move_wait {
                    for i in 0..self.held.len() {
                        if self.moves[i].is_none() && self.online[i] {
                            self.held[i] = true;
                        }
                    }
                    self.maybe_close(now, out);
                    return;
                }
                if now >= self.last_sent + self.cfg.resend {
                    self.resend(now, out);
                }
                let mut at = self.last_sent + self.cfg.resend;
                match self.cfg.tick_ms {
                    Some(ms) => at = at.min(self.opened_at + Duration::from_millis(ms)),
                    None => at = at.min(self.opened_at + self.cfg.move_wait),
                }
                out.push(Command::SetTimer { at: at.max(now) });
            }
            Phase::Lingering { until } => {
                if now >= until || !self.peers_up() {
                    self.finish(out);
                } else {
                    self.resend(now, out);
                    out.push(Command::SetTimer {
                        at: now + self.cfg.resend,
                    });
                }
            }
            Phase::Finished => {}
        }
    }

    fn resend(&mut self, now: Duration, out: &mut Vec<Command>) {
        self.last_sent = now;
        out.push(Command::Publish {
            key: self.tick_key.clone(),
            bytes: self.frame_bytes.clone(),
        });
    }
}

impl Node for WorldNode {
    fn token(&self) -> String {
        keys::alive_world(&self.cfg.run)
    }

    fn subscriptions(&self) -> Vec<String> {
        vec![keys::all_moves(&self.cfg.run)]
    }

    fn liveliness(&self) -> String {
        keys::alive_all(&self.cfg.run)
    }

    fn view(&self) -> Option<(String, Vec<u8>)> {
        if self.first_tick_at.is_none() && self.result.is_none() {
            // Nothing opened yet: the map alone says as much.
            return None;
        }
        let cells = self
            .world
            .map()
            .cells()
            .map(|c| self.world.cell_letter(c))
            .collect();
        let o = self.world.outcome();
        let v = WorldView {
            wire_version: WIRE_VERSION,
            frame: self.frame.clone(),
            cells,
            drops: o.drops,
            engine_failures: o.engine_failures,
            put_out: o.extinguished,
            burnt_out: o.burnt_out,
        };
        Some((keys::view_world(&self.cfg.run), encode(&v)))
    }

    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>) {
        if self.phase == Phase::Finished {
            return;
        }
        match ev {
            Event::Start => {
                self.started_at = now;
                tracing::info!(run = %self.cfg.run, uavs = self.cfg.uavs, "world up, waiting for the fleet");
                if let Some(r) = &self.resumed {
                    tracing::warn!(
                        tick = self.world.tick().0,
                        restarts = self.counters.restarts,
                        dropped = r.dropped,
                        "resumed from the log"
                    );
                    Self::line(
                        out,
                        &WorldLine::Resumed {
                            tick: self.world.tick().0,
                            restarts: self.counters.restarts,
                            dropped: r.dropped,
                        },
                    );
                } else if let Some(path) = &self.cfg.log {
                    let header = Entry::Header(LogHeader {
                        version: log::LOG_VERSION,
                        mission: self.cfg.mission(),
                    });
                    out.push(Command::Append {
                        path: path.clone(),
                        bytes: log::frame(&header),
                    });
                }
                if self.everyone_here() {
                    self.start(now, out);
                } else {
                    out.push(Command::SetTimer {
                        at: now + self.cfg.resend,
                    });
                }
            }
            Event::Sample { key, bytes } => self.on_move(now, &key, &bytes, out),
            Event::Liveliness { key, present } => self.on_liveliness(now, &key, present, out),
            Event::Timer => self.on_timer(now, out),
            Event::StopRequested => {
                tracing::info!(tick = self.frame.tick.0, "stop requested");
                if self.result.is_none() && self.phase != Phase::Waiting {
                    self.finish_run(now, true, out);
                }
                if self.phase == Phase::Waiting {
                    self.start_failed("stopped before the fleet came up".into(), out);
                }
                self.finish(out);
            }
        }
    }
}

#[cfg(test)]
mod tests;
