//! Receding-horizon regions (DESIGN 4; the paper's II.C, V.A and VIII).
//!
//! For a goal `g`, `W_0` holds the poses at `g` and `W_j` (`j >= 1`) those
//! whose cell is at Manhattan distance `3(j-1)..3j` from `g` (`W_1` without
//! `g` itself: 1..=2), the paper's Definition 6. Each `W_j` is its own GR(1)
//! game over poses (water is abstracted: no rule of a region reads it):
//!
//! - strict form, the paper's (2): the game ranges over `W_j | W_{j-1}`,
//!   so every move stays there; the guarantee is GF `W_{j-1}`;
//! - reach form: only a move made from `W_j` is confined to `W_j | W_{j-1}`
//!   (from `W_1`, to `W_0 | W_1 | W_2`); other moves are free in Phi;
//! - mixed (the runtime's chains): per region, strict where it wins every
//!   pose of the band, else reach.
//!
//! `W_1`'s guarantee is GF (at g) and its initial poses include `W_0`.
//! Initial inputs are free: the runtime may switch into a region on any tick.
//!
//! Algorithm 2: a pose of `W_j` whose game is lost (for some input) moves to
//! `W_{j+1}`; every game that reads a band that changed is solved again,
//! innermost first, until nothing moves. A band whose poses are all lost
//! keeps them (moving them out would leave the next band without a target):
//! that region stays unrealizable. Moves past the outermost band open a new
//! band, reported as created by Algorithm 2.

use crate::error::Result;
use crate::solver::Set;
use crate::spec::{Guarantee, Inputs, Poses, UavSpec, WaterModel};
use crate::work::Clock;
use bitvec::prelude::*;
use messages::{Action, Cell, Map};
use serde::{Deserialize, Serialize};
use std::time::Duration;

mod pose_game;

pub use pose_game::{PoseAnswer, Scratch, solve_on};

/// Width of a band in Manhattan distance (DESIGN 4).
pub const BAND_WIDTH: u32 = 3;

/// Algorithm 2 opens no band past this one (bands are `u8`, and the
/// runtime's region index too); a region there keeps its lost poses.
pub const MAX_BAND: u8 = 250;

/// Which region game.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Form {
    Strict,
    Reach,
    /// Per region: strict where it wins every pose of the band, else reach
    /// (DESIGN 4: the reach form is for bands the UAV cannot turn in). The
    /// runtime's chains.
    Mixed,
}

impl Form {
    pub fn name(self) -> &'static str {
        match self {
            Form::Strict => "strict",
            Form::Reach => "reach",
            Form::Mixed => "mixed",
        }
    }

    /// The region games tried, in order.
    fn attempts(self) -> &'static [Form] {
        match self {
            Form::Strict => &[Form::Strict],
            Form::Reach => &[Form::Reach],
            Form::Mixed => &[Form::Strict, Form::Reach],
        }
    }
}

/// The band of DESIGN 4 of a cell for goal `goal`: 0 at the goal, else
/// `d / 3 + 1`.
pub fn initial_band(goal: Cell, cell: Cell) -> u8 {
    match goal.manhattan(cell) {
        0 => 0,
        d => (d / BAND_WIDTH + 1).min(u32::from(MAX_BAND)) as u8,
    }
}

/// Bands `lo..=hi`: the part of Phi a region's game ranges over.
pub type Range = (u8, u8);

/// The band range of a strict region: `W_j | W_{j-1}`.
pub fn strict_range(j: u8) -> Range {
    (j - 1, j)
}

/// The band ranges a reach region's game is tried on, narrowest first; the
/// last is all of Phi (bands `0..=max_band`).
///
/// A move made from `W_j` stays in `W_j | W_{j-1}`, so a narrow game is
/// exact on `W_j` (same winning poses, same ranks, same moves as over all
/// of Phi) as soon as it wins every position of `W_{j-1}`: a wider game can
/// only win more there, and `W_j`'s answers depend on nothing else. A
/// margin of one band inside lets a UAV in `W_{j-1}` turn and come back.
/// Region 1 (whose moves out of `W_2` are free) is taken on `W_0..=W_3`
/// first, kept when it wins its initial poses (a wider game cannot lose
/// them), and widened otherwise.
pub fn reach_ranges(j: u8, max_band: u8) -> Vec<Range> {
    let clamp = |lo: u8, hi: u8| (lo, hi.min(max_band).max(j));
    let mut out = if j == 1 {
        vec![clamp(0, 3), clamp(0, 6)]
    } else {
        vec![
            clamp(j.saturating_sub(2), j),
            clamp(j.saturating_sub(5), j.saturating_add(3)),
        ]
    };
    out.push((0, max_band.max(j)));
    out.dedup();
    out
}

