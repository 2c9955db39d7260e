//! The world process's core: the lockstep clock of DESIGN 6, sans I/O.
//!
//! How it works: [`WorldNode`] owns a [`World`] and drives it from typed
//! events (see `messages::node`). It waits (bounded) for the base's and
//! every UAV's liveliness token, then opens tick 0. Each tick it publishes
//! the frame of state t and collects one valid Move per slot (the slot is
//! the topic the Move came on, `Topic::Move(i)`). A tick closes when every
//! UAV that is online has a valid Move, or is held; then the world applies
//! the moves and opens the next tick. Everything is idempotent by tick
//! number:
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
//! - a Move on the topic of no UAV of this fleet is counted (`malformed`)
//!   and dropped; bytes that do not decode never reach the core (the
//!   runner's `Host` counts them).
//!
//! The world is the authority on who is online: a UAV whose token goes
//! away is lost (not waited for; shown offline in the next frames, so the
//! base allocates without it); a token that comes back brings it online
//! again at its last state. Paced mode (`tick_ms`) closes a tick at its
//! deadline instead, counting a missed tick for each live UAV without a
//! valid Move. With `stop_when_lost` (the simulator's experiments) the run
//! ends at the first state from which success is impossible.
//!
//! Every wait has its own timer ([`WorldTimer`]), set when the wait begins
//! and cancelled when it is moot. Timers due at the same instant fire in
//! the order of their names: a tick's bound before its re-send, as one
//! timer checked them before.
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
//! timers); `config` the [`WorldConfig`] and the mission it names; `inbox`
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
use messages::node::{
    Batch, Command, Effect, Event, Input, LINGER, Msg, Node, Peer, Sub, Topic, Watch, Wiring,
};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use messages::wire::view::{WorldState, WorldStates, WorldView};
use messages::wire::world_to_all::WorldTick;
use messages::{Tick, UavId, WIRE_VERSION};
use std::sync::Arc;
use std::time::Duration;

/// Refusals in one tick, of Moves for that tick and slot, after which the
/// slot holds: an agent that keeps sending an invalid Move (its re-sends
/// every `RESEND`) costs the fleet 1.6 s, not `MOVE_WAIT` per tick.
pub const MAX_REFUSALS: u32 = 16;

/// What the world takes in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WorldInput {
    /// A Move on the topic of UAV `slot` (its sender; `mv.uav` may say
    /// otherwise, which the world refuses).
    Move { slot: UavId, mv: Move },
    /// A drone's telemetry on its topic, heard only while no base is: the
    /// world passes it on to the drones, which allocate from it (they link
    /// to the world, not to each other).
    Telemetry { slot: UavId, t: Telemetry },
}

impl Input for WorldInput {
    fn accept(topic: Topic, msg: Msg) -> Option<WorldInput> {
        match (topic, msg) {
            (Topic::Move(slot), Msg::Move(mv)) => Some(WorldInput::Move { slot, mv }),
            (Topic::Telemetry(slot), Msg::Telemetry(t)) => Some(WorldInput::Telemetry { slot, t }),
            _ => None,
        }
    }
}

/// The world's waits, one timer each. Declared in the order they fire
/// when due at the same instant: a tick's bound closes it before its frame
/// would be re-sent, and a resumed world starts before it would give up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum WorldTimer {
    /// Resumed from the log: the wait for the peers that were online.
    ResumeWait,
    /// Before tick 0: the wait for the base and every UAV.
    StartTimeout,
    /// Lockstep: the bound on a live UAV's Move of the open tick.
    MoveWait,
    /// Paced mode: the open tick's deadline.
    PacedDeadline,
    /// After the last frame: how long it is re-sent to peers still up.
    Linger,
    /// The next copy of the open (or last) tick's frame.
    Resend,
}

impl WorldTimer {
    const ALL: [WorldTimer; 6] = [
        WorldTimer::ResumeWait,
        WorldTimer::StartTimeout,
        WorldTimer::MoveWait,
        WorldTimer::PacedDeadline,
        WorldTimer::Linger,
        WorldTimer::Resend,
    ];
}

type Out = Vec<Command<WorldTimer>>;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Waiting,
    Ticking,
    Lingering,
    Finished,
}

