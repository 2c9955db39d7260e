//! The UAV process's core: one drone of DESIGN 6, sans I/O.
//!
//! How it works: [`UavNode`] waits for the world's frame of tick t and,
//! while the base is alive, for its `Goal(t)` and `DropWater(t)`; then its
//! [`Agent`] decides the Move, which is published and cached. Everything is
//! idempotent by tick: a re-sent frame of a tick already answered gets the
//! cached Move again (nothing is decided twice), and so does a frame of
//! the tick before (a world whose last log record was torn plays that
//! tick again); orders and older frames are ignored, and orders may come before their frame (they
//! travel another path). With the base's token gone the drone keeps its
//! last goal and DropWater and moves on the frame alone; a base that is
//! alive but silent is waited for at most `goal_wait`.
//!
//! With each Move it also publishes its Telemetry of the tick: its state
//! at t, the goal it flew to before t's orders and whether it had entered
//! that goal since it was assigned (DESIGN 8). While it waits for orders it
//! publishes it again on every re-sent frame: that is what a (re)started
//! base resumes from.
//!
//! A new process with the id of a lost drone takes the airframe over at
//! the state the world's frame gives: the world, not the drone, holds it.
//!
//! With an emulated radio (`UavConfig::radio`, docs/radio.md) the drone
//! applies the link's fates to what the base sends, as `launch sim` does:
//! every order still travels, and the drone knows, from its own cells at
//! the sending ticks, which Goal and DropWater the radio delivers at tick t
//! (sent at t or up to `max_delay` before) and which it loses. It waits
//! (bounded as above) for the orders delivered at t and for those sent at
//! t, then acts on the newest the radio has let through; a lost order is
//! never used. It publishes its telemetry of tick t as soon as it sees
//! frame t (the base allocates tick t from it) and re-sends the last
//! `max_delay + 1` on every re-sent frame.

use crate::agent::Agent;
use messages::node::{Command, Event, Node};
use messages::radio::{
    DROP_INDEX, Direction, DroneLinkReport, DroneRadio, Fate, GOAL_INDEX, History, LinkModel,
};
use messages::wire::base_to_uav::{DropWater, Goal};
use messages::wire::uav_to_base::GoalMemory;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::{UavSense, WorldTick};
use messages::{Cell, Tick, UavId, decode, encode, net::keys};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, VecDeque};
use std::time::Duration;

/// How long a drone whose base is alive waits for its orders of a tick
/// before it flies on with its last goal. Shorter than the world's
/// per-tick bound (5 s), so a stuck base costs the fleet one slow tick and
/// not a held UAV.
pub const GOAL_WAIT: Duration = Duration::from_secs(2);

/// How long after start-up a drone that has heard nothing of the base's
/// token still assumes it is there. Zenoh delivers the tokens already
/// declared (history) within milliseconds; a frame can beat them, and
/// moving without the base's orders then would break lockstep.
pub const PRESENCE_WAIT: Duration = Duration::from_secs(1);

/// How long after the base's token goes away a drone still waits for its
/// orders before it flies on without them. A base and a world stopped
/// together (a host going down) lose their tokens a few ms apart, in either
/// order: a drone that moved at once on the base's loss would send a Move
/// decided without orders to a world that will resume that tick, and break
/// lockstep. Short against a tick without the base (the drone flies on
/// after it), long against the spread of two tokens' loss (3-13 ms).
pub const BASE_GONE_GRACE: Duration = Duration::from_millis(300);

/// How long a drone waits for a world whose token has gone away before it
/// stops: a world restarts from its log in about a second; past this bound
/// it is not coming back, and a drone without a world has nothing to do.
pub const WORLD_WAIT: Duration = Duration::from_secs(30);

/// The UAV process's configuration.
#[derive(Debug, Clone)]
pub struct UavConfig {
    pub run: String,
    pub id: UavId,
    pub goal_wait: Duration,
    /// See [`WORLD_WAIT`].
    pub world_wait: Duration,
    /// The emulated radio link to the base; none: every order arrives.
    pub radio: Option<LinkModel>,
}

impl UavConfig {
    pub fn new(run: &str, id: UavId) -> UavConfig {
        UavConfig {
            run: run.to_string(),
            id,
            goal_wait: GOAL_WAIT,
            world_wait: WORLD_WAIT,
            radio: None,
        }
    }
}

