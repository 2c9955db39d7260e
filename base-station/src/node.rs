//! The base-station process's core: DESIGN 6's allocation step, sans I/O.
//!
//! How it works: [`BaseNode`] answers each tick frame of the world with one
//! `Orders` message (goal and DropWater) per UAV, computed once per tick by
//! [`Base`] and cached, so a re-sent frame (the world re-sends until it has every
//! Move) gets the same orders again; frames of earlier ticks are ignored.
//! Offline UAVs (the world's frame says so) are unavailable, so the base
//! re-allocates without a lost UAV on the first frame that shows it gone.
//!
//! Start and restart are one path: before its first allocation the base
//! waits (bounded by `resume_wait`, the [`BaseTimer::AllocateWait`] timer)
//! for the Telemetry of that tick from every online UAV, and takes each
//! UAV's goal and "entered since assigned" flag from it. At tick 0 that is
//! "no goal" for everyone, as in `Base::new`; mid-run it is exactly what
//! the base would remember had it never stopped (the drones kept their
//! last goals meanwhile), so a restarted base resumes from the world's
//! frame and the UAVs' word.
//!
//! With an emulated radio (`BaseConfig::radio`, docs/radio.md) the base
//! allocates tick t as `launch sim`'s radio path does: from the newest
//! telemetry the links have let through by t (a UAV never heard from
//! counts as at the base with a full tank), and the fire map from the
//! world's frame. From the frames it knows where each drone was at each
//! recent tick, so it knows which telemetry is due at t; it waits for
//! exactly that (at most `telemetry_wait`, the same timer), and on a
//! re-sent frame re-sends the orders of the last `max_delay + 1` ticks, any
//! of which a drone may still be waiting for.
//!
//! A world whose token went away is waited for (at most `world_wait`, the
//! [`BaseTimer::WorldWait`] timer), then the base stops.
//!
//! Lines for the supervisor on stdout: [`BaseLine`].

use crate::assign::{Mode, Order};
use crate::base::{Base, UavMemory};
use link::{Perfect, Uplink, Wait};
use messages::node::{
    BASE_RESUME_WAIT, Batch, Command, Event, Input, Msg, Node, Peer, Sub, TELEMETRY_WAIT, Topic,
    WORLD_WAIT, Watch, Wiring,
};
use messages::radio::{LinkModel, LinkStats};
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::view::{BaseStates, BaseView};
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, UavId, WIRE_VERSION};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Duration;

/// The base process's configuration.
#[derive(Debug, Clone)]
pub struct BaseConfig {
    pub map: Map,
    pub mode: Mode,
    pub uavs: u16,
    /// See [`BASE_RESUME_WAIT`].
    pub resume_wait: Duration,
    /// The emulated radio links to the drones; none: the base reads the
    /// world's frame (DESIGN 6).
    pub radio: Option<LinkModel>,
    /// With a radio: see [`TELEMETRY_WAIT`].
    pub telemetry_wait: Duration,
    /// See [`WORLD_WAIT`].
    pub world_wait: Duration,
    /// Which replica this is (its token; nothing else differs).
    pub replica: u8,
    /// A recorder watches: every tick's goals go to it, in batches
    /// ([`messages::node::Batch`]).
    pub record: bool,
}

impl BaseConfig {
    /// A base of `uavs` UAVs on `map` with no radio and the protocol's
    /// waits.
    pub fn new(map: Map, mode: Mode, uavs: u16) -> BaseConfig {
        BaseConfig {
            map,
            mode,
            uavs,
            resume_wait: messages::node::scaled(BASE_RESUME_WAIT, uavs),
            radio: None,
            telemetry_wait: messages::node::scaled(TELEMETRY_WAIT, uavs),
            world_wait: WORLD_WAIT,
            replica: 0,
            record: false,
        }
    }
}

/// One JSON line of the base on stdout (docs/fleet.md).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BaseLine {
    /// The first allocation, at `tick` (> 0: a restarted base), with the
    /// number of UAVs whose goal came from telemetry.
    Resumed { tick: u32, from_telemetry: u16 },
    /// The set of offline UAVs changed: from `tick` on the base allocates
    /// without these.
    Reallocated { tick: u32, offline: Vec<u16> },
    /// The world's last frame came, or a stop request: the base stops.
    Done {
        tick: u32,
        allocations: u32,
        malformed: u32,
        /// With a radio: each uplink's counts, in UAV id order, and the
        /// telemetry due that never came in time.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radio_up: Option<Vec<LinkStats>>,
        #[serde(default)]
        missing: u32,
        /// Times the world's token went away, and ms spent waiting for it.
        #[serde(default)]
        world_lost: u32,
        #[serde(default)]
        world_wait_ms: u64,
    },
}

