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
use link::{At, Downlink, Order, Perfect};
pub use messages::node::WORLD_WAIT;
use messages::node::{Command, Event, Node};
use messages::radio::{DroneLinkReport, LinkModel};
use messages::wire::base_to_uav::{DropWater, Goal};
use messages::wire::world_to_all::{UavSense, WorldTick};
use messages::{Cell, Tick, UavId, decode, encode, net::keys};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How long a drone whose base is alive waits for its orders of a tick
/// before it flies on with its last goal. Shorter than the world's
/// per-tick bound (5 s), so a stuck base costs the fleet one slow tick and
/// not a held UAV.
pub const GOAL_WAIT: Duration = Duration::from_secs(2);

/// How long after its first frame a drone that has heard nothing of the
/// base's token still assumes it is there. Zenoh delivers the tokens
/// already declared (history) within milliseconds of a link coming up; a
/// frame can beat them, and moving without the base's orders then would
/// break lockstep. Counted from the first frame, not from start-up: in a
/// large fleet on 2 cores the world waits tens of seconds for every link,
/// and a drone's link to the base may come up just after its first frame.
pub const PRESENCE_WAIT: Duration = Duration::from_secs(1);

/// How long after the base's token goes away a drone still waits for its
/// orders before it flies on without them. A base and a world stopped
/// together (a host going down) lose their tokens a few ms apart, in either
/// order: a drone that moved at once on the base's loss would send a Move
/// decided without orders to a world that will resume that tick, and break
/// lockstep. Short against a tick without the base (the drone flies on
/// after it), long against the spread of two tokens' loss (3-13 ms).
pub const BASE_GONE_GRACE: Duration = Duration::from_millis(300);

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
    /// Nothing yet: assumed present until `PRESENCE_WAIT` after the first
    /// frame.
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
    /// When the first frame came.
    first_frame_at: Option<Duration>,
    pending: Option<Pending>,
    /// The last tick answered and its Move and Telemetry, encoded.
    answered: Option<Answer>,
    /// The answer before it: a world whose last log record was torn
    /// resumes one tick behind the drones and asks for that tick again.
    earlier: Option<Answer>,
    /// How the base's orders reach the drone.
    link: Box<dyn Downlink>,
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
            first_frame_at: None,
            pending: None,
            answered: None,
            earlier: None,
            link: match cfg.radio.clone() {
                Some(l) => Box::new(radio::RadioEnd::new(l)),
                None => Box::<Perfect>::default(),
            },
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
        self.link.goal()
    }

    /// The downlink's counts, with an emulated radio.
    pub fn radio_report(&self) -> Option<DroneLinkReport> {
        self.link.report()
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
            BaseSeen::Unknown => self
                .first_frame_at
                .is_none_or(|at| now < at + PRESENCE_WAIT),
        }
    }

    fn publish_telemetry(&self, bytes: Vec<u8>, out: &mut Vec<Command>) {
        out.push(Command::Publish {
            key: self.telemetry_key.clone(),
            bytes,
        });
    }

    /// The Telemetry a base may wait for, on a frame of `tick` come again.
    fn resend_telemetry(
        &self,
        tick: Tick,
        sense: &UavSense,
        answered: Option<&[u8]>,
        out: &mut Vec<Command>,
    ) {
        for bytes in self.link.resend(tick, sense, answered) {
            self.publish_telemetry(bytes, out);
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
        self.first_frame_at.get_or_insert(now);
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
            self.resend_telemetry(frame.tick, &sense, Some(tel), out);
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
                if let Some(bytes) = self.link.on_frame(self.cfg.id, frame.tick, &sense) {
                    self.publish_telemetry(bytes, out);
                }
            }
        }
        self.try_decide(now, out);
        self.arm(now, out);
    }

    fn on_order(&mut self, now: Duration, key: &str, bytes: &[u8], out: &mut Vec<Command>) {
        let order = if key == self.goal_key {
            decode::<Goal>(bytes).map(Order::Goal)
        } else {
            decode::<DropWater>(bytes).map(Order::Drop)
        };
        match order {
            Ok(order) => {
                let at = At {
                    id: self.cfg.id,
                    pending: self.pending.map(|p| p.tick),
                    answered: self.answered.as_ref().map(|a| a.0),
                };
                // Another drone's order, or one no base could have sent yet.
                if order.uav() != self.cfg.id || !self.link.take(at, order) {
                    self.stats.malformed += 1;
                }
            }
            Err(e) => {
                self.stats.malformed += 1;
                tracing::warn!(uav = %self.cfg.id, %key, error = %e, "malformed order: dropped");
            }
        }
        self.try_decide(now, out);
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
        let base_expected = self.base_expected(now);
        let missing = self.link.missing(self.cfg.id, p.tick);
        if missing > 0 && base_expected && now < p.since + self.cfg.goal_wait {
            return;
        }
        let d = self
            .link
            .decide(&mut self.agent, &p, base_expected, missing);
        self.stats.missing += d.missing;
        self.stats.without_orders += u32::from(d.without_orders);
        let bytes = encode(&d.mv);
        // The Move first: it is what the world waits for.
        out.push(Command::Publish {
            key: self.move_key.clone(),
            bytes: bytes.clone(),
        });
        if d.publish_telemetry {
            self.publish_telemetry(d.telemetry.clone(), out);
        }
        self.stats.moves += 1;
        self.remember((p.tick, bytes, d.telemetry));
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
                take(self.first_frame_at.unwrap_or(now) + PRESENCE_WAIT);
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

    fn announce_after(&self) -> Option<String> {
        Some(self.base_key.clone())
    }

    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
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

mod link;
mod radio;
#[cfg(test)]
mod tests;
