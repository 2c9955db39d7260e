//! The UAV process's core: one drone of DESIGN 6, sans I/O.
//!
//! How it works: [`UavNode`] waits for the world's frame of tick t and,
//! while the base is alive, for its `Orders(t)` (goal and DropWater); then its
//! [`Agent`] decides the Move, which is published and cached. Everything is
//! idempotent by tick: a re-sent frame of a tick already answered gets the
//! cached Move again (nothing is decided twice), and so does a frame of
//! the tick before (a world whose last log record was torn plays that
//! tick again); orders and older frames are ignored, and orders may come
//! before their frame (they travel another path). With the base's token
//! gone the drone keeps its last goal and DropWater and moves on the frame
//! alone; a base that is alive but silent is waited for at most
//! `goal_wait`. Each of these waits has its own timer ([`UavTimer`]).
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
pub use fallback::Allocator;
use fallback::Fallback;
use link::{At, Downlink, Order, Perfect};
use messages::node::{
    BASE_GONE_GRACE, Command, Event, GOAL_WAIT, Input, Msg, Node, PRESENCE_WAIT, Peer, Sub,
    TELEMETRY_WAIT, Topic, WORLD_WAIT, Watch, Wiring,
};
use messages::radio::{DroneLinkReport, LinkModel};
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::{UavSense, UavTick, WorldTick};
use messages::{Cell, Tick, UavId};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Duration;

/// The UAV process's configuration.
#[derive(Debug, Clone)]
pub struct UavConfig {
    pub id: UavId,
    pub goal_wait: Duration,
    /// See [`WORLD_WAIT`].
    pub world_wait: Duration,
    /// The emulated radio link to the base; none: every order arrives.
    pub radio: Option<LinkModel>,
    /// With no base heard, allocate as the base would; ignored over the
    /// emulated radio, where the drone keeps its last orders (docs/radio.md).
    pub allocator: Option<Allocator>,
}

impl UavConfig {
    /// Drone `id` of a fleet of `uavs`, with the protocol's waits for a
    /// fleet that size.
    pub fn new(id: UavId, uavs: u16) -> UavConfig {
        UavConfig {
            id,
            goal_wait: messages::node::scaled(GOAL_WAIT, uavs),
            world_wait: WORLD_WAIT,
            radio: None,
            allocator: None,
        }
    }
}

/// What the drone takes from its subscriptions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UavInput {
    /// This drone's part of the world's frame of a tick: what the
    /// lockstep runs on.
    Tick(UavTick),
    /// The whole frame, as the world relays it while no base is heard
    /// (the drones' own allocation reads it).
    Frame(Arc<WorldTick>),
    /// The orders of base replica `k`, on this drone's orders topic of `k`.
    Orders(u8, Orders),
    /// A drone's telemetry, on its topic as the world relays it (heard
    /// only while the drones allocate).
    Telemetry { slot: UavId, t: Telemetry },
}

impl Input for UavInput {
    fn accept(topic: Topic, msg: Msg) -> Option<UavInput> {
        match (topic, msg) {
            (Topic::UavTick(_), Msg::UavTick(t)) => Some(UavInput::Tick(t)),
            (Topic::RelayedTick, Msg::RelayedFrame(f)) => Some(UavInput::Frame(f)),
            (Topic::Orders(_, k), Msg::Orders(_, o)) => Some(UavInput::Orders(k, o)),
            (Topic::Relayed(slot), Msg::Relayed(t)) => Some(UavInput::Telemetry { slot, t }),
            _ => None,
        }
    }
}

/// The drone's waits, each with its own timer. The order breaks ties: the
/// world's loss is seen before a wait for orders that it makes moot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum UavTimer {
    /// The world's token went: stop if it is not back within `world_wait`.
    WorldWait,
    /// A frame waits for its orders at most `goal_wait`.
    GoalWait,
    /// The base's token, unheard since the first frame, is assumed for
    /// [`PRESENCE_WAIT`].
    PresenceWait,
    /// The base's token went: its orders are still waited for during
    /// [`BASE_GONE_GRACE`].
    BaseGrace,
    /// Allocating without a base: the other drones' telemetry of the tick
    /// is waited for at most [`TELEMETRY_WAIT`], as a base waits for it.
    TelemetryWait,
}

type Out = Vec<Command<UavTimer>>;

