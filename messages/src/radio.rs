//! Emulated radio links between the base and each drone.
//!
//! Every base-drone link has two directions: down (the base's Goal and
//! DropWater) and up (the drone's Telemetry). Whether a message sent at tick
//! `t` arrives, and at which tick, is a pure function of (seed, link,
//! direction, tick, message index, the drone's distance from the base at
//! `t`): [`Radio::deliver`]. No state, no clock, no generator carried
//! between calls, so the in-process simulator and the processes of the fleet,
//! which both know all of these, take the same decisions, and a run replays
//! exactly.
//!
//! The model, in the order it is applied to a message:
//! 1. outages: a scheduled window `[from, to]` of ticks in which the link (or
//!    all links) is down in that direction: lost;
//! 2. bandwidth: at most `per_tick` messages per link, direction and tick;
//!    the message index counts from 0 in sending order, so later ones are
//!    lost first;
//! 3. range: lost with probability 0 within `reliable` cells of the base
//!    (plus `base_loss`), 1 beyond `lost` cells, and rising linearly in
//!    between (Euclidean distance between cell centres);
//! 4. latency: delivered `fixed + u` ticks after sending, `u` uniform in
//!    `0..=jitter`.
//!
//! The random draws come from a SplitMix64 hash of the inputs, one per
//! purpose (loss, jitter), so adding a purpose cannot shift the others.

use crate::model::types::{Cell, Tick, UavId};
use crate::wire::uav_to_base::{GoalMemory, Telemetry};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Which way a message travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Base -> drone: Goal, DropWater.
    Down,
    /// Drone -> base: Telemetry.
    Up,
}

/// Which directions an outage cuts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ways {
    #[default]
    Both,
    Down,
    Up,
}

impl Ways {
    fn cuts(self, d: Direction) -> bool {
        matches!(
            (self, d),
            (Ways::Both, _) | (Ways::Down, Direction::Down) | (Ways::Up, Direction::Up)
        )
    }
}

/// Loss as a function of distance from the base, in cells.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Range {
    /// Within this distance only `base_loss` applies (none: everywhere).
    pub reliable: Option<f64>,
    /// Beyond this distance every message is lost (set with `reliable`).
    pub lost: Option<f64>,
    /// Loss probability everywhere (also within `reliable`).
    pub base_loss: f64,
}

impl Range {
    /// The probability that a message over `distance` cells is lost.
    pub fn loss(&self, distance: f64) -> f64 {
        let ramp = match (self.reliable, self.lost) {
            (Some(r0), Some(r1)) if distance > r0 => {
                if distance >= r1 {
                    1.0
                } else {
                    (distance - r0) / (r1 - r0)
                }
            }
            _ => 0.0,
        };
        (self.base_loss + (1.0 - self.base_loss) * ramp).clamp(0.0, 1.0)
    }
}

/// Delivery delay in ticks: `fixed` plus a uniform draw in `0..=jitter`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Latency {
    pub fixed: u32,
    pub jitter: u32,
}

/// A scheduled outage: ticks `from..=to`, one drone or all, some directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub from: u32,
    pub to: u32,
    /// The drone whose link is down; all links when absent.
    #[serde(default)]
    pub uav: Option<u8>,
    #[serde(default)]
    pub ways: Ways,
}

/// The radio settings of a run. The default is a perfect radio.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Radio {
    /// Seed of the loss and jitter draws; the run's seed when absent.
    pub seed: Option<u64>,
    pub range: Range,
    pub latency: Latency,
    #[serde(rename = "outage")]
    pub outages: Vec<Outage>,
    /// At most this many messages per link, direction and tick (none: no cap).
    pub per_tick: Option<u32>,
    /// A drone flying on a goal sent more than this many ticks before counts
    /// a stale tick (default 5).
    pub stale_after: Option<u32>,
}