/// What the drone knows of the base's token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BaseSeen {
    /// Nothing yet: assumed present until `PRESENCE_WAIT` after start.
    Unknown,
    Present,
    Absent,
}

/// A frame waiting for its orders.
#[derive(Debug, Clone, Copy)]
struct Pending {
    tick: Tick,
    sense: UavSense,
    since: Duration,
}

/// What the drone did, for its report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct UavStats {
    pub moves: u32,
    /// Moves decided without the base's orders of their tick.
    pub without_orders: u32,
    pub resent: u32,
    pub malformed: u32,
    /// Orders due by the radio that never came in time (radio only).
    #[serde(default)]
    pub missing: u32,
    /// Times the world's token went away (the drone waited for it, its
    /// state kept), and ms spent waiting in all.
    #[serde(default)]
    pub world_lost: u32,
    #[serde(default)]
    pub world_wait_ms: u64,
}

/// The one JSON line of a UAV on stdout, when it stops (docs/fleet.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename = "uav_done")]
pub struct UavLine {
    pub uav: u8,
    #[serde(flatten)]
    pub stats: UavStats,
    /// The downlink's counts, with an emulated radio.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radio: Option<DroneLinkReport>,
}

/// The drone's end of an emulated link (see the module doc).
#[derive(Debug)]
struct RadioEnd {
    link: LinkModel,
    drone: DroneRadio,
    /// The drone's own cell at the recent ticks.
    cells: History<Cell>,
    /// Orders of a tick whose frame has not come yet (their fate needs the
    /// cell of that tick).
    parked: Vec<Parked>,
    /// (tick, index) of the orders received, within the window.
    seen: BTreeSet<(Tick, u32)>,
    /// The telemetry of the recent ticks, encoded, for re-sends.
    telemetry: VecDeque<(Tick, Vec<u8>)>,
}

#[derive(Debug, Clone, Copy)]
enum Parked {
    Goal(Tick, Cell),
    Drop(Tick, bool),
}

impl RadioEnd {
    fn new(link: LinkModel) -> RadioEnd {
        let keep = link.radio.max_delay() as usize + 1;
        RadioEnd {
            link,
            drone: DroneRadio::default(),
            cells: History::new(keep),
            parked: Vec::new(),
            seen: BTreeSet::new(),
            telemetry: VecDeque::with_capacity(keep),
        }
    }

    fn fate(&self, id: UavId, tick: Tick, index: u32) -> Option<Fate> {
        let cell = *self.cells.at(tick)?;
        Some(self.link.fate(id, Direction::Down, tick, index, cell))
    }

    /// An order came in: held by the radio, or parked until its tick's frame.
    fn take(&mut self, id: UavId, order: Parked) {
        let (tick, index) = match order {
            Parked::Goal(t, _) => (t, GOAL_INDEX),
            Parked::Drop(t, _) => (t, DROP_INDEX),
        };
        if !self.seen.insert((tick, index)) {
            return; // a re-send
        }
        match (self.fate(id, tick, index), order) {
            (Some(f), Parked::Goal(t, c)) => self.drone.receive_goal(t, f, c),
            (Some(f), Parked::Drop(t, on)) => self.drone.receive_drop(t, f, on),
            (None, _) => self.parked.push(order),
        }
    }

    /// Frame `tick` came: the drone was at `cell`.
    fn saw(&mut self, id: UavId, tick: Tick, cell: Cell) {
        self.cells.record(tick, cell);
        for order in std::mem::take(&mut self.parked) {
            let t = match order {
                Parked::Goal(t, _) | Parked::Drop(t, _) => t,
            };
            if t > tick {
                self.parked.push(order);
            } else {
                // Seen already: put it through without the re-send check.
                let index = if matches!(order, Parked::Goal(..)) {
                    GOAL_INDEX
                } else {
                    DROP_INDEX
                };
                match (self.fate(id, t, index), order) {
                    (Some(f), Parked::Goal(t, c)) => self.drone.receive_goal(t, f, c),
                    (Some(f), Parked::Drop(t, on)) => self.drone.receive_drop(t, f, on),
                    // Older than the window: it can no longer be due.
                    (None, _) => {}
                }
            }
        }
    }