/// What the base takes from its subscriptions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseInput {
    /// The world's tick frame.
    Frame(Arc<WorldTick>),
    /// Telemetry on the topic of UAV `slot` (which `t.uav` may contradict).
    Telemetry { slot: UavId, t: Telemetry },
}

impl Input for BaseInput {
    fn accept(topic: Topic, msg: Msg) -> Option<BaseInput> {
        match (topic, msg) {
            (Topic::Tick, Msg::Frame(f)) => Some(BaseInput::Frame(f)),
            (Topic::Telemetry(slot), Msg::Telemetry(t)) => Some(BaseInput::Telemetry { slot, t }),
            _ => None,
        }
    }
}

/// The base's waits, one timer each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BaseTimer {
    /// The pending frame has waited long enough for its telemetry
    /// (`resume_wait` before the first allocation, `telemetry_wait` with a
    /// radio): allocate without what is missing.
    AllocateWait,
    /// The world's token has been away for `world_wait`: stop.
    WorldWait,
}

/// One tick's orders as sent, by UAV id.
type Sent = Vec<Orders>;

type Out = Vec<Command<BaseTimer>>;

/// The base process's core (see the module doc).
#[derive(Debug)]
pub struct BaseNode {
    cfg: BaseConfig,
    base: Base,
    /// The last tick allocated and its orders, for re-sends.
    last: Option<Tick>,
    cached: Sent,
    orders: Vec<Order>,
    /// The frame waiting for telemetry, and since when.
    pending: Option<(Arc<WorldTick>, Duration)>,
    primed: bool,
    offline: Vec<u16>,
    /// How the drones' telemetry reaches the base.
    link: Box<dyn Uplink>,
    allocations: u32,
    malformed: u32,
    /// Since when the world's token is away, if it is; and the counts.
    world_gone_at: Option<Duration>,
    world_lost: u32,
    world_wait_ms: u64,
    finished: bool,
    /// The goal last sent to each UAV, for the live view.
    sent: Vec<Option<Cell>>,
    /// Goals for the recorder, when there is one.
    recorded: Batch<BaseView>,
}

impl BaseNode {
    pub fn new(cfg: BaseConfig) -> BaseNode {
        let n = usize::from(cfg.uavs);
        BaseNode {
            base: Base::new(&cfg.map, cfg.mode, cfg.uavs),
            last: None,
            cached: Vec::with_capacity(n),
            orders: Vec::with_capacity(n),
            pending: None,
            primed: false,
            offline: Vec::new(),
            link: match cfg.radio.clone() {
                Some(l) => Box::new(radio::RadioEnd::new(l, cfg.uavs)),
                None => Box::new(Perfect::new(cfg.uavs)),
            },
            allocations: 0,
            malformed: 0,
            world_gone_at: None,
            world_lost: 0,
            world_wait_ms: 0,
            finished: false,
            sent: vec![None; n],
            recorded: Batch::default(),
            cfg,
        }
    }

    /// Ticks allocated so far.
    pub fn allocations(&self) -> u32 {
        self.allocations
    }

    /// Messages dropped because they did not fit: a frame of another fleet
    /// size, telemetry of another UAV than its topic's or of a UAV beyond
    /// the fleet. (Bytes that did not decode are the host's count.)
    pub fn malformed(&self) -> u32 {
        self.malformed
    }

    /// What the base remembers of a UAV.
    pub fn memory(&self, uav: UavId) -> Option<UavMemory> {
        self.base.memory(uav)
    }

    /// Each uplink's counts, with an emulated radio.
    pub fn radio_up(&self) -> Option<Vec<LinkStats>> {
        self.link.radio_up()
    }

    fn done_line(&self, tick: u32) -> BaseLine {
        BaseLine::Done {
            tick,
            allocations: self.allocations,
            malformed: self.malformed,
            radio_up: self.radio_up(),
            missing: self.link.missing_total(),
            world_lost: self.world_lost,
            world_wait_ms: self.world_wait_ms,
        }
    }

