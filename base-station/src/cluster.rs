//! From a burning set to clusters in priority order (DESIGN 5 steps 1-2, 8).
//!
//! How it works: with three fires or fewer, each fire is its own cluster.
//! Otherwise, with `n` fires and `K = min(K_MAX, n - 1)`, K-means runs for
//! every `k` in `1..=K+1` (all from the same maximin seed list, of which
//! each run takes the first `k`), and the elbow `k_opt` in `2..=K` is the one
//! maximising the second difference `SSE(k-1) - 2 SSE(k) + SSE(k+1)` (ties:
//! the smaller `k`). `SSE_avg(k)` is the doubled SSE over `2n`, and `2n` is the
//! same for every `k`, so the doubled integer sums are compared directly.
//! The run of `k_opt` gives the clusters, minus any empty one, ordered by
//! priority `rho` (the sum of intensity levels), highest first; ties go to
//! the centroid of lower x, then y, then to the cluster holding the lowest
//! fire cell.
//!
//! ```
//! use base_station::Clusters;
//! use messages::{wire::world_to_all::Burning, Cell, Intensity};
//!
//! let fire = |x, y| Burning { cell: Cell::new(x, y), intensity: Intensity::Low };
//! // Three fires or fewer: one cluster each, here all of priority 1,
//! // ordered by centroid x.
//! let c = Clusters::of(&[fire(2, 2), fire(1, 1), fire(2, 1)]);
//! let firsts: Vec<Cell> = c.iter().map(|c| c.members[0].cell).collect();
//! assert_eq!(firsts, [Cell::new(1, 1), Cell::new(2, 1), Cell::new(2, 2)]);
//! assert!(c.elbow().is_none());
//! ```

use crate::kmeans::{self, Centroid};
use messages::Cell;
use messages::wire::world_to_all::Burning;
use serde::Serialize;
use std::cmp::Reverse;

/// The most clusters the elbow may choose (DESIGN 5).
pub const K_MAX: usize = 8;

/// Up to this many fires, each fire is its own cluster and no elbow is run
/// (DESIGN 5: the elbow needs `k - 1` and `k + 1` around some `k >= 2`).
pub const OWN_CLUSTER_MAX: usize = 3;

/// The elbow's evidence: the doubled SSE for `k = 1..=K+1` and its choice.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Default)]
pub struct Elbow {
    /// The number of clusters chosen (before empty clusters are dropped).
    pub k_opt: u8,
    /// `sse2[k - 1]` = the sum of doubled fire-to-centroid distances with `k`
    /// clusters; `SSE_avg(k) = sse2[k - 1] / (2 n)`.
    pub sse2: Vec<u64>,
}

impl Elbow {
    /// The mean fire-to-centroid distance in cells for each `k`, from 1.
    pub fn sse_avg(&self, fires: usize) -> Vec<f64> {
        self.sse2
            .iter()
            .map(|&s| s as f64 / (2.0 * fires.max(1) as f64))
            .collect()
    }
}

/// One cluster, as seen through [`Clusters::iter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cluster<'a> {
    /// Its fires, by cell.
    pub members: &'a [Burning],
    pub centroid: Centroid,
    /// `rho_c`: the sum of the members' intensity levels (1..3).
    pub priority: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Group {
    start: usize,
    len: usize,
    centroid: Centroid,
    priority: u32,
}

/// The clusters of one burning set, in priority order. A pure function of
/// the set (cells with intensities), which is why [`crate::Base`] caches it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Clusters {
    /// The fires grouped by cluster (in priority order), by cell inside each.
    fires: Vec<Burning>,
    groups: Vec<Group>,
    elbow: Option<Elbow>,
}

/// Buffers for building clusters, reused across cache misses.
#[derive(Debug, Default, Clone)]
pub(crate) struct BuildScratch {
    kmeans: kmeans::Scratch,
    /// The assignment of every run, `n` entries per `k`, `k = 1..=K+1`.
    assignments: Vec<u8>,
    /// The centroids of every run, `k` entries per `k`.
    centroids: Vec<Centroid>,
    one_assignment: Vec<u8>,
    one_centroids: Vec<Centroid>,
    /// (priority key, original cluster index) of the non-empty clusters.
    order: Vec<(Reverse<u32>, Centroid, Cell, usize)>,
}