    /// Orders not in yet that the drone must have to decide at `now`: those
    /// the radio delivers at `now`, and those sent at `now` whatever their
    /// fate. Waiting for the latter even when the radio loses them keeps the
    /// base in step: the world cannot close tick t before the base has
    /// allocated it, so the base sees every frame, as in `launch sim`.
    fn missing(&self, id: UavId, now: Tick) -> u32 {
        let mut n = 0;
        for s in self.link.window(now) {
            for index in [GOAL_INDEX, DROP_INDEX] {
                let needed = s == now || self.fate(id, s, index) == Some(Fate::Arrives(now));
                if needed && !self.seen.contains(&(s, index)) {
                    n += 1;
                }
            }
        }
        n
    }

    fn keep_telemetry(&mut self, tick: Tick, bytes: Vec<u8>) {
        if self.telemetry.back().is_some_and(|(t, _)| *t >= tick) {
            return;
        }
        if self.telemetry.len() > self.link.radio.max_delay() as usize {
            self.telemetry.pop_front();
        }
        self.telemetry.push_back((tick, bytes));
    }

    /// Forgets what can no longer be due after tick `now`.
    fn prune(&mut self, now: Tick) {
        let oldest = now.0.saturating_sub(self.link.radio.max_delay());
        self.seen.retain(|(t, _)| t.0 >= oldest);
    }

    fn report(&self) -> DroneLinkReport {
        DroneLinkReport {
            down: self.drone.down,
            stale_ticks: self.drone.stale_ticks,
        }
    }
}

/// A tick answered: its Move and Telemetry, encoded.
type Answer = (Tick, Vec<u8>, Vec<u8>);

/// The UAV process's core (see the module doc).
#[derive(Debug)]
pub struct UavNode {
    cfg: UavConfig,
    agent: Agent,
    tick_key: String,
    goal_key: String,
    drop_key: String,
    move_key: String,
    telemetry_key: String,
    base_key: String,
    world_key: String,
    base: BaseSeen,
    /// When the base's token went away (see [`BASE_GONE_GRACE`]).
    base_gone_at: Option<Duration>,
    /// Since when the world's token is away, if it is.
    world_gone_at: Option<Duration>,
    started_at: Duration,
    pending: Option<Pending>,
    /// The last tick answered and its Move and Telemetry, encoded.
    answered: Option<Answer>,
    /// The answer before it: a world whose last log record was torn
    /// resumes one tick behind the drones and asks for that tick again.
    earlier: Option<Answer>,
    /// Newest orders received (they may come before their frame).
    goal_in: Option<Goal>,
    drop_in: Option<DropWater>,
    /// What the drone flies with: the last orders it took.
    memory: GoalMemory,
    drop_water: bool,
    radio: Option<RadioEnd>,
    /// The last tick's Move was decided on its orders: the base is
    /// allocating, so Telemetry can wait for the Move (see `on_frame`).
    had_orders: bool,
    /// The tick whose Telemetry went out with its frame.
    telemetry_sent: Option<Tick>,
    stats: UavStats,
    finished: bool,
}

impl UavNode {
    pub fn new(cfg: UavConfig, agent: Agent) -> UavNode {
        let (run, id) = (cfg.run.clone(), cfg.id);
        UavNode {
            tick_key: keys::tick(&run),
            goal_key: keys::goal(&run, id),
            drop_key: keys::drop_water(&run, id),
            move_key: keys::moves(&run, id),
            telemetry_key: keys::telemetry(&run, id),
            base_key: keys::alive_base(&run),
            world_key: keys::alive_world(&run),
            base: BaseSeen::Unknown,
            base_gone_at: None,
            world_gone_at: None,
            started_at: Duration::ZERO,
            pending: None,
            answered: None,
            earlier: None,
            goal_in: None,
            drop_in: None,
            memory: GoalMemory::default(),
            drop_water: false,
            radio: cfg.radio.clone().map(RadioEnd::new),
            had_orders: false,
            telemetry_sent: None,
            stats: UavStats::default(),
            finished: false,
            agent,
            cfg,
        }
    }

