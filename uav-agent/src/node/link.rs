//! How the base's orders reach the drone: the one interface the node's
//! single path runs over, and the perfect link, where every order arrives
//! at once (the emulated radio is in `radio.rs`).

use super::Allocating;
use super::Pending;
use crate::agent::Agent;
use messages::node::MAX_BASES;
use messages::radio::DroneLinkReport;
use messages::wire::base_to_uav::{DropWater, Goal};
use messages::wire::uav_to_base::{GoalMemory, Telemetry};
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::UavSense;
use messages::{Cell, Tick, UavId};
use std::fmt;

/// One order of the base, for this drone (as its topic says).
#[derive(Debug, Clone, Copy)]
pub(super) enum Order {
    Goal(Goal),
    Drop(DropWater),
}

impl Order {
    pub(super) fn tick(&self) -> Tick {
        match self {
            Order::Goal(g) => g.tick,
            Order::Drop(d) => d.tick,
        }
    }
}

/// The drones' own allocation's slot in [`Perfect`]'s table, after one
/// per replica.
const DRONES: usize = MAX_BASES as usize;

/// The slot of an order's source in [`Perfect`]'s table.
fn slot(from: Allocating) -> usize {
    match from {
        Allocating::Base(k) => usize::from(k.min(MAX_BASES - 1)),
        Allocating::Drones => DRONES,
    }
}

/// The source of a slot of [`Perfect`]'s table.
fn source(slot: usize) -> Allocating {
    match slot {
        DRONES => Allocating::Drones,
        k => Allocating::Base(k as u8),
    }
}

/// Where the node stands when an order comes in.
#[derive(Debug, Clone, Copy)]
pub(super) struct At {
    pub id: UavId,
    /// The frame waiting for its orders.
    pub pending: Option<Tick>,
    /// The last tick answered.
    pub answered: Option<Tick>,
}

/// A Move decided, with what goes out and what is counted with it.
#[derive(Debug)]
pub(super) struct Decided {
    pub mv: Move,
    /// The Telemetry of the tick, cached for its re-sent frames (none: the
    /// link re-sends its own).
    pub telemetry: Option<Telemetry>,
    /// Send that Telemetry after the Move (it did not go with the frame).
    pub send_telemetry: bool,
    pub without_orders: bool,
    /// Orders due that never came (counted with a radio only).
    pub missing: u32,
    /// The goal and DropWater the Move was decided on.
    pub acted_on: (Option<Cell>, bool),
    /// Who sent the orders it was decided on (none: no orders, or a link
    /// that does not tell).
    pub source: Option<Allocating>,
}

/// The drone's end of its link to the base.
pub(super) trait Downlink: fmt::Debug + Send {
    /// The goal flown to and whether it was entered since it was assigned.
    fn goal(&self) -> (Option<Cell>, bool);

    /// The downlink's counts (an emulated radio only).
    fn report(&self) -> Option<DroneLinkReport>;

    /// A new frame of `tick`: the Telemetry to send at once, if any.
    fn on_frame(&mut self, id: UavId, tick: Tick, sense: &UavSense) -> Option<Telemetry>;

    /// A frame of `tick` came again: the Telemetry a base may wait for.
    /// `answered` is that tick's cached Telemetry, if it was answered.
    fn resend(&self, tick: Tick, sense: &UavSense, answered: Option<&Telemetry>) -> Vec<Telemetry>;

    /// An order for this drone came in from `from`; false if it cannot be
    /// genuine.
    fn take(&mut self, at: At, from: Allocating, order: Order) -> bool;

    /// The base replicas whose tokens are up, one bit each (bit k: base-k).
    fn bases_up(&mut self, _live: u8) {}

    /// How many orders the drone must still have to decide at `now`.
    fn missing(&self, id: UavId, now: Tick) -> u32;

    /// Decides the pending frame's Move, `missing` orders short, `base_up`
    /// if the base is alive (or may be).
    fn decide(&mut self, agent: &mut Agent, p: &Pending, base_up: bool, missing: u32) -> Decided;

    /// The Telemetry of `tick` to send now, before the Move (the drones
    /// allocating for themselves wait for it), marked as sent; none where
    /// the drones do not allocate (over the emulated radio).
    fn telemetry_now(&mut self, _tick: Tick, _sense: &UavSense) -> Option<Telemetry> {
        None
    }

    /// Orders that differed from the first of their tick (two bases, or a
    /// base and the drones' own allocation, that did not agree).
    fn divergent(&self) -> u32 {
        0
    }
}

