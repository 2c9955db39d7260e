//! The base-station process's core: DESIGN 6's allocation step, sans I/O.
//!
//! How it works: [`BaseNode`] answers each tick frame of the world with one
//! `Goal` and one `DropWater` per UAV, computed once per tick by [`Base`]
//! and cached, so a re-sent frame (the world re-sends until it has every
//! Move) gets the same orders again, byte for byte; frames of earlier
//! ticks are ignored. Offline UAVs (the world's frame says so) are
//! unavailable, so the base re-allocates without a lost UAV on the first
//! frame that shows it gone.
//!
//! Start and restart are one path: before its first allocation the base
//! waits (bounded by `resume_wait`) for the Telemetry of that tick from
//! every online UAV, and takes each UAV's goal and "entered since assigned"
//! flag from it. At tick 0 that is "no goal" for everyone, as in
//! `Base::new`; mid-run it is exactly what the base would remember had it
//! never stopped (the drones kept their last goals meanwhile), so a
//! restarted base resumes from the world's frame and the UAVs' word.
//!
//! With an emulated radio (`BaseConfig::radio`, docs/radio.md) the base
//! allocates tick t as `launch sim`'s radio path does: from the newest
//! telemetry the links have let through by t (a UAV never heard from
//! counts as at the base with a full tank), and the fire map from the
//! world's frame. From the frames it knows where each drone was at each
//! recent tick, so it knows which telemetry is due at t; it waits for
//! exactly that (at most `telemetry_wait`), and on a re-sent frame re-sends
//! the orders of the last `max_delay + 1` ticks, any of which a drone may
//! still be waiting for.
//!
//! Lines for the supervisor on stdout: [`BaseLine`].

use crate::assign::{Mode, Order, UavReport, radio_reports};
use crate::base::{Base, BaseSnapshot, UavMemory};
use messages::node::{Command, Event, Node};
use messages::radio::{BaseRadio, Direction, Fate, History, LinkModel, LinkStats, TELEMETRY_INDEX};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::view::BaseView;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, UavId, WIRE_VERSION, decode, encode, net::keys};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, VecDeque};
use std::time::Duration;

/// How long a starting base waits for the UAVs' telemetry of its first
/// frame. The UAVs publish it on every copy of a frame, and the world
/// re-sends frames every 100 ms, so a few hundred ms is plenty; after it
/// the UAVs that said nothing start with no goal.
pub const RESUME_WAIT: Duration = Duration::from_millis(1000);

/// With a radio: how long the base waits for the telemetry due at a tick
/// before it allocates without it. Shorter than a UAV's wait for its orders
/// (`GOAL_WAIT`, 2 s), so a late message costs one slow tick, not a drone
/// flying on without its orders; long against a TCP retransmission over a
/// lossy link (`--netns`), which is what it waits out in practice.
pub const TELEMETRY_WAIT: Duration = Duration::from_millis(1500);

/// How long the base waits for a world whose token has gone away before
/// it stops (it keeps its memory meanwhile; a world restarts from its log
/// in about a second).
pub const WORLD_WAIT: Duration = Duration::from_secs(30);

/// The base process's configuration.
#[derive(Debug, Clone)]
pub struct BaseConfig {
    pub run: String,
    pub map: Map,
    pub mode: Mode,
    pub uavs: u16,
    pub resume_wait: Duration,
    /// The emulated radio links to the drones; none: the base reads the
    /// world's frame (DESIGN 6).
    pub radio: Option<LinkModel>,
    /// With a radio: see [`TELEMETRY_WAIT`].
    pub telemetry_wait: Duration,
    /// See [`WORLD_WAIT`].
    pub world_wait: Duration,
}

/// One JSON line of the base on stdout (docs/fleet.md).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BaseLine {
    /// The first allocation, at `tick` (> 0: a restarted base), with the
    /// number of UAVs whose goal came from telemetry.
    Resumed { tick: u32, from_telemetry: u8 },
    /// The set of offline UAVs changed: from `tick` on the base allocates
    /// without these.
    Reallocated { tick: u32, offline: Vec<u8> },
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

/// One tick's orders, encoded: (UAV index, Goal bytes, DropWater bytes).
type Encoded = Vec<(usize, Vec<u8>, Vec<u8>)>;

