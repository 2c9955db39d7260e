//! What a fleet process keeps of the last few ticks.

use crate::model::types::Tick;
use std::collections::VecDeque;

/// What a fleet process saw at each of the last few ticks (the drones'
/// cells, from the world's frames): the inputs of the fates of messages
/// sent then.
#[derive(Debug, Clone)]
pub struct History<T> {
    recent: VecDeque<(Tick, T)>,
    keep: usize,
}

impl<T> History<T> {
    /// Keeps the last `keep` ticks (at least 1).
    pub fn new(keep: usize) -> History<T> {
        History {
            recent: VecDeque::with_capacity(keep.max(1)),
            keep: keep.max(1),
        }
    }

    /// Records what was seen at `tick`; a tick already recorded, or older
    /// than the newest, is ignored (frames are idempotent by tick).
    pub fn record(&mut self, tick: Tick, v: T) {
        if self.recent.back().is_some_and(|(t, _)| *t >= tick) {
            return;
        }
        if self.recent.len() == self.keep {
            self.recent.pop_front();
        }
        self.recent.push_back((tick, v));
    }

    /// What was seen at `tick`, if it is still kept.
    pub fn at(&self, tick: Tick) -> Option<&T> {
        self.recent.iter().find(|(t, _)| *t == tick).map(|(_, v)| v)
    }

    /// The oldest tick kept.
    pub fn oldest(&self) -> Option<Tick> {
        self.recent.front().map(|(t, _)| *t)
    }
}
