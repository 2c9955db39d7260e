//! The stateful core the simulator and the base-station process both drive.
//!
//! How it works: [`Base`] remembers, per UAV, the goal it gave and whether
//! the UAV has entered that goal since (DESIGN 8); DropWater is not stored,
//! since the base sends it on exactly with a fire goal. Each tick it reads
//! the UAVs' states (from the world's frame, [`Base::on_tick`], or from
//! their telemetry, [`Base::allocate_from`]), takes the clusters of the
//! burning set from a small cache, and allocates with the same code as the
//! pure [`crate::allocate`].
//!
//! The cache: clusters are a pure function of the burning set with its
//! intensities, and that set changes only when a fire grows or goes out, a
//! few hundred ticks apart. The key is the set sorted by cell. The cache
//! keeps the [`CLUSTER_CACHE_CAPACITY`] most recently used sets: a set can
//! come back (a High cell spreads, then the new fire is put out), and
//! checking four short keys costs next to nothing. On a hit, and once the
//! buffers have grown, the whole allocation runs without allocating.

use crate::assign::{self, AssignScratch, Mode, Order, UavReport};
use crate::cluster::{BuildScratch, Clusters, normalize};
use crate::error::{Error, Result};
use messages::wire::uav_to_base::GoalMemory;
use messages::wire::world_to_all::{Burning, WorldTick};
use messages::{Cell, Map, Tick, UavId, UavState};
use serde::{Deserialize, Serialize};

/// Burning sets whose clusters are kept (see the module doc).
pub const CLUSTER_CACHE_CAPACITY: usize = 4;

/// What the base remembers of one UAV between ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct UavMemory {
    /// The goal last given (or reported), `None` before any.
    pub goal: Option<Cell>,
    /// The UAV has entered that goal since it was given (DESIGN 8).
    pub entered_goal: bool,
}

impl UavMemory {
    /// DESIGN 8's "entered since assigned" rule, as the drones keep it.
    fn rule(self) -> GoalMemory {
        GoalMemory::resume(self.goal, self.entered_goal)
    }
}

impl From<GoalMemory> for UavMemory {
    fn from(m: GoalMemory) -> UavMemory {
        UavMemory {
            goal: m.goal(),
            entered_goal: m.entered(),
        }
    }
}

/// How often the cluster cache answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CacheStats {
    pub hits: u64,
    pub misses: u64,
}

/// Everything a restarted base needs to resume: the per-UAV memory. The
/// cache is left out, it is rebuilt from the next burning set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BaseSnapshot {
    /// The map's base cell, checked on restore.
    pub base: Cell,
    pub mode: Mode,
    /// The last tick allocated, `None` before the first.
    pub tick: Option<Tick>,
    /// One per UAV, by id.
    pub uavs: Vec<UavMemory>,
}

#[derive(Debug, Clone, Default)]
struct CacheEntry {
    key: Vec<Burning>,
    clusters: Clusters,
}

/// Most recently used first.
#[derive(Debug, Clone, Default)]
struct ClusterCache {
    entries: Vec<CacheEntry>,
    stats: CacheStats,
}

impl ClusterCache {
    fn get(&mut self, key: &[Burning], scratch: &mut BuildScratch) -> &Clusters {
        if let Some(i) = self.entries.iter().position(|e| e.key == key) {
            self.stats.hits += 1;
            self.entries[..=i].rotate_right(1);
        } else {
            self.stats.misses += 1;
            if self.entries.len() < CLUSTER_CACHE_CAPACITY {
                self.entries.push(CacheEntry::default());
            }
            // The least recently used entry is rebuilt in place, keeping its buffers.
            let last = self.entries.len() - 1;
            let e = &mut self.entries[last];
            e.key.clear();
            e.key.extend_from_slice(key);
            e.clusters.rebuild(key, scratch);
            self.entries.rotate_right(1);
        }
        &self.entries[0].clusters
    }
}

