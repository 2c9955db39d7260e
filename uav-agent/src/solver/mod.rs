//! An explicit-state GR(1) game solver (Piterman, Pnueli, Sa'ar 2006).
//!
//! # How it works
//!
//! A game is played on *positions* `(x, y)`: `x` is the environment's
//! current input (one of `n_inputs`), `y` the system's state (one of
//! `n_states`). Each round the system, seeing `x`, picks a successor state
//! `y'` allowed from `(x, y)` (Mealy: it moves knowing the current inputs),
//! then the environment picks the next input `x'` allowed at `y'`. A play is
//! won by the system when, if every environment liveness set `J^e_i` is
//! visited infinitely often, so is every system liveness set `J^s_j`.
//!
//! The winning region is the nested fixpoint
//!
//! ```text
//! Z = nu Z. AND_j mu Y. OR_i nu X. (J^s_j & Cpre Z) | Cpre Y | (!J^e_i & Cpre X)
//! Cpre S = { (x,y) | exists y' in sys(x,y): forall x' in env(y'): (x',y') in S }
//! ```
//!
//! Sets are `bitvec` bit sets over positions. The moves are precomputed in
//! compressed rows (position -> choice set -> successor states -> successor
//! positions, the inputs of a state sharing identical lists) and so are their predecessors
//! (state -> choice sets listing it -> positions using them). One `Cpre` is
//! a linear scan of a domain with cached per-choice answers, never a
//! search; in each `Y` iteration the domain is the predecessors of what
//! joined `Y` in the last one, and in each `X` iteration what is left of `X`.
//! Each `Y` iteration `r` first adds the positions that can force a step into
//! `Y_{r-1}` (sub-step 0), then the `X` parts for `i = 1, 2, ..` (sub-step
//! `i`); every position records the sub-step where it first appeared as its
//! *rank* for guarantee `j` (0 = already in `J^s_j`).
//!
//! The strategy keeps a counter `j` over the guarantees. At a position in
//! `J^s_j` the counter moves on to the next guarantee the position does not
//! already satisfy (it stays if the position satisfies them all). Then the
//! system picks the successor state whose worst-case rank (the highest rank
//! over the environment's answers) is lowest, ties going to the earlier
//! successor in the order the game lists them. Ranks never rise along a play,
//! and they stay level only inside an `X` part, that is while the
//! environment keeps away from its `J^e_i`: so the play reaches `J^s_j` or
//! the environment breaks an assumption.
//!
//! ```
//! use uav_agent::solver::{Game, solve, Strategy};
//! // A robot on a 3x3 grid (state = y*3 + x) that may step to a 4-neighbour
//! // or stay. Input 1 means "hold": the robot must stay. The environment
//! // promises to release the hold infinitely often; the robot must visit the
//! // corners (0,0) and (2,2) infinitely often.
//! let step = |s: usize, dx: i32, dy: i32| -> Option<usize> {
//!     let (x, y) = ((s % 3) as i32 + dx, (s / 3) as i32 + dy);
//!     ((0..3).contains(&x) && (0..3).contains(&y)).then(|| (y * 3 + x) as usize)
//! };
//! let mut game = Game::new(2, 9, |x, s, out| {
//!     if x == 1 {
//!         out.push(s);
//!     } else {
//!         for (dx, dy) in [(1, 0), (0, 1), (-1, 0), (0, -1)] {
//!             out.extend(step(s, dx, dy));
//!         }
//!     }
//! }, |_, _| true).unwrap();
//! game.set_init(|x, _| x == 0);
//! game.add_env_liveness(|x, _| x == 0);
//! game.add_sys_liveness(|_, s| s == 0);
//! game.add_sys_liveness(|_, s| s == 8);
//! let sol = solve(&game);
//! assert!(sol.realizable());
//! assert_eq!(sol.winning().count_ones(), 18);
//! // From (0,0) heading for (2,2): east first (the earlier of two equally
//! // short steps), and four steps in all.
//! let strat = Strategy::extract(&game, &sol);
//! let (mut s, mut j) = (0, 1);
//! let mut steps = 0;
//! while s != 8 {
//!     let (next, counter) = strat.next(game.position(0, s), j).unwrap();
//!     if steps == 0 {
//!         assert_eq!(next, 1);
//!     }
//!     s = next;
//!     j = counter;
//!     steps += 1;
//! }
//! assert_eq!(steps, 4);
//! // Without the promise to release the hold, the environment stalls forever.
//! let mut stalled = game.clone();
//! stalled.clear_env_liveness();
//! assert!(!solve(&stalled).realizable());
//! ```

use crate::error::{Error, Result};
use bitvec::prelude::*;

mod fixpoint;
mod strategy;
#[cfg(test)]
mod tests;

pub use fixpoint::{full, solve};
pub use strategy::Strategy;

/// A set of positions (or of states), one bit each.
pub type Set = BitVec<u64, Lsb0>;

/// No move: the position has no successor (the system is stuck there).
const NO_CHOICE: u32 = u32::MAX;
/// Rank of a position outside the winning region.
pub const NO_RANK: u32 = u32::MAX;