/// What the drone knows of the bases' tokens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BaseSeen {
    /// Nothing yet: assumed present until `PRESENCE_WAIT` after the first
    /// frame.
    Unknown,
    /// At least one replica's token is up.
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
    /// Well-formed messages refused: a frame without this UAV, another
    /// drone's order, an order no base could have sent yet.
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
    /// Moves decided on the drones' own allocation (no base heard), and
    /// times the drone took the allocation over from a base.
    #[serde(default)]
    pub allocated: u32,
    #[serde(default)]
    pub failovers: u32,
    /// Orders that differed from the first of their tick (kept: the first).
    #[serde(default)]
    pub divergent: u32,
}

/// Who sent an order, and who allocated the orders a drone acted on: a
/// base replica (as the key it came on says), or the drones themselves.
/// Spelt as the replica's identity (`base-<k>`) or `drones`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Allocating {
    Base(u8),
    Drones,
}

impl Allocating {
    /// As the lines and reports spell it.
    pub fn name(self) -> String {
        match self {
            Allocating::Base(k) => fleet_runtime::Role::Base(k).name(),
            Allocating::Drones => "drones".into(),
        }
    }

    pub fn is_base(self) -> bool {
        matches!(self, Allocating::Base(_))
    }
}

impl From<Allocating> for String {
    fn from(a: Allocating) -> String {
        a.name()
    }
}

impl TryFrom<String> for Allocating {
    type Error = String;

    fn try_from(s: String) -> Result<Allocating, String> {
        match fleet_runtime::Role::parse(&s) {
            _ if s == "drones" => Ok(Allocating::Drones),
            Some(fleet_runtime::Role::Base(k)) => Ok(Allocating::Base(k)),
            _ => Err(format!("'{s}': expected base-K or drones")),
        }
    }
}

/// A UAV's line on stdout when the allocation it acts on changes hands:
/// from the frame of `tick` on, it acts on `to`'s orders, not `from`'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename = "uav_failover")]
pub struct FailoverLine {
    pub uav: u16,
    pub tick: u32,
    pub from: Allocating,
    pub to: Allocating,
}

/// The one JSON line of a UAV on stdout, when it stops (docs/fleet.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename = "uav_done")]
pub struct UavLine {
    pub uav: u16,
    #[serde(flatten)]
    pub stats: UavStats,
    /// The downlink's counts, with an emulated radio.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radio: Option<DroneLinkReport>,
}

/// A tick answered, kept to answer its frame again without deciding twice.
#[derive(Debug, Clone, Copy)]
struct Answer {
    tick: Tick,
    mv: Move,
    /// Its Telemetry (none: the link re-sends its own).
    telemetry: Option<Telemetry>,
}

/// The UAV process's core (see the module doc).
#[derive(Debug)]
pub struct UavNode {
    cfg: UavConfig,
    agent: Agent,
    base: BaseSeen,
    /// The base replicas whose tokens are up (bit k: base-k; a token of
    /// no possible replica is no base).
    bases: u8,
    /// When the base's token went away (see [`BASE_GONE_GRACE`]).
    base_gone_at: Option<Duration>,
    /// Since when the world's token is away, if it is.
    world_gone_at: Option<Duration>,
    /// When the first frame came.
    first_frame_at: Option<Duration>,
    pending: Option<Pending>,
    /// The newest whole frame relayed (the drones' allocation reads the
    /// pending tick's).
    frame: Option<Arc<WorldTick>>,
    /// What the drones' allocation needs, kept from the first frame on
    /// (the others' telemetry may come before this drone sees the base go).
    fallback: Option<Fallback>,
    /// Allocating for itself (no base heard), since when.
    allocating: Option<Duration>,
    /// The last tick answered.
    answered: Option<Answer>,
    /// The answer before it: a world whose last log record was torn
    /// resumes one tick behind the drones and asks for that tick again.
    earlier: Option<Answer>,
    /// How the base's orders reach the drone.
    link: Box<dyn Downlink>,
    stats: UavStats,
    /// The goal and DropWater of the last Move decided.
    acted_on: (Option<Cell>, bool),
    /// Who allocated the last orders acted on.
    source: Option<Allocating>,
    finished: bool,
}

