//! Tiny worlds shared by the unit tests: fires and cells written as text,
//! the default map, frames with a few UAVs.

use crate::assign::Order;
use messages::wire::world_to_all::{Burning, Fire, StopSignal, UavSense, WorldTick};
use messages::{Cell, Heading, Intensity, Map, Tick, UavId, UavState, WIRE_VERSION, Water};

/// `"2,7,H;6,6,M"` -> fires, in the order written.
pub(crate) fn fires(s: &str) -> Vec<Burning> {
    s.split(';')
        .filter(|e| !e.trim().is_empty())
        .map(|e| {
            let p: Vec<&str> = e.split(',').collect();
            Burning {
                cell: Cell::new(p[0].trim().parse().unwrap(), p[1].trim().parse().unwrap()),
                intensity: Intensity::parse(p[2]).unwrap(),
            }
        })
        .collect()
}

/// `"2,7;5,2"` -> cells.
pub(crate) fn cells(s: &str) -> Vec<Cell> {
    s.split(';')
        .map(|e| {
            let (x, y) = e.split_once(',').unwrap();
            Cell::new(x.trim().parse().unwrap(), y.trim().parse().unwrap())
        })
        .collect()
}

/// The default map of DESIGN 1.
pub(crate) fn map() -> Map {
    Map::default_map()
}

/// The goals of orders, space separated: `"(1,1) (2,1)"`.
pub(crate) fn goals(orders: &[Order]) -> String {
    orders
        .iter()
        .map(|o| o.goal.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// UAV `id` at `(x, y)` heading N with a full tank.
pub(crate) fn sense(id: u16, x: u8, y: u8, stop_signal: bool, landed: bool) -> UavSense {
    UavSense {
        uav: UavId(id),
        state: UavState {
            cell: Cell::new(x, y),
            heading: Heading::N,
            water: Water::FULL,
        },
        stop_signal: StopSignal(stop_signal),
        fire: Fire(false),
        landed,
        online: true,
    }
}

/// The world's frame of state `tick`.
pub(crate) fn frame(tick: u32, burning: &[Burning], uavs: &[UavSense]) -> WorldTick {
    WorldTick {
        wire_version: WIRE_VERSION,
        tick: Tick(tick),
        uavs: uavs.to_vec(),
        burning: burning.to_vec(),
        fuel: 300,
        done: false,
    }
}
