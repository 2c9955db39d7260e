//! Giving each UAV a fire (DESIGN 5 steps 2-4, 8), and the pure entry point.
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

use crate::cluster::{Clusters, Elbow};
use crate::cost::{self, cost40};
use crate::error::{Error, Result};
use crate::kmeans::Centroid;
use crate::share;
use messages::model::map::Terrain;
use messages::wire::base_to_uav::{DropWater, Goal};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::Burning;
use messages::{Cell, Heading, Map, Tick, UavId, UavState, WIRE_VERSION, Water};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How a cluster's UAVs are given fires (section V.B of the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The UAV nearest the centroid picks; the whole cluster follows it.
    Sync,
    /// Each UAV picks a fire of its own while the cluster has one left.
    NonSync,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Sync => "sync",
            Mode::NonSync => "nonsync",
        }
    }
}

/// The command-line spelling is [`Mode::name`]: one name per mode.
impl clap::ValueEnum for Mode {
    fn value_variants<'a>() -> &'a [Self] {
        &[Mode::Sync, Mode::NonSync]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = Error;

    /// `sync` or `nonsync` (also `non-sync`, `non_sync`), any case.
    fn from_str(s: &str) -> Result<Mode> {
        match s.trim().to_ascii_lowercase().as_str() {
            "sync" => Ok(Mode::Sync),
            "nonsync" | "non-sync" | "non_sync" => Ok(Mode::NonSync),
            other => Err(Error::Input(format!(
                "unknown mode '{other}' (use sync or nonsync)"
            ))),
        }
    }
}

/// What the base knows of one UAV when it allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavReport {
    pub uav: UavId,
    /// Its state: the cell is the `x` of the cost; heading and water are
    /// carried for the caller, DESIGN 5 does not use them.
    pub state: UavState,
    /// Not (StopSignal on and landed), DESIGN 8.
    pub available: bool,
    /// The goal it is flying to, if it was given one.
    pub goal: Option<Cell>,
    /// It has entered that goal since it was assigned (DESIGN 8).
    pub entered_goal: bool,
}

impl UavReport {
    /// An available UAV at `cell` with no goal, heading N with a full tank.
    pub fn new(uav: UavId, cell: Cell) -> UavReport {
        UavReport {
            uav,
            state: UavState {
                cell,
                heading: Heading::N,
                water: Water::FULL,
            },
            available: true,
            goal: None,
            entered_goal: false,
        }
    }

    /// The same with a goal, entered since assigned or not.
    pub fn with_goal(mut self, goal: Cell, entered: bool) -> UavReport {
        self.goal = Some(goal);
        self.entered_goal = entered;
        self
    }

    /// The same, landed by an engine failure (not available).
    pub fn landed(mut self) -> UavReport {
        self.available = false;
        self
    }

    /// The goal the switching penalty measures from: the goal while it has
    /// not been entered since it was assigned. A goal on the base is no fire
    /// goal (it is what "no fires" sends) and carries no penalty.
    pub fn penalty_goal(&self, base: Cell) -> Option<Cell> {
        self.goal.filter(|&g| g != base && !self.entered_goal)
    }

    /// What an unavailable UAV keeps: its goal (the base before any), with
    /// DropWater on exactly for a fire goal.
    fn kept_order(&self, base: Cell) -> Order {
        let goal = self.goal.unwrap_or(base);
        Order {
            uav: self.uav,
            goal,
            drop_water: goal != base,
        }
    }
}

/// From the drone's own radioed telemetry (the emulated radio's path).
impl From<&Telemetry> for UavReport {
    fn from(t: &Telemetry) -> UavReport {
        UavReport {
            uav: t.uav,
            state: t.state,
            available: !(t.stop_signal && t.landed),
            goal: t.goal,
            entered_goal: t.entered_goal,
        }
    }
}

/// The reports the base allocates tick `frame.tick` from over an emulated
/// radio: each UAV's newest telemetry `links` has let through, or
/// for a UAV never heard from, the base's cell with no goal (where every UAV
/// starts); unavailable when the world's frame says it is offline. Returns
/// how many were heard from. The simulator and the base process both take
/// this one path.
pub fn radio_reports(
    links: &mut messages::radio::BaseRadio,
    frame: &messages::wire::world_to_all::WorldTick,
    home: Cell,
    out: &mut Vec<UavReport>,
) -> u8 {
    out.clear();
    let mut heard = 0u8;
    for s in &frame.uavs {
        let mut r = match links.newest(s.uav, frame.tick) {
            Some(tel) => {
                heard += 1;
                UavReport::from(&tel)
            }
            None => UavReport::new(s.uav, home),
        };
        r.available &= s.online;
        out.push(r);
    }
    heard
}