/// The newest orders from one source (they may come before their frame),
/// and the last tick both came for.
#[derive(Debug, Default, Clone, Copy)]
struct Held {
    goal: Option<Goal>,
    drop: Option<DropWater>,
    complete: Option<Tick>,
}

impl Held {
    /// The orders of tick `now`, if both are in.
    fn orders(&self, now: Tick) -> Option<(Cell, bool)> {
        match (self.goal, self.drop) {
            (Some(g), Some(d)) if g.tick == now && d.tick == now => Some((g.cell, d.on)),
            _ => None,
        }
    }
}

/// The perfect link: every order arrives at the tick it is sent, and the
/// drone acts on the orders of exactly the frame's tick.
///
/// With base replicas, whose orders should be the same, the drone follows
/// one: the lowest-numbered replica whose token is up and which sent the
/// orders of the last tick decided (or, when none did, the lowest up). So
/// every drone follows the same replica, not a mix of whichever came
/// first, and a replica that publishes other orders changes nothing while
/// a lower one lives: its orders are only compared, and counted when they
/// differ. A replica that went is dropped when its token goes; one that
/// restarted is followed again from the tick after its first orders. With
/// no replica up, a drone that allocates acts on its own allocation (what
/// a replica just gone sent is compared with it).
#[derive(Debug)]
pub(super) struct Perfect {
    /// The drones allocate when no replica is up.
    allocates: bool,
    /// Per source ([`slot`]).
    held: [Held; MAX_BASES as usize + 1],
    /// The slots that ever held an order (bit per slot): the others need
    /// no look.
    used: u16,
    /// Replicas whose token is up (bit k: base-k).
    live: u8,
    /// The tick of the last Move decided.
    decided: Option<Tick>,
    /// What the drone flies with: the last orders it took.
    memory: GoalMemory,
    drop_water: bool,
    /// The last tick's Move was decided on its orders: the base is
    /// allocating, so Telemetry can wait for the Move (see `on_frame`).
    had_orders: bool,
    /// The tick whose Telemetry went out with its frame.
    telemetry_sent: Option<Tick>,
    divergent: u32,
}

impl Perfect {
    pub(super) fn new(allocates: bool) -> Perfect {
        Perfect {
            allocates,
            held: [Held::default(); MAX_BASES as usize + 1],
            used: 0,
            // Until a token says otherwise, replica 0 is the base.
            live: 1,
            decided: None,
            memory: GoalMemory::default(),
            drop_water: false,
            had_orders: false,
            telemetry_sent: None,
            divergent: 0,
        }
    }

    fn telemetry(&self, tick: Tick, sense: &UavSense) -> Telemetry {
        self.memory.telemetry(tick, sense)
    }

    /// The slots that ever held an order.
    fn used(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.held.len()).filter(|&k| self.used & (1 << k) != 0)
    }

    /// The replica the drone follows now (see the type's doc), if any is up.
    fn followed(&self) -> Option<usize> {
        if self.live.is_power_of_two() {
            // One replica up (the common case): that one.
            return Some(self.live.trailing_zeros() as usize);
        }
        let up = (0..usize::from(MAX_BASES)).filter(|&k| self.live & (1 << k) != 0);
        let active = |k: &usize| {
            self.held[*k]
                .complete
                .is_some_and(|c| self.decided.is_some_and(|d| c >= d))
        };
        up.clone().find(active).or_else(|| up.min())
    }

    /// The orders of tick `now` the drone acts on, by slot: the followed
    /// replica's; with no replica up, its own allocation's, or, if it does
    /// not allocate, the first source's that has them.
    fn orders(&self, now: Tick) -> Option<(usize, (Cell, bool))> {
        let of = |k: usize| self.held[k].orders(now).map(|o| (k, o));
        match self.followed() {
            Some(k) => of(k),
            None if self.allocates => of(DRONES),
            None => self.any_orders(now),
        }
    }

    /// The orders of tick `now` of the lowest source that has them.
    fn any_orders(&self, now: Tick) -> Option<(usize, (Cell, bool))> {
        self.used()
            .find_map(|k| self.held[k].orders(now).map(|o| (k, o)))
    }
}

/// Whether an order of tick `t` replaces the one held (of tick `held`):
/// always for the pending frame's tick; else if it is newer, or the held
/// one is of a tick already answered. A forged order for a far tick thus
/// cannot shadow the real orders of the frame waited for.
fn takes(at: At, t: Tick, held: Option<Tick>) -> bool {
    if at.pending == Some(t) {
        return true;
    }
    if at.answered.is_some_and(|a| t <= a) {
        return false;
    }
    match held {
        None => true,
        Some(h) => {
            h <= t || at.answered.is_some_and(|a| h <= a) || at.pending.is_some_and(|p| h < p)
        }
    }
}

