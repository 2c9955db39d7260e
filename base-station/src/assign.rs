//! Giving each UAV a fire (DESIGN 5 steps 2-4, 8).
//!
//! How it works: the available UAVs are shared out among the clusters
//! ([`crate::share`]); each cluster, in priority order, takes its share of
//! the nearest UAVs still free (doubled Manhattan distance to its centroid,
//! ties to the lower id). Then, in Sync mode, the cluster's UAV nearest its
//! centroid picks the fire of least cost ([`crate::cost`]) and the whole
//! cluster flies there; in NonSync mode the UAVs, nearest first, each pick
//! the cheapest fire not yet picked in their cluster (all of them again once
//! every fire is picked). Every fire goal comes with DropWater on. With no
//! fire, every available UAV is sent to the base with DropWater off. An
//! unavailable UAV keeps its goal, and its DropWater, which is on exactly
//! when that goal is a fire (the base never sends a fire goal without it).
//!
//! Layout: [`reports`] holds what the allocation reads and writes (the
//! [`Mode`], each UAV's [`UavReport`], the [`Order`] it gets); this file the
//! core, [`assign()`]; [`explain`] the pure entry point [`allocate`], which
//! checks its input and says why each UAV went where it did.

mod explain;
mod reports;

pub use explain::{Allocation, Assignment, ClusterReport, Reason, allocate};
pub use reports::{Mode, Order, UavReport, radio_reports};

use crate::cluster::Clusters;
use crate::cost::{self, cost40};
use crate::kmeans::Centroid;
use crate::share;
use messages::wire::world_to_all::Burning;
use messages::{Cell, UavId};
use serde::Serialize;

/// Buffers of one allocation, reused tick after tick by [`crate::Base`].
#[derive(Debug, Default, Clone)]
pub(crate) struct AssignScratch {
    priorities: Vec<u32>,
    shares: Vec<u32>,
    /// Per report: already taken by a cluster.
    taken: Vec<bool>,
    /// (doubled distance to the centroid, id, report index) of free UAVs.
    candidates: Vec<(u32, UavId, usize)>,
    /// Per fire of the current cluster: picked already (NonSync).
    picked: Vec<bool>,
}

/// Why each UAV got its goal: filled only by the explaining entry point.
#[derive(Debug, Default, Clone)]
pub(crate) struct Trace {
    pub(super) shares: Vec<u32>,
    /// Per cluster, its UAVs nearest first.
    pub(super) members: Vec<Vec<UavId>>,
    /// Per report index, how it got its fire.
    pub(super) picks: Vec<Option<Pick>>,
}

/// How one UAV got its fire (explaining path only).
#[derive(Debug, Clone)]
pub(crate) struct Pick {
    pub(super) cluster: usize,
    /// The UAV whose pick it follows in Sync mode.
    pub(super) follows: Option<UavId>,
    /// The fires it chose from, with their costs.
    pub(super) costs: Vec<Candidate>,
}

/// A fire a UAV chose from, with its cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Candidate {
    pub fire: Cell,
    /// 40 g(f, x), exact.
    pub cost40: i64,
}

/// The allocation core. `reports` are sorted by id, one per id; writes one
/// order per report, in the same order.
pub(crate) fn assign(
    clusters: &Clusters,
    reports: &[UavReport],
    mode: Mode,
    base: Cell,
    s: &mut AssignScratch,
    out: &mut Vec<Order>,
    mut trace: Option<&mut Trace>,
) {
    out.clear();
    out.extend(reports.iter().map(|r| r.kept_order(base)));
    if let Some(t) = trace.as_deref_mut() {
        t.picks.clear();
        t.picks.resize(reports.len(), None);
        t.members.clear();
        t.shares.clear();
    }
    if clusters.is_empty() {
        send_available_home(reports, base, out);
        return;
    }
    let available = reports.iter().filter(|r| r.available).count() as u32;
    s.priorities.clear();
    s.priorities.extend(clusters.iter().map(|c| c.priority));
    share::apportion_into(&s.priorities, available, &mut s.shares);
    s.taken.clear();
    s.taken.extend(reports.iter().map(|r| !r.available));
    for (ci, cluster) in clusters.iter().enumerate() {
        let share = s.shares[ci] as usize;
        take_nearest(s, reports, cluster.centroid, share);
        if let Some(t) = trace.as_deref_mut() {
            t.members
                .push(s.candidates.iter().map(|&(_, id, _)| id).collect());
        }
        let round = ClusterRound {
            reports,
            base,
            ci,
            members: cluster.members,
            centroid: cluster.centroid,
        };
        match mode {
            Mode::Sync => round.sync(&s.candidates, out, &mut trace),
            Mode::NonSync => round.non_sync(&s.candidates, &mut s.picked, out, &mut trace),
        }
    }
    if let Some(t) = trace {
        t.shares.clone_from(&s.shares);
    }
}

