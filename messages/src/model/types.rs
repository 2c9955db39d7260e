//! Newtypes for every id and unit that crosses a crate boundary.
//!
//! Field and variant order is part of the wire format (postcard is
//! positional): append, never reorder.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A grid cell: `x` is the column (west to east), `y` the row (south to north).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct Cell {
    pub x: u8,
    pub y: u8,
}

impl Cell {
    pub const fn new(x: u8, y: u8) -> Self {
        Cell { x, y }
    }

    /// Manhattan distance in cells.
    pub fn manhattan(self, other: Cell) -> u32 {
        u32::from(self.x.abs_diff(other.x)) + u32::from(self.y.abs_diff(other.y))
    }

    /// The cell `(dx, dy)` away, if it has non-negative coordinates.
    pub fn offset(self, dx: i32, dy: i32) -> Option<Cell> {
        let x = i32::from(self.x) + dx;
        let y = i32::from(self.y) + dy;
        Some(Cell {
            x: u8::try_from(x).ok()?,
            y: u8::try_from(y).ok()?,
        })
    }

    /// The four neighbours N, E, S, W (those with non-negative coordinates).
    pub fn neighbours4(self) -> impl Iterator<Item = Cell> {
        [(0, 1), (1, 0), (0, -1), (-1, 0)]
            .into_iter()
            .filter_map(move |(dx, dy)| self.offset(dx, dy))
    }
}

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({},{})", self.x, self.y)
    }
}

/// A UAV's heading. The discriminants are the wire values.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub enum Heading {
    #[default]
    N,
    E,
    S,
    W,
}

impl Heading {
    pub const ALL: [Heading; 4] = [Heading::N, Heading::E, Heading::S, Heading::W];

    /// The unit step `(dx, dy)` of this heading.
    pub fn delta(self) -> (i32, i32) {
        match self {
            Heading::N => (0, 1),
            Heading::E => (1, 0),
            Heading::S => (0, -1),
            Heading::W => (-1, 0),
        }
    }

    /// Clockwise quarter turn.
    pub fn right(self) -> Heading {
        match self {
            Heading::N => Heading::E,
            Heading::E => Heading::S,
            Heading::S => Heading::W,
            Heading::W => Heading::N,
        }
    }

    /// Counter-clockwise quarter turn.
    pub fn left(self) -> Heading {
        match self {
            Heading::N => Heading::W,
            Heading::W => Heading::S,
            Heading::S => Heading::E,
            Heading::E => Heading::N,
        }
    }

    /// 0..4 in the order N, E, S, W (for dense state indexing).
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<Heading> {
        Heading::ALL.get(i).copied()
    }
}

/// Water in the tank, in drops of 12.5 L: 0..=4 (DESIGN 3).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct Water(pub u8);

impl Water {
    /// A full tank: 4 drops, 50 L.
    pub const FULL: Water = Water(4);
    pub const EMPTY: Water = Water(0);
    /// Litres in one drop.
    pub const LITRES_PER_DROP: f64 = 12.5;

    /// DESIGN 4's water rule for a move (never a Stop) from a tank of
    /// `self`: entering the base refills to full and drops nothing; a drop
    /// (`wants_drop`: into the goal with DropWater on) spends one level if
    /// there is one; otherwise the water is kept. `(water after, dropped)`.
    /// The one place the rule is coded: the synthesizer's games, the
    /// controllers and the world's validator all ask it.
    pub fn after_move(self, into_base: bool, wants_drop: bool) -> (Water, bool) {
        if into_base {
            (Water::FULL, false)
        } else if wants_drop && self.0 > 0 {
            (Water(self.0 - 1), true)
        } else {
            (self, false)
        }
    }
}

/// A UAV's id in the fleet, 0-based.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct UavId(pub u16);

impl UavId {
    /// Largest fleet (ids 0..=1023). On the wire an id is a varint: one
    /// byte below 128, two above.
    pub const MAX_FLEET: u16 = 1024;

    /// The ids of a fleet of `n` UAVs, 0..n; `n` is at most [`Self::MAX_FLEET`]
    /// (checked where a fleet size is read, e.g. `--uavs`).
    pub fn fleet(n: u16) -> impl Iterator<Item = UavId> {
        debug_assert!(n <= Self::MAX_FLEET, "a fleet has at most 1024 UAVs");
        (0..n.min(Self::MAX_FLEET)).map(UavId)
    }
}

impl fmt::Display for UavId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A world tick: state `t` is the world after `t` ticks (DESIGN 8). One tick is 3 s.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct Tick(pub u32);

impl Tick {
    /// Seconds of mission time per tick: l / v = 45 m / 15 m/s.
    pub const SECONDS: u32 = 3;

    pub fn next(self) -> Tick {
        Tick(self.0 + 1)
    }
}

impl fmt::Display for Tick {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Fire intensity (Table I). Ordered: `Low < Medium < High`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Intensity {
    Low,
    Medium,
    High,
}

impl Intensity {
    pub const ALL: [Intensity; 3] = [Intensity::Low, Intensity::Medium, Intensity::High];