impl Clusters {
    /// The clusters of a burning set given in any order. A cell given twice
    /// counts once, at its highest intensity.
    pub fn of(burning: &[Burning]) -> Clusters {
        let mut key = Vec::new();
        normalize(burning, &mut key);
        let mut c = Clusters::default();
        c.rebuild(&key, &mut BuildScratch::default());
        c
    }

    pub fn len(&self) -> usize {
        self.groups.len()
    }

    pub fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }

    /// The `i`-th cluster in priority order.
    pub fn get(&self, i: usize) -> Option<Cluster<'_>> {
        self.groups.get(i).map(|g| Cluster {
            members: &self.fires[g.start..g.start + g.len],
            centroid: g.centroid,
            priority: g.priority,
        })
    }

    /// The clusters in priority order.
    pub fn iter(&self) -> impl Iterator<Item = Cluster<'_>> + '_ {
        (0..self.groups.len()).filter_map(|i| self.get(i))
    }

    /// The elbow's choice, `None` with three fires or fewer.
    pub fn elbow(&self) -> Option<&Elbow> {
        self.elbow.as_ref()
    }

    /// Rebuilds from a normalized burning set (see [`normalize`]), reusing
    /// this value's buffers.
    pub(crate) fn rebuild(&mut self, fires: &[Burning], s: &mut BuildScratch) {
        let n = fires.len();
        if n <= OWN_CLUSTER_MAX {
            self.elbow = None;
            s.one_assignment.clear();
            s.one_assignment.extend(0..n as u8);
            s.one_centroids.clear();
            s.one_centroids
                .extend(fires.iter().map(|f| Centroid::at(f.cell)));
        } else {
            let elbow = self.elbow.get_or_insert_with(Elbow::default);
            let kk = K_MAX.min(n - 1);
            kmeans::maximin_seeds(fires, kk + 1, &mut s.kmeans.nearest, &mut s.kmeans.seeds);
            let seeds = std::mem::take(&mut s.kmeans.seeds);
            elbow.sse2.clear();
            s.assignments.clear();
            s.centroids.clear();
            for k in 1..=kk + 1 {
                let (sse2, _) = kmeans::lloyd(
                    fires,
                    &seeds[..k],
                    &mut s.one_assignment,
                    &mut s.one_centroids,
                    &mut s.kmeans,
                );
                elbow.sse2.push(sse2);
                s.assignments.extend_from_slice(&s.one_assignment);
                s.centroids.extend_from_slice(&s.one_centroids);
            }
            s.kmeans.seeds = seeds;
            let k_opt = elbow_choice(&elbow.sse2);
            elbow.k_opt = k_opt as u8;
            // Run k starts at n (k - 1) in the assignments and at
            // k (k - 1) / 2 in the centroids.
            s.one_assignment.clear();
            s.one_assignment
                .extend_from_slice(&s.assignments[n * (k_opt - 1)..n * k_opt]);
            let c0 = k_opt * (k_opt - 1) / 2;
            s.one_centroids.clear();
            s.one_centroids
                .extend_from_slice(&s.centroids[c0..c0 + k_opt]);
        }
        self.lay_out(fires, &s.one_assignment, &s.one_centroids, &mut s.order);
    }

    /// Fills the groups from one run: empty clusters dropped (DESIGN 8), the
    /// rest in priority order. `fires` are sorted by cell.
    fn lay_out(
        &mut self,
        fires: &[Burning],
        assignment: &[u8],
        centroids: &[Centroid],
        order: &mut Vec<(Reverse<u32>, Centroid, Cell, usize)>,
    ) {
        self.fires.clear();
        self.groups.clear();
        order.clear();
        let members_of = |j: usize| {
            fires
                .iter()
                .zip(assignment)
                .filter(move |(_, a)| usize::from(**a) == j)
                .map(|(f, _)| *f)
        };
        for (j, &centroid) in centroids.iter().enumerate() {
            let mut members = members_of(j);
            // The fires are sorted, so a cluster's first member is its lowest cell.
            let Some(lowest) = members.next() else {
                continue; // an empty cluster is dropped
            };
            let priority =
                lowest.intensity.level() + members.map(|f| f.intensity.level()).sum::<u32>();
            order.push((Reverse(priority), centroid, lowest.cell, j));
        }
        order.sort_unstable();
        for &(Reverse(priority), centroid, _, j) in order.iter() {
            let start = self.fires.len();
            self.fires.extend(members_of(j));
            self.groups.push(Group {
                start,
                len: self.fires.len() - start,
                centroid,
                priority,
            });
        }
    }
}

