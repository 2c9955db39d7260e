//! A drone that hears no base allocates for itself: the base's own code
//! (`base_station::Base::allocate_from`) run on the frame and every
//! drone's telemetry of its tick, of which the drone flies its own row.
//!
//! Why this gives the base's orders: a drone's telemetry of tick t holds
//! its state at t, the goal it flew to before t's orders and whether it had
//! entered that goal since it was assigned, which is all a base remembers
//! of it (a base restarted mid-mission resumes from exactly this). Every
//! drone computes the same allocation from the same inputs, so the fleet
//! needs no agreement round, and the trace equals the run with a base.

use base_station::{Base, Heard, Mode, UavReport};
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::WorldTick;
use messages::{Map, UavId};

/// What a drone needs to allocate as the base does.
#[derive(Debug, Clone)]
pub struct Allocator {
    pub map: Map,
    pub mode: Mode,
}

/// The allocation of the drones, while no base is heard.
#[derive(Debug)]
pub(super) struct Fallback {
    base: Base,
    /// The newest telemetry of each drone.
    telemetry: Heard,
    reports: Vec<UavReport>,
    orders: Vec<base_station::Order>,
}

impl Fallback {
    pub(super) fn new(a: &Allocator, uavs: u16) -> Fallback {
        Fallback {
            base: Base::new(&a.map, a.mode, uavs),
            telemetry: Heard::new(uavs),
            reports: Vec::with_capacity(usize::from(uavs)),
            orders: Vec::with_capacity(usize::from(uavs)),
        }
    }

    /// A drone's telemetry on its own topic (`slot`); false if it cannot be
    /// genuine (another drone's id, or no drone of this fleet).
    pub(super) fn hear(&mut self, slot: UavId, t: Telemetry) -> bool {
        t.uav == slot && self.telemetry.hear(t)
    }

    /// How many drones online in `frame` have not said where they are at
    /// its tick.
    pub(super) fn missing(&self, frame: &WorldTick) -> u32 {
        self.telemetry.missing(frame)
    }

    /// The orders of `me` at the frame's tick: the base's allocation from
    /// the telemetry of that tick (a drone not heard counts as unavailable,
    /// as the base counts it).
    pub(super) fn orders_of(&mut self, me: UavId, frame: &WorldTick) -> Option<Orders> {
        self.reports.clear();
        let heard = self.telemetry.iter().flatten();
        let of_tick = heard.filter(|t| t.tick == frame.tick);
        self.reports.extend(of_tick.map(UavReport::from));
        self.base
            .allocate_from_into(frame.tick, &frame.burning, &self.reports, &mut self.orders);
        let o = self.orders.iter().find(|o| o.uav == me)?;
        Some(o.message(frame.tick))
    }
}
