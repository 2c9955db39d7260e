//! The base's end of the emulated links (docs/radio.md): it allocates as
//! `launch sim`'s radio path does, from the telemetry the links let through.

use super::link::{Uplink, Wait};
use super::{BaseConfig, Sent};
use crate::assign::{Order, UavReport, radio_reports};
use crate::base::Base;
use fleet_runtime::BaseRadio;
use messages::radio::{
    Admit, Direction, Fate, History, LinkModel, LinkStats, TELEMETRY_INDEX, Window,
};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, UavId};
use std::time::Duration;

/// The emulated links (see the module doc of `node`).
#[derive(Debug)]
pub(super) struct RadioEnd {
    link: LinkModel,
    base: BaseRadio,
    /// Each UAV's id, cell and whether it was online, at the recent ticks.
    frames: History<Vec<(UavId, Cell, bool)>>,
    /// The telemetry received by (tick, uav), and the orders of the recent
    /// ticks, for re-sends.
    window: Window<u16, Sent>,
    reports: Vec<UavReport>,
    missing: u32,
}

impl RadioEnd {
    pub(super) fn new(link: LinkModel, uavs: u16) -> RadioEnd {
        let max_delay = link.radio.max_delay();
        RadioEnd {
            link,
            base: BaseRadio::new(uavs),
            frames: History::new(max_delay as usize + 1),
            window: Window::new(max_delay),
            reports: Vec::with_capacity(usize::from(uavs)),
            missing: 0,
        }
    }
}

impl Uplink for RadioEnd {
    fn radio_up(&self) -> Option<Vec<LinkStats>> {
        Some(self.base.up.clone())
    }

    fn missing_total(&self) -> u32 {
        self.missing
    }

    /// Notes where each drone is and what it sent; every frame waits for
    /// the telemetry due at its tick.
    fn on_frame(&mut self, frame: &WorldTick, held: Option<&WorldTick>, _: bool) -> Wait {
        if held.is_some_and(|p| p.tick == frame.tick) {
            // A re-sent frame while waiting for telemetry (the drones re-send
            // theirs on it): a drone may still wait for older orders.
            return Wait::Resend;
        }
        let t = frame.tick;
        let cells = frame.uavs.iter().map(|u| (u.uav, u.state.cell, u.online));
        self.frames.record(t, cells.collect());
        for u in frame.uavs.iter().filter(|u| u.online) {
            let fate = self
                .link
                .fate(u.uav, Direction::Up, t, TELEMETRY_INDEX, u.state.cell);
            self.base.count_up(u.uav, t, fate);
        }
        Wait::Start {
            keep_since: false,
            arm: true,
        }
    }

    /// Any telemetry in the window may be due later: kept by its tick (the
    /// first copy counts; re-sends are the same). A drone can be one frame
    /// ahead of the base, not more.
    fn on_telemetry(&mut self, t: Telemetry, newest: Option<Tick>) {
        if self.window.admit(newest, t.tick, t.uav.0) == Admit::New {
            let fate = self
                .link
                .fate(t.uav, Direction::Up, t.tick, TELEMETRY_INDEX, t.state.cell);
            self.base.receive(fate, t);
        }
    }

    /// Telemetry due at the frame's tick by the radio that has not come in.
    fn missing(&self, frame: &WorldTick, _: bool) -> u32 {
        let now = frame.tick;
        let mut n = 0;
        for s in self.window.ticks(now) {
            let Some(cells) = self.frames.at(s) else {
                continue;
            };
            for &(uav, cell, online) in cells {
                if online
                    && self.link.fate(uav, Direction::Up, s, TELEMETRY_INDEX, cell)
                        == Fate::Arrives(now)
                    && !self.window.has(s, uav.0)
                {
                    n += 1;
                }
            }
        }
        n
    }

    fn wait(&self, cfg: &BaseConfig) -> Duration {
        cfg.telemetry_wait
    }

    /// The newest telemetry the links have let through by the frame's tick
    /// (a UAV never heard from counts as at the base with a full tank).
    fn hear(&mut self, _: &mut Base, map: &Map, frame: &WorldTick, _: bool, missing: u32) -> u16 {
        if missing > 0 {
            self.missing += missing;
            tracing::debug!(tick = frame.tick.0, missing, "due telemetry never came");
        }
        let heard = radio_reports(&mut self.base, frame, map.base(), &mut self.reports);
        self.window.prune(frame.tick);
        heard
    }

    fn allocate(&mut self, base: &mut Base, frame: &WorldTick, orders: &mut Vec<Order>) {
        base.allocate_from_into(frame.tick, &frame.burning, &self.reports, orders);
    }

    fn keep(&mut self, tick: Tick, orders: &Sent) {
        self.window.keep(tick, orders.clone());
    }

    /// The orders of every tick still in the window.
    fn resend(&self, _: &Sent, publish: &mut dyn FnMut(&Sent)) {
        for orders in self.window.kept() {
            publish(orders);
        }
    }
}