impl UavNode {
    pub fn new(cfg: UavConfig, agent: Agent) -> UavNode {
        UavNode {
            base: BaseSeen::Unknown,
            bases: 0,
            base_gone_at: None,
            world_gone_at: None,
            first_frame_at: None,
            pending: None,
            frame: None,
            fallback: None,
            allocating: None,
            answered: None,
            earlier: None,
            link: match cfg.radio.clone() {
                Some(l) => Box::new(radio::RadioEnd::new(l)),
                // Without a radio: a drone with an allocator allocates.
                None => Box::new(Perfect::new(cfg.allocator.is_some())),
            },
            stats: UavStats::default(),
            acted_on: (None, false),
            source: None,
            finished: false,
            agent,
            cfg,
        }
    }

    /// The goal and DropWater the last Move was decided on (the in-process
    /// simulator's invariants check them).
    pub fn acted_on(&self) -> (Option<Cell>, bool) {
        self.acted_on
    }

    pub fn stats(&self) -> UavStats {
        self.stats
    }

    /// The goal the drone flies to and whether it has entered it.
    pub fn goal(&self) -> (Option<Cell>, bool) {
        self.link.goal()
    }

    /// The downlink's counts, with an emulated radio.
    pub fn radio_report(&self) -> Option<DroneLinkReport> {
        self.link.report()
    }

    fn finish(&mut self, out: &mut Out) {
        self.finished = true;
        let line = UavLine {
            uav: self.cfg.id.0,
            stats: self.stats,
            radio: self.radio_report(),
        };
        out.push(Command::stdout(
            serde_json::to_string(&line).expect("uav lines are plain data"),
        ));
        out.push(Command::finish());
    }

    /// With no base heard, does this drone allocate? Not over the radio
    /// (docs/radio.md).
    fn allocates(&self) -> bool {
        self.cfg.allocator.is_some() && self.cfg.radio.is_none()
    }

    /// Are a base's orders still to be waited for? A drone that allocates
    /// stops waiting as soon as no base's token is up: it only acts on its
    /// own allocation once every online drone's telemetry of the tick has
    /// come through the world (see `allocate`), which a world gone down
    /// with the base cannot relay.
    fn base_expected(&self, now: Duration) -> bool {
        match self.base {
            BaseSeen::Present => true,
            BaseSeen::Absent => {
                !self.allocates()
                    && self
                        .base_gone_at
                        .is_some_and(|at| now < at + BASE_GONE_GRACE)
            }
            BaseSeen::Unknown => self
                .first_frame_at
                .is_none_or(|at| now < at + PRESENCE_WAIT),
        }
    }

    /// The Telemetry a base may wait for, on a frame of `tick` come again.
    fn resend_telemetry(
        &self,
        tick: Tick,
        sense: &UavSense,
        answered: Option<&Telemetry>,
        out: &mut Out,
    ) {
        for t in self.link.resend(tick, sense, answered) {
            out.push(Command::send(Msg::Telemetry(t)));
        }
    }

    /// A whole frame relayed: kept for the drones' allocation if it is of
    /// a fleet holding this drone and not older than the pending tick.
    fn on_whole_frame(&mut self, now: Duration, frame: Arc<WorldTick>, out: &mut Out) {
        let mine = frame.uavs.get(usize::from(self.cfg.id.0));
        if mine.is_none_or(|s| s.uav != self.cfg.id) {
            self.stats.malformed += 1;
            tracing::warn!(uav = %self.cfg.id, tick = frame.tick.0, "relayed frame without this uav: dropped");
            return;
        }
        if self.pending.is_some_and(|p| frame.tick < p.tick) {
            return;
        }
        self.frame = Some(frame);
        if self.allocating.is_some() {
            self.try_decide(now, out);
        }
    }