/// What the base tells one UAV for a tick: its Goal and its DropWater.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Order {
    pub uav: UavId,
    pub goal: Cell,
    pub drop_water: bool,
}

impl Order {
    /// The wire Goal of this order for `tick`.
    pub fn goal_message(&self, tick: Tick) -> Goal {
        Goal {
            wire_version: WIRE_VERSION,
            tick,
            uav: self.uav,
            cell: self.goal,
        }
    }

    /// The wire DropWater of this order for `tick`.
    pub fn drop_water_message(&self, tick: Tick) -> DropWater {
        DropWater {
            wire_version: WIRE_VERSION,
            tick,
            uav: self.uav,
            on: self.drop_water,
        }
    }
}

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
    shares: Vec<u32>,
    /// Per cluster, its UAVs nearest first.
    members: Vec<Vec<UavId>>,
    /// Per report index, how it got its fire.
    picks: Vec<Option<Pick>>,
}

/// How one UAV got its fire (explaining path only).
#[derive(Debug, Clone)]
struct Pick {
    cluster: usize,
    /// The UAV whose pick it follows in Sync mode.
    follows: Option<UavId>,
    /// The fires it chose from, with their costs.
    costs: Vec<Candidate>,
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
        for (o, r) in out.iter_mut().zip(reports) {
            if r.available {
                o.goal = base;
                o.drop_water = false;
            }
        }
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
        s.candidates.clear();
        s.candidates.extend(
            reports
                .iter()
                .enumerate()
                .filter(|&(i, _)| !s.taken[i])
                .map(|(i, r)| (cluster.centroid.dist2(r.state.cell), r.uav, i)),
        );
        // Keys are unique (ids are), so an unstable sort is deterministic.
        s.candidates.sort_unstable();
        s.candidates.truncate(share);
        for &(_, _, i) in &s.candidates {
            s.taken[i] = true;
        }
        if let Some(t) = trace.as_deref_mut() {
            t.members
                .push(s.candidates.iter().map(|&(_, id, _)| id).collect());
        }
        let members = cluster.members;
        let mut order =
            |i: usize, fire: usize, follows: Option<UavId>, trace: &mut Option<&mut Trace>| {
                out[i] = Order {
                    uav: reports[i].uav,
                    goal: members[fire].cell,
                    drop_water: true,
                };
                if let Some(t) = trace.as_deref_mut() {
                    t.picks[i] = Some(Pick {
                        cluster: ci,
                        follows,
                        costs: Vec::new(),
                    });
                }
            };
        match mode {
            Mode::Sync => {
                let Some(&(_, leader, li)) = s.candidates.first() else {
                    continue;
                };
                let r = &reports[li];
                let (fire, _) = cost::cheapest(
                    members,
                    |_| true,
                    r.state.cell,
                    r.penalty_goal(base),
                    cluster.centroid,
                )
                .expect("a cluster has at least one fire");
                for &(_, _, i) in &s.candidates {
                    order(i, fire, (i != li).then_some(leader), &mut trace);
                }
                record_costs(&mut trace, li, members, r, base, cluster.centroid, |_| true);
            }
            Mode::NonSync => {
                s.picked.clear();
                s.picked.resize(members.len(), false);
                for &(_, _, i) in &s.candidates {
                    if s.picked.iter().all(|&p| p) {
                        s.picked.iter_mut().for_each(|p| *p = false);
                    }
                    let r = &reports[i];
                    let picked = &s.picked;
                    let (fire, _) = cost::cheapest(
                        members,
                        |f| !picked[f],
                        r.state.cell,
                        r.penalty_goal(base),
                        cluster.centroid,
                    )
                    .expect("an unpicked fire is left: the marks were just reset if not");
                    order(i, fire, None, &mut trace);
                    record_costs(&mut trace, i, members, r, base, cluster.centroid, |f| {
                        !picked[f]
                    });
                    s.picked[fire] = true;
                }
            }
        }
    }
    if let Some(t) = trace {
        t.shares.clone_from(&s.shares);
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

/// One cluster of an [`Allocation`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClusterReport {
    /// Its fires, by cell.
    pub members: Vec<Burning>,
    pub centroid: Centroid,
    /// `rho_c`, the sum of intensity levels.
    pub priority: u32,
    /// UAVs it was given by the apportionment.
    pub share: u32,
    /// The UAVs it took, nearest to its centroid first.
    pub uavs: Vec<UavId>,
}

