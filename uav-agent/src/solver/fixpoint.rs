//! The nested fixpoint: `Cpre`, ranked attractors, the outer `Z` loop and
//! the witness of an unrealizable game (see the parent module's doc).

use super::{Failure, Game, NO_CHOICE, NO_RANK, Set, Solution, Stats, Witness};
use bitvec::prelude::*;

pub(super) fn test_bit(words: &[u64], i: usize) -> bool {
    (words[i >> 6] >> (i & 63)) & 1 != 0
}

fn set_bit(words: &mut [u64], i: usize) {
    words[i >> 6] |= 1 << (i & 63);
}

/// `a == b` word by word (both have the same length).
fn same(a: &Set, b: &Set) -> bool {
    a.as_raw_slice() == b.as_raw_slice()
}

/// Calls `f` for every set bit of `words`.
pub(super) fn for_ones(words: &[u64], mut f: impl FnMut(usize)) {
    for (wi, &w) in words.iter().enumerate() {
        let mut w = w;
        while w != 0 {
            let b = w.trailing_zeros() as usize;
            f(wi * 64 + b);
            w &= w - 1;
        }
    }
}

/// A set of `n` bits, all on. Bits past `n` in the last word stay off, as
/// everywhere here: the raw-word loops rely on it.
pub fn full(n: usize) -> Set {
    let mut s = bitvec![u64, Lsb0; 0; n];
    s.fill(true);
    s
}

/// `dst = src` (bitvec's own copy goes bit range by bit range).
fn copy(dst: &mut Set, src: &Set) {
    dst.as_raw_mut_slice().copy_from_slice(src.as_raw_slice());
}

/// `dst = a & !b`.
fn assign_and_not(dst: &mut Set, a: &Set, b: &Set) {
    let (a, b) = (a.as_raw_slice(), b.as_raw_slice());
    for (i, d) in dst.as_raw_mut_slice().iter_mut().enumerate() {
        *d = a[i] & !b[i];
    }
}

/// `dst = a & b`.
fn assign_and(dst: &mut Set, a: &Set, b: &Set) {
    let (a, b) = (a.as_raw_slice(), b.as_raw_slice());
    for (i, d) in dst.as_raw_mut_slice().iter_mut().enumerate() {
        *d = a[i] & b[i];
    }
}

/// `dst = a | (b & c)`.
fn assign_or_and(dst: &mut Set, a: &Set, b: &Set, c: &Set) {
    let (a, b, c) = (a.as_raw_slice(), b.as_raw_slice(), c.as_raw_slice());
    for (i, d) in dst.as_raw_mut_slice().iter_mut().enumerate() {
        *d = a[i] | (b[i] & c[i]);
    }
}

/// `dst |= src`.
fn or_into(dst: &mut Set, src: &Set) {
    let s = src.as_raw_slice();
    for (i, d) in dst.as_raw_mut_slice().iter_mut().enumerate() {
        *d |= s[i];
    }
}

/// Evaluates `Cpre` with per-call caches of the choice-set and successor-
/// state answers (an answer is valid when its stamp equals the call's epoch).
struct Engine<'g> {
    g: &'g Game,
    choice_stamp: Vec<u32>,
    env_stamp: Vec<u32>,
    epoch: u32,
    calls: usize,
    /// States already expanded while marking candidates (by mark round).
    seen: Vec<u32>,
    round: u32,
    /// Reused buffers of `grow_x`.
    scratch: Set,
    stack: Vec<u32>,
}

impl<'g> Engine<'g> {
    fn new(g: &'g Game) -> Self {
        Engine {
            g,
            choice_stamp: vec![0; g.choice_off.len().saturating_sub(1)],
            env_stamp: vec![0; g.n_states],
            epoch: 0,
            calls: 0,
            seen: vec![0; g.n_states],
            round: 0,
            scratch: Set::new(),
            stack: Vec::new(),
        }
    }

