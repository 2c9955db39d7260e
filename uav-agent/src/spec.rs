//! The UAV specification of DESIGN 4, as a [`Game`] for any map and goal.
//!
//! Environment inputs: `StopSignal`, `Fire`, `DropWater` (8 combinations,
//! [`Inputs::index`]). System state: a pose of Phi (cell, heading) and, when
//! water is tracked, the water level 0..=4. One round: the UAV reads the
//! inputs at its state and moves (Mealy); then the world picks the inputs
//! at the new state. Safety: `StopSignal & !Fire` -> Stop (keep everything);
//! otherwise a legal move to a pose of Phi (and of the game's domain and
//! confinement rules, for receding-horizon regions); water by
//! [`water_after`]. Assumptions: GF !StopSignal, GF !Fire, GF DropWater.
//! Guarantees: as listed in the spec (whole grid: GF at g, GF w > 0).

use crate::error::Result;
use crate::solver::{Game, Set, Solution, Strategy};
use bitvec::prelude::*;
use messages::{Action, Cell, Heading, Map, Water};

/// Marks "no pose" in the dense tables.
pub const NO_POSE: u16 = u16::MAX;

/// One combination of the three environment inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Inputs {
    pub stop: bool,
    pub fire: bool,
    pub drop: bool,
}

impl Inputs {
    pub const COUNT: usize = 8;

    /// `stop | fire << 1 | drop << 2`.
    pub fn index(self) -> usize {
        usize::from(self.stop) | usize::from(self.fire) << 1 | usize::from(self.drop) << 2
    }

    pub fn from_index(i: usize) -> Inputs {
        Inputs {
            stop: i & 1 != 0,
            fire: i & 2 != 0,
            drop: i & 4 != 0,
        }
    }

    /// All 8 combinations, by index.
    pub fn all() -> impl Iterator<Item = Inputs> {
        (0..Self::COUNT).map(Self::from_index)
    }

    /// DESIGN 4: StopSignal and not over fire -> Stop.
    pub fn forced_stop(self) -> bool {
        self.stop && !self.fire
    }

    /// DESIGN 4's env init: no StopSignal, no Fire.
    pub fn env_init(self) -> bool {
        !self.stop && !self.fire
    }
}

/// DESIGN 4's water rule ([`Water::after_move`]) for a move into `next`
/// (never for a Stop) with `drop` the DropWater input: a drop is wanted
/// into the goal only. `(water after, dropped)`.
pub fn water_after(
    base: Cell,
    goal: Option<Cell>,
    next: Cell,
    drop: bool,
    w: Water,
) -> (Water, bool) {
    w.after_move(next == base, Some(next) == goal && drop)
}

/// Phi of a map with a dense index, and its move graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Poses {
    width: u8,
    list: Vec<(Cell, Heading)>,
    /// `cell index * 4 + heading` -> pose, or `NO_POSE`.
    index: Vec<u16>,
    /// Successor pose per action (forward, right, left), `NO_POSE` when the
    /// move is illegal or leaves Phi.
    succ: Vec<[u16; 3]>,
}

impl Poses {
    pub fn new(map: &Map) -> Poses {
        let phi = map.viable();
        // Viable::iter is by cell index, then heading: the pose order.
        let list: Vec<(Cell, Heading)> = phi.iter().collect();
        let mut index = vec![NO_POSE; map.cell_count() * 4];
        for (i, &(c, h)) in list.iter().enumerate() {
            index[map.index(c) * 4 + h.index()] = i as u16;
        }
        let succ = list
            .iter()
            .map(|&(c, h)| {
                let mut s = [NO_POSE; 3];
                for (k, a) in Action::MOVES.into_iter().enumerate() {
                    if let Some((c2, h2)) = map.step(c, h, a) {
                        s[k] = index[map.index(c2) * 4 + h2.index()];
                    }
                }
                s
            })
            .collect();
        Poses {
            width: map.width(),
            list,
            index,
            succ,
        }
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn get(&self, i: usize) -> (Cell, Heading) {
        self.list[i]
    }

    pub fn cell(&self, i: usize) -> Cell {
        self.list[i].0
    }

    /// The pose index of `(cell, heading)`, `None` outside Phi or the map.
    pub fn find(&self, cell: Cell, heading: Heading) -> Option<usize> {
        if cell.x >= self.width {
            return None;
        }
        let ci = cell.y as usize * self.width as usize + cell.x as usize;
        match self.index.get(ci * 4 + heading.index()) {
            Some(&i) if i != NO_POSE => Some(i as usize),
            _ => None,
        }
    }

    /// Where `action` (a move, not Stop) takes pose `i`, inside Phi.
    pub fn succ(&self, i: usize, action: Action) -> Option<usize> {
        let k = Action::MOVES.iter().position(|&a| a == action)?;
        match self.succ[i][k] {
            NO_POSE => None,
            s => Some(s as usize),
        }
    }

    /// The moves from pose `i` that stay in Phi, in tie-break order.
    pub fn moves(&self, i: usize) -> impl Iterator<Item = (Action, usize)> + '_ {
        Action::MOVES
            .into_iter()
            .zip(self.succ[i])
            .filter(|&(_, s)| s != NO_POSE)
            .map(|(a, s)| (a, s as usize))
    }