    fn line(out: &mut Out, line: &BaseLine) {
        let text = serde_json::to_string(line).expect("base lines are plain data");
        out.push(Command::stdout(text));
    }

    /// The done line, and the core stops.
    fn finish(&mut self, tick: u32, out: &mut Out) {
        if let Some(states) = self.recorded.take() {
            Self::send_states(states, out);
        }
        Self::line(out, &self.done_line(tick));
        self.finished = true;
        out.push(Command::finish());
    }

    fn on_frame(&mut self, now: Duration, frame: Arc<WorldTick>, out: &mut Out) {
        if frame.uavs.len() != usize::from(self.cfg.uavs)
            || frame
                .uavs
                .iter()
                .enumerate()
                .any(|(i, u)| usize::from(u.uav.0) != i)
        {
            self.malformed += 1;
            tracing::warn!(tick = frame.tick.0, "frame of another fleet size: dropped");
            return;
        }
        if frame.done {
            tracing::info!(tick = frame.tick.0, "the run ended");
            return self.finish(frame.tick.0, out);
        }
        match self.last {
            // A re-sent frame: the same orders again (with a radio, those of
            // every tick a drone may still wait for).
            Some(t) if frame.tick == t => return self.resend(out),
            Some(t) if frame.tick < t => return,
            _ => {}
        }
        let held = self.pending.as_ref().map(|(f, _)| &**f);
        match self.link.on_frame(&frame, held, self.primed) {
            Wait::Resend => return self.resend(out),
            Wait::Keep => {}
            Wait::Start { keep_since, arm } => {
                let since = match &self.pending {
                    Some((_, since)) if keep_since => *since,
                    _ => now,
                };
                self.pending = Some((frame, since));
                if arm {
                    let at = now + self.link.wait(&self.cfg);
                    out.push(Command::SetTimer(BaseTimer::AllocateWait, at));
                }
            }
        }
        self.try_allocate(now, out);
    }

    /// Allocates the pending frame once what it waits for is in (the first
    /// frame: every online UAV's telemetry; with a radio, the telemetry due
    /// at its tick), or once the link's wait is over.
    fn try_allocate(&mut self, now: Duration, out: &mut Out) {
        let Some((frame, since)) = &self.pending else {
            return;
        };
        let missing = self.link.missing(frame, self.primed);
        if missing > 0 && now < *since + self.link.wait(&self.cfg) {
            return;
        }
        let Some((frame, _)) = self.pending.take() else {
            return;
        };
        // Nothing is waited for any more.
        out.push(Command::CancelTimer(BaseTimer::AllocateWait));
        let heard = self
            .link
            .hear(&mut self.base, &self.cfg.map, &frame, self.primed, missing);
        if !self.primed {
            self.primed = true;
            Self::line(
                out,
                &BaseLine::Resumed {
                    tick: frame.tick.0,
                    from_telemetry: heard,
                },
            );
        }
        self.note_offline(&frame, out);
        self.link.allocate(&mut self.base, &frame, &mut self.orders);
        self.cache_orders(frame.tick);
        self.link.keep(frame.tick, &self.cached);
        // Only this tick's orders: older ones went out on their own ticks.
        Self::publish(self.cfg.replica, &self.cached, out);
        if let (true, Some(goals)) = (self.cfg.record, self.goals_sent()) {
            if let Some(states) = self.recorded.push(now, goals, frame.done) {
                Self::send_states(states, out);
            }
        }
    }

    fn resend(&self, out: &mut Out) {
        self.link.resend(&self.cached, &mut |orders| {
            Self::publish(self.cfg.replica, orders, out)
        });
    }

    fn note_offline(&mut self, frame: &WorldTick, out: &mut Out) {
        let now_offline = || frame.uavs.iter().filter(|u| !u.online).map(|u| u.uav.0);
        if !now_offline().eq(self.offline.iter().copied()) {
            let offline: Vec<u16> = now_offline().collect();
            tracing::warn!(
                tick = frame.tick.0,
                ?offline,
                "re-allocating: offline uavs changed"
            );
            Self::line(
                out,
                &BaseLine::Reallocated {
                    tick: frame.tick.0,
                    offline: offline.clone(),
                },
            );
            self.offline = offline;
        }
    }

