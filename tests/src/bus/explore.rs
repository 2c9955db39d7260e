//! Every interleaving of a short mission on the bus, in the manner of
//! stateright's checker: depth first over the network's choices (which
//! queued delivery goes next, and whether a sample arrives once, twice or
//! never), each path run to the mission's end and judged.
//!
//! Paths are not stored but replayed: a run is a pure function of its
//! choices, so a path is the list of choices made, and the next path is the
//! last choice that still has an untried option, moved on by one. The bound
//! has two parts: only the first `depth` choices of a run branch (the ones
//! after take the perfect network's: the queue's head, delivered once),
//! and at most `faults` of them may differ from the perfect network's.

use super::{BusError, BusReport, Chooser, Delivery, Item};
use launch::sim::Mission;
use std::collections::VecDeque;
use std::sync::Arc;
use uav_agent::controllers::Controllers;

/// How far the exploration goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bound {
    /// Choices of a run that branch; later ones take the default.
    pub depth: usize,
    /// Choices of a path that may differ from the perfect network's.
    pub faults: usize,
    /// Events a run may take before it counts as endless.
    pub max_events: u64,
}

/// The copies a sample can arrive in, in the order the explorer tries
/// them: the perfect network's (once) first.
const COPIES: [u8; 3] = [1, 0, 2];

/// Makes the choices of one path: those of `prefix`, then the defaults,
/// noting each branching choice as (option taken, options there were).
#[derive(Debug, Default)]
struct Script {
    prefix: Vec<usize>,
    trail: Vec<(usize, usize)>,
    depth: usize,
}

impl Script {
    fn choose(&mut self, options: usize) -> usize {
        if options < 2 || self.trail.len() >= self.depth {
            return 0;
        }
        let k = self.prefix.get(self.trail.len()).copied().unwrap_or(0);
        self.trail.push((k, options));
        k
    }

    /// The next path after this one, `None` when every path is done: the
    /// last choice that can take its next option within `faults`, moved on.
    fn next_path(&self, faults: usize) -> Option<Vec<usize>> {
        let mut used: Vec<usize> = Vec::with_capacity(self.trail.len());
        let mut n = 0;
        for &(k, _) in &self.trail {
            n += usize::from(k != 0);
            used.push(n);
        }
        (0..self.trail.len()).rev().find_map(|i| {
            let (k, options) = self.trail[i];
            let before = if i == 0 { 0 } else { used[i - 1] };
            (k + 1 < options && (k != 0 || before < faults)).then(|| {
                let mut p: Vec<usize> = self.trail[..i].iter().map(|&(k, _)| k).collect();
                p.push(k + 1);
                p
            })
        })
    }
}

impl Chooser for Script {
    fn next(&mut self, queue: &VecDeque<Delivery>, started: &[bool]) -> usize {
        // A core's Start comes before its other deliveries: those are no
        // choice of the network's, so they are not offered.
        let eligible: Vec<usize> = (0..queue.len())
            .filter(|&k| {
                let (j, ev) = &queue[k];
                started[*j] || *ev == Item::Start
            })
            .collect();
        eligible[self.choose(eligible.len())]
    }

    fn copies(&mut self) -> u8 {
        COPIES[self.choose(COPIES.len())]
    }
}

/// What an exploration found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Explored {
    /// Paths run, each to its mission's end.
    pub paths: u64,
    /// Of those, paths on which the network dropped or duplicated a sample.
    pub lossy: u64,
    /// The longest branching prefix reached.
    pub deepest: usize,
}

/// A path that broke a property: its choices (so that it replays) and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Counterexample {
    pub choices: Vec<usize>,
    pub reason: String,
}

/// Runs mission `m` on every path within `bound`, judging each run with
/// `check` (an error is the property it broke); stops at the first
/// counterexample.
pub fn explore(
    m: &Mission,
    controllers: &Arc<Controllers>,
    bound: Bound,
    mut check: impl FnMut(&Result<BusReport, BusError>) -> Result<(), String>,
) -> Result<Explored, Counterexample> {
    let mut found = Explored {
        paths: 0,
        lossy: 0,
        deepest: 0,
    };
    let mut prefix = Some(Vec::new());
    while let Some(p) = prefix {
        let mut script = Script {
            prefix: p,
            trail: Vec::new(),
            depth: bound.depth,
        };
        let got = super::run_with(m, controllers, &mut script, bound.max_events);
        found.paths += 1;
        found.deepest = found.deepest.max(script.trail.len());
        if matches!(&got, Ok(r) if r.dropped > 0 || r.duplicated > 0) {
            found.lossy += 1;
        }
        check(&got).map_err(|reason| Counterexample {
            choices: script.trail.iter().map(|&(k, _)| k).collect(),
            reason,
        })?;
        prefix = script.next_path(bound.faults);
    }
    Ok(found)
}

#[cfg(test)]
mod tests;