/// An explicit GR(1) game. See the module doc for the turn order.
#[derive(Debug, Clone)]
pub struct Game {
    n_inputs: usize,
    n_states: usize,
    /// Choice-set id of each position, `NO_CHOICE` when it has no move.
    pos_choice: Vec<u32>,
    /// Compressed rows: choice set -> successor states, in preference order.
    choice_off: Vec<u32>,
    choice_to: Vec<u32>,
    /// Compressed rows: successor state y' -> positions (x', y') the
    /// environment may answer with.
    env_off: Vec<u32>,
    env_to: Vec<u32>,
    /// Predecessors, compressed rows: state y' -> choice sets listing it,
    /// and choice set -> positions using it.
    pred_off: Vec<u32>,
    pred_choice: Vec<u32>,
    users_off: Vec<u32>,
    users: Vec<u32>,
    init: Set,
    env_live: Vec<Set>,
    sys_live: Vec<Set>,
}

impl Game {
    /// Builds a game. `sys(x, y, out)` pushes the states the system may move
    /// to from `(x, y)`, in preference order (ties in the strategy go to the
    /// earlier one); `env(y', x')` says whether the environment may answer
    /// with input `x'` once the system is in `y'` (a dependence of the
    /// environment on earlier inputs is expressed by keeping them in the
    /// state). Initial positions and liveness sets start empty.
    pub fn new(
        n_inputs: usize,
        n_states: usize,
        mut sys: impl FnMut(usize, usize, &mut Vec<usize>),
        mut env: impl FnMut(usize, usize) -> bool,
    ) -> Result<Game> {
        let n = n_inputs
            .checked_mul(n_states)
            .filter(|&n| n < u32::MAX as usize && n_inputs > 0)
            .ok_or_else(|| {
                Error::Game(format!(
                    "{n_inputs} inputs x {n_states} states does not fit a game"
                ))
            })?;
        let mut pos_choice = Vec::with_capacity(n);
        let mut choice_off = vec![0u32];
        let mut choice_to: Vec<u32> = Vec::new();
        let mut out = Vec::new();
        let mut key = Vec::new();
        // The lists met at this state so far: the inputs of a state share a
        // few lists. Lists are shared within a state only: a list of another
        // state is rarely the same, and finding it would cost a hash per
        // position. Ids only name what `Cpre` caches, so nothing else
        // depends on how lists are shared.
        let mut local: Vec<u32> = Vec::new();
        for y in 0..n_states {
            local.clear();
            for x in 0..n_inputs {
                out.clear();
                sys(x, y, &mut out);
                if out.is_empty() {
                    pos_choice.push(NO_CHOICE);
                    continue;
                }
                key.clear();
                for &s in &out {
                    if s >= n_states {
                        return Err(Error::Game(format!(
                            "move from ({x}, {y}) to state {s}, past the last state {}",
                            n_states - 1
                        )));
                    }
                    key.push(s as u32);
                }
                let list = |id: u32| {
                    &choice_to
                        [choice_off[id as usize] as usize..choice_off[id as usize + 1] as usize]
                };
                // Compared by hand: the lists are a few entries long, too
                // short to pay for a call to memcmp.
                let same = |id: u32| {
                    let l = list(id);
                    l.len() == key.len() && l.iter().zip(&key).all(|(a, b)| a == b)
                };
                let id = match local.iter().find(|&&id| same(id)) {
                    Some(&id) => id,
                    None => {
                        let id = (choice_off.len() - 1) as u32;
                        choice_to.extend_from_slice(&key);
                        choice_off.push(choice_to.len() as u32);
                        local.push(id);
                        id
                    }
                };
                pos_choice.push(id);
            }
        }
        let mut env_off = Vec::with_capacity(n_states + 1);
        let mut env_to = Vec::with_capacity(n);
        env_off.push(0);
        for y in 0..n_states {
            for x in 0..n_inputs {
                if env(y, x) {
                    env_to.push((y * n_inputs + x) as u32);
                }
            }
            env_off.push(env_to.len() as u32);
        }
        let n_choice = choice_off.len() - 1;
        let (pred_off, pred_choice) = transpose(
            n_states,
            (0..n_choice).flat_map(|c| {
                choice_to[choice_off[c] as usize..choice_off[c + 1] as usize]
                    .iter()
                    .map(move |&y| (y, c as u32))
            }),
        );
        let (users_off, users) = transpose(
            n_choice,
            pos_choice
                .iter()
                .enumerate()
                .filter(|(_, c)| **c != NO_CHOICE)
                .map(|(p, &c)| (c, p as u32)),
        );
        Ok(Game {
            n_inputs,
            n_states,
            pos_choice,
            choice_off,
            choice_to,
            env_off,
            env_to,
            pred_off,
            pred_choice,
            users_off,
            users,
            init: bitvec![u64, Lsb0; 0; n],
            env_live: Vec::new(),
            sys_live: Vec::new(),
        })
    }

    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_positions(&self) -> usize {
        self.n_inputs * self.n_states
    }