/// With no fire: every available UAV to the base, DropWater off.
fn send_available_home(reports: &[UavReport], base: Cell, out: &mut [Order]) {
    for (o, r) in out.iter_mut().zip(reports) {
        if r.available {
            o.goal = base;
            o.drop_water = false;
        }
    }
}

/// Leaves in `s.candidates` the `share` free UAVs nearest `centroid`,
/// nearest first, and marks them taken.
fn take_nearest(s: &mut AssignScratch, reports: &[UavReport], centroid: Centroid, share: usize) {
    s.candidates.clear();
    s.candidates.extend(
        reports
            .iter()
            .enumerate()
            .filter(|&(i, _)| !s.taken[i])
            .map(|(i, r)| (centroid.dist2(r.state.cell), r.uav, i)),
    );
    // Keys are unique (ids are), so an unstable sort is deterministic.
    s.candidates.sort_unstable();
    s.candidates.truncate(share);
    for &(_, _, i) in &s.candidates {
        s.taken[i] = true;
    }
}

/// One cluster's turn: what its UAVs' picks read.
struct ClusterRound<'a> {
    reports: &'a [UavReport],
    base: Cell,
    /// The cluster's index in priority order.
    ci: usize,
    members: &'a [Burning],
    centroid: Centroid,
}

impl ClusterRound<'_> {
    /// Sends report `i`'s UAV to fire `fire` of the cluster, DropWater on.
    fn order(
        &self,
        out: &mut [Order],
        (i, fire): (usize, usize),
        follows: Option<UavId>,
        trace: &mut Option<&mut Trace>,
    ) {
        out[i] = Order {
            uav: self.reports[i].uav,
            goal: self.members[fire].cell,
            drop_water: true,
        };
        if let Some(t) = trace.as_deref_mut() {
            t.picks[i] = Some(Pick {
                cluster: self.ci,
                follows,
                costs: Vec::new(),
            });
        }
    }

    /// Sync: the UAV nearest the centroid picks, and `candidates` all follow.
    fn sync(
        &self,
        candidates: &[(u32, UavId, usize)],
        out: &mut [Order],
        trace: &mut Option<&mut Trace>,
    ) {
        let Some(&(_, leader, li)) = candidates.first() else {
            return;
        };
        let r = &self.reports[li];
        let (fire, _) = cost::cheapest(
            self.members,
            |_| true,
            r.state.cell,
            r.penalty_goal(self.base),
            self.centroid,
        )
        .expect("a cluster has at least one fire");
        for &(_, _, i) in candidates {
            self.order(out, (i, fire), (i != li).then_some(leader), trace);
        }
        record_costs(trace, li, self.members, r, self.base, self.centroid, |_| {
            true
        });
    }

    /// NonSync: `candidates`, nearest first, each pick the cheapest fire not
    /// yet `picked` (all fires again once every one is picked).
    fn non_sync(
        &self,
        candidates: &[(u32, UavId, usize)],
        picked: &mut Vec<bool>,
        out: &mut [Order],
        trace: &mut Option<&mut Trace>,
    ) {
        picked.clear();
        picked.resize(self.members.len(), false);
        for &(_, _, i) in candidates {
            if picked.iter().all(|&p| p) {
                picked.iter_mut().for_each(|p| *p = false);
            }
            let r = &self.reports[i];
            let marks = &*picked;
            let (fire, _) = cost::cheapest(
                self.members,
                |f| !marks[f],
                r.state.cell,
                r.penalty_goal(self.base),
                self.centroid,
            )
            .expect("an unpicked fire is left: the marks were just reset if not");
            self.order(out, (i, fire), None, trace);
            record_costs(trace, i, self.members, r, self.base, self.centroid, |f| {
                !marks[f]
            });
            picked[fire] = true;
        }
    }
}