/// `k_opt` in `2..=K` maximising `sse(k-1) - 2 sse(k) + sse(k+1)`, ties to
/// the smaller `k`; `sse2[k - 1]` holds `k = 1..=K+1` (at least 4 entries).
fn elbow_choice(sse2: &[u64]) -> usize {
    let second_diff = |k: usize| sse2[k - 2] as i64 - 2 * sse2[k - 1] as i64 + sse2[k] as i64;
    let kk = sse2.len() - 1;
    let mut best = 2;
    for k in 3..=kk {
        if second_diff(k) > second_diff(best) {
            best = k;
        }
    }
    best
}

/// The cache key of a burning set: sorted by cell, a cell given twice kept
/// once at its highest intensity. Written into `out`, reusing its buffer.
pub(crate) fn normalize(burning: &[Burning], out: &mut Vec<Burning>) {
    out.clear();
    out.extend_from_slice(burning);
    // Sorting an already sorted list (the world sends one) is a linear scan.
    out.sort_unstable_by_key(|b| (b.cell, Reverse(b.intensity)));
    out.dedup_by_key(|b| b.cell);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{cells, fires};

    fn summary(c: &Clusters) -> Vec<(Vec<String>, String, u32)> {
        c.iter()
            .map(|c| {
                (
                    c.members
                        .iter()
                        .map(|f| format!("{}{}", f.cell, f.intensity))
                        .collect(),
                    c.centroid.to_string(),
                    c.priority,
                )
            })
            .collect()
    }

    #[test]
    fn the_elbow_picks_three_clusters_for_three_far_pairs() {
        // Fires A (1,1)H, B (2,1)L | E (1,8)L, F (2,8)L | C (8,1)L, D (8,2)L.
        // n = 6, K = min(8, 5) = 5: runs for k = 1..=6. Doubled cells:
        // A (2,2) B (4,2) E (2,16) F (4,16) C (16,2) D (16,4).
        // Seeds: A (only High); farthest from A: F (8) and D (8) tie, both
        // Low -> lowest x: F (2,8); then D (8 from its nearest); then E, B, C
        // (all 1 away, lowest x first).
        // k=1: median xs {1,1,2,2,8,8} -> 4, ys {1,1,1,2,8,8} -> 3: c = (4,3).
        //   Doubled distances A 3, E 15, B 1, F 13, C 13, D 13: S(1) = 58.
        // k=2: seeds A, F. Round 1: A, B, C (14 vs 26), D (16 vs 24) -> A;
        //   E, F -> F. Centroids (10,2) = median x {1,2,8,8}, y {1,1,1,2}, and
        //   (3,16). Round 2 repeats. S(2) = A 8 + B 6 + C 6 + D 8 + E 1 + F 1 = 30.
        // k=3: seeds A, F, D: {A,B} -> (3,2), {E,F} -> (3,16), {C,D} -> (16,3).
        //   Every fire 1 away: S(3) = 6.
        // k=4: + E: E alone (0), F alone (0), the two pairs 1 each: S(4) = 4.
        // k=5: + B: only {C,D} left as a pair: S(5) = 2. k=6: S(6) = 0.
        // Second differences: D(2) = 58 - 60 + 6 = 4, D(3) = 30 - 12 + 4 = 22,
        // D(4) = 6 - 8 + 2 = 0, D(5) = 4 - 4 + 0 = 0 -> k_opt = 3.
        // SSE_avg = S / 12: 4.83, 2.5, 0.5, 0.33, 0.17, 0.
        // Priorities: {A,B} 3 + 1 = 4; {E,F} 2 and {C,D} 2 tie, centroid
        // (1.5,8) has the lower x than (8,1.5).
        let c = Clusters::of(&fires("1,1,H;2,1,L;8,1,L;8,2,L;1,8,L;2,8,L"));
        let e = c.elbow().expect("six fires run the elbow");
        assert_eq!(e.sse2, vec![58, 30, 6, 4, 2, 0]);
        assert_eq!(e.k_opt, 3);
        assert_eq!(e.sse_avg(6)[1], 2.5);
        assert_eq!(
            summary(&c),
            vec![
                (vec!["(1,1)H".into(), "(2,1)L".into()], "(1.5,1)".into(), 4),
                (vec!["(1,8)L".into(), "(2,8)L".into()], "(1.5,8)".into(), 2),
                (vec!["(8,1)L".into(), "(8,2)L".into()], "(8,1.5)".into(), 2),
            ]
        );
    }

    #[test]
    fn the_elbow_picks_two_clusters_for_two_far_pairs() {
        // (1,1)H (2,1)M (7,7)M (8,7)L, K = 3, runs k = 1..=4.
        // k=1: c = (9,8) doubled, S = 13 + 11 + 11 + 13 = 48.
        // k=2: seeds (1,1), (8,7) (13 away): pairs, centroids (3,2), (15,14),
        //   every fire 1 away: S = 4. k=3: + (2,1): S = 2. k=4: 0.
        // D(2) = 48 - 8 + 2 = 42, D(3) = 4 - 4 + 0 = 0 -> k_opt = 2.
        let c = Clusters::of(&fires("1,1,H;2,1,M;7,7,M;8,7,L"));
        assert_eq!(c.elbow().map(|e| e.sse2.clone()), Some(vec![48, 4, 2, 0]));
        assert_eq!(
            summary(&c),
            vec![
                (vec!["(1,1)H".into(), "(2,1)M".into()], "(1.5,1)".into(), 5),
                (vec!["(7,7)M".into(), "(8,7)L".into()], "(7.5,7)".into(), 3),
            ]
        );
    }

    #[test]
    fn three_fires_or_fewer_are_one_cluster_each_in_priority_order() {
        // S1: (2,7) H = 3 first; (6,6) M and (5,2) M tie at 2: lower x first.
        let c = Clusters::of(&fires("2,7,H;6,6,M;5,2,M"));
        assert!(c.elbow().is_none());
        let firsts: Vec<_> = c.iter().map(|c| c.members[0].cell).collect();
        assert_eq!(firsts, cells("2,7;5,2;6,6"));
        assert!(Clusters::of(&[]).is_empty());
    }

    #[test]
    fn a_cell_given_twice_counts_once_at_its_highest_intensity() {
        let c = Clusters::of(&fires("2,2,L;2,2,H"));
        assert_eq!(
            summary(&c),
            vec![(vec!["(2,2)H".into()], "(2,2)".into(), 3)]
        );
    }

    #[test]
    fn an_empty_cluster_is_dropped_and_the_rest_keep_priority_order() {
        // Three centroids, nobody assigned to the middle one.
        let f = fires("1,1,L;2,2,H;8,8,M");
        let centroids = [
            Centroid::at(Cell::new(8, 8)),
            Centroid::at(Cell::new(5, 5)),
            Centroid { x2: 3, y2: 3 },
        ];
        let mut c = Clusters::default();
        c.lay_out(&f, &[2, 2, 0], &centroids, &mut Vec::new());
        // {(1,1)L, (2,2)H}: 4 before {(8,8)M}: 2.
        assert_eq!(
            summary(&c),
            vec![
                (
                    vec!["(1,1)L".into(), "(2,2)H".into()],
                    "(1.5,1.5)".into(),
                    4
                ),
                (vec!["(8,8)M".into()], "(8,8)".into(), 2),
            ]
        );
    }

    #[test]
    fn elbow_ties_go_to_the_smaller_k() {
        // S = 10, 5, 2, 1, 0: D(2) = 10 - 10 + 2 = 2, D(3) = 5 - 4 + 1 = 2,
        // D(4) = 2 - 2 + 0 = 0: a tie between 2 and 3 -> 2.
        assert_eq!(elbow_choice(&[10, 5, 2, 1, 0]), 2);
        // S = 10, 6, 2, 0: D(2) = 10 - 12 + 2 = 0, D(3) = 6 - 4 + 0 = 2 -> 3.
        assert_eq!(elbow_choice(&[10, 6, 2, 0]), 3);
    }
}