    /// `out = within & { positions with a choice listing a state that has
    /// an answer in `fresh` }`: the only positions that can join Cpre(Y)
    /// when `fresh` joins Y, found through the predecessor rows.
    ///
    /// With `dead_ends`, the states where the environment has no answer are
    /// expanded too: a move there is in every `Cpre`, so it joins in the
    /// first layer, and no answer ever joins to bring it up.
    fn candidates(&mut self, fresh: &Set, within: &Set, out: &mut Set, dead_ends: bool) {
        let g = self.g;
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.seen.fill(0);
            self.round = 1;
        }
        let round = self.round;
        let ww = within.as_raw_slice();
        let ow = out.as_raw_mut_slice();
        ow.fill(0);
        let seen = &mut self.seen;
        let mut expand = |y: usize| {
            if seen[y] == round {
                return;
            }
            seen[y] = round;
            for &c in &g.pred_choice[g.pred_off[y] as usize..g.pred_off[y + 1] as usize] {
                let c = c as usize;
                for &p in &g.users[g.users_off[c] as usize..g.users_off[c + 1] as usize] {
                    let p = p as usize;
                    if test_bit(ww, p) {
                        set_bit(ow, p);
                    }
                }
            }
        };
        for_ones(fresh.as_raw_slice(), |p2| expand(p2 / g.n_inputs));
        if dead_ends {
            for y in (0..g.n_states).filter(|&y| g.env_off[y] == g.env_off[y + 1]) {
                expand(y);
            }
        }
    }

    /// `out = domain & Cpre(target)`.
    fn cpre(&mut self, target: &Set, domain: &Set, out: &mut Set) {
        self.calls += 1;
        // Stamps hold `epoch << 1 | answer`; start over before they wrap.
        if self.epoch >= (u32::MAX >> 1) - 1 {
            self.choice_stamp.fill(0);
            self.env_stamp.fill(0);
            self.epoch = 0;
        }
        self.epoch += 1;
        let epoch = self.epoch << 1;
        let g = self.g;
        let tw = target.as_raw_slice();
        let ow = out.as_raw_mut_slice();
        ow.fill(0);
        let (cs, es) = (&mut self.choice_stamp, &mut self.env_stamp);
        for_ones(domain.as_raw_slice(), |p| {
            let c = g.pos_choice[p];
            if c == NO_CHOICE {
                return;
            }
            let c = c as usize;
            let ok = if cs[c] & !1 == epoch {
                cs[c] & 1 != 0
            } else {
                let mut any = false;
                for &q in &g.choice_to[g.choice_off[c] as usize..g.choice_off[c + 1] as usize] {
                    let q = q as usize;
                    let good = if es[q] & !1 == epoch {
                        es[q] & 1 != 0
                    } else {
                        let all = g.env_to[g.env_off[q] as usize..g.env_off[q + 1] as usize]
                            .iter()
                            .all(|&p2| test_bit(tw, p2 as usize));
                        es[q] = epoch | u32::from(all);
                        all
                    };
                    if good {
                        any = true;
                        break;
                    }
                }
                cs[c] = epoch | u32::from(any);
                any
            };
            if ok {
                set_bit(ow, p);
            }
        });
    }

    /// `x = nu X. A | (B & Z & Cpre X)` for this layer's `a`, given `last`,
    /// the same fixpoint for the last layer's (smaller) A; `top` is
    /// `A | (B & Cpre Z)`. Afterwards `last` holds `x`.
    ///
    /// The fixpoint is monotone in A, so `last` and `a` are in `x` for sure.
    /// A position `u` outside them is in `x` only if the system can go from
    /// `u` to a position of `a` outside `last` through positions it keeps:
    /// play the system's strategy for this layer against the environment's
    /// attractor strategy of the last layer (which wins from `u`, since `u`
    /// is not in `last`). Every step picks a state whose answers all lie in
    /// `top`, and it ends in `a` outside `last`. So the fixpoint only has to
    /// be iterated over what reaches `a - last` backwards through such
    /// states, a band round the part of A that is new, not the whole domain.
    fn grow_x(
        &mut self,
        a: &Set,
        top: &Set,
        last: &mut Set,
        x: &mut Set,
        [unsure, keep, sure]: [&mut Set; 3],
    ) {
        copy(sure, a);
        or_into(sure, last);
        assign_and_not(unsure, top, sure);
        // Seeds: a - last.
        assign_and_not(keep, a, last);
        let mut r = std::mem::take(&mut self.scratch);
        self.reach_back(keep, unsure, top, &mut r);
        // Greatest fixpoint over r, with `sure` fixed.
        loop {
            copy(x, sure);
            or_into(x, &r);
            self.cpre(x, &r, keep);
            if same(keep, &r) {
                break;
            }
            std::mem::swap(&mut r, keep);
        }
        self.scratch = r;
        copy(last, x);
    }

    /// `out` = the positions of `unsure` that reach `seeds` backwards: a
    /// position joins when one of its choices is a state whose answers all
    /// lie in `allowed`, one of them a seed or a position that joined.
    fn reach_back(&mut self, seeds: &Set, unsure: &Set, allowed: &Set, out: &mut Set) {
        let g = self.g;
        if out.len() != seeds.len() {
            *out = bitvec![u64, Lsb0; 0; seeds.len()];
        } else {
            out.as_raw_mut_slice().fill(0);
        }
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.seen.fill(0);
            self.round = 1;
        }
        let round = self.round;
        let mut stack = std::mem::take(&mut self.stack);
        stack.clear();
        for_ones(seeds.as_raw_slice(), |p| stack.push(p as u32));
        let (uw, aw) = (unsure.as_raw_slice(), allowed.as_raw_slice());
        let ow = out.as_raw_mut_slice();
        while let Some(q) = stack.pop() {
            let y = q as usize / g.n_inputs;
            if self.seen[y] == round {
                continue;
            }
            self.seen[y] = round;
            let answers = &g.env_to[g.env_off[y] as usize..g.env_off[y + 1] as usize];
            if !answers.iter().all(|&p2| test_bit(aw, p2 as usize)) {
                continue;
            }
            for &c in &g.pred_choice[g.pred_off[y] as usize..g.pred_off[y + 1] as usize] {
                let c = c as usize;
                for &p in &g.users[g.users_off[c] as usize..g.users_off[c + 1] as usize] {
                    let p = p as usize;
                    if test_bit(uw, p) && !test_bit(ow, p) {
                        set_bit(ow, p);
                        stack.push(p as u32);
                    }
                }
            }
        }
        self.stack = stack;
    }

    /// The attractor of guarantee `j` inside `z`, with ranks (module doc).
    fn attractor(
        &mut self,
        goal: &Set,
        not_env: &[Set],
        z: &Set,
        rank: &mut [u32],
        stats: &mut Stats,
    ) -> Set {
        let n = z.len();
        rank.fill(NO_RANK);
        let mut cz = bitvec![u64, Lsb0; 0; n];
        self.cpre(z, z, &mut cz);
        let mut y = bitvec![u64, Lsb0; 0; n];
        assign_and(&mut y, goal, &cz);
        for_ones(y.as_raw_slice(), |p| rank[p] = 0);
        let mut next_rank = 1u32;
        let mut dom = bitvec![u64, Lsb0; 0; n];
        let mut fresh = bitvec![u64, Lsb0; 0; n];
        let mut a = bitvec![u64, Lsb0; 0; n];
        let mut ynew = bitvec![u64, Lsb0; 0; n];
        let mut x = bitvec![u64, Lsb0; 0; n];
        let mut keep = bitvec![u64, Lsb0; 0; n];
        let mut top = bitvec![u64, Lsb0; 0; n];
        let mut sure = bitvec![u64, Lsb0; 0; n];
        // The X of each assumption in the last layer: the next one holds it.
        let mut prev_x: Vec<Option<Set>> = vec![None; not_env.len()];
        // What joined Y in the last layer (first: J^s & Cpre Z).
        let mut delta = y.clone();
        let mut first_layer = true;
        loop {
            stats.layers += 1;
            // Sub-step 0: A = Y | Cpre(Y). A position outside Y can join only
            // through a state with an answer that just joined Y.
            assign_and_not(&mut keep, z, &y);
            self.candidates(&delta, &keep, &mut dom, first_layer);
            first_layer = false;
            self.cpre(&y, &dom, &mut fresh);
            assign_or_and(&mut a, &y, &fresh, &fresh);
            for_ones(fresh.as_raw_slice(), |p| rank[p] = next_rank);
            next_rank += 1;
            copy(&mut ynew, &a);
            for (b, prev) in not_env.iter().zip(prev_x.iter_mut()) {
                // X = nu X. A | (B & Cpre X), from X_1 = A | (B & Cpre Z).
                assign_or_and(&mut top, &a, b, &cz);
                match prev {
                    None => {
                        copy(&mut x, &top);
                        loop {
                            assign_and_not(&mut dom, &x, &a);
                            self.cpre(&x, &dom, &mut keep);
                            or_into(&mut keep, &a);
                            if same(&keep, &x) {
                                break;
                            }
                            std::mem::swap(&mut x, &mut keep);
                        }
                        *prev = Some(x.clone());
                    }
                    Some(last) => {
                        self.grow_x(&a, &top, last, &mut x, [&mut dom, &mut keep, &mut sure])
                    }
                }
                assign_and_not(&mut fresh, &x, &ynew);
                for_ones(fresh.as_raw_slice(), |p| rank[p] = next_rank);
                next_rank += 1;
                or_into(&mut ynew, &x);
            }
            if same(&ynew, &y) {
                return y;
            }
            assign_and_not(&mut delta, &ynew, &y);
            std::mem::swap(&mut y, &mut ynew);
        }
    }
}