    /// 1, 2 or 3: the paper's level, used as `I_f` in the cost and in priorities.
    pub fn level(self) -> u32 {
        match self {
            Intensity::Low => 1,
            Intensity::Medium => 2,
            Intensity::High => 3,
        }
    }

    /// Ticks between growths: t_f / 3 s (429 / 375 / 333).
    pub fn growth_ticks(self) -> u32 {
        match self {
            Intensity::Low => 429,
            Intensity::Medium => 375,
            Intensity::High => 333,
        }
    }

    /// Fuel consumed at each growth, f_c.
    pub fn fuel_per_growth(self) -> u8 {
        match self {
            Intensity::Low => 1,
            Intensity::Medium => 2,
            Intensity::High => 3,
        }
    }

    /// Drops of 12.5 L that put the fire out: ceil(v_r * 2025 / 12.5) = 26 / 35 / 44.
    pub fn drops_to_extinguish(self) -> u16 {
        match self {
            Intensity::Low => 26,
            Intensity::Medium => 35,
            Intensity::High => 44,
        }
    }

    /// The next intensity after a growth (High stays High).
    pub fn grown(self) -> Intensity {
        match self {
            Intensity::Low => Intensity::Medium,
            Intensity::Medium | Intensity::High => Intensity::High,
        }
    }

    /// One letter: L, M, H.
    pub fn letter(self) -> char {
        match self {
            Intensity::Low => 'L',
            Intensity::Medium => 'M',
            Intensity::High => 'H',
        }
    }

    /// Parses `L`/`M`/`H`, `Low`/`Medium`/`High` (any case) or `1`/`2`/`3`.
    pub fn parse(s: &str) -> Option<Intensity> {
        match s.trim().to_ascii_lowercase().as_str() {
            "l" | "low" | "1" => Some(Intensity::Low),
            "m" | "medium" | "2" => Some(Intensity::Medium),
            "h" | "high" | "3" => Some(Intensity::High),
            _ => None,
        }
    }
}

impl fmt::Display for Intensity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.letter())
    }
}

/// A UAV's state (DESIGN 3): cell, heading, water.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default,
)]
pub struct UavState {
    pub cell: Cell,
    pub heading: Heading,
    pub water: Water,
}

impl UavState {
    /// Whether going from this state to `next` is a Stop (Definition 7):
    /// the same cell and heading. Every other action changes the cell.
    pub fn is_stop_to(self, next: UavState) -> bool {
        next.cell == self.cell && next.heading == self.heading
    }
}

/// One transition of a UAV, Definition 7: the three moves in their tie-break
/// order, then `Stop` (emergency landing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Action {
    Forward,
    Right,
    Left,
    Stop,
}

impl Action {
    /// The three moves, in the order ties are broken (DESIGN 8).
    pub const MOVES: [Action; 3] = [Action::Forward, Action::Right, Action::Left];

    /// Where this action takes `(cell, heading)`, ignoring the map.
    /// `None` if it would leave the non-negative quadrant.
    pub fn apply(self, cell: Cell, heading: Heading) -> Option<(Cell, Heading)> {
        let (fx, fy) = heading.delta();
        match self {
            Action::Stop => Some((cell, heading)),
            Action::Forward => cell.offset(fx, fy).map(|c| (c, heading)),
            Action::Right => {
                let h = heading.right();
                let (rx, ry) = h.delta();
                cell.offset(fx + rx, fy + ry).map(|c| (c, h))
            }
            Action::Left => {
                let h = heading.left();
                let (lx, ly) = h.delta();
                cell.offset(fx + lx, fy + ly).map(|c| (c, h))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_follow_definition_7_and_rotate_with_the_heading() {
        // From (4,4): forward, right turn, left turn, for headings N and E.
        let c = Cell::new(4, 4);
        for (heading, [forward, right, left]) in [
            (
                Heading::N,
                [
                    ((4, 5), Heading::N),
                    ((5, 5), Heading::E),
                    ((3, 5), Heading::W),
                ],
            ),
            (
                Heading::E,
                [
                    ((5, 4), Heading::E),
                    ((5, 3), Heading::S),
                    ((5, 5), Heading::N),
                ],
            ),
        ] {
            for (action, ((x, y), h)) in [
                (Action::Forward, forward),
                (Action::Right, right),
                (Action::Left, left),
            ] {
                assert_eq!(
                    action.apply(c, heading),
                    Some((Cell::new(x, y), h)),
                    "{action:?} from heading {heading:?}"
                );
            }
        }
    }

    #[test]
    fn drops_match_table_one_volumes() {
        // v_r * 2025 m2 / 12.5 L, rounded up: 0.156 -> 25.27 -> 26, 0.211 -> 34.18 -> 35,
        // 0.267 -> 43.25 -> 44.
        for (i, vr) in [
            (Intensity::Low, 0.156),
            (Intensity::Medium, 0.211),
            (Intensity::High, 0.267),
        ] {
            let drops = (vr * 2025.0 / Water::LITRES_PER_DROP).ceil() as u16;
            assert_eq!(i.drops_to_extinguish(), drops);
        }
    }
}