    /// The orders of `tick` as the messages to send, kept for re-sends.
    fn cache_orders(&mut self, tick: Tick) {
        self.cached.clear();
        for o in &self.orders {
            self.cached.push(o.message(tick));
            if let Some(g) = self.sent.get_mut(usize::from(o.uav.0)) {
                *g = Some(o.goal);
            }
        }
        self.last = Some(tick);
        self.allocations += 1;
    }

    /// The goals last sent, of the last tick allocated (once there is one).
    fn goals_sent(&self) -> Option<BaseView> {
        Some(BaseView {
            wire_version: WIRE_VERSION,
            tick: self.last?,
            goals: self.sent.clone(),
        })
    }

    fn send_states(states: Vec<BaseView>, out: &mut Out) {
        out.push(Command::send(Msg::BaseStates(Arc::new(BaseStates {
            wire_version: WIRE_VERSION,
            states,
        }))));
    }

    /// Replica `k`'s orders on its keys.
    fn publish(k: u8, orders: &Sent, out: &mut Out) {
        for o in orders {
            out.push(Command::send(Msg::Orders(k, *o)));
        }
    }

    fn on_telemetry(&mut self, now: Duration, slot: UavId, t: Telemetry, out: &mut Out) {
        if usize::from(slot.0) >= usize::from(self.cfg.uavs) || t.uav != slot {
            self.malformed += 1;
            tracing::warn!(
                slot = slot.0,
                uav = t.uav.0,
                "telemetry of another uav or fleet: dropped"
            );
            return;
        }
        let newest = self.pending.as_ref().map(|(f, _)| f.tick).or(self.last);
        self.link.on_telemetry(t, newest);
        self.try_allocate(now, out);
    }

    fn on_world(&mut self, now: Duration, present: bool, out: &mut Out) {
        tracing::info!(present, "world token");
        match (present, self.world_gone_at) {
            (false, None) => {
                tracing::warn!("world token gone: waiting for it");
                self.world_lost += 1;
                self.world_gone_at = Some(now);
                let at = now + self.cfg.world_wait;
                out.push(Command::SetTimer(BaseTimer::WorldWait, at));
            }
            (true, Some(at)) => {
                self.world_wait_ms += millis(now.saturating_sub(at));
                self.world_gone_at = None;
                out.push(Command::CancelTimer(BaseTimer::WorldWait));
            }
            _ => {}
        }
    }

    fn on_timer(&mut self, now: Duration, timer: BaseTimer, out: &mut Out) {
        match timer {
            BaseTimer::AllocateWait => self.try_allocate(now, out),
            BaseTimer::WorldWait => {
                // Cancelled when the world came back; a stale one is moot.
                let Some(at) = self.world_gone_at else {
                    return;
                };
                tracing::error!("the world did not come back: stopping");
                self.world_wait_ms += millis(now.saturating_sub(at));
                self.finish(self.last.map_or(0, |t| t.0), out);
            }
        }
    }
}

fn millis(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

impl Node for BaseNode {
    type Input = BaseInput;
    type Timer = BaseTimer;

    fn wiring(&self) -> Wiring {
        Wiring {
            token: Peer::Base(self.cfg.replica),
            subs: vec![Sub::One(Topic::Tick), Sub::Telemetry],
            watches: Watch::World,
            announce_after: None,
            publishes: UavId::fleet(self.cfg.uavs)
                .map(|i| Topic::Orders(i, self.cfg.replica))
                .collect(),
        }
    }

    fn view(&self) -> Option<Msg> {
        self.goals_sent().map(|v| Msg::BaseView(Arc::new(v)))
    }

    fn on_event(&mut self, now: Duration, ev: Event<BaseInput, BaseTimer>, out: &mut Out) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
                tracing::info!(uavs = self.cfg.uavs, "base up");
            }
            Event::Input(BaseInput::Frame(f)) => self.on_frame(now, f, out),
            Event::Input(BaseInput::Telemetry { slot, t }) => self.on_telemetry(now, slot, t, out),
            Event::Peer {
                peer: Peer::World,
                present,
            } => self.on_world(now, present, out),
            // Only the world's token is watched.
            Event::Peer { .. } => {}
            Event::Timer(timer) => self.on_timer(now, timer, out),
            Event::StopRequested => {
                tracing::info!("stop requested");
                self.finish(self.last.map_or(0, |t| t.0), out);
            }
        }
    }
}

mod link;
mod radio;
#[cfg(test)]
mod tests;