/// The base station's state machine: one [`Order`] per UAV per tick.
#[derive(Debug, Clone)]
pub struct Base {
    base: Cell,
    mode: Mode,
    tick: Option<Tick>,
    uavs: Vec<UavMemory>,
    /// Each UAV's cell in what its memory was last taken from (the last
    /// frame allocated from, or its report), `None` before any and after a
    /// restore: the move a frame shows is the change from this cell.
    cells: Vec<Option<Cell>>,
    cache: ClusterCache,
    // Buffers reused every tick (the hot path allocates nothing).
    key: Vec<Burning>,
    build: BuildScratch,
    scratch: AssignScratch,
    reports: Vec<UavReport>,
    seen: Vec<bool>,
    frame_reports: Vec<UavReport>,
}

impl Base {
    /// A base for `n_uavs` UAVs (ids `0..n_uavs`), none with a goal yet.
    pub fn new(map: &Map, mode: Mode, n_uavs: u16) -> Base {
        Base::with_memory(
            map.base(),
            mode,
            None,
            vec![UavMemory::default(); usize::from(n_uavs)],
        )
    }

    fn with_memory(base: Cell, mode: Mode, tick: Option<Tick>, uavs: Vec<UavMemory>) -> Base {
        let n = uavs.len();
        Base {
            base,
            mode,
            tick,
            uavs,
            cells: vec![None; n],
            cache: ClusterCache::default(),
            key: Vec::new(),
            build: BuildScratch::default(),
            scratch: AssignScratch::default(),
            reports: Vec::with_capacity(n),
            seen: Vec::with_capacity(n),
            frame_reports: Vec::with_capacity(n),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Number of UAVs, ids `0..n_uavs`.
    pub fn n_uavs(&self) -> u16 {
        self.uavs.len() as u16
    }

    /// The last tick allocated.
    pub fn tick(&self) -> Option<Tick> {
        self.tick
    }

    /// What the base remembers of a UAV.
    pub fn memory(&self, uav: UavId) -> Option<UavMemory> {
        self.uavs.get(usize::from(uav.0)).copied()
    }

    pub fn cache_stats(&self) -> CacheStats {
        self.cache.stats
    }

    /// Allocates from the world's frame of state `frame.tick` (DESIGN 8 step 2).
    ///
    /// A UAV's "entered its goal" flag is inferred from the frame with the
    /// drones' own rule (`GoalMemory::moved`): from its cell in the last
    /// frame allocated from to the cell it is in now (a Stop keeps the cell,
    /// every other action changes it). Where that cell is not known (the
    /// first frame, the first after a restore) nothing is inferred: the
    /// memory restored, from the drones' telemetry of that tick, already
    /// holds the move. Available as `UavSense::is_available` says. A UAV
    /// missing from the frame, or with an id `>= n_uavs`, counts as
    /// unavailable / is ignored.
    pub fn on_tick(&mut self, frame: &WorldTick) -> Vec<Order> {
        let mut out = Vec::with_capacity(self.uavs.len());
        self.on_tick_into(frame, &mut out);
        out
    }

    /// [`Base::on_tick`] into a reused buffer (the allocation-free path).
    pub fn on_tick_into(&mut self, frame: &WorldTick, out: &mut Vec<Order>) {
        let mut reports = std::mem::take(&mut self.frame_reports);
        reports.clear();
        let (uavs, cells) = (&self.uavs, &self.cells);
        reports.extend(frame.uavs.iter().filter_map(|s| {
            let i = usize::from(s.uav.0);
            let mut mem = uavs.get(i)?.rule();
            if let Some(from) = cells.get(i).copied().flatten() {
                mem.moved(from, s.state.cell);
            }
            Some(UavReport {
                uav: s.uav,
                state: s.state,
                available: s.is_available(),
                goal: mem.goal(),
                entered_goal: mem.entered(),
            })
        }));
        self.allocate_from_into(frame.tick, &frame.burning, &reports, out);
        self.frame_reports = reports;
    }

    /// Allocates from reports of the UAVs' own telemetry: each report's
    /// goal and entered flag replace what the base remembers (the drone
    /// knows what it flies to), and a frame after them measures the UAV's
    /// move from the report's cell. A UAV with no report counts as unavailable
    /// and keeps its last goal; for a UAV reported twice the first report
    /// counts; ids `>= n_uavs` are ignored. One order per UAV, by id.
    pub fn allocate_from(
        &mut self,
        tick: Tick,
        burning: &[Burning],
        reports: &[UavReport],
    ) -> Vec<Order> {
        let mut out = Vec::with_capacity(self.uavs.len());
        self.allocate_from_into(tick, burning, reports, &mut out);
        out
    }

    /// [`Base::allocate_from`] into a reused buffer (the allocation-free path).
    pub fn allocate_from_into(
        &mut self,
        tick: Tick,
        burning: &[Burning],
        reports: &[UavReport],
        out: &mut Vec<Order>,
    ) {
        let n = self.uavs.len();
        self.seen.clear();
        self.seen.resize(n, false);
        self.reports.clear();
        self.reports
            .extend(self.uavs.iter().enumerate().map(|(i, m)| UavReport {
                uav: UavId(i as u16),
                state: UavState::default(),
                available: false,
                goal: m.goal,
                entered_goal: m.entered_goal,
            }));
        for r in reports {
            let i = usize::from(r.uav.0);
            if i < n && !self.seen[i] {
                self.seen[i] = true;
                self.reports[i] = *r;
                self.uavs[i] = UavMemory {
                    goal: r.goal,
                    entered_goal: r.entered_goal,
                };
                // The memory now holds every move up to this cell.
                self.cells[i] = Some(r.state.cell);
            }
        }
        normalize(burning, &mut self.key);
        let clusters = self.cache.get(&self.key, &mut self.build);
        assign::assign(
            clusters,
            &self.reports,
            self.mode,
            self.base,
            &mut self.scratch,
            out,
            None,
        );
        for (o, r) in out.iter().zip(&self.reports) {
            if r.available {
                let mem = &mut self.uavs[usize::from(o.uav.0)];
                let mut rule = mem.rule();
                rule.assign(o.goal);
                *mem = UavMemory::from(rule);
            }
        }
        self.tick = Some(tick);
    }

    /// The state to save for a restart (see [`BaseSnapshot`]).
    pub fn snapshot(&self) -> BaseSnapshot {
        BaseSnapshot {
            base: self.base,
            mode: self.mode,
            tick: self.tick,
            uavs: self.uavs.clone(),
        }
    }

    /// A base resumed from a snapshot taken on `map`.
    pub fn restore(map: &Map, snapshot: BaseSnapshot) -> Result<Base> {
        if snapshot.base != map.base() {
            return Err(Error::Snapshot(format!(
                "taken with the base at {}, this map has it at {}",
                snapshot.base,
                map.base()
            )));
        }
        if snapshot.uavs.len() > usize::from(UavId::MAX_FLEET) {
            return Err(Error::Snapshot(format!(
                "{} UAVs, at most {} are supported",
                snapshot.uavs.len(),
                UavId::MAX_FLEET
            )));
        }
        if let Some((i, g)) = snapshot
            .uavs
            .iter()
            .enumerate()
            .find_map(|(i, m)| m.goal.filter(|&g| !map.is_flyable(g)).map(|g| (i, g)))
        {
            return Err(Error::Snapshot(format!(
                "UAV {i} has the goal {g}, which is not flyable on this map"
            )));
        }
        Ok(Base::with_memory(
            snapshot.base,
            snapshot.mode,
            snapshot.tick,
            snapshot.uavs,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{fires, frame, goals, map, sense};
    use messages::Heading;

    /// W = {(1,1)H, (2,1)M}, E = {(7,7)M, (8,7)L}; see `assign`'s tests.
    const TWO_PAIRS: &str = "1,1,H;2,1,M;7,7,M;8,7,L";

    fn base_with_goal(goal: Cell) -> Base {
        let m = map();
        let snap = BaseSnapshot {
            base: m.base(),
            mode: Mode::Sync,
            tick: Some(Tick(0)),
            uavs: vec![UavMemory {
                goal: Some(goal),
                entered_goal: false,
            }],
        };
        Base::restore(&m, snap).unwrap()
    }

    #[test]
    fn entering_the_goal_releases_the_switching_penalty() {
        let mut b = base_with_goal(Cell::new(2, 1));
        let f = fires(TWO_PAIRS);
        // Tick 1 at (1,2), goal (2,1) not entered: (1,1): 12*1 + 400*1 - 84
        // - 14 = 314; (2,1): 12*2 - 56 - 14 = -46 -> stays on (2,1).
        let o = b.on_tick(&frame(1, &f, &[sense(0, 1, 2, false, false)]));
        assert_eq!(goals(&o), "(2,1)");
        assert!(!b.memory(UavId(0)).unwrap().entered_goal);
        // Tick 2 at (2,1), flying: it entered. No penalty: (1,1): 12 - 84 -
        // 14 = -86; (2,1): -56 - 14 = -70 -> (1,1), a new goal: flag cleared.
        let o = b.on_tick(&frame(2, &f, &[sense(0, 2, 1, false, false)]));
        assert_eq!(goals(&o), "(1,1)");
        assert_eq!(
            b.memory(UavId(0)),
            Some(UavMemory {
                goal: Some(Cell::new(1, 1)),
                entered_goal: false
            })
        );
        // Tick 3 at (2,2): the penalty now measures from (1,1): (2,1) costs
        // 12*1 + 400*1 - 70 = 342, (1,1) 12*2 - 98 = -74 -> (1,1).
        let o = b.on_tick(&frame(3, &f, &[sense(0, 2, 2, false, false)]));
        assert_eq!(goals(&o), "(1,1)");
        assert_eq!(b.tick(), Some(Tick(3)));
    }

    #[test]
    fn being_landed_on_the_goal_is_no_entering() {
        // At (2,1) but landed, StopSignal off (available): not entered, so
        // the penalty holds: (1,1): 12 + 400 - 98 = 314 vs (2,1): -70.
        let mut b = base_with_goal(Cell::new(2, 1));
        let o = b.on_tick(&frame(1, &fires(TWO_PAIRS), &[sense(0, 2, 1, false, true)]));
        assert_eq!(goals(&o), "(2,1)");
        assert!(!b.memory(UavId(0)).unwrap().entered_goal);
    }

    #[test]
    fn the_same_goal_again_keeps_the_entered_flag() {
        // One fire: the UAV enters it and is given it again.
        let mut b = base_with_goal(Cell::new(5, 5));
        let f = fires("5,5,M");
        b.on_tick(&frame(1, &f, &[sense(0, 5, 4, false, false)]));
        assert!(!b.memory(UavId(0)).unwrap().entered_goal);
        let o = b.on_tick(&frame(2, &f, &[sense(0, 5, 5, false, false)]));
        assert_eq!(goals(&o), "(5,5)");
        assert!(b.memory(UavId(0)).unwrap().entered_goal);
    }

    #[test]
    fn only_a_change_of_cell_into_the_goal_is_an_entering() {
        let f = fires("5,5,M");
        let at = |b: &mut Base, t: u32, x: u8, y: u8| {
            b.on_tick(&frame(t, &f, &[sense(0, x, y, false, false)]));
            b.memory(UavId(0)).unwrap().entered_goal
        };
        // Restored (from telemetry, which holds the move of its tick) and
        // on the goal: nothing is inferred from the first frame.
        let mut b = base_with_goal(Cell::new(5, 5));
        assert!(!at(&mut b, 1, 5, 5));
        // Held in place, not landed (a move the world did not get): still
        // no entering.
        assert!(!at(&mut b, 2, 5, 5));
        // Out and back in: an entering.
        assert!(!at(&mut b, 3, 5, 4));
        assert!(at(&mut b, 4, 5, 5));
    }

    #[test]
    fn a_frame_after_telemetry_measures_the_move_from_the_reported_cell() {
        let f = fires("5,5,M");
        let mut b = Base::new(&map(), Mode::Sync, 1);
        let r = UavReport::new(UavId(0), Cell::new(5, 4)).with_goal(Cell::new(5, 5), false);
        b.allocate_from(Tick(0), &f, &[r]);
        b.on_tick(&frame(1, &f, &[sense(0, 5, 5, false, false)]));
        assert!(b.memory(UavId(0)).unwrap().entered_goal);
    }

    #[test]
    fn an_unavailable_uav_keeps_its_orders_and_before_any_goal_the_base() {
        let mut b = Base::new(&map(), Mode::NonSync, 3);
        let f = fires("5,5,M");
        // UAV 0 landed with StopSignal on; UAV 1 flying; UAV 2 not in the frame.
        let o = b.on_tick(&frame(
            1,
            &f,
            &[sense(0, 0, 4, true, true), sense(1, 2, 2, true, false)],
        ));
        assert_eq!(goals(&o), "(0,4) (5,5) (0,4)");
        assert_eq!(
            o.iter().map(|o| o.drop_water).collect::<Vec<_>>(),
            [false, true, false]
        );
        assert_eq!(o.iter().map(|o| o.uav.0).collect::<Vec<_>>(), [0, 1, 2]);
        // UAV 1 lands later: it keeps (5,5) and DropWater on while a new fire burns.
        let o = b.on_tick(&frame(
            2,
            &fires("5,5,M;8,8,H"),
            &[sense(1, 2, 2, true, true)],
        ));
        assert_eq!(goals(&o), "(0,4) (5,5) (0,4)");
        assert!(o[1].drop_water);
    }

    #[test]
    fn the_cache_answers_while_the_burning_set_stands_still() {
        let mut b = Base::new(&map(), Mode::Sync, 2);
        let f = fires(TWO_PAIRS);
        let mut reversed = f.clone();
        reversed.reverse();
        let uavs = [sense(0, 0, 4, false, false), sense(1, 5, 5, false, false)];
        let first = b.on_tick(&frame(0, &f, &uavs));
        // The same set in another order is the same key.
        let again = b.on_tick(&frame(1, &reversed, &uavs));
        assert_eq!(first, again);
        assert_eq!(b.cache_stats(), CacheStats { hits: 1, misses: 1 });
        // Five other sets push the first out of a cache of four.
        for i in 0..5u8 {
            b.on_tick(&frame(2, &fires(&format!("{},4,L", i + 1)), &uavs));
        }
        b.on_tick(&frame(3, &f, &uavs));
        assert_eq!(b.cache_stats(), CacheStats { hits: 1, misses: 7 });
        // And a set seen within the last four comes back from the cache.
        b.on_tick(&frame(4, &fires("5,4,L"), &uavs));
        assert_eq!(b.cache_stats(), CacheStats { hits: 2, misses: 7 });
    }

    #[test]
    fn telemetry_overrides_what_the_base_remembers() {
        let m = map();
        let mut b = Base::new(&m, Mode::Sync, 2);
        let f = fires(TWO_PAIRS);
        // UAV 0 says it flies to (2,1), not entered; UAV 1 sends nothing.
        let r = UavReport::new(UavId(0), Cell::new(0, 4)).with_goal(Cell::new(2, 1), false);
        let o = b.allocate_from(Tick(7), &f, &[r, UavReport::new(UavId(9), Cell::new(1, 1))]);
        assert_eq!(goals(&o), "(2,1) (0,4)");
        assert_eq!(o.len(), 2, "the report of an unknown id is ignored");
        assert_eq!(b.tick(), Some(Tick(7)));
    }

    #[test]
    fn a_snapshot_round_trips_through_json_and_refuses_another_map() {
        let mut b = Base::new(&map(), Mode::NonSync, 2);
        let f = fires(TWO_PAIRS);
        let uavs = [sense(0, 0, 4, false, false), sense(1, 8, 5, false, false)];
        b.on_tick(&frame(0, &f, &uavs));
        let snap = b.snapshot();
        let json = serde_json::to_string(&snap).unwrap();
        let back: BaseSnapshot = serde_json::from_str(&json).unwrap();
        let mut r = Base::restore(&map(), back).unwrap();
        // The resumed base answers the next tick as the original does.
        let next = [sense(0, 1, 5, false, false), sense(1, 8, 6, false, false)];
        assert_eq!(
            r.on_tick(&frame(1, &f, &next)),
            b.on_tick(&frame(1, &f, &next))
        );
        let other = Map::from_picture("#####\n#...#\nB...#\n#...#\n#####\n").unwrap();
        assert!(
            Base::restore(&other, snap)
                .unwrap_err()
                .to_string()
                .contains("base")
        );
    }

    #[test]
    fn headings_and_water_do_not_change_the_allocation() {
        let mut a = Base::new(&map(), Mode::Sync, 1);
        let mut b = Base::new(&map(), Mode::Sync, 1);
        let f = fires(TWO_PAIRS);
        let mut s = sense(0, 4, 4, false, false);
        let oa = a.on_tick(&frame(0, &f, &[s]));
        s.state.heading = Heading::W;
        s.state.water = messages::Water(0);
        assert_eq!(oa, b.on_tick(&frame(0, &f, &[s])));
    }
}
