//! The move validator: is one `Move` allowed by DESIGN 3 and 8?
//!
//! How it works: the world knows each UAV's state, its StopSignal and
//! whether its cell burns, so it can tell which kind of transition a `Move`
//! claims. Same cell and heading is a Stop; anything else must be one of the
//! three moves of Definition 7 on the map (`Map::moves`) into a state of Phi.
//! Then the StopSignal rule (Stop iff StopSignal on and the cell not
//! burning) and the water rule are checked. A refusal is data, not an
//! error: the world counts it as a fault and the UAV holds its state.

use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::StopSignal;
use messages::{Cell, Heading, Map, Tick, UavId, UavState, Viable, Water};

/// Why the world refused a `Move` (DESIGN 6: "refused with a logged reason").
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MoveRefused {
    /// The move is for another tick than the one the world is at.
    #[error("move for tick {got}, the world is at tick {expected}")]
    WrongTick { expected: Tick, got: Tick },
    /// No UAV of that id in this run.
    #[error("no uav {uav} in a fleet of {fleet}")]
    UnknownUav { uav: UavId, fleet: u16 },
    /// The move says it is from one UAV but came in another UAV's slot
    /// (the sender's key).
    #[error("move for uav {claimed} sent as uav {sender}")]
    WrongSender { sender: UavId, claimed: UavId },
    /// The next cell and heading are not one of the three moves of
    /// Definition 7 from the UAV's state, on the map and off obstacles.
    #[error("{from}{from_h:?} -> {to}{to_h:?} is not a legal move")]
    IllegalMove {
        from: Cell,
        from_h: Heading,
        to: Cell,
        to_h: Heading,
    },
    /// A legal move into a state with no infinite future (outside Phi).
    #[error("{cell}{heading:?} is outside the viable set Phi")]
    NotViable { cell: Cell, heading: Heading },
    /// StopSignal is on and the UAV's cell does not burn: it must land.
    #[error("stop signal on over an unburnt cell: the uav must stop")]
    MustStop,
    /// A Stop while StopSignal is off, or over a burning cell.
    #[error("stop refused: {}", if *.burning { "its cell is burning" } else { "stop signal is off" })]
    MustMove { burning: bool },
    /// The water claimed does not follow from the water held (DESIGN 3).
    #[error("water rule: had {had}, claims {claims}, dropped {dropped}: {rule}")]
    WaterRule {
        had: u8,
        claims: u8,
        dropped: bool,
        rule: WaterRule,
    },
}

/// Which part of the water rule a move broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaterRule {
    /// A Stop keeps its water and never drops.
    StopKeepsWater,
    /// Entering the base refills to 4 and drops nothing.
    BaseRefills,
    /// A drop needs water and spends exactly one drop.
    DropSpendsOne,
    /// A move without a drop keeps its water.
    MoveKeepsWater,
}

impl std::fmt::Display for WaterRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WaterRule::StopKeepsWater => "a stop keeps its water and never drops",
            WaterRule::BaseRefills => "entering the base refills to 4 and drops nothing",
            WaterRule::DropSpendsOne => "a drop needs water and spends exactly one",
            WaterRule::MoveKeepsWater => "a move without a drop keeps its water",
        })
    }
}

/// What the validator needs to know about one UAV at the current state.
#[derive(Debug, Clone, Copy)]
pub struct UavView {
    pub state: UavState,
    pub stop_signal: StopSignal,
    /// The UAV's cell burns at the current state (its Fire input).
    pub fire: bool,
}

/// Checks the transition of `m` from `uav` (tick and id are the caller's
/// business). Returns whether it is a Stop.
pub fn check_transition(
    map: &Map,
    phi: &Viable,
    uav: &UavView,
    m: &Move,
) -> Result<bool, MoveRefused> {
    let now = uav.state;
    let next = m.next;
    let stop = now.is_stop_to(next);
    if stop {
        if !uav.stop_signal.0 || uav.fire {
            return Err(MoveRefused::MustMove { burning: uav.fire });
        }
        if m.dropped || next.water != now.water {
            return Err(water(
                now.water,
                next.water,
                m.dropped,
                WaterRule::StopKeepsWater,
            ));
        }
        return Ok(true);
    }
    if !map
        .moves(now.cell, now.heading)
        .any(|(_, c, h)| c == next.cell && h == next.heading)
    {
        return Err(MoveRefused::IllegalMove {
            from: now.cell,
            from_h: now.heading,
            to: next.cell,
            to_h: next.heading,
        });
    }
    if !phi.contains(next.cell, next.heading) {
        return Err(MoveRefused::NotViable {
            cell: next.cell,
            heading: next.heading,
        });
    }
    if uav.stop_signal.0 && !uav.fire {
        return Err(MoveRefused::MustStop);
    }
    // DESIGN 4's water rule, asked of its one coding; a drop claimed is a
    // drop wanted, so the claim must be exactly what the rule gives.
    let into_base = next.cell == map.base();
    if now.water.after_move(into_base, m.dropped) != (next.water, m.dropped) {
        let rule = if into_base {
            WaterRule::BaseRefills
        } else if m.dropped {
            WaterRule::DropSpendsOne
        } else {
            WaterRule::MoveKeepsWater
        };
        return Err(water(now.water, next.water, m.dropped, rule));
    }
    Ok(false)
}