impl Downlink for Perfect {
    fn goal(&self) -> (Option<Cell>, bool) {
        (self.memory.goal(), self.memory.entered())
    }

    fn report(&self) -> Option<DroneLinkReport> {
        None
    }

    fn on_frame(&mut self, _: UavId, tick: Tick, sense: &UavSense) -> Option<Telemetry> {
        // Where the drone is, at once, when the base may be starting (no
        // orders last tick): it waits for this before its first allocation,
        // and in paced mode there may be no re-sent frame before the
        // deadline. Else it goes after the Move, off the tick's critical path.
        if self.had_orders {
            return None;
        }
        self.telemetry_sent = Some(tick);
        Some(self.telemetry(tick, sense))
    }

    fn resend(&self, tick: Tick, sense: &UavSense, answered: Option<&Telemetry>) -> Vec<Telemetry> {
        vec![
            answered
                .copied()
                .unwrap_or_else(|| self.telemetry(tick, sense)),
        ]
    }

    fn take(&mut self, at: At, from: Allocating, order: Order) -> bool {
        // An order that differs from one of the same tick (from any source)
        // is a divergence, counted and logged. A source's first order of a
        // tick stays: a copy of it changes nothing.
        let differs = |h: &Held| match order {
            Order::Goal(g) => h.goal.is_some_and(|o| o.tick == g.tick && o.cell != g.cell),
            Order::Drop(d) => h.drop.is_some_and(|o| o.tick == d.tick && o.on != d.on),
        };
        if self.used().any(|k| differs(&self.held[k])) {
            self.divergent += 1;
            tracing::warn!(uav = %at.id, tick = order.tick().0, ?from, ?order, "orders of one tick differ");
        }
        self.used |= 1 << slot(from);
        let h = &mut self.held[slot(from)];
        match order {
            Order::Goal(g) => {
                let held = h.goal.map(|o| o.tick);
                if held != Some(g.tick) && takes(at, g.tick, held) {
                    h.goal = Some(g);
                }
            }
            Order::Drop(d) => {
                let held = h.drop.map(|o| o.tick);
                if held != Some(d.tick) && takes(at, d.tick, held) {
                    h.drop = Some(d);
                }
            }
        }
        if let (Some(g), Some(d)) = (h.goal, h.drop) {
            if g.tick == d.tick {
                h.complete = Some(g.tick);
            }
        }
        true
    }

    fn bases_up(&mut self, live: u8) {
        self.live = live;
    }

    fn divergent(&self) -> u32 {
        self.divergent
    }

    fn missing(&self, _: UavId, now: Tick) -> u32 {
        u32::from(self.orders(now).is_none())
    }

    fn telemetry_now(&mut self, tick: Tick, sense: &UavSense) -> Option<Telemetry> {
        self.telemetry_sent = Some(tick);
        Some(self.telemetry(tick, sense))
    }

    fn decide(&mut self, agent: &mut Agent, p: &Pending, _: bool, _: u32) -> Decided {
        // Telemetry of tick t: the state at t and the goal as it was before
        // this tick's orders (what a base that never stopped remembers).
        let telemetry = self.telemetry(p.tick, &p.sense);
        // Past the wait (or with no replica up): any source's orders.
        let picked = self.orders(p.tick).or_else(|| self.any_orders(p.tick));
        let orders = picked.map(|(_, o)| o);
        match orders {
            Some((goal, drop_water)) => {
                self.memory.assign(goal);
                self.drop_water = drop_water;
            }
            None => {
                tracing::debug!(uav = %p.sense.uav, tick = p.tick.0, "moving on the last goal");
            }
        }
        let mv = agent.decide(p.tick, &p.sense, self.memory.goal(), self.drop_water);
        self.memory.moved(p.sense.state.cell, mv.next.cell);
        self.had_orders = orders.is_some();
        self.decided = Some(p.tick);
        Decided {
            mv,
            telemetry: Some(telemetry),
            send_telemetry: self.telemetry_sent != Some(p.tick),
            without_orders: orders.is_none(),
            missing: 0,
            acted_on: (self.memory.goal(), self.drop_water),
            source: picked.map(|(k, _)| source(k)),
        }
    }
}
