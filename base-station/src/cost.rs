//! The cost (14) of the paper, as an exact integer (DESIGN 5 step 3, 8).
//!
//! `g(f, x) = d_f |x - f| + s_f |gl - f| - n_f (I_f + |c - f|)` with
//! `d_f = 0.3`, `s_f = 10`, `n_f = 0.7` and Manhattan norms in cells. Times
//! 40 every term is an integer, the centroid term taken on doubled
//! coordinates: `40 g = 12 |x - f| + 400 |gl - f| - 28 I_f - 14 |2f - 2c|`.
//!
//! ```
//! use base_station::{cost::cost40, kmeans::Centroid};
//! use messages::{wire::world_to_all::Burning, Cell, Intensity};
//!
//! let f = Burning { cell: Cell::new(1, 1), intensity: Intensity::High };
//! let c = Centroid { x2: 3, y2: 2 }; // (1.5, 1)
//! // From (0,4): 12 * 4 - 28 * 3 - 14 * 1 = -50, i.e. g = -1.25.
//! assert_eq!(cost40(&f, Cell::new(0, 4), None, c), -50);
//! // With an unentered goal at (2,1), the switching penalty adds 400 * 1.
//! assert_eq!(cost40(&f, Cell::new(0, 4), Some(Cell::new(2, 1)), c), 350);
//! ```

use crate::kmeans::Centroid;
use messages::Cell;
use messages::wire::world_to_all::Burning;

/// 40 d_f, d_f = 0.3: the weight of the UAV-to-fire distance.
pub const DISTANCE_40: i64 = 12;
/// 40 s_f, s_f = 10: the switching penalty per cell between the goal and the fire.
pub const SWITCH_40: i64 = 400;
/// 40 n_f, n_f = 1 - d_f = 0.7: the weight of intensity and of distance from the centroid.
pub const INTENSITY_40: i64 = 28;
/// 40 n_f / 2: the centroid distance is taken doubled, so half the weight.
pub const CENTROID_40_PER_HALF: i64 = 14;

/// `40 g(f, x)` for a UAV at `x`. `penalty_goal` is the UAV's goal while
/// the switching penalty applies (a goal not entered since it was
/// assigned), `None` otherwise.
pub fn cost40(fire: &Burning, x: Cell, penalty_goal: Option<Cell>, centroid: Centroid) -> i64 {
    let f = fire.cell;
    DISTANCE_40 * i64::from(x.manhattan(f))
        + penalty_goal.map_or(0, |gl| SWITCH_40 * i64::from(gl.manhattan(f)))
        - INTENSITY_40 * i64::from(fire.intensity.level())
        - CENTROID_40_PER_HALF * i64::from(centroid.dist2(f))
}

/// The index in `fires` of the cheapest fire among those `allowed`, ties to
/// the lower cell; `fires` are sorted by cell, so the first minimum wins.
/// Returns (index, 40 g); `None` if nothing is allowed.
pub(crate) fn cheapest(
    fires: &[Burning],
    allowed: impl Fn(usize) -> bool,
    x: Cell,
    penalty_goal: Option<Cell>,
    centroid: Centroid,
) -> Option<(usize, i64)> {
    let mut best: Option<(usize, i64)> = None;
    for (i, f) in fires.iter().enumerate() {
        if !allowed(i) {
            continue;
        }
        let c = cost40(f, x, penalty_goal, centroid);
        if best.is_none_or(|(_, b)| c < b) {
            best = Some((i, c));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::fires;

    #[test]
    fn the_cost_is_forty_times_equation_fourteen() {
        // f = (7,7) M, x = (8,5), c = (7.5,7): 0.3 * 3 - 0.7 * (2 + 0.5)
        // = 0.9 - 1.75 = -0.85, times 40 = -34.
        let f = fires("7,7,M")[0];
        assert_eq!(
            cost40(&f, Cell::new(8, 5), None, Centroid { x2: 15, y2: 14 }),
            -34
        );
    }

    #[test]
    fn cost_ties_go_to_the_lower_cell() {
        // Two Low fires at the same distance from x = (3,3) and from c = (3,3).
        let f = fires("2,3,L;4,3,L");
        let c = Centroid::at(Cell::new(3, 3));
        assert_eq!(
            cheapest(&f, |_| true, Cell::new(3, 3), None, c).map(|b| b.0),
            Some(0)
        );
        assert_eq!(
            cheapest(&f, |i| i == 1, Cell::new(3, 3), None, c).map(|b| b.0),
            Some(1)
        );
        assert_eq!(cheapest(&f, |_| false, Cell::new(3, 3), None, c), None);
    }
}