    pub fn stats(&self) -> UavStats {
        self.stats
    }

    /// The goal the drone flies to and whether it has entered it.
    pub fn goal(&self) -> (Option<Cell>, bool) {
        match &self.radio {
            Some(r) => r.drone.goal(),
            None => (self.memory.goal(), self.memory.entered()),
        }
    }

    /// The downlink's counts, with an emulated radio.
    pub fn radio_report(&self) -> Option<DroneLinkReport> {
        self.radio.as_ref().map(RadioEnd::report)
    }

    fn finish(&mut self, out: &mut Vec<Command>) {
        self.finished = true;
        let line = UavLine {
            uav: self.cfg.id.0,
            stats: self.stats,
            radio: self.radio_report(),
        };
        out.push(Command::Stdout(
            serde_json::to_string(&line).expect("uav lines are plain data"),
        ));
        out.push(Command::Finish);
    }

    fn base_expected(&self, now: Duration) -> bool {
        match self.base {
            BaseSeen::Present => true,
            BaseSeen::Absent => self
                .base_gone_at
                .is_some_and(|at| now < at + BASE_GONE_GRACE),
            BaseSeen::Unknown => now < self.started_at + PRESENCE_WAIT,
        }
    }

    fn telemetry(&self, tick: Tick, sense: &UavSense) -> Vec<u8> {
        match &self.radio {
            Some(r) => encode(&r.drone.telemetry(tick, sense)),
            None => encode(&self.memory.telemetry(tick, sense)),
        }
    }

    /// Publishes the telemetry a base may wait for: that of `tick`, or with
    /// a radio every tick's still in its window.
    fn publish_telemetry(&self, tick: Tick, sense: &UavSense, out: &mut Vec<Command>) {
        match &self.radio {
            Some(r) => {
                for (_, bytes) in &r.telemetry {
                    out.push(Command::Publish {
                        key: self.telemetry_key.clone(),
                        bytes: bytes.clone(),
                    });
                }
            }
            None => out.push(Command::Publish {
                key: self.telemetry_key.clone(),
                bytes: self.telemetry(tick, sense),
            }),
        }
    }

    fn on_frame(&mut self, now: Duration, bytes: &[u8], out: &mut Vec<Command>) {
        let frame: WorldTick = match decode(bytes) {
            Ok(f) => f,
            Err(e) => {
                self.stats.malformed += 1;
                tracing::warn!(uav = %self.cfg.id, error = %e, "malformed frame: dropped");
                return;
            }
        };
        let Some(sense) = frame.uavs.get(usize::from(self.cfg.id.0)).copied() else {
            self.stats.malformed += 1;
            tracing::warn!(uav = %self.cfg.id, tick = frame.tick.0, "frame without this uav: dropped");
            return;
        };
        if sense.uav != self.cfg.id {
            self.stats.malformed += 1;
            return;
        }
        if frame.done {
            tracing::info!(uav = %self.cfg.id, tick = frame.tick.0, "the run ended");
            self.finish(out);
            return;
        }
        if self.pending.is_some_and(|p| p.tick > frame.tick) {
            return;
        }
        let again = [&self.answered, &self.earlier]
            .into_iter()
            .flatten()
            .find(|(t, _, _)| *t == frame.tick);
        if let Some((_, mv, tel)) = again {
            // A re-sent frame, or a tick played again: the cached answer.
            self.stats.resent += 1;
            out.push(Command::Publish {
                key: self.move_key.clone(),
                bytes: mv.clone(),
            });
            if self.radio.is_some() {
                self.publish_telemetry(frame.tick, &sense, out);
            } else {
                out.push(Command::Publish {
                    key: self.telemetry_key.clone(),
                    bytes: tel.clone(),
                });
            }
            return;
        }
        if self
            .answered
            .as_ref()
            .is_some_and(|(t, _, _)| frame.tick < *t)
        {
            return;
        }
        match &self.pending {
            Some(p) if p.tick == frame.tick => {
                // A re-sent frame while waiting for orders: say where we
                // are (a starting base waits for this) and wait on.
                self.publish_telemetry(frame.tick, &sense, out);
            }
            _ => {
                // A frame that replaces one never answered (paced mode
                // closed it) keeps the wait's start: a silent base is
                // waited for at most `goal_wait`, however fast frames come.
                let since = self.pending.map_or(now, |p| p.since);
                self.pending = Some(Pending {
                    tick: frame.tick,
                    sense,
                    since,
                });
                if self.radio.is_none() && !self.had_orders {
                    // Where the drone is, at once, when the base may be
                    // starting (no orders last tick): it waits for this
                    // before its first allocation, and in paced mode there
                    // may be no re-sent frame before the deadline. Else it
                    // goes after the Move, off the tick's critical path.
                    self.telemetry_sent = Some(frame.tick);
                    out.push(Command::Publish {
                        key: self.telemetry_key.clone(),
                        bytes: self.telemetry(frame.tick, &sense),
                    });
                }
                if self.radio.is_some() {
                    // The base allocates tick t from this, over the radio.
                    let tel = self.telemetry(frame.tick, &sense);
                    if let Some(r) = self.radio.as_mut() {
                        r.saw(self.cfg.id, frame.tick, sense.state.cell);
                        r.keep_telemetry(frame.tick, tel.clone());
                    }
                    out.push(Command::Publish {
                        key: self.telemetry_key.clone(),
                        bytes: tel,
                    });
                }
            }
        }
        self.try_decide(now, out);
        self.arm(now, out);
    }