    /// The set of poses where `f` holds.
    pub fn set_where(&self, mut f: impl FnMut(usize) -> bool) -> Set {
        let mut s = bitvec![u64, Lsb0; 0; self.len()];
        for i in 0..self.len() {
            if f(i) {
                s.set(i, true);
            }
        }
        s
    }
}

/// Whether the game carries the water level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaterModel {
    /// States are (pose, w), w in 0..=4, with the water rule.
    Tracked,
    /// States are poses. Sound only when no rule of the game reads `w`
    /// (receding-horizon regions): the water update is then a passive
    /// counter the runtime applies, and the game is the same for every `w`.
    Abstracted,
}

/// A system liveness guarantee.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Guarantee {
    /// GF (cell = goal).
    AtGoal,
    /// GF (w > 0). Needs [`WaterModel::Tracked`].
    WaterLeft,
    /// GF (pose in the set): a receding-horizon region's next region.
    InPoses(Set),
}

impl Guarantee {
    pub fn name(&self) -> &'static str {
        match self {
            Guarantee::AtGoal => "GF(at goal)",
            Guarantee::WaterLeft => "GF(w > 0)",
            Guarantee::InPoses(_) => "GF(in next region)",
        }
    }
}

/// The names of the environment assumptions, in game order.
pub const ASSUMPTIONS: [&str; 3] = ["GF(!StopSignal)", "GF(!Fire)", "GF(DropWater)"];

/// A UAV game before it is built: what DESIGN 4 fixes for one goal, plus
/// the restrictions of a receding-horizon region.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UavSpec {
    pub goal: Cell,
    pub base: Cell,
    pub water: WaterModel,
    /// The poses the game ranges over; a move out of it is not allowed.
    pub domain: Set,
    /// `(from, to)`: a move made from a pose of `from` must land in `to`.
    pub confine: Vec<(Set, Set)>,
    /// Initial poses (with any heading listed, inside the domain).
    pub init_poses: Set,
    /// Initial water is 4 (else any level).
    pub init_full_tank: bool,
    /// Initial inputs satisfy DESIGN 4's env init (else any).
    pub env_init: bool,
    pub guarantees: Vec<Guarantee>,
}

impl UavSpec {
    /// DESIGN 4's game for goal `goal` on the whole grid.
    pub fn whole_grid(map: &Map, poses: &Poses, goal: Cell) -> UavSpec {
        let all = poses.set_where(|_| true);
        UavSpec {
            goal,
            base: map.base(),
            water: WaterModel::Tracked,
            domain: all.clone(),
            confine: Vec::new(),
            init_poses: all,
            init_full_tank: true,
            env_init: true,
            guarantees: vec![Guarantee::AtGoal, Guarantee::WaterLeft],
        }
    }

    /// A move from pose `from` to pose `to` (both in Phi) is allowed.
    pub fn move_allowed(&self, from: usize, to: usize) -> bool {
        self.domain[to] && self.confine.iter().all(|(f, t)| !f[from] || t[to])
    }

    pub fn water_levels(&self) -> usize {
        match self.water {
            WaterModel::Tracked => usize::from(Water::FULL.0) + 1,
            WaterModel::Abstracted => 1,
        }
    }

