//! Both ends of the emulated radio links (`messages::radio`) as the
//! simulator and the processes hold them: the messages in flight, the
//! newest received, and the counts.

use messages::radio::{Fate, LinkStats};
use messages::wire::uav_to_base::{GoalMemory, Telemetry};
use messages::{Cell, Tick, UavId};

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

    /// The drone went from `from` to `to` ([`GoalMemory::moved`]).
    pub fn moved(&mut self, from: Cell, to: Cell) {
        self.memory.moved(from, to);
    }

    /// The telemetry of state `sense` at `tick`.
    pub fn telemetry(
        &self,
        tick: Tick,
        sense: &messages::wire::world_to_all::UavSense,
    ) -> Telemetry {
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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn a_drone_acts_on_its_newest_goal_and_tracks_entering_it() {
        let mut d = DroneRadio::default();
        assert_eq!(d.orders(Tick(0), 5), (None, false));
        d.goal_sent(Tick(0), Fate::Arrives(Tick(2)), Cell::new(5, 5));
        d.drop_sent(Tick(0), Fate::Arrives(Tick(2)), true);
        assert_eq!(d.orders(Tick(1), 5), (None, false));
        assert_eq!(d.orders(Tick(2), 5), (Some(Cell::new(5, 5)), true));
        d.moved(Cell::new(5, 4), Cell::new(5, 5));
        assert!(d.goal().1);
        // The same cell again is no new assignment; another one clears it.
        d.goal_sent(Tick(3), Fate::Arrives(Tick(3)), Cell::new(5, 5));
        d.orders(Tick(3), 5);
        assert!(d.goal().1);
        d.goal_sent(Tick(4), Fate::Arrives(Tick(4)), Cell::new(2, 2));
        d.orders(Tick(4), 5);
        assert!(!d.goal().1);
        // Nothing new for 7 ticks: the goal of tick 4 is stale from tick 10.
        for t in 5..=11 {
            d.orders(Tick(t), 5);
        }
        assert_eq!(d.stale_ticks, 2);
        assert_eq!(d.down.sent, 4);
    }
}