/// The poses of each band, in pose order: what a region's sets are built
/// from without a scan of Phi.
#[derive(Debug, Clone, Default)]
pub struct BandMembers(Vec<Vec<u16>>);

impl BandMembers {
    pub fn new(bands: &[u8]) -> BandMembers {
        let top = bands.iter().copied().max().unwrap_or(0);
        let mut m = vec![Vec::new(); usize::from(top) + 1];
        for (p, &b) in bands.iter().enumerate() {
            m[usize::from(b)].push(p as u16);
        }
        BandMembers(m)
    }

    /// The poses of band `b` (none past the last band).
    pub fn of(&self, b: u8) -> &[u16] {
        self.0.get(usize::from(b)).map_or(&[], Vec::as_slice)
    }

    /// Moves `poses` (sorted) from the bands `bands` gives them to band `to`.
    fn move_to(&mut self, poses: &[usize], bands: &[u8], to: u8) {
        let to = usize::from(to);
        if self.0.len() <= to {
            self.0.resize(to + 1, Vec::new());
        }
        let mut from: Vec<u8> = poses.iter().map(|&p| bands[p]).collect();
        from.sort_unstable();
        from.dedup();
        for b in from {
            self.0[usize::from(b)].retain(|p| poses.binary_search(&usize::from(*p)).is_err());
        }
        self.0[to].extend(poses.iter().map(|&p| p as u16));
        self.0[to].sort_unstable();
    }

    fn set(&self, n: usize, bands: impl IntoIterator<Item = u8>) -> Set {
        let mut s = bitvec![u64, Lsb0; 0; n];
        for b in bands {
            for &p in self.of(b) {
                s.set(usize::from(p), true);
            }
        }
        s
    }
}

/// The game of region `j` over bands `range` for the current bands (one
/// per pose of Phi); `form` is `Strict` or `Reach` (`Mixed` reads as
/// `Reach`). A strict region's range is [`strict_range`].
pub fn region_spec(
    map: &Map,
    poses: &Poses,
    goal: Cell,
    form: Form,
    bands: &[u8],
    j: u8,
    range: Range,
) -> UavSpec {
    region_spec_of(
        map,
        poses.len(),
        goal,
        form,
        &BandMembers::new(bands),
        j,
        range,
    )
}

fn region_spec_of(
    map: &Map,
    n: usize,
    goal: Cell,
    form: Form,
    members: &BandMembers,
    j: u8,
    range: Range,
) -> UavSpec {
    let here = members.set(n, [j]);
    let inner = members.set(n, [j - 1]);
    let mut init = here.clone();
    if j == 1 {
        init |= inner.as_bitslice();
    }
    let guarantee = if j == 1 {
        Guarantee::AtGoal
    } else {
        Guarantee::InPoses(inner.clone())
    };
    let mut near = here.clone();
    near |= inner.as_bitslice();
    let (domain, confine) = match form {
        Form::Strict => (near, Vec::new()),
        Form::Reach | Form::Mixed => {
            if j == 1 {
                near |= members.set(n, [2]).as_bitslice();
            }
            (members.set(n, range.0..=range.1), vec![(here, near)])
        }
    };
    UavSpec {
        goal,
        base: map.base(),
        water: WaterModel::Abstracted,
        domain,
        confine,
        init_poses: init,
        init_full_tank: false,
        env_init: false,
        guarantees: vec![guarantee],
    }
}

