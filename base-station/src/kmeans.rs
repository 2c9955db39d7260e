//! K-means with Manhattan distance and median centroids (DESIGN 5 step 1, 8).
//!
//! How it works: `k` seeds are chosen by maximin (the hottest fire first,
//! then each time the fire farthest from every seed so far), so the same
//! fire set always gives the same clusters. Then Lloyd rounds: each fire
//! goes to its nearest centroid (ties to the lower cluster index), and each
//! non-empty cluster's centroid moves to the component-wise median of its
//! fires, until an assignment repeats (at most [`MAX_ROUNDS`] rounds). A
//! median of an even count is the mean of the two middle values, so a
//! centroid may sit on a half cell: centroids are kept doubled
//! ([`Centroid`]) and every distance is a doubled integer, never a float.
//!
//! Three fires of a 3x3 forest, two of them side by side:
//!
//! ```
//! use base_station::kmeans::{kmeans, Centroid};
//! use messages::{wire::world_to_all::Burning, Cell, Intensity};
//!
//! let fire = |x, y, intensity| Burning { cell: Cell::new(x, y), intensity };
//! let fires = [
//!     fire(0, 0, Intensity::High),
//!     fire(1, 0, Intensity::Low),
//!     fire(2, 2, Intensity::Low),
//! ];
//! let run = kmeans(&fires, 2);
//! // Seeds: (0,0) (the hottest), then (2,2) (4 away, against 1 for (1,0)).
//! // (1,0) joins (0,0): the centroid moves to x = (0 + 1) / 2 = 0.5.
//! assert_eq!(run.assignment, vec![0, 0, 1]);
//! assert_eq!(run.centroids, vec![Centroid { x2: 1, y2: 0 }, Centroid { x2: 4, y2: 4 }]);
//! // Doubled distances: |0 - 1| + |2 - 1| + 0 = 2, i.e. 1 cell in all.
//! assert_eq!(run.sse2, 2);
//! ```

use messages::Cell;
use messages::wire::world_to_all::Burning;
use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};
use std::cmp::Reverse;
use std::fmt;

/// Lloyd rounds at most: DESIGN 8, as MATLAB's `kmeans` (`MaxIter` = 100).
pub const MAX_ROUNDS: u32 = 100;

/// A centroid in doubled coordinates: it sits at `(x2 / 2, y2 / 2)` cells,
/// so the mean of two middle values (a half cell) is exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Centroid {
    pub x2: u16,
    pub y2: u16,
}

impl Centroid {
    /// The centroid on a cell.
    pub fn at(cell: Cell) -> Centroid {
        Centroid {
            x2: u16::from(cell.x) * 2,
            y2: u16::from(cell.y) * 2,
        }
    }

    /// Twice the Manhattan distance to a cell: `|2 p - 2 c|`.
    pub fn dist2(self, cell: Cell) -> u32 {
        u32::from((u16::from(cell.x) * 2).abs_diff(self.x2))
            + u32::from((u16::from(cell.y) * 2).abs_diff(self.y2))
    }

    /// The column, in cells (a multiple of 0.5).
    pub fn x(self) -> f64 {
        f64::from(self.x2) / 2.0
    }

    /// The row, in cells (a multiple of 0.5).
    pub fn y(self) -> f64 {
        f64::from(self.y2) / 2.0
    }
}

/// Written like a cell, with `.5` where it sits on a half cell: `(1.5,8)`.
impl fmt::Display for Centroid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let half = |v: u16| {
            if v % 2 == 0 {
                format!("{}", v / 2)
            } else {
                format!("{}.5", v / 2)
            }
        };
        write!(f, "({},{})", half(self.x2), half(self.y2))
    }
}

/// In JSON a centroid reads as cells, `{"x": 1.5, "y": 8.0}`.
impl Serialize for Centroid {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Centroid", 2)?;
        st.serialize_field("x", &self.x())?;
        st.serialize_field("y", &self.y())?;
        st.end()
    }
}

/// One K-means run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KMeans {
    /// The cluster of each fire, in the order the fires were given.
    pub assignment: Vec<u8>,
    /// One per cluster, `k` in all; an empty cluster keeps its last centroid.
    pub centroids: Vec<Centroid>,
    /// Sum of the doubled fire-to-centroid distances (2 x the cityblock SSE).
    pub sse2: u64,
    /// Assignment rounds run (the last one repeated the one before, unless
    /// [`MAX_ROUNDS`] stopped the loop).
    pub rounds: u32,
}

/// K-means of `fires` into `k` clusters (`k` is clamped to `1..=fires.len()`,
/// and to 255). The fires' cells must be distinct; their order does not
/// change the result, only the order of `assignment`.
pub fn kmeans(fires: &[Burning], k: usize) -> KMeans {
    let mut scratch = Scratch::default();
    let k = k.clamp(1, fires.len().clamp(1, usize::from(u8::MAX)));
    maximin_seeds(fires, k, &mut scratch.nearest, &mut scratch.seeds);
    let seeds = std::mem::take(&mut scratch.seeds);
    let mut run = KMeans {
        assignment: Vec::new(),
        centroids: Vec::new(),
        sse2: 0,
        rounds: 0,
    };
    if fires.is_empty() {
        return run;
    }
    let (sse2, rounds) = lloyd(
        fires,
        &seeds,
        &mut run.assignment,
        &mut run.centroids,
        &mut scratch,
    );
    run.sse2 = sse2;
    run.rounds = rounds;
    run
}