/// What became of one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Fate {
    /// It arrives at this tick (the sending tick or later).
    Arrives(Tick),
    /// Lost in a scheduled outage.
    Outage,
    /// Lost to the bandwidth cap.
    Bandwidth,
    /// Lost to range (or the base loss).
    Range,
}

/// Why a radio setting is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("radio: {0}")]
pub struct RadioError(pub String);

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Purposes of a draw, so each has a stream of its own.
const LOSS: u64 = 1;
const JITTER: u64 = 2;

impl Radio {
    /// A perfect radio: everything arrives at once.
    pub fn perfect() -> Radio {
        Radio::default()
    }

    /// Whether this radio can lose or delay anything.
    pub fn is_perfect(&self) -> bool {
        self.range.base_loss == 0.0
            && self.range.reliable.is_none()
            && self.latency == Latency::default()
            && self.outages.is_empty()
            && self.per_tick.is_none()
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), RadioError> {
        let r = &self.range;
        if !(0.0..=1.0).contains(&r.base_loss) {
            return Err(RadioError(format!(
                "base_loss = {} is not a probability in [0, 1]",
                r.base_loss
            )));
        }
        match (r.reliable, r.lost) {
            (None, None) => {}
            (Some(r0), Some(r1)) if r0 >= 0.0 && r1 >= r0 => {}
            (Some(r0), Some(r1)) => {
                return Err(RadioError(format!(
                    "range: need 0 <= reliable <= lost, got reliable = {r0}, lost = {r1}"
                )));
            }
            _ => {
                return Err(RadioError(
                    "range: give both reliable and lost, or neither".into(),
                ));
            }
        }
        for o in &self.outages {
            if o.to < o.from {
                return Err(RadioError(format!(
                    "outage {}-{} ends before it starts",
                    o.from, o.to
                )));
            }
        }
        if self.per_tick == Some(0) {
            return Err(RadioError("per_tick must be at least 1".into()));
        }
        Ok(())
    }

    /// Reads radio settings from TOML text (`origin` names it in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Radio, RadioError> {
        let r: Radio = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |s| {
                text[..s.start.min(text.len())].matches('\n').count() + 1
            });
            RadioError(format!("{origin}:{line}: {}", e.message()))
        })?;
        r.validate()
            .map_err(|e| RadioError(format!("{origin}: {}", e.0)))?;
        Ok(r)
    }

    /// Reads radio settings from a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Radio, RadioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RadioError(format!("{}: {e}", path.display())))?;
        Radio::parse(&text, &path.display().to_string())
    }

    /// The settings as TOML (what [`Radio::parse`] reads back).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("radio settings are plain data")
    }

    /// These settings with the seed a run seeded `run_seed` uses written
    /// in, so that processes that do not know the run's seed (the base, the
    /// drones) and a trace's reader take the same draws.
    pub fn resolved(&self, run_seed: u64) -> Radio {
        Radio {
            seed: Some(self.seed_for(run_seed)),
            ..self.clone()
        }
    }

    /// The link model of a fleet process from settings read from `origin`,
    /// which must carry their seed (see [`Radio::resolved`]).
    pub fn link_model(self, base: Cell, origin: &str) -> Result<LinkModel, RadioError> {
        let seed = self.seed.ok_or_else(|| {
            RadioError(format!(
                "{origin}: a fleet process needs the radio's seed (`seed = N`; launch fleet writes it)"
            ))
        })?;
        Ok(LinkModel {
            radio: self,
            seed,
            base,
        })
    }

    /// The most ticks a delivered message can take: `fixed + jitter`. A
    /// receiver in the fleet only needs the last this-many-plus-one ticks
    /// to know which messages are due.
    pub fn max_delay(&self) -> u32 {
        self.latency.fixed.saturating_add(self.latency.jitter)
    }

    /// See [`Radio::stale_after`](field@Radio::stale_after).
    pub fn stale_after(&self) -> u32 {
        self.stale_after.unwrap_or(5)
    }

    /// The seed of the draws for a run seeded `run_seed`.
    pub fn seed_for(&self, run_seed: u64) -> u64 {
        self.seed.unwrap_or(run_seed)
    }

    fn draw(seed: u64, purpose: u64, link: UavId, d: Direction, tick: Tick, index: u32) -> u64 {
        let mut h = splitmix(seed ^ purpose.wrapping_mul(0xd6e8_feb8_6659_fd93));
        h = splitmix(h ^ u64::from(link.0));
        h = splitmix(h ^ (d as u64));
        h = splitmix(h ^ u64::from(tick.0));
        splitmix(h ^ u64::from(index))
    }

    /// The fate of message `index` (0-based, in sending order within the
    /// tick) sent at `tick` on the link of drone `link` in direction `d`, with
    /// the drone at `drone` and the base at `base`; `seed` is
    /// [`Radio::seed_for`] of the run.
    #[allow(clippy::too_many_arguments)]
    pub fn deliver(
        &self,
        seed: u64,
        link: UavId,
        d: Direction,
        tick: Tick,
        index: u32,
        drone: Cell,
        base: Cell,
    ) -> Fate {
        if self.outages.iter().any(|o| {
            (o.from..=o.to).contains(&tick.0) && o.uav.is_none_or(|u| u == link.0) && o.ways.cuts(d)
        }) {
            return Fate::Outage;
        }
        if self.per_tick.is_some_and(|cap| index >= cap) {
            return Fate::Bandwidth;
        }
        let p = self.range.loss(distance(drone, base));
        if p > 0.0 {
            let u = (Self::draw(seed, LOSS, link, d, tick, index) >> 11) as f64
                * (1.0 / (1u64 << 53) as f64);
            if u < p {
                return Fate::Range;
            }
        }
        let jitter = if self.latency.jitter == 0 {
            0
        } else {
            (Self::draw(seed, JITTER, link, d, tick, index) % (u64::from(self.latency.jitter) + 1))
                as u32
        };
        Fate::Arrives(Tick(tick.0 + self.latency.fixed + jitter))
    }
}