/// Region `j`'s game over bands `range` (a strict region: over
/// [`strict_range`]) on the current bands, solved on poses: the game
/// [`region_spec`] builds, read from the bands without a set over Phi.
pub fn solve_banded(
    poses: &Poses,
    goal: Cell,
    form: Form,
    (bands, members): (&[u8], &BandMembers),
    j: u8,
    range: Range,
    scratch: &mut Scratch,
) -> PoseAnswer {
    let reach = form != Form::Strict;
    let (lo, hi) = if reach { range } else { strict_range(j) };
    let domain = scratch.union_sorted((lo..=hi).map(|b| members.of(b)));
    // A reach game confines only a move made from W_j: to W_{j-1} | W_j,
    // and from W_1 to W_0..=W_2.
    let top = if j == 1 { 2 } else { j };
    let allowed = |p: usize, q: usize| {
        let b = bands[q];
        (lo..=hi).contains(&b) && (!reach || bands[p] != j || (j - 1..=top).contains(&b))
    };
    let target = |p: usize| {
        if j == 1 {
            poses.cell(p) == goal
        } else {
            bands[p] == j - 1
        }
    };
    solve_on(domain, allowed, target, poses, scratch)
}

/// What happened to one region game.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RegionReport {
    pub j: u8,
    /// The game kept for the region (strict or reach).
    pub form: Form,
    pub realizable: bool,
    /// The band was opened by Algorithm 2, past DESIGN's outermost band.
    pub created: bool,
    /// States of the last game solved (poses of its domain).
    pub states: usize,
    pub winning_states: usize,
    /// Initial poses of the region after Algorithm 2.
    pub initial: usize,
    /// Poses moved out to the next band by Algorithm 2.
    pub moved_out: usize,
    pub solves: usize,
    pub time: Duration,
    /// For an unrealizable region: a lost initial pose and the guarantee.
    pub witness: Option<String>,
}

/// One region's controller: the move per pose of its domain, where it wins.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RegionStrategy {
    pub j: u8,
    pub form: Form,
    pub realizable: bool,
    /// The bands the game ranged over.
    pub range: Range,
    /// `(pose, move)` where the region wins, in pose order.
    pub actions: Vec<(u16, Action)>,
}

impl RegionStrategy {
    /// The move at `pose` (of Phi), if the region wins there.
    pub fn action(&self, pose: usize) -> Option<Action> {
        let i = self
            .actions
            .binary_search_by_key(&pose, |&(p, _)| usize::from(p))
            .ok()?;
        Some(self.actions[i].1)
    }
}

/// A goal's chain of regions after Algorithm 2.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainResult {
    pub goal: Cell,
    pub form: Form,
    /// Final band of each pose of Phi.
    pub bands: Vec<u8>,
    /// Region `j` at index `j - 1`.
    pub regions: Vec<RegionStrategy>,
    pub reports: Vec<RegionReport>,
}

impl ChainResult {
    pub fn realizable(&self) -> bool {
        self.regions.iter().all(|r| r.realizable)
    }
}

/// A region's last solve: strategy, states, winning states, initial poses, witness.
type Settled = (RegionStrategy, usize, usize, usize, Option<String>);

#[derive(Default)]
struct Slot {
    dirty: bool,
    solves: usize,
    moved_out: usize,
    time: Duration,
    /// Bands the last solve read (its domain).
    range: Option<Range>,
    last: Option<Settled>,
}

/// One solved attempt at a region.
struct Attempt {
    form: Form,
    range: Range,
    answer: PoseAnswer,
    lost: Vec<usize>,
}