    /// Builds the game. Its cost is that of the domain, not of Phi.
    pub fn build(&self, poses: &Poses) -> Result<UavGame> {
        let local_poses: Vec<u16> = self.domain.iter_ones().map(|i| i as u16).collect();
        // The domain is listed in pose order: a pose's local index is found
        // by binary search, so nothing here is sized by Phi.
        let local = |p: usize| local_poses.binary_search(&(p as u16)).ok();
        let nw = self.water_levels();
        let tracked = self.water == WaterModel::Tracked;
        let n_states = local_poses.len() * nw;
        // Inputs come innermost: the moves of a state are worked out once
        // per DropWater value, not once per input.
        let mut memo: (usize, bool, Vec<usize>) = (usize::MAX, false, Vec::new());
        let mut game = Game::new(
            Inputs::COUNT,
            n_states,
            |x, y, out| {
                let inputs = Inputs::from_index(x);
                if inputs.forced_stop() {
                    out.push(y);
                    return;
                }
                let drop = tracked && inputs.drop;
                if memo.0 == y && memo.1 == drop {
                    out.extend_from_slice(&memo.2);
                    return;
                }
                let start = out.len();
                let pose = local_poses[y / nw] as usize;
                let w = Water((y % nw) as u8);
                for (_, to) in poses.moves(pose) {
                    if !self.move_allowed(pose, to) {
                        continue;
                    }
                    let w2 = if tracked {
                        water_after(self.base, Some(self.goal), poses.cell(to), inputs.drop, w)
                            .0
                            .0 as usize
                    } else {
                        0
                    };
                    if let Some(l) = local(to) {
                        out.push(l * nw + w2);
                    }
                }
                memo.0 = y;
                memo.1 = drop;
                memo.2.clear();
                memo.2.extend_from_slice(&out[start..]);
            },
            |_, _| true,
        )?;
        let full = usize::from(Water::FULL.0);
        game.set_init(|x, y| {
            let pose = local_poses[y / nw] as usize;
            self.init_poses[pose]
                && (!self.init_full_tank || !tracked || y % nw == full)
                && (!self.env_init || Inputs::from_index(x).env_init())
        });
        game.add_env_liveness(|x, _| !Inputs::from_index(x).stop);
        game.add_env_liveness(|x, _| !Inputs::from_index(x).fire);
        game.add_env_liveness(|x, _| Inputs::from_index(x).drop);
        for g in &self.guarantees {
            match g {
                Guarantee::AtGoal => game
                    .add_sys_liveness(|_, y| poses.cell(local_poses[y / nw] as usize) == self.goal),
                Guarantee::WaterLeft => game.add_sys_liveness(|_, y| tracked && y % nw > 0),
                Guarantee::InPoses(set) => {
                    game.add_sys_liveness(|_, y| set[local_poses[y / nw] as usize])
                }
            }
        }
        Ok(UavGame {
            game,
            poses: local_poses,
            n_water: nw,
        })
    }
}

/// A built UAV game and its state numbering.
#[derive(Debug, Clone)]
pub struct UavGame {
    pub game: Game,
    /// Local pose -> pose of Phi, in pose order.
    poses: Vec<u16>,
    n_water: usize,
}

impl UavGame {
    /// The game state of pose `pose` (of Phi) with water `w` (ignored when
    /// water is abstracted).
    pub fn state(&self, pose: usize, w: Water) -> Option<usize> {
        if pose > usize::from(u16::MAX) || usize::from(w.0) > usize::from(Water::FULL.0) {
            return None;
        }
        let l = self.poses.binary_search(&(pose as u16)).ok()?;
        let w = if self.n_water == 1 {
            0
        } else {
            usize::from(w.0)
        };
        Some(l * self.n_water + w)
    }

    /// Pose of Phi and water of a game state (water 0 when abstracted).
    pub fn decode(&self, y: usize) -> (usize, Water) {
        (
            self.poses[y / self.n_water] as usize,
            Water((y % self.n_water) as u8),
        )
    }

    pub fn position(&self, inputs: Inputs, pose: usize, w: Water) -> Option<usize> {
        self.state(pose, w)
            .map(|y| self.game.position(inputs.index(), y))
    }

    pub fn water_levels(&self) -> usize {
        self.n_water
    }

    /// The poses of Phi in the game's domain, in local order.
    pub fn domain_poses(&self) -> impl Iterator<Item = usize> + '_ {
        self.poses.iter().map(|&p| p as usize)
    }
}

