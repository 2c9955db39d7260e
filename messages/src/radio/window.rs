//! What a fleet process keeps of the last few ticks.

use crate::model::types::Tick;
use std::collections::{BTreeSet, VecDeque};

/// At most this many ticks are reserved up front; the rest grow as ticks
/// come. Checked settings bound the delay, but settings built without
/// [`crate::radio::Radio::validate`] must not reserve memory for a delay
/// never reached.
const RESERVE: usize = 64;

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
            recent: VecDeque::with_capacity(keep.clamp(1, RESERVE)),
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

/// What became of a message offered to a [`Window`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admit {
    /// New and within the window: act on it.
    New,
    /// A copy of one already taken (senders re-send): ignore it.
    Again,
    /// Sent more than one tick after the newest frame here: a peer answers
    /// the frames it sees, so this is forged or of another run.
    Ahead,
    /// Sent before the window: it can no longer be due.
    Stale,
}

/// A fleet process's view of the radio's last `max_delay + 1` ticks: which
/// messages came in (by sending tick and a key, so re-sends count once),
/// and its own last messages, kept for re-sending, since a peer may still
/// wait for any of them.
#[derive(Debug, Clone)]
pub struct Window<K, M> {
    max_delay: u32,
    seen: BTreeSet<(Tick, K)>,
    sent: VecDeque<(Tick, M)>,
}

impl<K: Ord + Copy, M> Window<K, M> {
    /// A window of messages delayed at most `max_delay` ticks.
    pub fn new(max_delay: u32) -> Window<K, M> {
        Window {
            max_delay,
            seen: BTreeSet::new(),
            sent: VecDeque::with_capacity((max_delay as usize).saturating_add(1).min(RESERVE)),
        }
    }

    /// The ticks whose messages can be due at `now`: `now - max_delay ..= now`.
    pub fn ticks(&self, now: Tick) -> impl Iterator<Item = Tick> + use<K, M> {
        (now.0.saturating_sub(self.max_delay)..=now.0).map(Tick)
    }

    /// Message `key` sent at `tick` came in, `newest` being the newest frame
    /// here; a [`Admit::New`] one is remembered.
    pub fn admit(&mut self, newest: Option<Tick>, tick: Tick, key: K) -> Admit {
        if tick.0 > newest.map_or(0, |t| t.0 + 1) {
            return Admit::Ahead;
        }
        if newest.is_some_and(|t| tick.0 + self.max_delay < t.0) {
            return Admit::Stale;
        }
        if self.seen.insert((tick, key)) {
            Admit::New
        } else {
            Admit::Again
        }
    }

    /// Whether message `key` sent at `tick` came in (and is still kept).
    pub fn has(&self, tick: Tick, key: K) -> bool {
        self.seen.contains(&(tick, key))
    }

    /// Forgets what came in and can no longer be due after `now`.
    pub fn prune(&mut self, now: Tick) {
        let oldest = now.0.saturating_sub(self.max_delay);
        self.seen.retain(|(t, _)| t.0 >= oldest);
    }

    /// Keeps this process's message of `tick` for re-sending, dropping the
    /// oldest past the window; a tick not newer than the last is ignored.
    pub fn keep(&mut self, tick: Tick, msg: M) {
        if self.sent.back().is_some_and(|(t, _)| *t >= tick) {
            return;
        }
        if self.sent.len() > self.max_delay as usize {
            self.sent.pop_front();
        }
        self.sent.push_back((tick, msg));
    }

    /// The messages kept, oldest first.
    pub fn kept(&self) -> impl Iterator<Item = &M> {
        self.sent.iter().map(|(_, m)| m)
    }

    /// The newest message kept.
    pub fn last_kept(&self) -> Option<&M> {
        self.sent.back().map(|(_, m)| m)
    }
}