/// Buffers reused across runs, so that building clusters allocates only
/// while they grow.
#[derive(Debug, Default, Clone)]
pub(crate) struct Scratch {
    /// Each fire's distance to its nearest seed (seeding).
    pub(crate) nearest: Vec<u32>,
    /// Seed indices into the fires.
    pub(crate) seeds: Vec<usize>,
    /// The next assignment while the current one is kept for comparison.
    next: Vec<u8>,
    /// One coordinate of one cluster's fires, to take its median.
    coords: Vec<u8>,
}

/// The first `count` maximin seeds (DESIGN 5): the fire of highest intensity
/// (ties: lowest x, then y), then each time the fire farthest from its
/// nearest seed (ties: higher intensity, then lowest x, then y).
pub(crate) fn maximin_seeds(
    fires: &[Burning],
    count: usize,
    nearest: &mut Vec<u32>,
    out: &mut Vec<usize>,
) {
    out.clear();
    let Some(first) =
        (0..fires.len()).min_by_key(|&i| (Reverse(fires[i].intensity), fires[i].cell))
    else {
        return;
    };
    out.push(first);
    nearest.clear();
    nearest.extend(fires.iter().map(|f| f.cell.manhattan(fires[first].cell)));
    while out.len() < count.min(fires.len()) {
        // A chosen fire is at distance 0 from itself and every other cell is
        // at least 1 away, so the maximum is never a fire already chosen.
        let next = (0..fires.len())
            .max_by_key(|&i| (nearest[i], fires[i].intensity, Reverse(fires[i].cell)))
            .expect("fires is not empty");
        out.push(next);
        let c = fires[next].cell;
        for (d, f) in nearest.iter_mut().zip(fires) {
            *d = (*d).min(f.cell.manhattan(c));
        }
    }
}

/// Lloyd's loop from `seeds` (DESIGN 8). Writes the final assignment and the
/// centroids (one per seed), returns (doubled SSE, rounds).
pub(crate) fn lloyd(
    fires: &[Burning],
    seeds: &[usize],
    assignment: &mut Vec<u8>,
    centroids: &mut Vec<Centroid>,
    scratch: &mut Scratch,
) -> (u64, u32) {
    centroids.clear();
    centroids.extend(seeds.iter().map(|&s| Centroid::at(fires[s].cell)));
    assignment.clear();
    let mut rounds = 0;
    while rounds < MAX_ROUNDS {
        rounds += 1;
        let next = &mut scratch.next;
        next.clear();
        next.extend(fires.iter().map(|f| nearest_centroid(centroids, f.cell)));
        if *next == *assignment {
            break;
        }
        std::mem::swap(assignment, next);
        for (j, c) in centroids.iter_mut().enumerate() {
            let (j, coords) = (j as u8, &mut scratch.coords);
            let Some(x2) = cluster_median(fires, assignment, j, |c| c.x, coords) else {
                // An empty cluster keeps its centroid (DESIGN 5).
                continue;
            };
            let y2 = cluster_median(fires, assignment, j, |c| c.y, coords)
                .expect("the cluster has the same fires as for x");
            *c = Centroid { x2, y2 };
        }
    }
    let sse2 = fires
        .iter()
        .zip(assignment.iter())
        .map(|(f, &a)| u64::from(centroids[usize::from(a)].dist2(f.cell)))
        .sum();
    (sse2, rounds)
}

/// The doubled median of one coordinate (`coord`) of cluster `j`'s fires,
/// `None` for an empty cluster; `buf` is scratch.
fn cluster_median(
    fires: &[Burning],
    assignment: &[u8],
    j: u8,
    coord: fn(Cell) -> u8,
    buf: &mut Vec<u8>,
) -> Option<u16> {
    buf.clear();
    buf.extend(
        fires
            .iter()
            .zip(assignment)
            .filter(|(_, a)| **a == j)
            .map(|(f, _)| coord(f.cell)),
    );
    median2(buf)
}

/// The index of the nearest centroid, ties to the lower index.
fn nearest_centroid(centroids: &[Centroid], cell: Cell) -> u8 {
    let mut best = 0;
    let mut best_d = u32::MAX;
    for (j, c) in centroids.iter().enumerate() {
        let d = c.dist2(cell);
        if d < best_d {
            best = j;
            best_d = d;
        }
    }
    best as u8
}

