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

use crate::assign::{Mode, Order};
use crate::base::{Base, UavMemory};
use link::{Perfect, Uplink, Wait};
pub use messages::node::WORLD_WAIT;
use messages::node::{Command, Event, Node};
use messages::radio::{LinkModel, LinkStats};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::view::BaseView;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, UavId, WIRE_VERSION, decode, encode, net::keys};
use serde::{Deserialize, Serialize};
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
    /// The frame waiting for telemetry, and since when.
    pending: Option<(WorldTick, Duration)>,
    primed: bool,
    offline: Vec<u8>,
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
            // A re-sent frame: the same orders again (with a radio, those of
            // every tick a drone may still wait for).
            Some(t) if frame.tick == t => return self.resend(out),
            Some(t) if frame.tick < t => return,
            _ => {}
        }
        let held = self.pending.as_ref().map(|(f, _)| f);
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
                    out.push(Command::SetTimer {
                        at: now + self.link.wait(&self.cfg),
                    });
                }
            }
        }
        self.try_allocate(now, out);
    }

    /// Allocates the pending frame once what it waits for is in (the first
    /// frame: every online UAV's telemetry; with a radio, the telemetry due
    /// at its tick), or once the link's wait is over.
    fn try_allocate(&mut self, now: Duration, out: &mut Vec<Command>) {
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
        self.publish(&self.cached, out);
    }

    fn resend(&self, out: &mut Vec<Command>) {
        self.link
            .resend(&self.cached, &mut |orders| self.publish(orders, out));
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
            .filter(|&i| i < usize::from(self.cfg.uavs));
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
        let newest = self.pending.as_ref().map(|(f, _)| f.tick).or(self.last);
        self.link.on_telemetry(t, newest);
        self.try_allocate(now, out);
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
                self.try_allocate(now, out);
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

mod link;
mod radio;
#[cfg(test)]
mod tests;
