//! A region game solved on poses, in time linear in its domain.
//!
//! In a region game (water abstracted, one guarantee, no environment
//! safety) the environment can only delay the UAV: `StopSignal & !Fire`
//! keeps the pose, every other input lets the UAV make any of its legal
//! moves, and GF !StopSignal says the delay ends. So the game is won
//! exactly where the one-player Buchi game on poses is won: the poses from
//! which some path, inside the domain and its confinement, visits the
//! target infinitely often. And a pose is won for every input or for none.
//!
//! The general solver's strategy is the shortest path to the target. Its
//! ranks on such a game are, for a pose at distance `d >= 1` from the
//! target (moves within the winning region; 0 at a winning target pose):
//! the inputs that move join the attractor in the `Cpre Y` step of layer
//! `d` (`StopSignal & Fire` one layer earlier, in the `X` part of GF
//! !StopSignal), and the two inputs that force a Stop in that `X` part of
//! layer `d`. With three assumptions that is rank `4d - 2`, the worst over
//! the inputs; the other two `X` parts add nothing. The worst rank is
//! strictly increasing in `d`, so "the successor of lowest worst rank, ties
//! to the order of the moves" is "the successor nearest the target, ties
//! to forward, right, left", which is what is computed here.
//!
//! Winning poses, moves and the first lost initial pose are those of the
//! general solver on the same game (a property test builds both on random
//! maps, domains, confinements and targets); the verifier checks every
//! runtime chain made from them.

use crate::spec::Poses;
use messages::Action;

/// Not in the domain, or not reached.
const NONE: u32 = u32::MAX;

/// The answer of one region game.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PoseAnswer {
    /// The domain's poses (of Phi), in pose order.
    domain: Vec<u16>,
    /// Per domain pose: won (for every input).
    won: Vec<bool>,
    /// `(pose, move)` at every won pose, in pose order.
    actions: Vec<(u16, Action)>,
}

impl PoseAnswer {
    /// Poses of the game's domain.
    pub fn states(&self) -> usize {
        self.domain.len()
    }

    /// Poses won for every input.
    pub fn winning(&self) -> usize {
        self.won.iter().filter(|&&w| w).count()
    }

    /// Whether `pose` (of Phi) is in the domain and won.
    pub fn won(&self, pose: usize) -> bool {
        u16::try_from(pose)
            .ok()
            .and_then(|p| self.domain.binary_search(&p).ok())
            .is_some_and(|l| self.won[l])
    }

    /// The moves at the won poses, in pose order.
    pub fn into_actions(self) -> Vec<(u16, Action)> {
        self.actions
    }
}

/// Buffers reused across the games of a chain, so that a game costs its
/// domain and not Phi, and allocates little.
#[derive(Debug, Clone)]
pub struct Scratch {
    /// Pose of Phi -> local index in the current domain, `NONE` outside.
    local: Vec<u32>,
    /// One bit per pose of Phi, all off between calls.
    mark: Vec<u64>,
    off: Vec<u32>,
    to: Vec<u32>,
    act: Vec<Action>,
    target: Vec<bool>,
    pred_off: Vec<u32>,
    fill: Vec<u32>,
    pred: Vec<u32>,
    live: Vec<u32>,
    dist: Vec<u32>,
    queue: Vec<u32>,
}

impl Scratch {
    pub fn new(poses: &Poses) -> Scratch {
        Scratch {
            local: vec![NONE; poses.len()],
            mark: vec![0; poses.len().div_ceil(64)],
            off: Vec::new(),
            to: Vec::new(),
            act: Vec::new(),
            target: Vec::new(),
            pred_off: Vec::new(),
            fill: Vec::new(),
            pred: Vec::new(),
            live: Vec::new(),
            dist: Vec::new(),
            queue: Vec::new(),
        }
    }
}

impl Scratch {
    /// The poses of some lists (of Phi), each once, in pose order: a bit
    /// per pose and a scan of the words, cheaper than a sort.
    pub fn union_sorted<'a>(&mut self, lists: impl IntoIterator<Item = &'a [u16]>) -> Vec<u16> {
        let mut n = 0;
        for list in lists {
            for &p in list {
                self.mark[usize::from(p) >> 6] |= 1 << (p & 63);
            }
            n += list.len();
        }
        let mut out = Vec::with_capacity(n);
        for (wi, w) in self.mark.iter_mut().enumerate() {
            let mut bits = std::mem::take(w);
            while bits != 0 {
                out.push((wi * 64) as u16 + bits.trailing_zeros() as u16);
                bits &= bits - 1;
            }
        }
        out
    }
}