/// Messages in flight to one receiver on one link: each is released at its
/// arrival tick, and the receiver acts on the newest one it has (by the
/// tick it was sent), so a late message never overrides a newer one.
#[derive(Debug, Clone)]
pub struct Inbox<T> {
    /// (arrival, sent, message), in sending order; small: at most latency
    /// ticks' worth of messages are in flight.
    pending: Vec<(Tick, Tick, T)>,
    newest: Option<(Tick, T)>,
}

impl<T> Default for Inbox<T> {
    fn default() -> Self {
        Inbox {
            pending: Vec::new(),
            newest: None,
        }
    }
}

impl<T: Clone> Inbox<T> {
    /// A message sent at `sent` whose fate is `fate` (lost ones are dropped).
    pub fn push(&mut self, sent: Tick, fate: Fate, msg: T) {
        if let Fate::Arrives(at) = fate {
            self.pending.push((at, sent, msg));
        }
    }

    /// Releases everything that has arrived by `now`, and returns the newest
    /// message received so far with the tick it was sent at.
    pub fn poll(&mut self, now: Tick) -> Option<(Tick, T)> {
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].0 <= now {
                let (_, sent, msg) = self.pending.remove(i);
                if self.newest.as_ref().is_none_or(|(t, _)| sent >= *t) {
                    self.newest = Some((sent, msg));
                }
            } else {
                i += 1;
            }
        }
        self.newest.clone()
    }

    /// The newest message released so far, without releasing more.
    pub fn newest(&self) -> Option<&(Tick, T)> {
        self.newest.as_ref()
    }
}

/// Counts of one link direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    pub sent: u32,
    pub delivered: u32,
    /// Lost to outages, the bandwidth cap or range.
    pub lost: u32,
    pub lost_outage: u32,
    pub lost_bandwidth: u32,
    pub lost_range: u32,
    /// Delivered after the tick they were sent in.
    pub late: u32,
}