/// The base's end of the emulated links (see the module doc).
#[derive(Debug)]
struct RadioEnd {
    link: LinkModel,
    base: BaseRadio,
    /// Each UAV's cell and whether it was online, at the recent ticks.
    frames: History<Vec<(Cell, bool)>>,
    /// (uav, tick) of the telemetry received, within the window.
    seen: BTreeSet<(u8, Tick)>,
    /// The orders of the recent ticks, encoded, for re-sends.
    sent: VecDeque<(Tick, Encoded)>,
    reports: Vec<UavReport>,
    /// The frame waiting for its due telemetry, and since when.
    pending: Option<(WorldTick, Duration)>,
    missing: u32,
}

impl RadioEnd {
    fn new(link: LinkModel, uavs: u16) -> RadioEnd {
        let keep = link.radio.max_delay() as usize + 1;
        RadioEnd {
            link,
            base: BaseRadio::new(uavs),
            frames: History::new(keep),
            seen: BTreeSet::new(),
            sent: VecDeque::with_capacity(keep),
            reports: Vec::with_capacity(usize::from(uavs)),
            pending: None,
            missing: 0,
        }
    }

    /// Telemetry due at `now` by the radio that has not come in.
    fn missing_at(&self, now: Tick) -> u32 {
        let mut n = 0;
        for s in self.link.window(now) {
            let Some(cells) = self.frames.at(s) else {
                continue;
            };
            for (i, &(cell, online)) in cells.iter().enumerate() {
                let uav = UavId(i as u8);
                if online
                    && self.link.fate(uav, Direction::Up, s, TELEMETRY_INDEX, cell)
                        == Fate::Arrives(now)
                    && !self.seen.contains(&(uav.0, s))
                {
                    n += 1;
                }
            }
        }
        n
    }
}

/// The base process's core (see the module doc).
#[derive(Debug)]
pub struct BaseNode {
    cfg: BaseConfig,
    base: Base,
    tick_key: String,
    goal_keys: Vec<String>,
    drop_keys: Vec<String>,
    /// The last tick allocated and its orders, encoded, for re-sends.
    last: Option<Tick>,
    cached: Encoded,
    orders: Vec<Order>,
    /// The newest telemetry of each UAV.
    telemetry: Vec<Option<Telemetry>>,
    /// The first frame, waiting for telemetry; when it came.
    pending: Option<(WorldTick, Duration)>,
    primed: bool,
    offline: Vec<u8>,
    radio: Option<RadioEnd>,
    allocations: u32,
    malformed: u32,
    /// Since when the world's token is away, if it is; and the counts.
    world_gone_at: Option<Duration>,
    world_lost: u32,
    world_wait_ms: u64,
    finished: bool,
    /// The goal last sent to each UAV, for the live view.
    sent: Vec<Option<Cell>>,
}

impl BaseNode {
    pub fn new(cfg: BaseConfig) -> BaseNode {
        let n = usize::from(cfg.uavs);
        BaseNode {
            base: Base::new(&cfg.map, cfg.mode, cfg.uavs),
            tick_key: keys::tick(&cfg.run),
            goal_keys: UavId::fleet(cfg.uavs)
                .map(|i| keys::goal(&cfg.run, i))
                .collect(),
            drop_keys: UavId::fleet(cfg.uavs)
                .map(|i| keys::drop_water(&cfg.run, i))
                .collect(),
            last: None,
            cached: Vec::with_capacity(n),
            orders: Vec::with_capacity(n),
            telemetry: vec![None; n],
            pending: None,
            primed: false,
            offline: Vec::new(),
            radio: cfg.radio.clone().map(|l| RadioEnd::new(l, cfg.uavs)),
            allocations: 0,
            malformed: 0,
            world_gone_at: None,
            world_lost: 0,
            world_wait_ms: 0,
            finished: false,
            sent: vec![None; n],
            cfg,
        }
    }

    /// Ticks allocated so far.
    pub fn allocations(&self) -> u32 {
        self.allocations
    }

    /// Samples dropped because they did not decode or did not fit.
    pub fn malformed(&self) -> u32 {
        self.malformed
    }

    /// What the base remembers of a UAV.
    pub fn memory(&self, uav: UavId) -> Option<UavMemory> {
        self.base.memory(uav)
    }

    /// Each uplink's counts, with an emulated radio.
    pub fn radio_up(&self) -> Option<Vec<LinkStats>> {
        self.radio.as_ref().map(|r| r.base.up.clone())
    }