/// Runs Algorithm 2 for one goal and form (module doc).
pub fn synthesize_chain(
    poses: &Poses,
    goal: Cell,
    form: Form,
    clock: &dyn Clock,
) -> Result<ChainResult> {
    let n = poses.len();
    let mut bands: Vec<u8> = (0..n).map(|p| initial_band(goal, poses.cell(p))).collect();
    let mut members = BandMembers::new(&bands);
    let mut scratch = Scratch::new(poses);
    let design_max = bands.iter().copied().max().unwrap_or(0);
    let mut max_band = design_max;
    let mut slots = new_slots(max_band);
    while let Some(j) = (1..=max_band).find(|&j| slots[j as usize].dirty) {
        let ju = j as usize;
        slots[ju].dirty = false;
        let t0 = clock.now();
        let init = initial_poses(&members, j);
        let (tried, solves) = first_kept_attempt(
            (poses, goal, form),
            (&bands, &members),
            (j, max_band),
            &init,
            &mut scratch,
        );
        slots[ju].solves += solves;
        let Some(Attempt {
            form: kept,
            range,
            answer,
            lost,
        }) = tried
        else {
            continue;
        };
        slots[ju].range = Some(range);
        if !lost.is_empty() && lost.len() < init.len() && j < MAX_BAND {
            // Lost poses of W_0 (region 1's initial poses) move too.
            move_poses(&lost, &mut bands, &mut members, j + 1);
            slots[ju].moved_out += lost.len();
            slots[ju].time += clock.now().saturating_sub(t0);
            if j == max_band {
                max_band += 1;
                slots.push(Slot::default());
            }
            mark_readers_dirty(&mut slots, j, max_band);
            continue;
        }
        let witness = lost_witness(poses, j, &lost);
        let states = answer.states();
        let winning = answer.winning();
        let actions = answer.into_actions();
        let realizable = lost.is_empty();
        let strategy = RegionStrategy {
            j,
            form: kept,
            realizable,
            range,
            actions,
        };
        slots[ju].last = Some((strategy, states, winning, init.len(), witness));
        slots[ju].time += clock.now().saturating_sub(t0);
    }
    let (regions, reports) = settled_regions(&mut slots, goal, max_band, design_max)?;
    Ok(ChainResult {
        goal,
        form,
        bands,
        regions,
        reports,
    })
}

/// One slot per region up to `max_band`, every region dirty; slot 0 unused,
/// and one spare slot above the top.
fn new_slots(max_band: u8) -> Vec<Slot> {
    (0..=max_band as usize + 1)
        .map(|j| Slot {
            dirty: j >= 1 && j <= max_band as usize,
            ..Slot::default()
        })
        .collect()
}

/// The region's initial poses: W_j, and W_0 for region 1.
fn initial_poses(members: &BandMembers, j: u8) -> Vec<usize> {
    let mut init: Vec<usize> = members.of(j).iter().map(|&p| usize::from(p)).collect();
    if j == 1 {
        init.extend(members.of(0).iter().map(|&p| usize::from(p)));
        init.sort_unstable();
    }
    init
}

/// Tries region `j`'s forms and ranges in order: the first attempt kept
/// (if any), and how many games were solved on the way.
fn first_kept_attempt(
    (poses, goal, form): (&Poses, Cell, Form),
    (bands, members): (&[u8], &BandMembers),
    (j, max_band): (u8, u8),
    init: &[usize],
    scratch: &mut Scratch,
) -> (Option<Attempt>, usize) {
    let mut solves = 0;
    for &f in form.attempts() {
        let ranges = match f {
            Form::Strict => vec![strict_range(j)],
            Form::Reach | Form::Mixed => reach_ranges(j, max_band),
        };
        for &range in &ranges {
            solves += 1;
            let whole = range == (0, max_band.max(j));
            let need = needed_poses((f, form), whole, j, init, members);
            let answer = solve_banded(poses, goal, f, (bands, members), j, range, scratch);
            if need.is_some_and(|need| !need.iter().all(|&p| answer.won(p))) {
                // Strict lost: on to the reach form; reach not exact: wider.
                if f == Form::Strict {
                    break;
                }
                continue;
            }
            // Kept, and exact: a strict game ranges over its own bands, the
            // whole range is all of Phi, and a narrow reach game that wins
            // what `need` names equals the game over all of Phi on W_j
            // (`reach_ranges`). A mixed chain's strict attempt got here
            // only by winning every initial pose, so nothing is left to try.
            let lost: Vec<usize> = init.iter().copied().filter(|&p| !answer.won(p)).collect();
            let attempt = Attempt {
                form: f,
                range,
                answer,
                lost,
            };
            return (Some(attempt), solves);
        }
    }
    (None, solves)
}

