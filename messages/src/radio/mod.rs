//! Emulated radio links between the base and each drone.
//!
//! Every base-drone link has two directions: down (the base's Goal and
//! DropWater) and up (the drone's Telemetry). Whether a message sent at tick
//! `t` arrives, and at which tick, is a pure function of (seed, link,
//! direction, tick, message index, the drone's distance from the base at
//! `t`): [`Radio::deliver`]. No state, no clock, no generator carried
//! between calls, so the in-process simulator and the processes of the fleet,
//! which both know all of these, take the same decisions, and a run replays
//! exactly.
//!
//! The model, in the order it is applied to a message:
//! 1. outages: a scheduled window `[from, to]` of ticks in which the link (or
//!    all links) is down in that direction: lost;
//! 2. bandwidth: at most `per_tick` messages per link, direction and tick;
//!    the message index counts from 0 in sending order, so later ones are
//!    lost first;
//! 3. range: lost with probability 0 within `reliable` cells of the base
//!    (plus `base_loss`), 1 beyond `lost` cells, and rising linearly in
//!    between (Euclidean distance between cell centres);
//! 4. latency: delivered `fixed + u` ticks after sending, `u` uniform in
//!    `0..=jitter`.
//!
//! The random draws come from a SplitMix64 hash of the inputs, one per
//! purpose (loss, jitter), so adding a purpose cannot shift the others.

mod link;
mod merge;
mod settings;
mod stats;
mod window;

pub use link::{DROP_INDEX, Fate, GOAL_INDEX, LinkModel, TELEMETRY_INDEX, distance};
pub use merge::merge_radio;
pub use settings::{Direction, Latency, MAX_DELAY, Outage, Radio, RadioError, Range, Ways};
pub use stats::{DroneLinkReport, LinkReport, LinkStats, RadioReport};
pub use window::{Admit, History, Window};

#[cfg(test)]
mod tests;
