//! Properties checked on every simulated tick (debug builds and tests),
//! independently of the world's own move validation: they look only at
//! consecutive tick frames, the base's orders and the moves.

use fire_world::{CellState, World};
use messages::uav_to_world::Move;
use messages::world_to_all::WorldTick;
use messages::{Cell, Map, Water};

/// The base's order to one UAV for a tick, as the UAV received it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    pub goal: Option<Cell>,
    pub drop_water: bool,
}

/// A broken property: which, at which tick, and about what.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("tick {tick}: always \"{property}\" broken: {detail}")]
pub struct Violation {
    pub tick: u32,
    pub property: &'static str,
    pub detail: String,
}

/// What is remembered between ticks: cells that may never burn again.
#[derive(Debug, Clone)]
pub struct Checker {
    finished: Vec<bool>,
}

impl Checker {
    pub fn new(map: &Map) -> Checker {
        Checker {
            finished: vec![false; map.cell_count()],
        }
    }

    /// Checks the step from `before` (state t) to `after` (state t+1).
    pub fn check(
        &mut self,
        world: &World,
        before: &WorldTick,
        received: &[Received],
        moves: &[Option<Move>],
        after: &WorldTick,
    ) -> Result<(), Violation> {
        let map = world.map();
        let tick = before.tick.0;
        let fail = |property: &'static str, detail: String| Violation {
            tick,
            property,
            detail,
        };
        if after.fuel > before.fuel {
            return Err(fail(
                "fuel never rises",
                format!("{} -> {}", before.fuel, after.fuel),
            ));
        }
        for (b, a) in before.uavs.iter().zip(&after.uavs) {
            let id = b.uav;
            let (s0, s1) = (b.state, a.state);
            if !map.is_flyable(s1.cell) {
                return Err(fail(
                    "no UAV on an obstacle or off the map",
                    format!("uav {id} at {}", s1.cell),
                ));
            }
            if b.stop_signal.0
                && b.landed
                && !b.fire.0
                && (s1.cell, s1.heading) != (s0.cell, s0.heading)
            {
                return Err(fail(
                    "no move while landed",
                    format!("uav {id} moved {} -> {}", s0.cell, s1.cell),
                ));
            }
            if s1.water > s0.water && !(s1.cell == map.base() && s1.cell != s0.cell) {
                return Err(fail(
                    "a refill only at the base",
                    format!(
                        "uav {id} water {} -> {} at {}",
                        s0.water.0, s1.water.0, s1.cell
                    ),
                ));
            }
            if s1.water > Water::FULL {
                return Err(fail(
                    "water within the tank",
                    format!("uav {id} water {}", s1.water.0),
                ));
            }
            let dropped = moves
                .get(usize::from(id.0))
                .and_then(|m| m.as_ref())
                .is_some_and(|m| m.dropped && m.next == s1);
            if dropped {
                let r = received
                    .get(usize::from(id.0))
                    .copied()
                    .unwrap_or(Received {
                        goal: None,
                        drop_water: false,
                    });
                let entering = s1.cell != s0.cell && Some(s1.cell) == r.goal;
                if !(entering && r.drop_water && s0.water.0 > 0) {
                    return Err(fail(
                        "a drop only on entering the goal with DropWater and water",
                        format!(
                            "uav {id} dropped at {} (goal {:?}, DropWater {}, water {})",
                            s1.cell, r.goal, r.drop_water, s0.water.0
                        ),
                    ));
                }
            }
        }
        for c in map.forest_cells() {
            let i = map.index(c);
            match world.cell_state(c) {
                CellState::Burning { .. } if self.finished[i] => {
                    return Err(fail(
                        "an extinguished or burnt cell never burns again",
                        format!("{c} burns again"),
                    ));
                }
                CellState::Extinguished | CellState::BurntOut => self.finished[i] = true,
                _ => {}
            }
        }
        Ok(())
    }
}