/// The outer `Z` loop: the winning region for `goals`, and the ranks of the
/// last pass (computed with the final `Z`, since that pass changed nothing).
fn winning_region(
    engine: &mut Engine<'_>,
    goals: &[Set],
    not_env: &[Set],
    ranks: &mut [Vec<u32>],
    stats: &mut Stats,
) -> Set {
    // The winning region can always stay in itself, so it lies inside the
    // safe region: starting there spares a pass over every dead end.
    let mut z = safe_region(engine.g);
    loop {
        stats.passes += 1;
        let mut changed = false;
        for (j, goal) in goals.iter().enumerate() {
            let y = engine.attractor(goal, not_env, &z, &mut ranks[j], stats);
            if !same(&y, &z) {
                z = y;
                changed = true;
            }
        }
        if !changed {
            return z;
        }
    }
}

/// `nu X. Cpre X`: the positions from which the system can stay forever,
/// in time linear in the game (a count of the live states of each choice
/// list, lowered as states are lost).
fn safe_region(g: &Game) -> Set {
    let n = g.n_positions();
    let mut safe = full(n);
    let n_choice = g.choice_off.len() - 1;
    let mut live: Vec<u32> = (0..n_choice)
        .map(|c| g.choice_off[c + 1] - g.choice_off[c])
        .collect();
    let mut lost_state = vec![false; g.n_states];
    let mut stack: Vec<u32> = (0..n as u32)
        .filter(|&p| g.pos_choice[p as usize] == NO_CHOICE)
        .collect();
    for &p in &stack {
        safe.set(p as usize, false);
    }
    while let Some(q) = stack.pop() {
        let y = q as usize / g.n_inputs;
        // Only an answer the environment may give loses its state.
        if lost_state[y] || g.answers(y).binary_search(&q).is_err() {
            continue;
        }
        lost_state[y] = true;
        for &c in &g.pred_choice[g.pred_off[y] as usize..g.pred_off[y + 1] as usize] {
            let c = c as usize;
            live[c] -= 1;
            if live[c] == 0 {
                for &p in &g.users[g.users_off[c] as usize..g.users_off[c + 1] as usize] {
                    if safe[p as usize] {
                        safe.set(p as usize, false);
                        stack.push(p);
                    }
                }
            }
        }
    }
    safe
}