    fn on_order(&mut self, now: Duration, key: &str, bytes: &[u8], out: &mut Vec<Command>) {
        let fits = |uav: UavId, me: UavId| uav == me;
        if self.radio.is_some() {
            self.on_radio_order(key, bytes);
            self.try_decide(now, out);
            return;
        }
        if key == self.goal_key {
            match decode::<Goal>(bytes) {
                Ok(g) if fits(g.uav, self.cfg.id) => {
                    if self.takes(g.tick, self.goal_in.map(|o| o.tick)) {
                        self.goal_in = Some(g);
                    }
                }
                Ok(_) => self.stats.malformed += 1,
                Err(e) => {
                    self.stats.malformed += 1;
                    tracing::warn!(uav = %self.cfg.id, %key, error = %e, "malformed goal: dropped");
                }
            }
        } else {
            match decode::<DropWater>(bytes) {
                Ok(d) if fits(d.uav, self.cfg.id) => {
                    if self.takes(d.tick, self.drop_in.map(|o| o.tick)) {
                        self.drop_in = Some(d);
                    }
                }
                Ok(_) => self.stats.malformed += 1,
                Err(e) => {
                    self.stats.malformed += 1;
                    tracing::warn!(uav = %self.cfg.id, %key, error = %e, "malformed drop: dropped");
                }
            }
        }
        self.try_decide(now, out);
    }

    /// An order over the emulated radio: any tick may be due later, so it is
    /// kept by sending tick (the first copy counts; re-sends are the same).
    fn on_radio_order(&mut self, key: &str, bytes: &[u8]) {
        let order = if key == self.goal_key {
            decode::<Goal>(bytes).map(|g| (g.uav, Parked::Goal(g.tick, g.cell)))
        } else {
            decode::<DropWater>(bytes).map(|d| (d.uav, Parked::Drop(d.tick, d.on)))
        };
        let (uav, order) = match order {
            Ok(o) => o,
            Err(e) => {
                self.stats.malformed += 1;
                tracing::warn!(uav = %self.cfg.id, %key, error = %e, "malformed order: dropped");
                return;
            }
        };
        let tick = match order {
            Parked::Goal(t, _) | Parked::Drop(t, _) => t,
        };
        // The base answers the frames it sees: an order can be at most one
        // tick ahead of the newest frame here. Further is forged or of
        // another run; older than the window can no longer be due.
        let newest = self
            .pending
            .map(|p| p.tick)
            .or(self.answered.as_ref().map(|a| a.0));
        let ahead = tick.0 > newest.map_or(0, |t| t.0 + 1);
        if uav != self.cfg.id || ahead {
            self.stats.malformed += 1;
            return;
        }
        if let Some(r) = self.radio.as_mut() {
            let stale = newest.is_some_and(|t| tick.0 + r.link.radio.max_delay() < t.0);
            if !stale {
                r.take(self.cfg.id, order);
            }
        }
    }