/// The move the strategy makes at `(pose, w)` with counter `counter`: the
/// same for every input that does not force a Stop (checked), `None` when
/// the state is not winning for every input.
pub fn strategy_action(
    poses: &Poses,
    ug: &UavGame,
    sol: &Solution,
    strat: &Strategy,
    pose: usize,
    w: Water,
    counter: usize,
) -> std::result::Result<Option<Action>, String> {
    let mut found: Option<Action> = None;
    let Some(y) = ug.state(pose, w) else {
        return Ok(None);
    };
    for inputs in Inputs::all() {
        let p = ug.game.position(inputs.index(), y);
        if !sol.winning()[p] {
            return Ok(None);
        }
        if inputs.forced_stop() {
            continue;
        }
        let Some((y2, _)) = strat.next(p, counter) else {
            return Ok(None);
        };
        let (pose2, _) = ug.decode(y2);
        let a = poses
            .moves(pose)
            .find(|&(_, s)| s == pose2)
            .map(|(a, _)| a)
            .ok_or_else(|| format!("strategy move from pose {pose} to {pose2} is not a move"))?;
        match found {
            None => found = Some(a),
            Some(b) if b == a => {}
            Some(b) => {
                let (c, h) = poses.get(pose);
                return Err(format!(
                    "at {c} {h:?} w={} the strategy moves {b:?} or {a:?} depending on the inputs",
                    w.0
                ));
            }
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::solve;
    use crate::test_util::{TinyGame, ring_map, tiny_map, tiny_whole_grid};

    #[test]
    fn inputs_round_trip_through_their_index() {
        for i in 0..Inputs::COUNT {
            assert_eq!(Inputs::from_index(i).index(), i);
        }
        assert!(Inputs::from_index(1).forced_stop());
        assert!(!Inputs::from_index(3).forced_stop());
    }

    #[test]
    fn water_rule_drops_on_the_goal_and_refills_at_the_base() {
        let base = Cell::new(0, 4);
        let g = Cell::new(5, 5);
        // (target, cell entered, DropWater, water before) -> (water after, a drop)
        for (target, cell, drop, w, want) in [
            (Some(g), g, true, 2, (Water(1), true)),
            (Some(g), g, true, 0, (Water(0), false)),
            (Some(g), g, false, 2, (Water(2), false)),
            (Some(base), base, true, 1, (Water(4), false)),
            (None, Cell::new(1, 1), true, 3, (Water(3), false)),
        ] {
            assert_eq!(water_after(base, target, cell, drop, Water(w)), want);
        }
    }

    #[test]
    fn the_three_by_three_map_has_two_four_cycles() {
        // Phi: the clockwise and the counter-clockwise loops through the four
        // edge midpoints (8 poses), and each corner with the two headings that
        // lead into a loop (8 more). Every pose has exactly one move in Phi.
        let m = tiny_map();
        let p = Poses::new(&m);
        assert_eq!(p.len(), 16);
        for i in 0..p.len() {
            assert_eq!(p.moves(i).count(), 1, "{:?}", p.get(i));
        }
    }

    #[test]
    fn a_goal_outside_phi_is_unrealizable_with_its_witness() {
        // The centre of the 3x3 map is flyable but no pose there is viable.
        let TinyGame {
            poses: p,
            game: g,
            sol,
            ..
        } = tiny_whole_grid(Cell::new(1, 1));
        let w = sol.witness().expect("unrealizable");
        assert_eq!(w.failure, crate::solver::Failure::Guarantee(0));
        let (pose, water) = g.decode(w.state);
        assert_eq!(p.get(pose), (Cell::new(0, 0), Heading::N));
        assert_eq!(water, Water::FULL);
        assert_eq!(Inputs::from_index(w.input), Inputs::default());
    }

    #[test]
    fn whole_grid_game_on_the_ring_is_won_everywhere() {
        let m = ring_map();
        let p = Poses::new(&m);
        let spec = UavSpec::whole_grid(&m, &p, Cell::new(2, 2));
        let g = spec.build(&p).unwrap();
        let sol = solve(&g.game);
        assert!(sol.realizable());
        assert_eq!(
            sol.winning_states(&g.game).count_ones(),
            p.len() * 5,
            "every pose and water level"
        );
    }
}