/// The world process's core (see the module doc).
#[derive(Debug)]
pub struct WorldNode {
    cfg: WorldConfig,
    world: World,
    phase: Phase,
    /// Tokens present now, by slot; and the base replicas'.
    online: Vec<bool>,
    bases: std::collections::BTreeSet<u8>,
    /// The open tick's frame, shared (not copied) with every send of it.
    frame: Arc<WorldTick>,
    /// The frame before it, written over for the next tick once nobody
    /// holds it any more: a run of millions of ticks then allocates no
    /// frame per tick.
    spare: Arc<WorldTick>,
    /// This tick: valid Moves, refusals, held slots.
    moves: Vec<Option<Move>>,
    refusals: Vec<u32>,
    held: Vec<bool>,
    /// The Moves the last closed tick applied (swapped with `moves`, not
    /// copied).
    last_moves: Vec<Option<Move>>,
    opened_at: Duration,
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
    /// A tick was opened: `frame` is a state of the run, not the room
    /// made for one.
    opened: bool,
    /// States for the recorder, when there is one.
    recorded: Batch<WorldState>,
}

/// A frame with room for `n` UAVs, before any tick opened.
fn empty_frame(n: usize) -> Arc<WorldTick> {
    Arc::new(WorldTick {
        wire_version: WIRE_VERSION,
        tick: Tick(0),
        uavs: Vec::with_capacity(n),
        burning: Vec::new(),
        fuel: 0,
        done: false,
    })
}

impl WorldNode {
    pub fn new(cfg: WorldConfig) -> WorldNode {
        let n = usize::from(cfg.uavs);
        let mut world = World::new(&cfg.scenario, cfg.uavs, cfg.seed);
        for i in UavId::fleet(cfg.uavs) {
            world.set_online(i, false);
        }
        WorldNode {
            world,
            phase: Phase::Waiting,
            online: vec![false; n],
            bases: std::collections::BTreeSet::new(),
            frame: empty_frame(n),
            spare: empty_frame(n),
            moves: vec![None; n],
            refusals: vec![0; n],
            held: vec![false; n],
            last_moves: vec![None; n],
            opened_at: Duration::ZERO,
            counters: Counters::new(cfg.uavs),
            latencies_us: Vec::new(),
            first_tick_at: None,
            result: None,
            start_error: None,
            resumed: None,
            first_tick: 0,
            opened: false,
            recorded: Batch::default(),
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

    /// The frame of the open tick (the last one, once the run has ended);
    /// before tick 0 opens, an empty frame of state 0.
    pub fn frame(&self) -> &Arc<WorldTick> {
        &self.frame
    }

    /// The frame of the open tick (the last one, once the run has ended);
    /// `None` before the first tick this process opened.
    pub fn opened(&self) -> Option<&Arc<WorldTick>> {
        self.opened.then_some(&self.frame)
    }

    /// The Moves the last closed tick applied, by slot (`None`: the UAV
    /// held); all `None` before the first tick closes.
    pub fn last_moves(&self) -> &[Option<Move>] {
        &self.last_moves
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

    fn alive_count(&self) -> u16 {
        let n = self.online.iter().filter(|&&o| o).count();
        u16::try_from(n).expect("a fleet has at most u16::MAX uavs")
    }

    /// The run cannot start: said on stdout, kept for [`WorldNode::start_error`].
    fn start_failed(&mut self, message: String, out: &mut Out) {
        Self::line(
            out,
            &WorldLine::Error {
                message: message.clone(),
            },
        );
        self.start_error = Some(message);
    }

    fn line(out: &mut Out, line: &WorldLine) {
        let text = serde_json::to_string(line).expect("world lines are plain data");
        out.push(Command::stdout(text));
    }

    fn everyone_here(&self) -> bool {
        let uavs = match &self.resumed {
            Some(r) => (0..self.online.len()).all(|i| self.online[i] || !r.expect[i]),
            None => self.online.iter().all(|&o| o),
        };
        let bases = match self.resumed {
            Some(_) => self.cfg.bases.min(1),
            None => self.cfg.bases,
        };
        uavs && self.bases.len() >= usize::from(bases)
    }

    /// Is any base replica's token up?
    fn base_present(&self) -> bool {
        !self.bases.is_empty()
    }

    fn on_start(&mut self, now: Duration, out: &mut Out) {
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
            out.push(Command::Do(Effect::Append {
                path: path.clone(),
                bytes: log::frame(&header),
            }));
        }
        if self.everyone_here() {
            self.start(now, out);
            return;
        }
        out.push(Command::SetTimer(
            WorldTimer::StartTimeout,
            now + self.cfg.start_timeout,
        ));
        if self.resumed.is_some() {
            out.push(Command::SetTimer(
                WorldTimer::ResumeWait,
                now + self.cfg.resume_wait,
            ));
        }
    }

    fn start(&mut self, now: Duration, out: &mut Out) {
        out.push(Command::CancelTimer(WorldTimer::StartTimeout));
        out.push(Command::CancelTimer(WorldTimer::ResumeWait));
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
                out.push(Command::trace(std::mem::take(&mut r.trace)));
            }
        } else if self.cfg.trace {
            out.push(Command::trace(self.cfg.header().line()));
        }
        self.open_tick(now, out);
        // A fleet whose every UAV is gone still ticks: the fire goes on.
        self.maybe_close(now, out);
    }