    /// The index of position `(x, y)`.
    pub fn position(&self, x: usize, y: usize) -> usize {
        y * self.n_inputs + x
    }

    /// `(x, y)` of a position index.
    pub fn split(&self, p: usize) -> (usize, usize) {
        (p % self.n_inputs, p / self.n_inputs)
    }

    /// The set of positions where `f(x, y)` holds.
    pub fn positions_where(&self, mut f: impl FnMut(usize, usize) -> bool) -> Set {
        let mut s = bitvec![u64, Lsb0; 0; self.n_positions()];
        let words = s.as_raw_mut_slice();
        let mut p = 0;
        for y in 0..self.n_states {
            for x in 0..self.n_inputs {
                if f(x, y) {
                    words[p >> 6] |= 1 << (p & 63);
                }
                p += 1;
            }
        }
        s
    }

    pub fn set_init(&mut self, f: impl FnMut(usize, usize) -> bool) {
        self.init = self.positions_where(f);
    }

    pub fn add_env_liveness(&mut self, f: impl FnMut(usize, usize) -> bool) {
        let s = self.positions_where(f);
        self.env_live.push(s);
    }

    pub fn add_sys_liveness(&mut self, f: impl FnMut(usize, usize) -> bool) {
        let s = self.positions_where(f);
        self.sys_live.push(s);
    }

    /// Drops every environment assumption (used to show what they buy).
    pub fn clear_env_liveness(&mut self) {
        self.env_live.clear();
    }

    pub fn init(&self) -> &Set {
        &self.init
    }

    pub fn sys_liveness(&self) -> &[Set] {
        &self.sys_live
    }

    pub fn env_liveness(&self) -> &[Set] {
        &self.env_live
    }

    /// The successor states the system may pick at position `p`, in
    /// preference order.
    pub fn choices(&self, p: usize) -> &[u32] {
        match self.pos_choice[p] {
            NO_CHOICE => &[],
            c => {
                let c = c as usize;
                &self.choice_to[self.choice_off[c] as usize..self.choice_off[c + 1] as usize]
            }
        }
    }

    /// The positions the environment may answer with once in state `y`.
    pub fn answers(&self, y: usize) -> &[u32] {
        &self.env_to[self.env_off[y] as usize..self.env_off[y + 1] as usize]
    }

    /// The guarantees, with `TRUE` standing in when the game has none.
    fn guarantees(&self) -> Vec<Set> {
        if self.sys_live.is_empty() {
            vec![full(self.n_positions())]
        } else {
            self.sys_live.clone()
        }
    }
}

/// Compressed rows of the reverse of `pairs` (row, value): row -> values,
/// values in the order given.
fn transpose(rows: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> (Vec<u32>, Vec<u32>) {
    let mut off = vec![0u32; rows + 1];
    for (r, _) in pairs.clone() {
        off[r as usize + 1] += 1;
    }
    for i in 0..rows {
        off[i + 1] += off[i];
    }
    let mut fill = off.clone();
    let mut vals = vec![0u32; off[rows] as usize];
    for (r, v) in pairs {
        vals[fill[r as usize] as usize] = v;
        fill[r as usize] += 1;
    }
    (off, vals)
}

/// Why an initial position is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The environment can force the system into a position with no move.
    Safety,
    /// This guarantee (index into the sys liveness list) cannot be met from
    /// the position even on its own: the lowest such index.
    Guarantee(usize),
    /// Each guarantee can be met on its own, but not all of them together.
    Together,
}

/// An initial position outside the winning region, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Witness {
    pub input: usize,
    pub state: usize,
    pub failure: Failure,
}

/// Work counters of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Passes of the outer `Z` loop.
    pub passes: usize,
    /// `Y` iterations over all passes and guarantees.
    pub layers: usize,
    /// `Cpre` evaluations.
    pub cpre_calls: usize,
}

/// The winning region, the attractor ranks and the realizability answer.
#[derive(Debug, Clone)]
pub struct Solution {
    winning: Set,
    /// `ranks[j][p]`: the sub-step where `p` joined the attractor of
    /// guarantee `j`, `NO_RANK` outside the winning region.
    ranks: Vec<Vec<u32>>,
    /// The first lost initial position, if any.
    lost: Option<usize>,
    /// Why it is lost.
    witness: Option<Witness>,
    stats: Stats,
}

impl Solution {
    pub fn winning(&self) -> &Set {
        &self.winning
    }

    /// Every initial position is winning.
    pub fn realizable(&self) -> bool {
        self.lost.is_none()
    }

    /// Why the game is unrealizable; `None` when it is realizable.
    pub fn witness(&self) -> Option<Witness> {
        self.witness
    }

    pub fn rank(&self, guarantee: usize, p: usize) -> u32 {
        self.ranks[guarantee][p]
    }

    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// States `y` that are winning whatever the current input.
    pub fn winning_states(&self, game: &Game) -> Set {
        let mut s = bitvec![u64, Lsb0; 0; game.n_states()];
        for y in 0..game.n_states() {
            let all = (0..game.n_inputs()).all(|x| self.winning[game.position(x, y)]);
            s.set(y, all);
        }
        s
    }
}
