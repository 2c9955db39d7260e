//! States kept for a recorder until they are sent: a recorded world or
//! base sends its every state, but in batches, so that a lockstep fleet's
//! recorder wakes up ten times a second, not with every tick.

use super::waits::{RECORD_BATCH, RECORD_EVERY};
use std::time::Duration;

/// The states not sent yet, and when the last batch went.
#[derive(Debug, Clone)]
pub struct Batch<T> {
    states: Vec<T>,
    sent_at: Option<Duration>,
}

impl<T> Default for Batch<T> {
    fn default() -> Batch<T> {
        Batch {
            states: Vec::new(),
            sent_at: None,
        }
    }
}

impl<T> Batch<T> {
    /// Keeps `state` (of time `now`); the batch, if it is to go now: a
    /// state [`RECORD_EVERY`] after the last batch went (so a paced fleet's
    /// every state goes at once), the [`RECORD_BATCH`]th, or the `last`.
    pub fn push(&mut self, now: Duration, state: T, last: bool) -> Option<Vec<T>> {
        self.states.push(state);
        let due = self.sent_at.is_none_or(|at| now >= at + RECORD_EVERY);
        if last || due || self.states.len() >= RECORD_BATCH {
            self.sent_at = Some(now);
            return self.take();
        }
        None
    }

    /// What is left to send (a core that finishes).
    pub fn take(&mut self) -> Option<Vec<T>> {
        (!self.states.is_empty()).then(|| std::mem::take(&mut self.states))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_goes_when_due_full_or_last() {
        let ms = Duration::from_millis;
        let mut b = Batch::default();
        assert_eq!(b.push(ms(0), 0, false), Some(vec![0]), "the first at once");
        assert_eq!(b.push(ms(1), 1, false), None);
        assert_eq!(b.push(ms(2), 2, false), None);
        let due = ms(0) + RECORD_EVERY;
        assert_eq!(b.push(due, 3, false), Some(vec![1, 2, 3]));
        let mut sent = Vec::new();
        for i in 0..RECORD_BATCH {
            sent.extend(b.push(due + ms(1), i, false).unwrap_or_default());
        }
        assert_eq!(sent.len(), RECORD_BATCH, "full");
        assert_eq!(b.push(due + ms(2), 7, true), Some(vec![7]), "the last");
        assert_eq!(b.push(due + ms(3), 8, false), None);
        assert_eq!(b.take(), Some(vec![8]));
        assert_eq!(b.take(), None);
    }
}