fn water(had: Water, claims: Water, dropped: bool, rule: WaterRule) -> MoveRefused {
    MoveRefused::WaterRule {
        had: had.0,
        claims: claims.0,
        dropped,
        rule,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::wire::uav_to_world::Move;
    use messages::{UavId, WIRE_VERSION};

    fn st(x: u8, y: u8, heading: Heading, water: u8) -> UavState {
        UavState {
            cell: Cell::new(x, y),
            heading,
            water: Water(water),
        }
    }

    fn check(
        now: UavState,
        signal: bool,
        fire: bool,
        next: UavState,
        dropped: bool,
    ) -> Result<bool, MoveRefused> {
        let map = Map::default_map();
        let view = UavView {
            state: now,
            stop_signal: StopSignal(signal),
            fire,
        };
        let m = Move {
            wire_version: WIRE_VERSION,
            tick: Tick(3),
            uav: UavId(0),
            next,
            dropped,
        };
        check_transition(&map, &map.viable(), &view, &m)
    }

    fn water_rule(r: Result<bool, MoveRefused>) -> Option<WaterRule> {
        match r {
            Err(MoveRefused::WaterRule { rule, .. }) => Some(rule),
            _ => None,
        }
    }

    #[test]
    fn the_three_moves_of_definition_seven_are_accepted() {
        // From (5,2) heading N: forward (5,3)N, right (6,3)E is the ridge,
        // left (4,3)W.
        let now = st(5, 2, Heading::N, 2);
        assert_eq!(
            check(now, false, false, st(5, 3, Heading::N, 2), false),
            Ok(false)
        );
        assert_eq!(
            check(now, false, false, st(4, 3, Heading::W, 1), true),
            Ok(false)
        );
        assert!(matches!(
            check(now, false, false, st(6, 3, Heading::E, 2), false),
            Err(MoveRefused::IllegalMove { .. })
        ));
        // A jump, and a right heading on the wrong cell, are no moves.
        assert!(matches!(
            check(now, false, false, st(5, 4, Heading::N, 2), false),
            Err(MoveRefused::IllegalMove { .. })
        ));
        assert!(matches!(
            check(now, false, false, st(5, 3, Heading::E, 2), false),
            Err(MoveRefused::IllegalMove { .. })
        ));
    }

    #[test]
    fn stop_is_required_exactly_when_the_signal_is_on_over_an_unburnt_cell() {
        let now = st(5, 2, Heading::N, 2);
        let fwd = st(5, 3, Heading::N, 2);
        assert_eq!(check(now, true, false, now, false), Ok(true));
        assert_eq!(
            check(now, true, false, fwd, false),
            Err(MoveRefused::MustStop)
        );
        assert_eq!(check(now, true, true, fwd, false), Ok(false));
        assert_eq!(
            check(now, true, true, now, false),
            Err(MoveRefused::MustMove { burning: true })
        );
        assert_eq!(
            check(now, false, false, now, false),
            Err(MoveRefused::MustMove { burning: false })
        );
        assert_eq!(
            check(now, false, true, now, false),
            Err(MoveRefused::MustMove { burning: true })
        );
    }

    #[test]
    fn every_part_of_the_water_rule_is_enforced() {
        use Heading::{N, W};
        use WaterRule::{BaseRefills, DropSpendsOne, MoveKeepsWater, StopKeepsWater};
        let now = st(5, 2, N, 2);
        // Entering the base (0,4): from (1,3)W the right turn is (0,4)N.
        let near = st(1, 3, W, 1);
        // (from, StopSignal, to, dropped, the rule broken)
        for (from, stop, to, dropped, rule) in [
            // A Stop never drops and keeps w.
            (now, true, now, true, StopKeepsWater),
            (now, true, st(5, 2, N, 1), false, StopKeepsWater),
            // A drop spends exactly one, and needs water.
            (now, false, st(5, 3, N, 0), true, DropSpendsOne),
            (st(5, 2, N, 0), false, st(5, 3, N, 0), true, DropSpendsOne),
            // No drop, no change.
            (now, false, st(5, 3, N, 1), false, MoveKeepsWater),
            (now, false, st(5, 3, N, 4), false, MoveKeepsWater),
            // The base fills the tank, and no drop happens there.
            (near, false, st(0, 4, N, 1), false, BaseRefills),
            (near, false, st(0, 4, N, 4), true, BaseRefills),
        ] {
            let got = water_rule(check(from, stop, false, to, dropped));
            assert_eq!(got, Some(rule), "{from:?} -> {to:?}, dropped {dropped}");
        }
        assert_eq!(check(near, false, false, st(0, 4, N, 4), false), Ok(false));
    }

    #[test]
    fn refusals_read_as_one_line_each() {
        let e = check(
            st(5, 2, Heading::N, 2),
            false,
            false,
            st(5, 3, Heading::N, 4),
            false,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "water rule: had 2, claims 4, dropped false: a move without a drop keeps its water"
        );
        assert_eq!(
            MoveRefused::MustMove { burning: true }.to_string(),
            "stop refused: its cell is burning"
        );
        assert_eq!(
            MoveRefused::WrongTick {
                expected: Tick(4),
                got: Tick(3)
            }
            .to_string(),
            "move for tick 3, the world is at tick 4"
        );
    }
}
