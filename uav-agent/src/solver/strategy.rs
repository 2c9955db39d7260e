//! The counter strategy extracted from a solved game.

use super::fixpoint::for_ones;
use super::{Game, NO_RANK, Set, Solution};

/// The counter strategy of the module doc: for each guarantee and winning
/// position, the state to move to.
#[derive(Debug, Clone)]
pub struct Strategy {
    n_positions: usize,
    /// `choice[j * n_positions + p]`, `u32::MAX` outside the winning region.
    choice: Vec<u32>,
    guarantees: Vec<Set>,
}

impl Strategy {
    pub fn extract(game: &Game, sol: &Solution) -> Strategy {
        let n = game.n_positions();
        let goals = game.guarantees();
        let mut choice = vec![u32::MAX; n * goals.len()];
        let mut worst = vec![NO_RANK; game.n_states()];
        for j in 0..goals.len() {
            let rank = &sol.ranks[j];
            for (y, w) in worst.iter_mut().enumerate() {
                // No answer at all means the environment is stuck: the
                // system wins there, the best a successor can be.
                *w = game
                    .answers(y)
                    .iter()
                    .map(|&p| rank[p as usize])
                    .max()
                    .unwrap_or(0);
            }
            for_ones(sol.winning.as_raw_slice(), |p| {
                let best = game
                    .choices(p)
                    .iter()
                    .copied()
                    .filter(|&s| worst[s as usize] != NO_RANK)
                    .min_by_key(|&s| worst[s as usize]);
                if let Some(s) = best {
                    choice[j * n + p] = s;
                }
            });
        }
        Strategy {
            n_positions: n,
            choice,
            guarantees: goals,
        }
    }

    /// The counter after arriving at `p` with counter `j`: the next
    /// guarantee `p` does not satisfy, or `j` if it satisfies all.
    pub fn counter_at(&self, p: usize, j: usize) -> usize {
        let m = self.guarantees.len();
        if !self.guarantees[j][p] {
            return j;
        }
        (1..m)
            .map(|k| (j + k) % m)
            .find(|&jj| !self.guarantees[jj][p])
            .unwrap_or(j)
    }

    /// The state to move to from `p` with counter `j`, and the counter it
    /// moves with; `None` outside the winning region.
    pub fn next(&self, p: usize, j: usize) -> Option<(usize, usize)> {
        let j = self.counter_at(p, j);
        match self.choice[j * self.n_positions + p] {
            u32::MAX => None,
            s => Some((s as usize, j)),
        }
    }
}