    /// Step (1) into the frame of the new tick: the older of the two
    /// frames if nobody holds it any more, else a new one.
    fn next_frame(&mut self) {
        std::mem::swap(&mut self.frame, &mut self.spare);
        match Arc::get_mut(&mut self.frame) {
            Some(f) => self.world.begin_tick_into(f),
            None => self.frame = Arc::new(self.world.begin_tick()),
        }
    }

    /// Sends the open tick's frame: whole to the bases, and to each drone
    /// its own part; while no base is heard, whole to the drones as well,
    /// since they then allocate from it.
    fn send_frame(&self, out: &mut Out) {
        out.push(Command::send(Msg::Frame(Arc::clone(&self.frame))));
        out.extend(
            UavId::fleet(self.frame.uavs.len() as u16)
                .filter_map(|id| self.frame.of_uav(id))
                .map(|t| Command::send(Msg::UavTick(t))),
        );
        if !self.base_present() {
            out.push(Command::send(Msg::RelayedFrame(Arc::clone(&self.frame))));
        }
    }

    /// With a recorder, the open state joins its batch (the last one, the
    /// mission's end, goes at once).
    fn record(&mut self, now: Duration, out: &mut Out) {
        if !self.cfg.record {
            return;
        }
        let Some(view) = self.state() else { return };
        let state = WorldState {
            view,
            refused: self.refused(),
        };
        if let Some(states) = self.recorded.push(now, state, self.frame.done) {
            Self::send_states(states, out);
        }
    }

    /// Moves refused so far, at the world's door or by its model: the
    /// result's `faults`.
    fn refused(&self) -> u32 {
        self.counters.moves.faults_per_uav.iter().sum()
    }

    fn send_states(states: Vec<WorldState>, out: &mut Out) {
        out.push(Command::send(Msg::WorldStates(Arc::new(WorldStates {
            wire_version: WIRE_VERSION,
            states,
        }))));
    }

    /// The world's state and counts, once a tick was opened.
    fn state(&self) -> Option<WorldView> {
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
        Some(WorldView {
            wire_version: WIRE_VERSION,
            frame: (*self.frame).clone(),
            cells,
            drops: o.drops,
            engine_failures: o.engine_failures,
            put_out: o.extinguished,
            burnt_out: o.burnt_out,
        })
    }