/// One UAV's result, with the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Assignment {
    pub uav: UavId,
    pub cell: Cell,
    pub available: bool,
    pub goal: Cell,
    pub drop_water: bool,
    /// The cluster (index into [`Allocation::clusters`]) it was given to.
    pub cluster: Option<usize>,
    /// In Sync mode, the UAV whose pick it follows (none for the picker).
    pub follows: Option<UavId>,
    /// The switching penalty applied to its pick (a goal not entered yet).
    pub penalty: bool,
    /// The fires it chose from with their costs (empty for followers,
    /// unavailable UAVs and when there is no fire).
    pub candidates: Vec<Candidate>,
}

/// The result of [`allocate`]: orders plus everything that explains them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Allocation {
    pub mode: Mode,
    /// The elbow's evidence, `None` with three fires or fewer.
    pub elbow: Option<Elbow>,
    /// In priority order.
    pub clusters: Vec<ClusterReport>,
    /// One per UAV, by id.
    pub assignments: Vec<Assignment>,
}

impl Allocation {
    /// The orders, one per UAV, by id.
    pub fn orders(&self) -> Vec<Order> {
        self.assignments
            .iter()
            .map(|a| Order {
                uav: a.uav,
                goal: a.goal,
                drop_water: a.drop_water,
            })
            .collect()
    }
}

/// Checks that a burning set fits the map: every fire on a forest cell, no
/// cell twice.
pub fn validate_fires(map: &Map, burning: &[Burning]) -> Result<()> {
    let mut seen: Vec<Cell> = Vec::with_capacity(burning.len());
    for b in burning {
        let cell = b.cell;
        let what = match map.terrain(cell) {
            None => {
                return Err(Error::FireOffMap {
                    cell,
                    width: map.width(),
                    height: map.height(),
                });
            }
            Some(Terrain::Forest) => None,
            Some(Terrain::Obstacle) => Some("an obstacle"),
            Some(Terrain::Base) => Some("the base"),
            Some(Terrain::Border) => Some("a border cell with no fuel"),
        };
        if let Some(what) = what {
            return Err(Error::FireNotForest { cell, what });
        }
        if seen.contains(&cell) {
            return Err(Error::DuplicateFire { cell });
        }
        seen.push(cell);
    }
    Ok(())
}

/// Checks that reports fit the map: one per id, cells and goals flyable.
pub fn validate_uavs(map: &Map, uavs: &[UavReport]) -> Result<()> {
    if uavs.len() > 256 {
        return Err(Error::TooManyUavs { count: uavs.len() });
    }
    let mut seen = [false; 256];
    for r in uavs {
        let slot = &mut seen[usize::from(r.uav.0)];
        if *slot {
            return Err(Error::DuplicateUav { uav: r.uav });
        }
        *slot = true;
        if !map.is_flyable(r.state.cell) {
            return Err(Error::UavCell {
                uav: r.uav,
                what: "cell",
                cell: r.state.cell,
            });
        }
        if let Some(g) = r.goal.filter(|&g| !map.is_flyable(g)) {
            return Err(Error::UavCell {
                uav: r.uav,
                what: "goal",
                cell: g,
            });
        }
    }
    Ok(())
}