impl LinkStats {
    /// Counts one message's fate.
    pub fn record(&mut self, sent: Tick, fate: Fate) {
        self.sent += 1;
        match fate {
            Fate::Arrives(at) => {
                self.delivered += 1;
                if at > sent {
                    self.late += 1;
                }
            }
            Fate::Outage => {
                self.lost += 1;
                self.lost_outage += 1;
            }
            Fate::Bandwidth => {
                self.lost += 1;
                self.lost_bandwidth += 1;
            }
            Fate::Range => {
                self.lost += 1;
                self.lost_range += 1;
            }
        }
    }
}

/// The drone's end of its radio link: what it has received from the base,
/// its side of "entered its goal since it was assigned" (DESIGN 8, reported
/// in its telemetry), and the counts of its downlink.
#[derive(Debug, Clone, Default)]
pub struct DroneRadio {
    goals: Inbox<Cell>,
    drops: Inbox<bool>,
    memory: GoalMemory,
    /// Downlink (Goal, DropWater) counts.
    pub down: LinkStats,
    /// Ticks flown on a goal sent more than `stale_after` ticks before.
    pub stale_ticks: u32,
}

/// Message indices within a tick, per direction: the order of sending.
pub const GOAL_INDEX: u32 = 0;
pub const DROP_INDEX: u32 = 1;
pub const TELEMETRY_INDEX: u32 = 0;

impl DroneRadio {
    /// The base sent a Goal at `sent` whose fate is `fate` (the simulator:
    /// sender and receiver in one).
    pub fn goal_sent(&mut self, sent: Tick, fate: Fate, cell: Cell) {
        self.count_down(sent, fate);
        self.receive_goal(sent, fate, cell);
    }

    /// The base sent a DropWater at `sent` whose fate is `fate`.
    pub fn drop_sent(&mut self, sent: Tick, fate: Fate, on: bool) {
        self.count_down(sent, fate);
        self.receive_drop(sent, fate, on);
    }

    /// Counts a downlink message sent at `sent` (the fleet's drone counts
    /// at the sending tick, whether or not the message ever comes).
    pub fn count_down(&mut self, sent: Tick, fate: Fate) {
        self.down.record(sent, fate);
    }

    /// A Goal sent at `sent` came in over the network: held until the tick
    /// its fate says (dropped if lost). Counts nothing.
    pub fn receive_goal(&mut self, sent: Tick, fate: Fate, cell: Cell) {
        self.goals.push(sent, fate, cell);
    }

    /// A DropWater sent at `sent` came in over the network.
    pub fn receive_drop(&mut self, sent: Tick, fate: Fate, on: bool) {
        self.drops.push(sent, fate, on);
    }

    /// The goal flown to and whether it was entered since it was assigned.
    pub fn goal(&self) -> (Option<Cell>, bool) {
        (self.memory.goal(), self.memory.entered())
    }

    /// The orders the drone acts on at `now`: the newest goal and DropWater
    /// received (none yet: no goal, DropWater off). Call once per tick: it
    /// counts a stale tick when the goal is older than `stale_after`.
    pub fn orders(&mut self, now: Tick, stale_after: u32) -> (Option<Cell>, bool) {
        let goal = self.goals.poll(now);
        let drop = self.drops.poll(now).is_some_and(|(_, on)| on);
        if let Some((sent, cell)) = goal {
            self.memory.assign(cell);
            if now.0.saturating_sub(sent.0) > stale_after {
                self.stale_ticks += 1;
            }
        }
        (self.memory.goal(), drop)
    }

    /// The drone moved (not a Stop) into `cell`.
    pub fn moved_into(&mut self, cell: Cell) {
        self.memory.moved_into(cell);
    }

    /// The telemetry of state `sense` at `tick`.
    pub fn telemetry(&self, tick: Tick, sense: &crate::wire::world_to_all::UavSense) -> Telemetry {
        self.memory.telemetry(tick, sense)
    }
}