/// The complements of the assumptions: the `B` of each `X` part.
fn not_env(game: &Game, all: &Set) -> Vec<Set> {
    game.env_live
        .iter()
        .map(|s| {
            let mut c = all.clone();
            assign_and_not(&mut c, all, s);
            c
        })
        .collect()
}

/// Solves a game: winning region, ranks per guarantee, and a witness when
/// some initial position is lost.
pub fn solve(game: &Game) -> Solution {
    let n = game.n_positions();
    let goals = game.guarantees();
    let all = full(n);
    let not_env = not_env(game, &all);
    let mut engine = Engine::new(game);
    let mut stats = Stats::default();
    let mut ranks = vec![vec![NO_RANK; n]; goals.len()];
    let z = winning_region(&mut engine, &goals, &not_env, &mut ranks, &mut stats);
    stats.cpre_calls = engine.calls;
    let mut lost_init = bitvec![u64, Lsb0; 0; n];
    assign_and_not(&mut lost_init, &game.init, &z);
    let mut sol = Solution {
        winning: z,
        ranks,
        lost: lost_init.first_one(),
        witness: None,
        stats,
    };
    explain(game, &mut sol);
    sol
}

/// Fills in the witness of an unrealizable game's answer (nothing to do
/// when the game is realizable or the witness is there).
fn explain(game: &Game, sol: &mut Solution) {
    let Some(p) = sol.lost else {
        return;
    };
    if sol.witness.is_some() {
        return;
    }
    let n = game.n_positions();
    let goals = game.guarantees();
    let all = full(n);
    let not_env = not_env(game, &all);
    let mut engine = Engine::new(game);
    // Why: first safety (nu X. Cpre X), then each guarantee on its own.
    let safe = safe_region(game);
    let failure = if !safe[p] {
        Failure::Safety
    } else {
        let mut scratch = Stats::default();
        let mut rank = vec![vec![NO_RANK; n]];
        (0..goals.len())
            .find(|&j| {
                let zj = winning_region(
                    &mut engine,
                    std::slice::from_ref(&goals[j]),
                    &not_env,
                    &mut rank,
                    &mut scratch,
                );
                !zj[p]
            })
            .map_or(Failure::Together, Failure::Guarantee)
    };
    let (input, state) = game.split(p);
    sol.witness = Some(Witness {
        input,
        state,
        failure,
    });
}