    fn done_line(&self, tick: u32) -> BaseLine {
        BaseLine::Done {
            tick,
            allocations: self.allocations,
            malformed: self.malformed,
            radio_up: self.radio_up(),
            missing: self.radio.as_ref().map_or(0, |r| r.missing),
            world_lost: self.world_lost,
            world_wait_ms: self.world_wait_ms,
        }
    }

    fn line(out: &mut Vec<Command>, line: &BaseLine) {
        let text = serde_json::to_string(line).expect("base lines are plain data");
        out.push(Command::Stdout(text));
    }

    fn on_frame(&mut self, now: Duration, bytes: &[u8], out: &mut Vec<Command>) {
        let frame: WorldTick = match decode(bytes) {
            Ok(f) => f,
            Err(e) => {
                self.malformed += 1;
                tracing::warn!(key = %self.tick_key, error = %e, "malformed frame: dropped");
                return;
            }
        };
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
            Self::line(out, &self.done_line(frame.tick.0));
            self.finished = true;
            out.push(Command::Finish);
            return;
        }
        match self.last {
            Some(t) if frame.tick == t => {
                // A re-sent frame: the same orders again (with a radio, those
                // of every tick a drone may still wait for).
                if self.radio.is_some() {
                    self.publish_window(out);
                } else {
                    self.publish_cached(out);
                }
                return;
            }
            Some(t) if frame.tick < t => return,
            _ => {}
        }
        if self.radio.is_some() {
            self.on_radio_frame(now, frame, out);
            return;
        }
        if !self.primed {
            match &self.pending {
                None => {
                    self.pending = Some((frame, now));
                    out.push(Command::SetTimer {
                        at: now + self.cfg.resume_wait,
                    });
                }
                // A newer frame (paced mode closed the one waited on): wait
                // for its telemetry instead, bounded from the first frame.
                Some((f, since)) if f.tick < frame.tick => {
                    let since = *since;
                    self.pending = Some((frame, since));
                }
                Some(_) => {}
            }
            self.try_prime(now, out);
            return;
        }
        self.allocate(&frame, out);
    }

    /// Takes the UAVs' goals from their telemetry of the pending frame's
    /// tick once every online UAV has sent it, or once `resume_wait` is over.
    fn try_prime(&mut self, now: Duration, out: &mut Vec<Command>) {
        let Some((frame, since)) = &self.pending else {
            return;
        };
        let all_in = frame.uavs.iter().filter(|u| u.online).all(|u| {
            self.telemetry[usize::from(u.uav.0)]
                .as_ref()
                .is_some_and(|t| t.tick >= frame.tick)
        });
        if !all_in && now < *since + self.cfg.resume_wait {
            return;
        }
        let Some((frame, _)) = self.pending.take() else {
            return;
        };
        let mut from_telemetry = 0u8;
        let uavs: Vec<UavMemory> = self
            .telemetry
            .iter()
            .map(|t| match t {
                Some(t) => {
                    from_telemetry += 1;
                    UavMemory {
                        goal: t.goal.filter(|&g| self.cfg.map.is_flyable(g)),
                        entered_goal: t.entered_goal,
                    }
                }
                None => UavMemory::default(),
            })
            .collect();
        let snap = BaseSnapshot {
            base: self.cfg.map.base(),
            mode: self.cfg.mode,
            tick: None,
            uavs,
        };
        match Base::restore(&self.cfg.map, snap) {
            Ok(b) => self.base = b,
            Err(e) => tracing::warn!(error = %e, "telemetry does not fit the map: starting afresh"),
        }
        self.primed = true;
        tracing::info!(tick = frame.tick.0, from_telemetry, "first allocation");
        Self::line(
            out,
            &BaseLine::Resumed {
                tick: frame.tick.0,
                from_telemetry,
            },
        );
        self.allocate(&frame, out);
    }

    /// A new frame with a radio: note where each drone is and what it sent,
    /// then allocate once the telemetry due has come.
    fn on_radio_frame(&mut self, now: Duration, frame: WorldTick, out: &mut Vec<Command>) {
        let Some(r) = self.radio.as_mut() else {
            return;
        };
        if r.pending
            .as_ref()
            .is_some_and(|(p, _)| p.tick == frame.tick)
        {
            // A re-sent frame while waiting for telemetry (the drones re-send
            // theirs on it): a drone may still wait for older orders.
            self.publish_window(out);
            return;
        }
        let t = frame.tick;
        r.frames.record(
            t,
            frame
                .uavs
                .iter()
                .map(|u| (u.state.cell, u.online))
                .collect(),
        );
        for u in frame.uavs.iter().filter(|u| u.online) {
            let fate = r
                .link
                .fate(u.uav, Direction::Up, t, TELEMETRY_INDEX, u.state.cell);
            r.base.count_up(u.uav, t, fate);
        }
        r.pending = Some((frame, now));
        out.push(Command::SetTimer {
            at: now + self.cfg.telemetry_wait,
        });
        self.try_allocate_radio(now, out);
    }

    /// Allocates the pending frame once the telemetry due at its tick is in,
    /// or `telemetry_wait` is over.
    fn try_allocate_radio(&mut self, now: Duration, out: &mut Vec<Command>) {
        let Some(r) = self.radio.as_mut() else {
            return;
        };
        let Some((frame, since)) = &r.pending else {
            return;
        };
        let missing = r.missing_at(frame.tick);
        if missing > 0 && now < *since + self.cfg.telemetry_wait {
            return;
        }
        let Some((frame, _)) = r.pending.take() else {
            return;
        };
        if missing > 0 {
            r.missing += missing;
            tracing::debug!(tick = frame.tick.0, missing, "due telemetry never came");
        }
        let heard = radio_reports(&mut r.base, &frame, self.cfg.map.base(), &mut r.reports);
        let oldest = frame.tick.0.saturating_sub(r.link.radio.max_delay());
        r.seen.retain(|(_, t)| t.0 >= oldest);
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
        let Some(r) = self.radio.as_mut() else {
            return;
        };
        self.base
            .allocate_from_into(frame.tick, &frame.burning, &r.reports, &mut self.orders);
        self.cache_orders(frame.tick);
        let Some(r) = self.radio.as_mut() else {
            return;
        };
        if r.sent.len() > r.link.radio.max_delay() as usize {
            r.sent.pop_front();
        }
        r.sent.push_back((frame.tick, self.cached.clone()));
        // Only this tick's orders: older ones went out on their own ticks.
        self.publish_cached(out);
    }

    /// The orders of every tick still in the window (a re-sent frame).
    fn publish_window(&self, out: &mut Vec<Command>) {
        let Some(r) = &self.radio else {
            return;
        };
        for (_, cached) in &r.sent {
            self.publish(cached, out);
        }
    }

    fn note_offline(&mut self, frame: &WorldTick, out: &mut Vec<Command>) {
        let offline: Vec<u8> = frame
            .uavs
            .iter()
            .filter(|u| !u.online)
            .map(|u| u.uav.0)
            .collect();
        if offline != self.offline {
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

    fn allocate(&mut self, frame: &WorldTick, out: &mut Vec<Command>) {
        self.note_offline(frame, out);
        self.base.on_tick_into(frame, &mut self.orders);
        self.cache_orders(frame.tick);
        self.publish_cached(out);
    }

    /// Encodes the orders of `tick` for publishing and re-sends.
    fn cache_orders(&mut self, tick: Tick) {
        self.cached.clear();
        for o in &self.orders {
            self.cached.push((
                usize::from(o.uav.0),
                encode(&o.goal_message(tick)),
                encode(&o.drop_water_message(tick)),
            ));
            if let Some(g) = self.sent.get_mut(usize::from(o.uav.0)) {
                *g = Some(o.goal);
            }
        }
        self.last = Some(tick);
        self.allocations += 1;
    }

    fn publish_cached(&self, out: &mut Vec<Command>) {
        self.publish(&self.cached, out);
    }

    fn publish(&self, orders: &Encoded, out: &mut Vec<Command>) {
        for (i, goal, drop) in orders {
            out.push(Command::Publish {
                key: self.goal_keys[*i].clone(),
                bytes: goal.clone(),
            });
            out.push(Command::Publish {
                key: self.drop_keys[*i].clone(),
                bytes: drop.clone(),
            });
        }
    }

    fn on_telemetry(&mut self, now: Duration, key: &str, bytes: &[u8], out: &mut Vec<Command>) {
        let slot = keys::uav_of(key)
            .map(|u| usize::from(u.0))
            .filter(|&i| i < self.telemetry.len());
        let t: Telemetry = match (slot, decode::<Telemetry>(bytes)) {
            (Some(i), Ok(t)) if usize::from(t.uav.0) == i => t,
            (_, Err(e)) => {
                self.malformed += 1;
                tracing::warn!(%key, error = %e, "malformed telemetry: dropped");
                return;
            }
            _ => {
                self.malformed += 1;
                tracing::warn!(%key, "telemetry of another uav or fleet: dropped");
                return;
            }
        };
        let i = usize::from(t.uav.0);
        if let Some(r) = self.radio.as_mut() {
            // Any telemetry in the window may be due later: kept by its tick
            // (the first copy counts; re-sends are the same). A drone can be
            // one frame ahead of the base, not more.
            let newest = r.pending.as_ref().map(|(f, _)| f.tick).or(self.last);
            let ahead = t.tick.0 > newest.map_or(0, |n| n.0 + 1);
            let old = newest.is_some_and(|n| t.tick.0 + r.link.radio.max_delay() < n.0);
            if !ahead && !old && r.seen.insert((t.uav.0, t.tick)) {
                let fate = r
                    .link
                    .fate(t.uav, Direction::Up, t.tick, TELEMETRY_INDEX, t.state.cell);
                r.base.receive(fate, t);
            }
            self.try_allocate_radio(now, out);
            return;
        }
        if self.telemetry[i].is_none_or(|old| old.tick <= t.tick) {
            self.telemetry[i] = Some(t);
        }
        if self.pending.is_some() {
            self.try_prime(now, out);
        }
    }
}

impl Node for BaseNode {
    fn token(&self) -> String {
        keys::alive_base(&self.cfg.run)
    }

    fn subscriptions(&self) -> Vec<String> {
        vec![
            keys::tick(&self.cfg.run),
            keys::all_telemetry(&self.cfg.run),
        ]
    }

    fn liveliness(&self) -> String {
        keys::alive_world(&self.cfg.run)
    }

    fn view(&self) -> Option<(String, Vec<u8>)> {
        let tick = self.last?;
        let v = BaseView {
            wire_version: WIRE_VERSION,
            tick,
            goals: self.sent.clone(),
        };
        Some((keys::view_base(&self.cfg.run), encode(&v)))
    }

    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
                tracing::info!(run = %self.cfg.run, uavs = self.cfg.uavs, "base up");
            }
            Event::Sample { key, bytes } => {
                if key == self.tick_key {
                    self.on_frame(now, &bytes, out);
                } else {
                    self.on_telemetry(now, &key, &bytes, out);
                }
            }
            Event::Liveliness { key, present } => {
                tracing::info!(%key, present, "world token");
                match (present, self.world_gone_at) {
                    (false, None) => {
                        tracing::warn!("world token gone: waiting for it");
                        self.world_lost += 1;
                        self.world_gone_at = Some(now);
                        out.push(Command::SetTimer {
                            at: now + self.cfg.world_wait,
                        });
                    }
                    (true, Some(at)) => {
                        self.world_wait_ms +=
                            u64::try_from(now.saturating_sub(at).as_millis()).unwrap_or(u64::MAX);
                        self.world_gone_at = None;
                    }
                    _ => {}
                }
            }
            Event::Timer => {
                if let Some(at) = self.world_gone_at {
                    if now >= at + self.cfg.world_wait {
                        tracing::error!("the world did not come back: stopping");
                        self.world_wait_ms +=
                            u64::try_from(now.saturating_sub(at).as_millis()).unwrap_or(u64::MAX);
                        Self::line(out, &self.done_line(self.last.map_or(0, |t| t.0)));
                        self.finished = true;
                        out.push(Command::Finish);
                        return;
                    }
                    // Another wait's timer came first: the world's again.
                    out.push(Command::SetTimer {
                        at: at + self.cfg.world_wait,
                    });
                }
                if self.radio.is_some() {
                    self.try_allocate_radio(now, out);
                } else {
                    self.try_prime(now, out);
                }
            }
            Event::StopRequested => {
                tracing::info!("stop requested");
                Self::line(out, &self.done_line(self.last.map_or(0, |t| t.0)));
                self.finished = true;
                out.push(Command::Finish);
            }
        }
    }
}

#[cfg(test)]
mod tests;