/// The pure entry point: from the burning cells and the UAVs' reports (any
/// order, one per UAV), each UAV's Goal and DropWater, with the clusters
/// and costs that led there. Computes the clusters afresh; [`crate::Base`]
/// caches them.
pub fn allocate(
    map: &Map,
    burning: &[Burning],
    uavs: &[UavReport],
    mode: Mode,
) -> Result<Allocation> {
    validate_fires(map, burning)?;
    validate_uavs(map, uavs)?;
    let clusters = Clusters::of(burning);
    let mut reports = uavs.to_vec();
    reports.sort_unstable_by_key(|r| r.uav);
    let mut trace = Trace::default();
    let mut orders = Vec::new();
    assign(
        &clusters,
        &reports,
        mode,
        map.base(),
        &mut AssignScratch::default(),
        &mut orders,
        Some(&mut trace),
    );
    let cluster_reports = clusters
        .iter()
        .enumerate()
        .map(|(ci, c)| ClusterReport {
            members: c.members.to_vec(),
            centroid: c.centroid,
            priority: c.priority,
            share: trace.shares.get(ci).copied().unwrap_or(0),
            uavs: trace.members.get(ci).cloned().unwrap_or_default(),
        })
        .collect();
    let assignments = reports
        .iter()
        .zip(&orders)
        .zip(trace.picks)
        .map(|((r, o), pick)| {
            let (cluster, follows, candidates) = match pick {
                Some(p) => (Some(p.cluster), p.follows, p.costs),
                None => (None, None, Vec::new()),
            };
            Assignment {
                uav: r.uav,
                cell: r.state.cell,
                available: r.available,
                goal: o.goal,
                drop_water: o.drop_water,
                cluster,
                follows,
                penalty: cluster.is_some()
                    && follows.is_none()
                    && r.penalty_goal(map.base()).is_some(),
                candidates,
            }
        })
        .collect();
    Ok(Allocation {
        mode,
        elbow: clusters.elbow().cloned(),
        clusters: cluster_reports,
        assignments,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{fires, goals, map};

    fn uav(id: u8, x: u8, y: u8) -> UavReport {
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
        assert_eq!(sync.assignments[1].follows, Some(UavId(0)));
        assert_eq!(
            sync.assignments[0].candidates,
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
            non.assignments[1].candidates,
            vec![Candidate {
                fire: Cell::new(2, 1),
                cost40: -10
            }]
        );
        assert_eq!(
            sync.assignments[2].candidates,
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
        let m = map();
        let f = fires(TWO_PAIRS);
        let keep = allocate(
            &m,
            &f,
            &[uav(0, 0, 4).with_goal(Cell::new(2, 1), false)],
            Mode::Sync,
        )
        .unwrap();
        assert_eq!(goals(&keep.orders()), "(2,1)");
        assert!(keep.assignments[0].penalty);
        assert_eq!(keep.assignments[0].candidates[0].cost40, 350);
        // Without a goal it would take (1,1) (-50 < -10).
        let free = allocate(&m, &f, &[uav(0, 0, 4)], Mode::Sync).unwrap();
        assert_eq!(goals(&free.orders()), "(1,1)");
        // After entering (2,1), at (2,1): (1,1): 12*1 - 84 - 14 = -86,
        // (2,1): 0 - 56 - 14 = -70 -> released to (1,1).
        let entered = allocate(
            &m,
            &f,
            &[uav(0, 2, 1).with_goal(Cell::new(2, 1), true)],
            Mode::Sync,
        )
        .unwrap();
        assert_eq!(goals(&entered.orders()), "(1,1)");
        assert!(!entered.assignments[0].penalty);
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

    #[test]
    fn bad_input_is_refused_with_what_and_where() {
        let m = map();
        let e = |f: &str| {
            allocate(&m, &fires(f), &[], Mode::Sync)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(e("3,6,H"), "fire at (3,6) is on an obstacle");
        assert_eq!(e("0,4,H"), "fire at (0,4) is on the base");
        assert_eq!(e("12,4,H"), "fire at (12,4) is off the 10x10 map");
        assert_eq!(e("2,2,H;2,2,L"), "two fires at (2,2)");
        let u = |r: UavReport| allocate(&m, &[], &[r], Mode::Sync).unwrap_err().to_string();
        assert_eq!(
            u(uav(3, 3, 6)),
            "UAV 3: cell (3,6) is not a flyable cell of the map"
        );
        assert_eq!(
            allocate(&m, &[], &[uav(1, 1, 1), uav(1, 2, 2)], Mode::Sync).unwrap_err(),
            Error::DuplicateUav { uav: UavId(1) }
        );
    }

    #[test]
    fn modes_parse_in_any_case_and_refuse_others() {
        assert_eq!("Sync".parse::<Mode>(), Ok(Mode::Sync));
        assert_eq!("non-sync".parse::<Mode>(), Ok(Mode::NonSync));
        assert_eq!(
            "fast".parse::<Mode>().unwrap_err().to_string(),
            "unknown mode 'fast' (use sync or nonsync)"
        );
    }

    #[test]
    fn telemetry_reads_as_a_report() {
        let t = Telemetry {
            wire_version: WIRE_VERSION,
            tick: Tick(3),
            uav: UavId(2),
            state: UavState::default(),
            goal: Some(Cell::new(5, 5)),
            entered_goal: true,
            stop_signal: true,
            landed: false,
        };
        let r = UavReport::from(&t);
        assert!(r.available, "flying with StopSignal on is still available");
        assert_eq!((r.goal, r.entered_goal), (Some(Cell::new(5, 5)), true));
        assert!(!UavReport::from(&Telemetry { landed: true, ..t }).available);
    }
}