/// The base's end of the links: the newest telemetry heard from each drone.
#[derive(Debug, Clone)]
pub struct BaseRadio {
    inboxes: Vec<Inbox<Telemetry>>,
    /// Uplink counts per drone.
    pub up: Vec<LinkStats>,
}

impl BaseRadio {
    pub fn new(n_uavs: u16) -> BaseRadio {
        BaseRadio {
            inboxes: vec![Inbox::default(); usize::from(n_uavs)],
            up: vec![LinkStats::default(); usize::from(n_uavs)],
        }
    }

    /// Drone `t.uav` sent `t` at `t.tick` with fate `fate` (the simulator).
    pub fn telemetry_sent(&mut self, fate: Fate, t: Telemetry) {
        self.count_up(t.uav, t.tick, fate);
        self.receive(fate, t);
    }

    /// Counts an uplink message of drone `uav` sent at `sent`.
    pub fn count_up(&mut self, uav: UavId, sent: Tick, fate: Fate) {
        if let Some(up) = self.up.get_mut(usize::from(uav.0)) {
            up.record(sent, fate);
        }
    }

    /// Telemetry `t` came in over the network: held until the tick its fate
    /// says (dropped if lost). Counts nothing.
    pub fn receive(&mut self, fate: Fate, t: Telemetry) {
        if let Some(inbox) = self.inboxes.get_mut(usize::from(t.uav.0)) {
            inbox.push(t.tick, fate, t);
        }
    }

    /// The newest telemetry of drone `uav` received by `now`.
    pub fn newest(&mut self, uav: UavId, now: Tick) -> Option<Telemetry> {
        self.inboxes
            .get_mut(usize::from(uav.0))
            .and_then(|i| i.poll(now))
            .map(|(_, t)| t)
    }
}

/// The emulated radio as a fleet process applies it: the settings, the
/// run's radio seed (resolved: processes other than the world do not know
/// the run's seed) and the base's cell.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkModel {
    pub radio: Radio,
    pub seed: u64,
    pub base: Cell,
}

impl LinkModel {
    /// The fate of message `index` sent at `tick` on drone `uav`'s link in
    /// direction `d`, the drone being at `drone` then.
    pub fn fate(&self, uav: UavId, d: Direction, tick: Tick, index: u32, drone: Cell) -> Fate {
        self.radio
            .deliver(self.seed, uav, d, tick, index, drone, self.base)
    }

    /// The ticks whose messages can be due at `now`: `now - max_delay ..= now`.
    pub fn window(&self, now: Tick) -> impl Iterator<Item = Tick> + use<> {
        (now.0.saturating_sub(self.radio.max_delay())..=now.0).map(Tick)
    }
}

/// What a fleet process saw at each of the last few ticks (the drones'
/// cells, from the world's frames): the inputs of the fates of messages
/// sent then.
#[derive(Debug, Clone)]
pub struct History<T> {
    recent: VecDeque<(Tick, T)>,
    keep: usize,
}

impl<T> History<T> {
    /// Keeps the last `keep` ticks (at least 1).
    pub fn new(keep: usize) -> History<T> {
        History {
            recent: VecDeque::with_capacity(keep.max(1)),
            keep: keep.max(1),
        }
    }

    /// Records what was seen at `tick`; a tick already recorded, or older
    /// than the newest, is ignored (frames are idempotent by tick).
    pub fn record(&mut self, tick: Tick, v: T) {
        if self.recent.back().is_some_and(|(t, _)| *t >= tick) {
            return;
        }
        if self.recent.len() == self.keep {
            self.recent.pop_front();
        }
        self.recent.push_back((tick, v));
    }

    /// What was seen at `tick`, if it is still kept.
    pub fn at(&self, tick: Tick) -> Option<&T> {
        self.recent.iter().find(|(t, _)| *t == tick).map(|(_, v)| v)
    }

