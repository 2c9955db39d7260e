//! The drone's end of an emulated radio link (docs/radio.md): the link's
//! fates applied to what the base sends, as `launch sim` does.

use super::Allocating;
use super::Pending;
use super::link::{At, Decided, Downlink, Order};
use crate::agent::Agent;
use fleet_runtime::DroneRadio;
use messages::radio::{
    Admit, DROP_INDEX, Direction, DroneLinkReport, Fate, GOAL_INDEX, History, LinkModel, Window,
};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::UavSense;
use messages::{Cell, Tick, UavId};

/// The emulated link (see the module doc of `node`).
#[derive(Debug)]
pub(super) struct RadioEnd {
    link: LinkModel,
    drone: DroneRadio,
    /// The drone's own cell at the recent ticks.
    cells: History<Cell>,
    /// Orders of a tick whose frame has not come yet (their fate needs the
    /// cell of that tick).
    parked: Vec<Order>,
    /// The orders received by (tick, index), and the telemetry of the
    /// recent ticks, for re-sends.
    window: Window<u32, Telemetry>,
}

fn index(order: &Order) -> u32 {
    match order {
        Order::Goal(_) => GOAL_INDEX,
        Order::Drop(_) => DROP_INDEX,
    }
}

impl RadioEnd {
    pub(super) fn new(link: LinkModel) -> RadioEnd {
        let max_delay = link.radio.max_delay();
        RadioEnd {
            link,
            drone: DroneRadio::default(),
            cells: History::new(max_delay as usize + 1),
            parked: Vec::new(),
            window: Window::new(max_delay),
        }
    }

    fn fate(&self, id: UavId, tick: Tick, index: u32) -> Option<Fate> {
        let cell = *self.cells.at(tick)?;
        Some(self.link.fate(id, Direction::Down, tick, index, cell))
    }

    /// Hands `order` to the radio if its fate is known; false if not (its
    /// tick's cell is not, or no longer, kept).
    fn deliver(&mut self, id: UavId, order: Order) -> bool {
        let Some(f) = self.fate(id, order.tick(), index(&order)) else {
            return false;
        };
        match order {
            Order::Goal(g) => self.drone.receive_goal(g.tick, f, g.cell),
            Order::Drop(d) => self.drone.receive_drop(d.tick, f, d.on),
        }
        true
    }
}

impl Downlink for RadioEnd {
    fn goal(&self) -> (Option<Cell>, bool) {
        self.drone.goal()
    }

    fn report(&self) -> Option<DroneLinkReport> {
        Some(DroneLinkReport {
            down: self.drone.down,
            stale_ticks: self.drone.stale_ticks,
        })
    }

    /// The base allocates tick t from this telemetry, over the radio; the
    /// orders parked for this tick can now be put through.
    fn on_frame(&mut self, id: UavId, tick: Tick, sense: &UavSense) -> Option<Telemetry> {
        let telemetry = self.drone.telemetry(tick, sense);
        self.cells.record(tick, sense.state.cell);
        for order in std::mem::take(&mut self.parked) {
            if order.tick() > tick {
                self.parked.push(order);
            } else {
                // Older than the window if no fate: it can no longer be due.
                self.deliver(id, order);
            }
        }
        self.window.keep(tick, telemetry);
        Some(telemetry)
    }

    /// Every tick's telemetry still in the window.
    fn resend(&self, _: Tick, _: &UavSense, _: Option<&Telemetry>) -> Vec<Telemetry> {
        self.window.kept().copied().collect()
    }

    /// Any tick may be due later, so an order is kept by sending tick (the
    /// first copy counts; re-sends are the same). The base answers the
    /// frames it sees: an order can be at most one tick ahead of the newest
    /// frame here. Replicas' orders are taken as copies of one another.
    fn take(&mut self, at: At, _: Allocating, order: Order) -> bool {
        let newest = at.pending.or(at.answered);
        match self.window.admit(newest, order.tick(), index(&order)) {
            Admit::Ahead => return false,
            Admit::Stale | Admit::Again => {}
            Admit::New => {
                if !self.deliver(at.id, order) {
                    self.parked.push(order);
                }
            }
        }
        true
    }

    /// Orders not in yet that the drone must have to decide at `now`: those
    /// the radio delivers at `now`, and those sent at `now` whatever their
    /// fate. Waiting for the latter even when the radio loses them keeps the
    /// base in step: the world cannot close tick t before the base has
    /// allocated it, so the base sees every frame, as in `launch sim`.
    fn missing(&self, id: UavId, now: Tick) -> u32 {
        let mut n = 0;
        for s in self.window.ticks(now) {
            for index in [GOAL_INDEX, DROP_INDEX] {
                let needed = s == now || self.fate(id, s, index) == Some(Fate::Arrives(now));
                if needed && !self.window.has(s, index) {
                    n += 1;
                }
            }
        }
        n
    }

    /// Acts on the newest orders received, as `launch sim`'s radio path
    /// does, step for step.
    fn decide(&mut self, agent: &mut Agent, p: &Pending, base_up: bool, missing: u32) -> Decided {
        let id = p.sense.uav;
        if missing > 0 {
            tracing::debug!(uav = %id, tick = p.tick.0, missing, "due orders never came");
        }
        if base_up {
            // The base sent its orders of this tick (or will): count them.
            for index in [GOAL_INDEX, DROP_INDEX] {
                if let Some(f) = self.fate(id, p.tick, index) {
                    self.drone.count_down(p.tick, f);
                }
            }
        }
        let stale_after = self.link.radio.stale_after();
        let (mv, goal, drop_water) =
            agent.decide_over(&mut self.drone, p.tick, &p.sense, stale_after);
        self.window.prune(p.tick);
        Decided {
            mv,
            telemetry: None,
            send_telemetry: false,
            without_orders: missing > 0,
            missing,
            acted_on: (goal, drop_water),
            source: None,
        }
    }
}
