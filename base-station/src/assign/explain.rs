//! The pure entry point [`allocate`]: the input checked against the map,
//! the clusters computed afresh, and the answer explained (clusters,
//! shares, each UAV's costs) for `base-station allocate`.

use super::{AssignScratch, Candidate, Mode, Order, Trace, UavReport, assign};
use crate::cluster::{Clusters, Elbow};
use crate::error::{Error, Result};
use crate::kmeans::Centroid;
use messages::model::map::Terrain;
use messages::wire::world_to_all::Burning;
use messages::{Cell, Map, UavId};
use serde::Serialize;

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
    #[serde(flatten)]
    pub reason: Reason,
}

/// Why an [`Assignment`] has its goal: the pick that made it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Reason {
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
fn validate_fires(map: &Map, burning: &[Burning]) -> Result<()> {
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
fn validate_uavs(map: &Map, uavs: &[UavReport]) -> Result<()> {
    if uavs.len() > usize::from(UavId::MAX_FLEET) {
        return Err(Error::TooManyUavs { count: uavs.len() });
    }
    let mut seen = vec![false; usize::from(UavId::MAX_FLEET)];
    for r in uavs {
        let Some(slot) = seen.get_mut(usize::from(r.uav.0)) else {
            return Err(Error::Input(format!(
                "UAV {}: ids are below {}",
                r.uav,
                UavId::MAX_FLEET
            )));
        };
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
            let reason = match pick {
                Some(p) => Reason {
                    cluster: Some(p.cluster),
                    follows: p.follows,
                    penalty: p.follows.is_none() && r.penalty_goal(map.base()).is_some(),
                    candidates: p.costs,
                },
                None => Reason::default(),
            };
            Assignment {
                uav: r.uav,
                cell: r.state.cell,
                available: r.available,
                goal: o.goal,
                drop_water: o.drop_water,
                reason,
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
    use crate::test_util::{fires, map};

    fn uav(id: u16, x: u8, y: u8) -> UavReport {
        UavReport::new(UavId(id), Cell::new(x, y))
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
}
