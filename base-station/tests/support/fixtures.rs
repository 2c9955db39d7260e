//! Fleets and burning sets for the allocation-free test and the benchmark
//! (`benches/allocation.rs` includes this file by path): `n` of the default
//! map's 50 forest cells, evenly spread, and ten UAVs spread over the
//! flyable cells, each flying to a fire, every other one entered.

use base_station::UavReport;
use messages::wire::world_to_all::{Burning, Fire, StopSignal, UavSense, WorldTick};
use messages::{Cell, Intensity, Map, Tick, UavId, WIRE_VERSION};

/// UAVs of the benchmark: the fleet size of BENCHMARKS.md's allocation rows.
pub const UAVS: usize = 10;

/// `n` (1..=50) forest cells of the default map, evenly spread, burning
/// High, Medium, Low in turn.
pub fn fires(n: usize) -> Vec<Burning> {
    let forest: Vec<Cell> = Map::default_map().forest_cells().collect();
    (0..n)
        .map(|i| Burning {
            cell: forest[i * forest.len() / n],
            intensity: Intensity::ALL[2 - i % 3],
        })
        .collect()
}

/// The same cells with fire `v`'s intensity moved on by one: a different
/// burning set, so a different cache key, of the same size.
pub fn variant(fires: &[Burning], v: usize) -> Vec<Burning> {
    let mut f = fires.to_vec();
    let i = v % f.len();
    f[i].intensity = Intensity::ALL[(f[i].intensity.level() as usize) % 3];
    f
}

/// Ten UAVs on the default map, each with a goal on one of `fires`, every
/// other one entered.
pub fn fleet(fires: &[Burning]) -> Vec<UavReport> {
    spread_fleet(&Map::default_map(), fires, UAVS)
}

/// `n` UAVs spread evenly over `map`'s flyable cells, UAV `i` flying to
/// fire `i` (round the list), every other one entered.
pub fn spread_fleet(map: &Map, fires: &[Burning], n: usize) -> Vec<UavReport> {
    let flyable: Vec<Cell> = map.cells().filter(|&c| map.is_flyable(c)).collect();
    (0..n)
        .map(|i| {
            let r = UavReport::new(UavId(i as u16), flyable[i * flyable.len() / n]);
            r.with_goal(fires[i % fires.len()].cell, i % 2 == 0)
        })
        .collect()
}

/// The world's frame of state `tick` with `fires` burning and every UAV of
/// `uavs` flying where its report says, online, StopSignal off.
pub fn frame(tick: u32, fires: &[Burning], uavs: &[UavReport]) -> WorldTick {
    WorldTick {
        wire_version: WIRE_VERSION,
        tick: Tick(tick),
        uavs: uavs
            .iter()
            .map(|r| UavSense {
                uav: r.uav,
                state: r.state,
                stop_signal: StopSignal(false),
                fire: Fire(false),
                landed: false,
                online: true,
            })
            .collect(),
        burning: fires.to_vec(),
        fuel: 300,
        done: false,
    }
}