/// Twice the median (the mean of the two middle values for an even count);
/// `None` for no values. Sorts `values`.
fn median2(values: &mut [u8]) -> Option<u16> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    values.sort_unstable();
    Some(if n % 2 == 1 {
        u16::from(values[n / 2]) * 2
    } else {
        u16::from(values[n / 2 - 1]) + u16::from(values[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::fires;

    /// The cells of the first `k` maximin seeds of `spec`, in seeding order.
    fn seed_cells(spec: &str, k: usize) -> Vec<String> {
        let f = fires(spec);
        let (mut nearest, mut seeds) = (Vec::new(), Vec::new());
        maximin_seeds(&f, k, &mut nearest, &mut seeds);
        seeds.iter().map(|&i| f[i].cell.to_string()).collect()
    }

    #[test]
    fn seeding_starts_hot_then_goes_far_then_breaks_ties_by_intensity_then_cell() {
        // (5,5) is the only High: first. Distances from it: (1,1) 8, (8,8) 6,
        // (1,8) 7, (8,1) 7 -> (1,1). Then nearest distances: (8,8) min(6, 14)
        // = 6, (1,8) min(7, 7) = 7, (8,1) 7: a tie at 7 between (1,8) L and
        // (8,1) M -> the higher intensity (8,1). Then (1,8) (7 vs 6).
        assert_eq!(
            seed_cells("5,5,H;1,1,L;8,8,L;1,8,L;8,1,M", 5),
            ["(5,5)", "(1,1)", "(8,1)", "(1,8)", "(8,8)"]
        );
    }

    #[test]
    fn seeding_ties_on_equal_intensity_go_to_the_lowest_x_then_y() {
        // All Low: the first is the lowest cell by (x, y), (1,1) before
        // (1,2) and (2,1); then the farthest from it, (8,8) at 14.
        assert_eq!(seed_cells("8,8,L;1,2,L;1,1,L;2,1,L", 2), ["(1,1)", "(8,8)"]);
    }

    #[test]
    fn medians_of_even_counts_sit_on_half_cells() {
        assert_eq!(median2(&mut [3, 1, 2]), Some(4));
        assert_eq!(median2(&mut [8, 1, 7, 2]), Some(9));
        assert_eq!(median2(&mut []), None);
    }

    #[test]
    fn one_cluster_centres_on_the_median() {
        // xs {1,2,7,8} -> (2 + 7) = 9 doubled; ys {1,1,7,7} -> 8 doubled.
        let run = kmeans(&fires("1,1,H;2,1,M;7,7,M;8,7,L"), 1);
        assert_eq!(run.centroids, vec![Centroid { x2: 9, y2: 8 }]);
        // Doubled distances 13 + 11 + 11 + 13.
        assert_eq!(run.sse2, 48);
        // Round 1 assigns, round 2 repeats it.
        assert_eq!(run.rounds, 2);
    }

    #[test]
    fn an_empty_cluster_keeps_its_centroid_and_can_win_fires_back() {
        // Maximin never repeats a seed; a repeated one forces an empty cluster.
        // Doubled: (1,1) -> (2,2), (2,1) -> (4,2), (8,8) -> (16,16).
        // Seeds 0, 0, 2: c0 = c1 = (2,2), c2 = (16,16).
        // Round 1: (1,1) and (2,1) tie between c0 and c1 -> c0; (8,8) -> c2.
        //   c0 -> median of (1,1), (2,1) = (3,2); c1 is empty and stays (2,2).
        // Round 2: (1,1): c0 1, c1 0 -> c1; (2,1): c0 1, c1 2 -> c0.
        //   c0 -> (4,2), c1 -> (2,2). Round 3 repeats: stop.
        let f = fires("1,1,L;2,1,L;8,8,L");
        let mut s = Scratch::default();
        let (mut a, mut c) = (Vec::new(), Vec::new());
        let (sse2, rounds) = lloyd(&f, &[0, 0, 2], &mut a, &mut c, &mut s);
        assert_eq!(a, vec![1, 0, 2]);
        assert_eq!(
            c,
            vec![
                Centroid { x2: 4, y2: 2 },
                Centroid { x2: 2, y2: 2 },
                Centroid { x2: 16, y2: 16 }
            ]
        );
        assert_eq!((sse2, rounds), (0, 3));
    }

    #[test]
    fn the_result_does_not_depend_on_the_order_of_the_fires() {
        let a = fires("1,1,H;1,8,L;2,1,L;2,8,L;8,1,L;8,2,L");
        let mut b = a.clone();
        b.reverse();
        let (ra, rb) = (kmeans(&a, 3), kmeans(&b, 3));
        assert_eq!(ra.centroids, rb.centroids);
        assert_eq!(ra.sse2, rb.sse2);
        let mut back = rb.assignment.clone();
        back.reverse();
        assert_eq!(ra.assignment, back);
    }

    #[test]
    fn centroids_print_half_cells() {
        assert_eq!(Centroid { x2: 3, y2: 16 }.to_string(), "(1.5,8)");
        assert_eq!(
            serde_json::to_string(&Centroid { x2: 3, y2: 16 }).unwrap(),
            r#"{"x":1.5,"y":8.0}"#
        );
    }
}