    /// The oldest tick kept.
    pub fn oldest(&self) -> Option<Tick> {
        self.recent.front().map(|(t, _)| *t)
    }
}

/// Radio counts of one run, for its JSON result.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RadioReport {
    /// Per drone, in id order.
    pub links: Vec<LinkReport>,
    /// A goal is stale when sent more than this many ticks before it is used.
    pub stale_after: u32,
}

/// One base-drone link's counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkReport {
    pub uav: u8,
    pub down: LinkStats,
    pub up: LinkStats,
    pub stale_ticks: u32,
}

/// A drone's side of its link's counts (a fleet UAV process reports it;
/// the base reports the uplinks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DroneLinkReport {
    pub down: LinkStats,
    pub stale_ticks: u32,
}

/// Euclidean distance between cell centres, in cells.
pub fn distance(a: Cell, b: Cell) -> f64 {
    let dx = f64::from(a.x) - f64::from(b.x);
    let dy = f64::from(a.y) - f64::from(b.y);
    (dx * dx + dy * dy).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: Cell = Cell::new(0, 4);

    fn lossy() -> Radio {
        Radio {
            seed: None,
            range: Range {
                reliable: Some(3.0),
                lost: Some(7.0),
                base_loss: 0.05,
            },
            latency: Latency {
                fixed: 1,
                jitter: 2,
            },
            outages: vec![Outage {
                from: 200,
                to: 260,
                uav: Some(2),
                ways: Ways::Down,
            }],
            per_tick: Some(2),
            stale_after: None,
        }
    }

    #[test]
    fn a_perfect_radio_delivers_everything_at_once() {
        let r = Radio::perfect();
        assert!(r.is_perfect());
        for t in 0..100 {
            assert_eq!(
                r.deliver(
                    9,
                    UavId(1),
                    Direction::Up,
                    Tick(t),
                    0,
                    Cell::new(9, 9),
                    BASE
                ),
                Fate::Arrives(Tick(t))
            );
        }
    }

    #[test]
    fn decisions_repeat_exactly_for_a_seed_and_differ_for_another() {
        let r = lossy();
        let fates = |seed| -> Vec<Fate> {
            (0..500)
                .map(|t| {
                    r.deliver(
                        seed,
                        UavId(1),
                        Direction::Down,
                        Tick(t),
                        0,
                        Cell::new(5, 5),
                        BASE,
                    )
                })
                .collect()
        };
        assert_eq!(fates(7), fates(7));
        assert_ne!(fates(7), fates(8));
    }

    #[test]
    fn a_drone_beyond_range_gets_nothing_and_one_within_loses_only_the_base_loss() {
        let r = lossy();
        // (8,8) is sqrt(64 + 16) = 8.9 cells from (0,4): beyond lost = 7.
        let far = (0..1000)
            .filter(|&t| {
                matches!(
                    r.deliver(
                        3,
                        UavId(0),
                        Direction::Up,
                        Tick(t),
                        0,
                        Cell::new(8, 8),
                        BASE
                    ),
                    Fate::Arrives(_)
                )
            })
            .count();
        assert_eq!(far, 0);
        // (1,5) is 1.4 cells away: only the 5 % base loss applies.
        let near = (0..10_000)
            .filter(|&t| {
                r.deliver(
                    3,
                    UavId(0),
                    Direction::Up,
                    Tick(t),
                    0,
                    Cell::new(1, 5),
                    BASE,
                ) == Fate::Range
            })
            .count();
        assert!((350..650).contains(&near), "{near} of 10000 lost");
    }

    #[test]
    fn an_outage_blocks_exactly_its_ticks_link_and_direction() {
        let r = Radio {
            outages: vec![Outage {
                from: 200,
                to: 260,
                uav: Some(2),
                ways: Ways::Down,
            }],
            ..Radio::perfect()
        };
        for t in 0..400u32 {
            let f = r.deliver(1, UavId(2), Direction::Down, Tick(t), 0, BASE, BASE);
            assert_eq!(f == Fate::Outage, (200..=260).contains(&t), "tick {t}");
            // Other drones and the uplink are untouched.
            assert_eq!(
                r.deliver(1, UavId(1), Direction::Down, Tick(t), 0, BASE, BASE),
                Fate::Arrives(Tick(t))
            );
            assert_eq!(
                r.deliver(1, UavId(2), Direction::Up, Tick(t), 0, BASE, BASE),
                Fate::Arrives(Tick(t))
            );
        }
    }

    #[test]
    fn the_bandwidth_cap_drops_the_later_messages_of_a_tick() {
        let r = Radio {
            per_tick: Some(1),
            ..Radio::perfect()
        };
        assert_eq!(
            r.deliver(1, UavId(0), Direction::Down, Tick(5), 0, BASE, BASE),
            Fate::Arrives(Tick(5))
        );
        assert_eq!(
            r.deliver(1, UavId(0), Direction::Down, Tick(5), 1, BASE, BASE),
            Fate::Bandwidth
        );
    }

    #[test]
    fn latency_stays_within_fixed_plus_jitter_and_uses_the_whole_range() {
        let r = Radio {
            latency: Latency {
                fixed: 1,
                jitter: 2,
            },
            ..Radio::perfect()
        };
        let mut seen = [false; 3];
        for t in 0..300u32 {
            match r.deliver(4, UavId(3), Direction::Down, Tick(t), 0, BASE, BASE) {
                Fate::Arrives(a) => {
                    let late = a.0 - t;
                    assert!((1..=3).contains(&late));
                    seen[(late - 1) as usize] = true;
                }
                f => panic!("{f:?}"),
            }
        }
        assert_eq!(seen, [true; 3]);
    }

    #[test]
    fn an_inbox_releases_at_arrival_and_keeps_the_newest_sent() {
        let mut inbox = Inbox::default();
        inbox.push(Tick(10), Fate::Arrives(Tick(13)), "a");
        inbox.push(Tick(11), Fate::Arrives(Tick(12)), "b");
        inbox.push(Tick(12), Fate::Range, "lost");
        assert_eq!(inbox.poll(Tick(11)), None);
        assert_eq!(inbox.poll(Tick(12)), Some((Tick(11), "b")));
        // "a" arrives later but was sent earlier: "b" stays the newest.
        assert_eq!(inbox.poll(Tick(13)), Some((Tick(11), "b")));
        assert_eq!(inbox.poll(Tick(99)), Some((Tick(11), "b")));
    }

    #[test]
    fn link_stats_count_every_fate() {
        let mut s = LinkStats::default();
        s.record(Tick(1), Fate::Arrives(Tick(1)));
        s.record(Tick(1), Fate::Arrives(Tick(3)));
        s.record(Tick(1), Fate::Outage);
        s.record(Tick(1), Fate::Bandwidth);
        s.record(Tick(1), Fate::Range);
        assert_eq!(
            (
                s.sent,
                s.delivered,
                s.late,
                s.lost,
                s.lost_outage,
                s.lost_bandwidth,
                s.lost_range
            ),
            (5, 2, 1, 3, 1, 1, 1)
        );
    }

    #[test]
    fn a_drone_acts_on_its_newest_goal_and_tracks_entering_it() {
        let mut d = DroneRadio::default();
        assert_eq!(d.orders(Tick(0), 5), (None, false));
        d.goal_sent(Tick(0), Fate::Arrives(Tick(2)), Cell::new(5, 5));
        d.drop_sent(Tick(0), Fate::Arrives(Tick(2)), true);
        assert_eq!(d.orders(Tick(1), 5), (None, false));
        assert_eq!(d.orders(Tick(2), 5), (Some(Cell::new(5, 5)), true));
        d.moved_into(Cell::new(5, 5));
        assert!(d.memory.entered());
        // The same cell again is no new assignment; another one clears it.
        d.goal_sent(Tick(3), Fate::Arrives(Tick(3)), Cell::new(5, 5));
        d.orders(Tick(3), 5);
        assert!(d.memory.entered());
        d.goal_sent(Tick(4), Fate::Arrives(Tick(4)), Cell::new(2, 2));
        d.orders(Tick(4), 5);
        assert!(!d.memory.entered());
        // Nothing new for 7 ticks: the goal of tick 4 is stale from tick 10.
        for t in 5..=11 {
            d.orders(Tick(t), 5);
        }
        assert_eq!(d.stale_ticks, 2);
        assert_eq!(d.down.sent, 4);
    }

    #[test]
    fn settings_survive_toml_and_resolve_their_seed() {
        let r = lossy();
        assert_eq!(Radio::parse(&r.to_toml(), "x").unwrap(), r);
        let fixed = r.resolved(77);
        assert_eq!(fixed.seed, Some(77));
        assert_eq!(Radio::parse(&fixed.to_toml(), "x").unwrap(), fixed);
        // A seed given stays.
        assert_eq!(fixed.resolved(5).seed, Some(77));
        let e = r.clone().link_model(BASE, "r.toml").unwrap_err();
        assert!(e.0.contains("needs the radio's seed"), "{e}");
        let m = fixed.link_model(BASE, "r.toml").unwrap();
        assert_eq!(m.seed, 77);
        // Max delay 1 + 2: a message due at 10 was sent at 7..=10.
        let w: Vec<u32> = m.window(Tick(10)).map(|t| t.0).collect();
        assert_eq!(w, vec![7, 8, 9, 10]);
        assert_eq!(m.window(Tick(1)).count(), 2);
    }

    #[test]
    fn a_history_keeps_the_last_ticks_once_each() {
        let mut h = History::new(3);
        for t in 0..5u32 {
            h.record(Tick(t), t * 10);
            h.record(Tick(t), 999); // a re-sent frame changes nothing
        }
        assert_eq!(h.oldest(), Some(Tick(2)));
        assert_eq!(h.at(Tick(4)), Some(&40));
        assert_eq!(h.at(Tick(1)), None);
        h.record(Tick(3), 0); // older than the newest: ignored
        assert_eq!(h.at(Tick(3)), Some(&30));
    }

    #[test]
    fn loss_rises_linearly_between_reliable_and_lost() {
        let r = Range {
            reliable: Some(3.0),
            lost: Some(7.0),
            base_loss: 0.0,
        };
        assert_eq!(r.loss(2.0), 0.0);
        assert_eq!(r.loss(5.0), 0.5);
        assert_eq!(r.loss(7.0), 1.0);
        assert_eq!(r.loss(20.0), 1.0);
    }

    #[test]
    fn settings_are_read_from_toml_and_checked() {
        let r = Radio::parse(
            "seed = 5\nper_tick = 2\n[range]\nreliable = 3.0\nlost = 7.0\n[latency]\nfixed = 1\njitter = 2\n[[outage]]\nfrom = 200\nto = 260\n",
            "r.toml",
        )
        .unwrap();
        assert_eq!(r.seed, Some(5));
        assert_eq!(r.outages[0].uav, None);
        assert_eq!(r.outages[0].ways, Ways::Both);
        let e = Radio::parse("[range]\nreliable = 5.0\nlost = 2.0\n", "r.toml").unwrap_err();
        assert!(e.0.contains("reliable <= lost"), "{e}");
        let e = Radio::parse("[latency]\nfixd = 1\n", "r.toml").unwrap_err();
        assert!(e.0.starts_with("r.toml:2:"), "{e}");
        assert!(Radio::parse("[[outage]]\nfrom = 9\nto = 3\n", "r.toml").is_err());
        assert!(Radio::parse("[range]\nreliable = 3.0\n", "r.toml").is_err());
        // Settings survive a JSON round trip (traces carry them).
        let back: Radio = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
    }
}