    /// Whether an order of tick `t` replaces the one held (of tick `held`):
    /// always for the pending frame's tick; else if it is newer, or the
    /// held one is of a tick already answered. A forged order for a far
    /// tick thus cannot shadow the real orders of the frame waited for.
    fn takes(&self, t: Tick, held: Option<Tick>) -> bool {
        if self.pending.is_some_and(|p| p.tick == t) {
            return true;
        }
        let answered = self.answered.as_ref().map(|a| a.0);
        if answered.is_some_and(|a| t <= a) {
            return false;
        }
        match held {
            None => true,
            Some(h) => {
                h <= t
                    || answered.is_some_and(|a| h <= a)
                    || self.pending.is_some_and(|p| h < p.tick)
            }
        }
    }

    fn remember(&mut self, answer: Answer) {
        self.earlier = self.answered.replace(answer);
    }

    /// Decides the pending frame's Move if its orders are in, or may no
    /// longer be waited for.
    fn try_decide(&mut self, now: Duration, out: &mut Vec<Command>) {
        let Some(p) = self.pending else {
            return;
        };
        if self.world_gone_at.is_some() {
            // Nobody to take a Move: the world resumes this tick, or an
            // earlier one, and asks again.
            return;
        }
        if self.radio.is_some() {
            self.try_decide_radio(now, p, out);
            return;
        }
        let orders = match (self.goal_in, self.drop_in) {
            (Some(g), Some(d)) if g.tick == p.tick && d.tick == p.tick => Some((g.cell, d.on)),
            _ => None,
        };
        if orders.is_none() && self.base_expected(now) && now < p.since + self.cfg.goal_wait {
            return;
        }
        // Telemetry of tick t: the state at t and the goal as it was before
        // this tick's orders (what a base that never stopped remembers).
        let tel = self.telemetry(p.tick, &p.sense);
        match orders {
            Some((goal, drop_water)) => {
                self.memory.assign(goal);
                self.drop_water = drop_water;
            }
            None => {
                self.stats.without_orders += 1;
                tracing::debug!(uav = %self.cfg.id, tick = p.tick.0, "moving on the last goal");
            }
        }
        let mv: Move = self
            .agent
            .decide(p.tick, &p.sense, self.memory.goal(), self.drop_water);
        if !p.sense.state.is_stop_to(mv.next) {
            self.memory.moved_into(mv.next.cell);
        }
        let bytes = encode(&mv);
        // The Move first: it is what the world waits for.
        out.push(Command::Publish {
            key: self.move_key.clone(),
            bytes: bytes.clone(),
        });
        if self.telemetry_sent != Some(p.tick) {
            out.push(Command::Publish {
                key: self.telemetry_key.clone(),
                bytes: tel.clone(),
            });
        }
        self.had_orders = orders.is_some();
        self.stats.moves += 1;
        self.remember((p.tick, bytes, tel));
        self.pending = None;
    }

    /// [`Self::try_decide`] over the emulated radio: waits for the orders
    /// due at this tick, then acts on the newest received (as `launch sim`'s
    /// radio path does, step for step).
    fn try_decide_radio(&mut self, now: Duration, p: Pending, out: &mut Vec<Command>) {
        let id = self.cfg.id;
        let base_expected = self.base_expected(now);
        let Some(r) = self.radio.as_mut() else {
            return;
        };
        let missing = r.missing(id, p.tick);
        if missing > 0 && base_expected && now < p.since + self.cfg.goal_wait {
            return;
        }
        if missing > 0 {
            self.stats.missing += missing;
            self.stats.without_orders += 1;
            tracing::debug!(uav = %id, tick = p.tick.0, missing, "due orders never came");
        }
        if base_expected {
            // The base sent its orders of this tick (or will): count them.
            for index in [GOAL_INDEX, DROP_INDEX] {
                if let Some(f) = r.fate(id, p.tick, index) {
                    r.drone.count_down(p.tick, f);
                }
            }
        }
        let stale_after = r.link.radio.stale_after();
        let (mv, _, _) = self
            .agent
            .decide_over(&mut r.drone, p.tick, &p.sense, stale_after);
        r.prune(p.tick);
        let tel = r
            .telemetry
            .back()
            .map(|(_, b)| b.clone())
            .unwrap_or_default();
        let bytes = encode(&mv);
        out.push(Command::Publish {
            key: self.move_key.clone(),
            bytes: bytes.clone(),
        });
        self.stats.moves += 1;
        self.remember((p.tick, bytes, tel));
        self.pending = None;
    }
}