/// Records the costs a UAV chose from (explaining path only).
fn record_costs(
    trace: &mut Option<&mut Trace>,
    i: usize,
    members: &[Burning],
    r: &UavReport,
    base: Cell,
    centroid: Centroid,
    allowed: impl Fn(usize) -> bool,
) {
    let Some(t) = trace.as_deref_mut() else {
        return;
    };
    if let Some(Pick { costs, .. }) = t.picks[i].as_mut() {
        costs.extend(
            members
                .iter()
                .enumerate()
                .filter(|&(f, _)| allowed(f))
                .map(|(_, f)| Candidate {
                    fire: f.cell,
                    cost40: cost40(f, r.state.cell, r.penalty_goal(base), centroid),
                }),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{fires, goals, map};

    fn uav(id: u16, x: u8, y: u8) -> UavReport {
        UavReport::new(UavId(id), Cell::new(x, y))
    }

    /// The two far pairs of `cluster`'s tests: W = {(1,1)H, (2,1)M},
    /// rho 5, centroid (1.5,1) = (3,2) doubled; E = {(7,7)M, (8,7)L}, rho 3,
    /// centroid (7.5,7) = (15,14) doubled.
    const TWO_PAIRS: &str = "1,1,H;2,1,M;7,7,M;8,7,L";

    #[test]
    fn sync_sends_the_cluster_after_its_leader_and_nonsync_spreads_it() {
        // UAVs 0 at (0,4), 1 at (1,5), 2 at (8,5). n = 3, rho 5 and 3,
        // tot 8: 15/8 = 1 r 7, 9/8 = 1 r 1 -> W 2, E 1.
        // Doubled distances to W's (3,2): UAV 0 (0,8): 3 + 6 = 9, UAV 1
        // (2,10): 1 + 8 = 9, UAV 2 (16,10): 13 + 8 = 21. W takes 0 and 1
        // (a tie at 9, the lower id first, so 0 leads); E gets 2.
        // Costs for UAV 0, no goal: (1,1)H: 12*4 - 28*3 - 14*1 = -50;
        // (2,1)M: 12*5 - 28*2 - 14*1 = -10 -> (1,1).
        // For UAV 2 in E: (7,7)M: 12*3 - 56 - 14*1 = -34; (8,7)L: 12*2 - 28
        // - 14*1 = -18 -> (7,7).
        // Sync: UAV 1 follows 0 to (1,1). NonSync: UAV 1 gets the one fire
        // left, (2,1): 12*5 - 56 - 14 = -10.
        let m = map();
        let f = fires(TWO_PAIRS);
        let u = [uav(0, 0, 4), uav(1, 1, 5), uav(2, 8, 5)];
        let sync = allocate(&m, &f, &u, Mode::Sync).unwrap();
        let non = allocate(&m, &f, &u, Mode::NonSync).unwrap();
        assert_eq!(goals(&sync.orders()), "(1,1) (1,1) (7,7)");
        assert_eq!(goals(&non.orders()), "(1,1) (2,1) (7,7)");
        assert_eq!(sync.clusters[0].uavs, vec![UavId(0), UavId(1)]);
        assert_eq!(sync.assignments[1].reason.follows, Some(UavId(0)));
        assert_eq!(
            sync.assignments[0].reason.candidates,
            vec![
                Candidate {
                    fire: Cell::new(1, 1),
                    cost40: -50
                },
                Candidate {
                    fire: Cell::new(2, 1),
                    cost40: -10
                },
            ]
        );
        assert_eq!(
            non.assignments[1].reason.candidates,
            vec![Candidate {
                fire: Cell::new(2, 1),
                cost40: -10
            }]
        );
        assert_eq!(
            sync.assignments[2].reason.candidates,
            vec![
                Candidate {
                    fire: Cell::new(7, 7),
                    cost40: -34
                },
                Candidate {
                    fire: Cell::new(8, 7),
                    cost40: -18
                },
            ]
        );
        assert!(sync.orders().iter().all(|o| o.drop_water));
    }

    #[test]
    fn nonsync_starts_again_from_all_fires_once_each_is_picked() {
        // Five UAVs at the base: rho 5, 3, n = 5: 25/8 = 3 r 1, 15/8 = 1 r 7
        // -> W 3, E 2. W's three: 0, 1, 2 (all 9 away, by id). UAV 0 takes
        // (1,1) (-50 vs -10), UAV 1 the one left, (2,1), and UAV 2 finds none
        // left, so all again: (1,1). In E, from (0,4): (7,7)M 12*10 - 56 - 14
        // = 50, (8,7)L 12*11 - 28 - 14 = 90: UAV 3 takes (7,7), UAV 4 (8,7).
        let u: Vec<_> = (0..5).map(|i| uav(i, 0, 4)).collect();
        let a = allocate(&map(), &fires(TWO_PAIRS), &u, Mode::NonSync).unwrap();
        assert_eq!(a.clusters[0].share, 3);
        assert_eq!(goals(&a.orders()), "(1,1) (2,1) (1,1) (7,7) (8,7)");
    }

    #[test]
    fn the_switching_penalty_keeps_a_uav_on_its_fire_until_it_entered() {
        // One UAV, two clusters: one each to the first in priority order, W.
        // At (0,4) with goal (2,1) not entered: (1,1): -50 + 400 * 1 = 350,
        // (2,1): -10 + 0 = -10 -> it keeps (2,1).
        let (m, f) = (map(), fires(TWO_PAIRS));
        let one = |r: UavReport| allocate(&m, &f, &[r], Mode::Sync).unwrap();
        let keep = one(uav(0, 0, 4).with_goal(Cell::new(2, 1), false));
        assert_eq!(goals(&keep.orders()), "(2,1)");
        assert!(keep.assignments[0].reason.penalty);
        assert_eq!(keep.assignments[0].reason.candidates[0].cost40, 350);
        // Without a goal it would take (1,1) (-50 < -10).
        assert_eq!(goals(&one(uav(0, 0, 4)).orders()), "(1,1)");
        // After entering (2,1), at (2,1): (1,1): 12*1 - 84 - 14 = -86,
        // (2,1): 0 - 56 - 14 = -70 -> released to (1,1).
        let entered = one(uav(0, 2, 1).with_goal(Cell::new(2, 1), true));
        assert_eq!(goals(&entered.orders()), "(1,1)");
        assert!(!entered.assignments[0].reason.penalty);
    }

    #[test]
    fn fewer_uavs_than_clusters_serve_the_highest_priorities() {
        // S1, two UAVs: three clusters (2,7)H 3, then (5,2)M and (6,6)M at 2
        // (lower centroid x first). Doubled distances to (2,7) = (4,14):
        // UAV 0 (0,8): 4 + 6 = 10; UAV 1 (2,10): 2 + 4 = 6 -> UAV 1 goes
        // there, UAV 0 to (5,2); (6,6) gets nobody.
        let u = [uav(0, 0, 4), uav(1, 1, 5)];
        let a = allocate(&map(), &fires("2,7,H;6,6,M;5,2,M"), &u, Mode::Sync).unwrap();
        assert_eq!(goals(&a.orders()), "(5,2) (2,7)");
        let shares: Vec<u32> = a.clusters.iter().map(|c| c.share).collect();
        assert_eq!(shares, vec![1, 1, 0]);
    }

    #[test]
    fn no_fire_sends_everyone_home_and_a_landed_uav_keeps_its_orders() {
        let m = map();
        let u = [
            uav(0, 5, 5).with_goal(Cell::new(2, 2), false),
            uav(1, 6, 5).with_goal(Cell::new(2, 2), false).landed(),
            uav(2, 1, 1).landed(),
        ];
        let a = allocate(&m, &[], &u, Mode::Sync).unwrap();
        let o = a.orders();
        assert_eq!(goals(&o), "(0,4) (2,2) (0,4)");
        assert_eq!(
            o.iter().map(|o| o.drop_water).collect::<Vec<_>>(),
            [false, true, false]
        );
        // The landed UAV keeps its goal while fires burn too.
        let a = allocate(&m, &fires("5,5,L"), &u, Mode::Sync).unwrap();
        assert_eq!(goals(&a.orders()), "(5,5) (2,2) (0,4)");
    }
}