/// Solves the region game over `domain` (poses of Phi, in pose order)
/// whose allowed moves are the moves of Phi for which `allowed(from, to)`
/// holds (`to` in the domain, checked here too) and whose guarantee is GF
/// `target`.
pub fn solve_on(
    domain: Vec<u16>,
    allowed: impl Fn(usize, usize) -> bool,
    target: impl Fn(usize) -> bool,
    poses: &Poses,
    scratch: &mut Scratch,
) -> PoseAnswer {
    let n = domain.len();
    scratch.load_moves(&domain, allowed, target, poses);
    scratch.load_preds(n);
    let mut won = scratch.safe_region(n);
    scratch.keep_reaching(&mut won);
    let actions = scratch.best_moves(&domain, &won);
    PoseAnswer {
        domain,
        won,
        actions,
    }
}

/// Row `l` of a table in compressed rows (`off` has one entry more than rows).
fn row<'a>(off: &[u32], data: &'a [u32], l: usize) -> &'a [u32] {
    &data[off[l] as usize..off[l + 1] as usize]
}

/// The phases of [`solve_on`], each on the buffers the previous ones filled.
/// Poses here are local indices into the domain.
impl Scratch {
    /// The moves, in the order the game lists them, in compressed rows
    /// (`off`, `to`, `act`), and which poses are targets.
    fn load_moves(
        &mut self,
        domain: &[u16],
        allowed: impl Fn(usize, usize) -> bool,
        target: impl Fn(usize) -> bool,
        poses: &Poses,
    ) {
        let Scratch {
            local,
            off,
            to,
            act,
            target: is_target,
            ..
        } = self;
        for (l, &p) in domain.iter().enumerate() {
            local[usize::from(p)] = l as u32;
        }
        off.clear();
        to.clear();
        act.clear();
        off.push(0u32);
        for &p in domain {
            let p = usize::from(p);
            for (a, q) in poses.moves(p) {
                if local[q] != NONE && allowed(p, q) {
                    to.push(local[q]);
                    act.push(a);
                }
            }
            off.push(to.len() as u32);
        }
        is_target.clear();
        is_target.extend(domain.iter().map(|&p| target(usize::from(p))));
        for &p in domain {
            local[usize::from(p)] = NONE;
        }
    }

    /// The reverse of the moves, in compressed rows (`pred_off`, `pred`).
    fn load_preds(&mut self, n: usize) {
        let Scratch {
            off,
            to,
            pred_off,
            fill,
            pred,
            ..
        } = self;
        pred_off.clear();
        pred_off.resize(n + 1, 0);
        for &t in to.iter() {
            pred_off[t as usize + 1] += 1;
        }
        for i in 0..n {
            pred_off[i + 1] += pred_off[i];
        }
        fill.clear();
        fill.extend_from_slice(pred_off);
        pred.clear();
        pred.resize(to.len(), 0);
        for l in 0..n {
            for &t in row(off, to, l) {
                pred[fill[t as usize] as usize] = l as u32;
                fill[t as usize] += 1;
            }
        }
    }

    /// The safe region: the poses that can keep moving forever.
    fn safe_region(&mut self, n: usize) -> Vec<bool> {
        let Scratch {
            off,
            pred_off,
            pred,
            live,
            queue,
            ..
        } = self;
        live.clear();
        live.extend((0..n).map(|l| off[l + 1] - off[l]));
        let mut won: Vec<bool> = live.iter().map(|&c| c > 0).collect();
        queue.clear();
        queue.extend((0..n as u32).filter(|&l| !won[l as usize]));
        while let Some(t) = queue.pop() {
            for &l in row(pred_off, pred, t as usize) {
                let l = l as usize;
                live[l] -= 1;
                if live[l] == 0 && won[l] {
                    won[l] = false;
                    queue.push(l as u32);
                }
            }
        }
        won
    }