/// The poses an attempt in form `f` (of a chain in `form`) must win to be
/// kept, or `None` if any result is kept.
fn needed_poses(
    (f, form): (Form, Form),
    whole: bool,
    j: u8,
    init: &[usize],
    members: &BandMembers,
) -> Option<Vec<usize>> {
    // A mixed chain's strict attempt is kept only if it wins all
    // its initial poses, a narrow reach attempt only if it wins
    // all of W_{j-1} (region 1: its initial poses).
    if f == Form::Strict {
        (form == Form::Mixed).then(|| init.to_vec())
    } else if whole {
        None
    } else if j == 1 {
        Some(init.to_vec())
    } else {
        Some(members.of(j - 1).iter().map(|&p| usize::from(p)).collect())
    }
}

/// Moves `lost` into band `to`.
fn move_poses(lost: &[usize], bands: &mut [u8], members: &mut BandMembers, to: u8) {
    members.move_to(lost, bands, to);
    for &p in lost {
        bands[p] = to;
    }
}

/// After poses moved from band `j` to `j + 1`.
fn mark_readers_dirty(slots: &mut [Slot], j: u8, max_band: u8) {
    let ju = j as usize;
    // Bands j and j+1 changed: every game that read one of them is
    // solved again (j+1 and j+2 read them as their own or inner band).
    for (k, slot) in slots.iter_mut().enumerate().skip(1) {
        let reads = slot.range.is_some_and(|(lo, hi)| lo <= j + 1 && j <= hi);
        let next = k == ju + 1 || k == ju + 2;
        if k <= max_band as usize && (k == ju || reads || next) {
            slot.dirty = true;
        }
    }
}

/// The first lost initial pose, with the inputs a general solver
/// names first (all off): every input loses there.
fn lost_witness(poses: &Poses, j: u8, lost: &[usize]) -> Option<String> {
    lost.first().map(|&pose| {
        let (c, h) = poses.get(pose);
        format!(
            "pose {c} {h:?} with inputs {:?} loses {}",
            Inputs::default(),
            if j == 1 {
                Guarantee::AtGoal.name()
            } else {
                Guarantee::InPoses(Set::new()).name()
            }
        )
    })
}

/// Each region's last solve, in region order, with its report.
fn settled_regions(
    slots: &mut [Slot],
    goal: Cell,
    max_band: u8,
    design_max: u8,
) -> Result<(Vec<RegionStrategy>, Vec<RegionReport>)> {
    let mut regions = Vec::new();
    let mut reports = Vec::new();
    for j in 1..=max_band {
        let slot = &mut slots[j as usize];
        let (strategy, states, winning_states, initial, witness) =
            slot.last.take().ok_or_else(|| crate::Error::Synthesis {
                goal,
                reason: format!("region {j} was never settled"),
            })?;
        reports.push(RegionReport {
            j,
            form: strategy.form,
            realizable: strategy.realizable,
            created: j > design_max,
            states,
            winning_states,
            initial,
            moved_out: slot.moved_out,
            solves: slot.solves,
            time: slot.time,
            witness,
        });
        regions.push(strategy);
    }
    Ok((regions, reports))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::ring_map;
    use crate::work::NoClock;

    #[test]
    fn bands_follow_definition_six() {
        let g = Cell::new(4, 4);
        assert_eq!(initial_band(g, g), 0);
        assert_eq!(initial_band(g, Cell::new(5, 4)), 1);
        assert_eq!(initial_band(g, Cell::new(5, 5)), 1);
        assert_eq!(initial_band(g, Cell::new(6, 5)), 2);
        assert_eq!(initial_band(g, Cell::new(9, 4)), 2);
        assert_eq!(initial_band(g, Cell::new(9, 5)), 3);
    }

    #[test]
    fn every_region_on_the_ring_is_settled_by_algorithm_two() {
        let m = ring_map();
        let p = Poses::new(&m);
        for form in [Form::Strict, Form::Reach, Form::Mixed] {
            let c = synthesize_chain(&p, Cell::new(2, 2), form, &NoClock).unwrap();
            assert_eq!(c.regions.len(), c.reports.len());
            // Every initial pose of a realizable region has a move.
            for r in c.regions.iter().filter(|r| r.realizable) {
                for pose in 0..p.len() {
                    let home = c.bands[pose] == r.j || (r.j == 1 && c.bands[pose] == 0);
                    if home {
                        assert!(
                            r.action(pose).is_some(),
                            "{form:?} j={} {:?}",
                            r.j,
                            p.get(pose)
                        );
                    }
                }
            }
        }
    }
}