    fn on_frame(&mut self, now: Duration, frame: UavTick, out: &mut Out) {
        let sense = frame.sense;
        if sense.uav != self.cfg.id {
            self.stats.malformed += 1;
            tracing::warn!(uav = %self.cfg.id, tick = frame.tick.0, "frame of another uav: dropped");
            return;
        }
        if self.first_frame_at.is_none() {
            self.first_frame_at = Some(now);
            if self.base == BaseSeen::Unknown {
                out.push(Command::SetTimer(
                    UavTimer::PresenceWait,
                    now + PRESENCE_WAIT,
                ));
            }
        }
        if frame.done {
            tracing::info!(uav = %self.cfg.id, tick = frame.tick.0, "the run ended");
            self.finish(out);
            return;
        }
        if self.pending.is_some_and(|p| p.tick > frame.tick) {
            return;
        }
        let again = [self.answered, self.earlier]
            .into_iter()
            .flatten()
            .find(|a| a.tick == frame.tick);
        if let Some(a) = again {
            // A re-sent frame, or a tick played again: the cached answer.
            self.stats.resent += 1;
            out.push(Command::send(Msg::Move(a.mv)));
            self.resend_telemetry(frame.tick, &sense, a.telemetry.as_ref(), out);
            return;
        }
        if self.answered.is_some_and(|a| frame.tick < a.tick) {
            return;
        }
        match &self.pending {
            Some(p) if p.tick == frame.tick => {
                // A re-sent frame while waiting for orders: say where we
                // are (a starting base waits for this) and wait on.
                self.resend_telemetry(frame.tick, &sense, None, out);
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
                out.push(Command::SetTimer(
                    UavTimer::GoalWait,
                    since + self.cfg.goal_wait,
                ));
                if let Some(t) = self.link.on_frame(self.cfg.id, frame.tick, &sense) {
                    out.push(Command::send(Msg::Telemetry(t)));
                }
                if self.fallback.is_none() {
                    if let Some(a) = self.cfg.allocator.as_ref().filter(|_| self.allocates()) {
                        self.fallback = Some(Fallback::new(a, frame.fleet));
                    }
                }
                if self.allocating.is_some() {
                    self.say_where(out);
                }
            }
        }
        self.try_decide(now, out);
    }

    /// A replica's orders: the goal and the DropWater, each taken on its
    /// own (an emulated radio decides the fate of each).
    fn on_orders(&mut self, now: Duration, from: u8, orders: Orders, out: &mut Out) {
        let at = At {
            id: self.cfg.id,
            pending: self.pending.map(|p| p.tick),
            answered: self.answered.map(|a| a.tick),
        };
        let (goal, drop) = orders.split();
        let from = Allocating::Base(from);
        // Another drone's orders, or ones no base could have sent yet (both
        // halves are taken, each on its own, whatever the other's fate).
        let genuine = orders.uav == self.cfg.id && {
            let goal = self.link.take(at, from, Order::Goal(goal));
            self.link.take(at, from, Order::Drop(drop)) && goal
        };
        if !genuine {
            self.stats.malformed += 1;
        }
        self.stats.divergent = self.link.divergent();
        self.try_decide(now, out);
    }

    fn remember(&mut self, answer: Answer) {
        self.earlier = self.answered.replace(answer);
    }

    /// Decides the pending frame's Move if its orders are in, or may no
    /// longer be waited for.
    fn try_decide(&mut self, now: Duration, out: &mut Out) {
        let Some(p) = self.pending else {
            return;
        };
        if self.world_gone_at.is_some() {
            // Nobody to take a Move: the world resumes this tick, or an
            // earlier one, and asks again.
            return;
        }
        let base_expected = self.base_expected(now);
        if !base_expected && self.allocates() {
            if self.allocating.is_none() {
                self.take_over(now, p.tick, out);
            }
            if self.link.missing(self.cfg.id, p.tick) > 0 && !self.allocate(now, p, out) {
                return;
            }
        }
        let missing = self.link.missing(self.cfg.id, p.tick);
        if missing > 0 && base_expected && now < p.since + self.cfg.goal_wait {
            return;
        }
        let d = self
            .link
            .decide(&mut self.agent, &p, base_expected, missing);
        self.stats.missing += d.missing;
        self.stats.without_orders += u32::from(d.without_orders);
        // The Move first: it is what the world waits for.
        out.push(Command::send(Msg::Move(d.mv)));
        if let Some(t) = d.telemetry.filter(|_| d.send_telemetry) {
            out.push(Command::send(Msg::Telemetry(t)));
        }
        self.stats.moves += 1;
        self.acted_on = d.acted_on;
        if let Some(now) = d.source {
            if let Some(was) = self.source.filter(|&was| was != now) {
                self.failover_line(p.tick.0, was, now, out);
            }
            self.source = Some(now);
        }
        self.remember(Answer {
            tick: p.tick,
            mv: d.mv,
            telemetry: d.telemetry,
        });
        self.pending = None;
        out.push(Command::CancelTimer(UavTimer::GoalWait));
    }
}

/// The drones' own allocation (`fallback.rs`).
impl UavNode {
    /// No base heard: from the pending frame of `tick` on, the drones
    /// allocate, from the others' telemetry (relayed by the world), and
    /// this drone says where it is.
    fn take_over(&mut self, now: Duration, tick: Tick, out: &mut Out) {
        if self.fallback.is_none() {
            return;
        }
        tracing::warn!(uav = %self.cfg.id, tick = tick.0, "no base heard: the drones allocate");
        self.allocating = Some(now);
        self.stats.failovers += 1;
        self.say_where(out);
    }