    /// nu Z. mu Y. (target & Pre Z) | Pre Y, from `won` = the safe region,
    /// leaving in `dist` the distance to the target from the last pass: a
    /// pass keeps what reaches, inside Z, a target that can move on inside Z.
    fn keep_reaching(&mut self, won: &mut [bool]) {
        let n = won.len();
        let Scratch {
            off,
            to,
            target: is_target,
            pred_off,
            pred,
            dist,
            queue,
            ..
        } = self;
        dist.clear();
        dist.resize(n, NONE);
        loop {
            dist.fill(NONE);
            queue.clear();
            for l in 0..n {
                if won[l] && is_target[l] && row(off, to, l).iter().any(|&t| won[t as usize]) {
                    dist[l] = 0;
                    queue.push(l as u32);
                }
            }
            let mut head = 0;
            while head < queue.len() {
                let t = queue[head] as usize;
                head += 1;
                for &l in row(pred_off, pred, t) {
                    let l = l as usize;
                    if won[l] && dist[l] == NONE {
                        dist[l] = dist[t] + 1;
                        queue.push(l as u32);
                    }
                }
            }
            let mut changed = false;
            for l in 0..n {
                if won[l] && dist[l] == NONE {
                    won[l] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }

    /// At each won pose, the move to the won successor nearest the target,
    /// ties to the order of the moves.
    fn best_moves(&self, domain: &[u16], won: &[bool]) -> Vec<(u16, Action)> {
        let Scratch {
            off, to, act, dist, ..
        } = self;
        let mut actions = Vec::new();
        for l in 0..domain.len() {
            if !won[l] {
                continue;
            }
            let best = (off[l] as usize..off[l + 1] as usize)
                .filter(|&e| won[to[e] as usize])
                .min_by_key(|&e| dist[to[e] as usize]);
            if let Some(e) = best {
                actions.push((domain[l], act[e]));
            }
        }
        actions
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rh::{
        BandMembers, Form, initial_band, reach_ranges, region_spec, solve_banded, strict_range,
    };
    use crate::solver::{Strategy, solve as solve_game};
    use crate::spec::{Guarantee, Inputs, UavSpec, WaterModel, strategy_action};
    use bitvec::prelude::*;
    use messages::{Cell, Map, Water};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Solves the region game `spec` on poses (water abstracted, one guarantee).
    fn solve(spec: &UavSpec, poses: &Poses, scratch: &mut Scratch) -> PoseAnswer {
        debug_assert_eq!(spec.water, WaterModel::Abstracted, "a region game");
        debug_assert_eq!(spec.guarantees.len(), 1, "a region game");
        let domain: Vec<u16> = spec.domain.iter_ones().map(|p| p as u16).collect();
        let target = |p: usize| match &spec.guarantees[0] {
            Guarantee::AtGoal => poses.cell(p) == spec.goal,
            Guarantee::InPoses(set) => set[p],
            Guarantee::WaterLeft => false,
        };
        solve_on(
            domain,
            |p, q| spec.move_allowed(p, q),
            target,
            poses,
            scratch,
        )
    }

    /// The general solver's answer to the same game, as `PoseAnswer`.
    fn reference(spec: &UavSpec, poses: &Poses) -> PoseAnswer {
        let ug = spec.build(poses).expect("the game builds");
        let sol = solve_game(&ug.game);
        let strat = Strategy::extract(&ug.game, &sol);
        let wins = sol.winning_states(&ug.game);
        let domain: Vec<u16> = ug.domain_poses().map(|p| p as u16).collect();
        let won = domain
            .iter()
            .map(|&p| ug.state(usize::from(p), Water(0)).is_some_and(|y| wins[y]))
            .collect();
        let mut actions = Vec::new();
        for p in ug.domain_poses() {
            let a = strategy_action(poses, &ug, &sol, &strat, p, Water(0), 0)
                .expect("one move for every input that moves");
            if let Some(a) = a {
                actions.push((p as u16, a));
            }
        }
        // Every pose is won for all inputs or for none.
        for y in 0..ug.game.n_states() {
            let n_won = (0..Inputs::COUNT)
                .filter(|&x| sol.winning()[ug.game.position(x, y)])
                .count();
            assert!(
                n_won == 0 || n_won == Inputs::COUNT,
                "state {y}: {n_won} inputs"
            );
        }
        PoseAnswer {
            domain,
            won,
            actions,
        }
    }

    fn generated(side: u8, seed: u64) -> Map {
        messages::model::generate::generate(messages::model::generate::Spec {
            side,
            fires: 1,
            seed,
        })
        .expect("a generated map")
        .map
    }

    fn random_set(rng: &mut ChaCha8Rng, n: usize, p: f64) -> crate::solver::Set {
        let mut s = bitvec![u64, Lsb0; 0; n];
        for i in 0..n {
            s.set(i, rng.random_bool(p));
        }
        s
    }

    /// Every region game of `map` for bands drawn from the initial ones
    /// (each pose moved out by up to `shift` bands, as Algorithm 2 moves
    /// them), solved from the bands and from the spec, against the general
    /// solver. Returns the number of games.
    fn agree_on_bands(map: &Map, shift: u8, seed: u64) -> usize {
        let poses = Poses::new(map);
        let mut scratch = Scratch::new(&poses);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut games = 0;
        for goal in map.forest_cells() {
            let bands: Vec<u8> = (0..poses.len())
                .map(|p| initial_band(goal, poses.cell(p)) + rng.random_range(0..=shift))
                .collect();
            let members = BandMembers::new(&bands);
            let top = bands.iter().copied().max().unwrap_or(0);
            for j in 1..=top {
                for (form, range) in std::iter::once((Form::Strict, strict_range(j)))
                    .chain(reach_ranges(j, top).into_iter().map(|r| (Form::Reach, r)))
                {
                    let spec = region_spec(map, &poses, goal, form, &bands, j, range);
                    let want = reference(&spec, &poses);
                    let case = format!("goal {goal} {form:?} j={j} range {range:?}");
                    assert_eq!(solve(&spec, &poses, &mut scratch), want, "{case}");
                    let banded = solve_banded(
                        &poses,
                        goal,
                        form,
                        (&bands, &members),
                        j,
                        range,
                        &mut scratch,
                    );
                    assert_eq!(banded, want, "{case}, from the bands");
                    games += 1;
                }
            }
        }
        games
    }

    #[test]
    fn every_region_game_of_the_default_map_agrees_with_the_general_solver() {
        let games = agree_on_bands(&Map::default_map(), 0, 0);
        assert!(games > 500, "{games} games");
    }

    #[test]
    fn region_games_on_shifted_bands_agree_with_the_general_solver() {
        for seed in 0..3 {
            let games = agree_on_bands(&generated(10, seed), 1, seed);
            assert!(games > 100, "{games} games");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(120))]

        /// Random maps, domains, confinements, targets and initial poses.
        #[test]
        fn the_pose_solver_agrees_with_the_general_solver(
            side in 8u8..=12,
            seed in any::<u64>(),
            shape in any::<u64>(),
        ) {
            let map = generated(side, seed);
            let poses = Poses::new(&map);
            let n = poses.len();
            let mut rng = ChaCha8Rng::seed_from_u64(shape);
            let cells: Vec<Cell> = map.forest_cells().collect();
            let goal = cells[rng.random_range(0..cells.len())];
            let dense = rng.random_range(0.5..1.0);
            let domain = random_set(&mut rng, n, dense);
            let confine = (0..rng.random_range(0..3usize))
                .map(|_| (random_set(&mut rng, n, 0.3), random_set(&mut rng, n, 0.7)))
                .collect();
            let guarantee = if rng.random_bool(0.3) {
                Guarantee::AtGoal
            } else {
                let p = rng.random_range(0.02..0.3);
                Guarantee::InPoses(random_set(&mut rng, n, p))
            };
            let spec = UavSpec {
                goal,
                base: map.base(),
                water: WaterModel::Abstracted,
                init_poses: {
                    let mut s = random_set(&mut rng, n, 0.4);
                    s &= domain.as_bitslice();
                    s
                },
                domain,
                confine,
                init_full_tank: false,
                env_init: false,
                guarantees: vec![guarantee],
            };
            let mut scratch = Scratch::new(&poses);
            prop_assert_eq!(solve(&spec, &poses, &mut scratch), reference(&spec, &poses));
        }
    }
}