fn ms(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

impl UavNode {
    /// The world's token went away or came back. Away: the drone keeps
    /// its state and decides nothing (bounded by `world_wait`). Back: the
    /// wait for orders starts again, since the world re-sends its frame.
    fn on_world_token(&mut self, now: Duration, present: bool) {
        match (present, self.world_gone_at) {
            (false, None) => {
                tracing::warn!(uav = %self.cfg.id, "world token gone: waiting for it");
                self.stats.world_lost += 1;
                self.world_gone_at = Some(now);
            }
            (true, Some(at)) => {
                tracing::info!(uav = %self.cfg.id, "world token back");
                self.stats.world_wait_ms += ms(now.saturating_sub(at));
                self.world_gone_at = None;
                if let Some(p) = self.pending.as_mut() {
                    p.since = now;
                }
                if self.base == BaseSeen::Absent {
                    // A base that went with the world gets its grace again:
                    // it may be coming back with it.
                    self.base_gone_at = Some(now);
                }
            }
            _ => {}
        }
    }

    /// Sets the timer to the next moment a wait may end.
    fn arm(&self, now: Duration, out: &mut Vec<Command>) {
        let mut at: Option<Duration> = None;
        let mut take = |t: Duration| at = Some(at.map_or(t, |a: Duration| a.min(t)));
        if let Some(g) = self.world_gone_at {
            take(g + self.cfg.world_wait);
        }
        if let Some(p) = self.pending {
            take(p.since + self.cfg.goal_wait);
            if self.base == BaseSeen::Unknown {
                take(self.started_at + PRESENCE_WAIT);
            }
            if let Some(g) = self.base_gone_at.filter(|_| self.base == BaseSeen::Absent) {
                if now < g + BASE_GONE_GRACE {
                    take(g + BASE_GONE_GRACE);
                }
            }
        }
        if let Some(at) = at {
            out.push(Command::SetTimer { at: at.max(now) });
        }
    }
}

impl Node for UavNode {
    fn token(&self) -> String {
        keys::alive_uav(&self.cfg.run, self.cfg.id)
    }

    fn subscriptions(&self) -> Vec<String> {
        vec![
            self.tick_key.clone(),
            self.goal_key.clone(),
            self.drop_key.clone(),
        ]
    }

    fn liveliness(&self) -> String {
        keys::alive_world_and_base(&self.cfg.run)
    }

    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
                self.started_at = now;
                tracing::info!(uav = %self.cfg.id, run = %self.cfg.run, "uav up");
            }
            Event::Sample { key, bytes } => {
                if key == self.tick_key {
                    self.on_frame(now, &bytes, out);
                } else {
                    self.on_order(now, &key, &bytes, out);
                }
            }
            Event::Liveliness { key, present } => {
                if key == self.base_key {
                    let was = self.base;
                    self.base = if present {
                        BaseSeen::Present
                    } else {
                        BaseSeen::Absent
                    };
                    if !present && was != BaseSeen::Absent {
                        self.base_gone_at = Some(now);
                    }
                    tracing::info!(uav = %self.cfg.id, present, "base token");
                } else if key == self.world_key {
                    self.on_world_token(now, present);
                } else {
                    return;
                }
                self.try_decide(now, out);
                self.arm(now, out);
            }
            Event::Timer => {
                if let Some(at) = self.world_gone_at {
                    if now >= at + self.cfg.world_wait {
                        tracing::error!(uav = %self.cfg.id, "the world did not come back: stopping");
                        self.stats.world_wait_ms += ms(now.saturating_sub(at));
                        self.finish(out);
                        return;
                    }
                }
                self.try_decide(now, out);
                self.arm(now, out);
            }
            Event::StopRequested => {
                tracing::info!(uav = %self.cfg.id, "stop requested");
                self.finish(out);
            }
        }
    }
}

#[cfg(test)]
mod tests;