    /// A base is heard again: it allocates from the next tick it sees.
    fn hand_back(&mut self, now: Duration, out: &mut Out) {
        if self.allocating.take().is_none() {
            return;
        }
        tracing::info!(uav = %self.cfg.id, "a base is back: it allocates");
        out.push(Command::CancelTimer(UavTimer::TelemetryWait));
        // A base back from a restart first hears where everyone is.
        self.wait_for_orders_again(now, out);
    }

    fn failover_line(&self, tick: u32, from: Allocating, to: Allocating, out: &mut Out) {
        let line = FailoverLine {
            uav: self.cfg.id.0,
            tick,
            from,
            to,
        };
        out.push(Command::stdout(
            serde_json::to_string(&line).expect("uav lines are plain data"),
        ));
    }

    /// Sends (and keeps) this drone's telemetry of the pending tick: the
    /// other drones allocate from it.
    fn say_where(&mut self, out: &mut Out) {
        let (Some(p), Some(fb)) = (self.pending, self.fallback.as_mut()) else {
            return;
        };
        if let Some(t) = self.link.telemetry_now(p.tick, &p.sense) {
            fb.hear(self.cfg.id, t);
            out.push(Command::send(Msg::Telemetry(t)));
        }
    }

    fn on_telemetry(&mut self, now: Duration, slot: UavId, t: Telemetry, out: &mut Out) {
        // Before the first frame nothing is allocated yet; the world
        // relays on every re-sent frame.
        let Some(fb) = self.fallback.as_mut() else {
            return;
        };
        if !fb.hear(slot, t) {
            self.stats.malformed += 1;
            return;
        }
        if self.allocating.is_some() {
            self.try_decide(now, out);
        }
    }

    /// The drones' orders of the pending tick, taken as the base's would
    /// be, once every online drone's telemetry of it is in (or waited for
    /// long enough); false while it waits.
    fn allocate(&mut self, now: Duration, p: Pending, out: &mut Out) -> bool {
        let (Some(fb), Some(since)) = (self.fallback.as_mut(), self.allocating) else {
            return true;
        };
        // The world relays the whole frame and the telemetry once it too
        // hears no base: both are waited for, as a base waits for
        // telemetry.
        let frame = self.frame.as_ref().filter(|f| f.tick == p.tick);
        let from = p.since.max(since);
        if frame.is_none_or(|f| fb.missing(f) > 0) && now < from + TELEMETRY_WAIT {
            out.push(Command::SetTimer(
                UavTimer::TelemetryWait,
                from + TELEMETRY_WAIT,
            ));
            return false;
        }
        out.push(Command::CancelTimer(UavTimer::TelemetryWait));
        let Some(orders) = frame.and_then(|f| fb.orders_of(self.cfg.id, f)) else {
            return true;
        };
        let (goal, drop) = orders.split();
        let at = At {
            id: self.cfg.id,
            pending: Some(p.tick),
            answered: self.answered.map(|a| a.tick),
        };
        self.link.take(at, Allocating::Drones, Order::Goal(goal));
        self.link.take(at, Allocating::Drones, Order::Drop(drop));
        self.stats.allocated += 1;
        true
    }
}

