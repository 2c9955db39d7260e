//! Tiny worlds and a dumb pilot shared by this crate's tests.

use crate::world::World;
use messages::model::scenario::InitialFire;
use messages::wire::uav_to_world::Move;
use messages::{Cell, Intensity, Map, Params, Scenario, UavId, UavState, WIRE_VERSION, Water};

/// A 5 x 5 map: 9 forest cells around (2,2), base at (0,2) on the west edge.
pub const SMALL: &str = "#####\n#...#\nB...#\n#...#\n#####\n";

/// Parameters with no randomness: no failures, DESIGN's other defaults.
pub fn calm() -> Params {
    Params {
        p_fail: 0.0,
        ..Params::default()
    }
}

/// S1 with engines failing with probability `p_fail`, DESIGN's other
/// defaults.
pub fn s1_failing(p_fail: f64) -> Scenario {
    Scenario {
        params: Params {
            p_fail,
            ..Params::default()
        },
        ..Scenario::load("S1").expect("S1 ships")
    }
}

/// A scenario on `map` (the default map if `None`) with these fires.
pub fn scenario(map: Option<&str>, fires: &[(u8, u8, Intensity)], params: Params) -> Scenario {
    Scenario {
        name: "test".into(),
        description: String::new(),
        map: map.map_or_else(Map::default_map, |p| {
            Map::from_picture(p).expect("test maps are valid")
        }),
        fires: fires
            .iter()
            .map(|&(x, y, intensity)| InitialFire {
                cell: Cell::new(x, y),
                intensity,
            })
            .collect(),
        params,
    }
}

/// A Move of UAV `id` at the world's tick.
pub fn mv(world: &World, id: u16, next: UavState, dropped: bool) -> Move {
    Move {
        wire_version: WIRE_VERSION,
        tick: world.tick(),
        uav: UavId(id),
        next,
        dropped,
    }
}

/// The Stop of UAV `id`: same state, no drop.
pub fn stop(world: &World, id: u16) -> Move {
    let s = world.uav(UavId(id)).expect("known uav").state;
    mv(world, id, s, false)
}

/// A legal Move for UAV `id`: Stop when it must, else the first move into
/// Phi in tie-break order (`choice` rotates among them), dropping if `drop`
/// and it has water and is not entering the base.
pub fn pilot(world: &World, id: u16, choice: usize, drop: bool) -> Move {
    let u = world.uav(UavId(id)).expect("known uav");
    let burning = world.forest().is_burning(u.state.cell);
    if u.stop_signal.0 && !burning {
        return stop(world, id);
    }
    let options: Vec<(Cell, messages::Heading)> = world
        .map()
        .moves(u.state.cell, u.state.heading)
        .filter(|&(_, c, h)| world.viable().contains(c, h))
        .map(|(_, c, h)| (c, h))
        .collect();
    let (cell, heading) = options[choice % options.len()];
    let (water, dropped) = if cell == world.map().base() {
        (Water::FULL, false)
    } else if drop && u.state.water.0 > 0 {
        (Water(u.state.water.0 - 1), true)
    } else {
        (u.state.water, false)
    };
    mv(
        world,
        id,
        UavState {
            cell,
            heading,
            water,
        },
        dropped,
    )
}