    /// Opens the current tick: step (1), publish the frame, trace it.
    fn open_tick(&mut self, now: Duration, out: &mut Out) {
        self.next_frame();
        self.opened = true;
        // An experiment that needs only success or failure ends at the
        // first state where success is impossible, as `launch sim` does:
        // that state is traced, and not sent.
        let lost = self.cfg.stop_when_lost && self.world.success_impossible();
        if !lost {
            self.send_frame(out);
            self.record(now, out);
        }
        if self.cfg.trace {
            let mut text = String::new();
            trace::frame_lines(&self.frame, &mut text);
            out.push(Command::trace(text));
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
        if lost {
            self.finish_run(now, false, out);
            self.finish(out);
            return;
        }
        if self.frame.done {
            self.finish_run(now, false, out);
            self.phase = Phase::Lingering;
            out.push(Command::CancelTimer(WorldTimer::MoveWait));
            out.push(Command::CancelTimer(WorldTimer::PacedDeadline));
            out.push(Command::SetTimer(WorldTimer::Linger, now + LINGER));
            out.push(Command::SetTimer(WorldTimer::Resend, now + self.cfg.resend));
            return;
        }
        out.push(Command::SetTimer(WorldTimer::Resend, now + self.cfg.resend));
        match self.cfg.tick_ms {
            Some(ms) => out.push(Command::SetTimer(
                WorldTimer::PacedDeadline,
                now + Duration::from_millis(ms),
            )),
            None => out.push(Command::SetTimer(
                WorldTimer::MoveWait,
                now + self.cfg.move_wait,
            )),
        }
    }

    /// Lockstep: closes the tick when every live slot has a Move or holds.
    /// Closing opens the next tick, which is ready at once when no UAV is
    /// online (the fire goes on): so a loop, not a recursion thousands of
    /// ticks deep.
    fn maybe_close(&mut self, now: Duration, out: &mut Out) {
        while self.phase == Phase::Ticking
            && self.cfg.tick_ms.is_none()
            && (0..self.online.len())
                .all(|i| self.moves[i].is_some() || self.held[i] || !self.online[i])
        {
            self.close_tick(now, out);
        }
    }

    fn close_tick(&mut self, now: Duration, out: &mut Out) {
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
        let report = self.world.apply_validated(&self.moves);
        if let Some(path) = &self.cfg.log {
            // Before the next frame goes out: a frame seen is a tick logged.
            let entry = Entry::Tick(TickEntry {
                tick,
                moves: self.moves.clone(),
                online: self.frame.uavs.iter().map(|u| u.online).collect(),
                counters: self.counters.clone(),
            });
            out.push(Command::Do(Effect::Append {
                path: path.clone(),
                bytes: log::frame(&entry),
            }));
        }
        for r in &report.refused {
            // Moves were validated on arrival; this would be a bug.
            tracing::error!(uav = %r.uav, tick, reason = %r.reason, "move refused at apply");
        }
        std::mem::swap(&mut self.moves, &mut self.last_moves);
        self.open_tick(now, out);
    }

    fn finish_run(&mut self, now: Duration, stopped: bool, out: &mut Out) {
        let mut outcome = self.world.outcome();
        outcome.faults = self.refused();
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
            online: self.alive_count(),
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
        self.base_present() || self.online.iter().any(|&o| o)
    }

    fn finish(&mut self, out: &mut Out) {
        if let Some(states) = self.recorded.take() {
            Self::send_states(states, out);
        }
        self.phase = Phase::Finished;
        out.extend(WorldTimer::ALL.map(Command::CancelTimer));
        out.push(Command::finish());
    }

    fn on_timer(&mut self, now: Duration, timer: WorldTimer, out: &mut Out) {
        match (timer, self.phase) {
            (WorldTimer::ResumeWait, Phase::Waiting) => {
                tracing::warn!(
                    tick = self.world.tick().0,
                    "not every peer is back: resuming without them"
                );
                self.start(now, out);
            }
            (WorldTimer::StartTimeout, Phase::Waiting) => self.start_timed_out(out),
            (WorldTimer::MoveWait, Phase::Ticking) => {
                for i in 0..self.held.len() {
                    if self.moves[i].is_none() && self.online[i] {
                        self.held[i] = true;
                    }
                }
                self.maybe_close(now, out);
            }
            (WorldTimer::PacedDeadline, Phase::Ticking) => self.close_tick(now, out),
            (WorldTimer::Linger, Phase::Lingering) => self.finish(out),
            (WorldTimer::Resend, Phase::Lingering) if !self.peers_up() => self.finish(out),
            (WorldTimer::Resend, Phase::Ticking | Phase::Lingering) => {
                self.send_frame(out);
                out.push(Command::SetTimer(WorldTimer::Resend, now + self.cfg.resend));
            }
            // The wait of a phase that is over: moot.
            _ => {}
        }
    }

    fn start_timed_out(&mut self, out: &mut Out) {
        let missing: Vec<String> = self
            .online
            .iter()
            .enumerate()
            .filter(|(_, o)| !**o)
            .map(|(i, _)| format!("uav {i}"))
            .chain(
                (0..self.cfg.bases)
                    .filter(|k| !self.bases.contains(k))
                    .map(|k| fleet_runtime::Role::Base(k).name()),
            )
            .collect();
        // Said once, by the line the shell prints from it (a log line too
        // would say it twice on a terminal).
        let message = format!(
            "not every process came up within {} s: missing {}",
            self.cfg.start_timeout.as_secs_f64(),
            missing.join(", ")
        );
        self.start_failed(message, out);
        self.finish(out);
    }
}

impl Node for WorldNode {
    type Input = WorldInput;
    type Timer = WorldTimer;

    fn wiring(&self) -> Wiring {
        Wiring {
            token: Peer::World,
            subs: vec![Sub::Moves],
            watches: Watch::All,
            announce_after: None,
            publishes: std::iter::once(Topic::Tick)
                .chain(UavId::fleet(self.cfg.uavs).map(Topic::UavTick))
                .collect(),
        }
    }

    fn view(&self) -> Option<Msg> {
        self.state().map(|v| Msg::WorldView(Arc::new(v)))
    }

    fn on_event(&mut self, now: Duration, ev: Event<WorldInput, WorldTimer>, out: &mut Out) {
        if self.phase == Phase::Finished {
            return;
        }
        match ev {
            Event::Start => self.on_start(now, out),
            Event::Input(WorldInput::Move { slot, mv }) => self.on_move(now, slot, mv, out),
            Event::Input(WorldInput::Telemetry { slot, t }) => self.relay(slot, t, out),
            Event::Peer { peer, present } => self.on_peer(now, peer, present, out),
            Event::Timer(t) => self.on_timer(now, t, out),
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