fn ms(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

impl UavNode {
    /// A base replica's token came or went; only whether any is up
    /// matters. None left: its orders are still waited for during the
    /// grace (the world may be going down with it), unless the drones
    /// allocate.
    fn on_base_token(&mut self, now: Duration, k: u8, present: bool, out: &mut Out) {
        tracing::info!(uav = %self.cfg.id, replica = k, present, "base token");
        if k >= messages::node::MAX_BASES {
            return;
        }
        if present {
            self.bases |= 1 << k;
        } else {
            self.bases &= !(1 << k);
        }
        self.link.bases_up(self.bases);
        let present = self.bases != 0;
        let was = self.base;
        if was == BaseSeen::Unknown {
            out.push(Command::CancelTimer(UavTimer::PresenceWait));
        }
        if present {
            self.base = BaseSeen::Present;
            if was == BaseSeen::Absent {
                out.push(Command::CancelTimer(UavTimer::BaseGrace));
            }
            self.hand_back(now, out);
        } else {
            self.base = BaseSeen::Absent;
            if was != BaseSeen::Absent {
                self.base_gone_at = Some(now);
                out.push(Command::SetTimer(
                    UavTimer::BaseGrace,
                    now + BASE_GONE_GRACE,
                ));
            }
        }
    }

    /// The pending frame's orders are waited for afresh, from `now`.
    fn wait_for_orders_again(&mut self, now: Duration, out: &mut Out) {
        if let Some(p) = self.pending.as_mut() {
            p.since = now;
            out.push(Command::SetTimer(
                UavTimer::GoalWait,
                now + self.cfg.goal_wait,
            ));
        }
    }

    /// The world's token went away or came back. Away: the drone keeps
    /// its state and decides nothing (bounded by `world_wait`). Back: the
    /// wait for orders starts again, since the world re-sends its frame.
    fn on_world_token(&mut self, now: Duration, present: bool, out: &mut Out) {
        match (present, self.world_gone_at) {
            (false, None) => {
                tracing::warn!(uav = %self.cfg.id, "world token gone: waiting for it");
                self.stats.world_lost += 1;
                self.world_gone_at = Some(now);
                out.push(Command::SetTimer(
                    UavTimer::WorldWait,
                    now + self.cfg.world_wait,
                ));
            }
            (true, Some(at)) => {
                tracing::info!(uav = %self.cfg.id, "world token back");
                self.stats.world_wait_ms += ms(now.saturating_sub(at));
                self.world_gone_at = None;
                out.push(Command::CancelTimer(UavTimer::WorldWait));
                self.wait_for_orders_again(now, out);
                if self.base == BaseSeen::Absent {
                    // A base that went with the world gets its grace again:
                    // it may be coming back with it.
                    self.base_gone_at = Some(now);
                    out.push(Command::SetTimer(
                        UavTimer::BaseGrace,
                        now + BASE_GONE_GRACE,
                    ));
                }
            }
            _ => {}
        }
    }

    /// The world did not come back within `world_wait`.
    fn on_world_wait(&mut self, now: Duration, out: &mut Out) {
        if let Some(at) = self.world_gone_at {
            tracing::error!(uav = %self.cfg.id, "the world did not come back: stopping");
            self.stats.world_wait_ms += ms(now.saturating_sub(at));
            self.finish(out);
        }
    }
}

impl Node for UavNode {
    type Input = UavInput;
    type Timer = UavTimer;

    fn wiring(&self) -> Wiring {
        let id = self.cfg.id;
        let mut subs = vec![Sub::One(Topic::UavTick(id)), Sub::OrdersOf(id)];
        // Nothing comes on them while a base is up: the world relays only
        // while none is. Subscribed from the start, so that nothing
        // relayed is missed in the moment the base goes.
        if self.allocates() {
            subs.extend([Sub::One(Topic::RelayedTick), Sub::Relayed]);
        }
        Wiring {
            token: Peer::Uav(id),
            subs,
            watches: Watch::WorldAndBase,
            announce_after: Some(Watch::Base),
            publishes: vec![Topic::Move(id), Topic::Telemetry(id)],
        }
    }

    fn on_event(&mut self, now: Duration, ev: Event<UavInput, UavTimer>, out: &mut Out) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
                tracing::info!(uav = %self.cfg.id, "uav up");
            }
            Event::Input(UavInput::Tick(t)) => self.on_frame(now, t, out),
            Event::Input(UavInput::Frame(f)) => self.on_whole_frame(now, f, out),
            Event::Input(UavInput::Telemetry { slot, t }) => self.on_telemetry(now, slot, t, out),
            Event::Input(UavInput::Orders(k, o)) => self.on_orders(now, k, o, out),
            Event::Peer { peer, present } => {
                match peer {
                    Peer::Base(k) => self.on_base_token(now, k, present, out),
                    Peer::World => self.on_world_token(now, present, out),
                    Peer::Uav(_) => return,
                }
                self.try_decide(now, out);
            }
            Event::Timer(UavTimer::WorldWait) => self.on_world_wait(now, out),
            Event::Timer(
                UavTimer::GoalWait
                | UavTimer::PresenceWait
                | UavTimer::BaseGrace
                | UavTimer::TelemetryWait,
            ) => {
                self.try_decide(now, out);
            }
            Event::StopRequested => {
                tracing::info!(uav = %self.cfg.id, "stop requested");
                self.finish(out);
            }
        }
    }
}

mod fallback;
mod link;
mod radio;
#[cfg(test)]
mod tests;
