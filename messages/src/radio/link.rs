//! The delivery function: the fate of one message, a pure function of the
//! settings and the message's coordinates, and the link model a fleet
//! process applies it with.

use super::settings::{Direction, Radio, RadioError};
use crate::model::types::{Cell, Tick, UavId};
use serde::{Deserialize, Serialize};

/// What became of one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Fate {
    /// It arrives at this tick (the sending tick or later).
    Arrives(Tick),
    /// Lost in a scheduled outage.
    Outage,
    /// Lost to the bandwidth cap.
    Bandwidth,
    /// Lost to range (or the base loss).
    Range,
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Purposes of a draw, so each has a stream of its own.
const LOSS: u64 = 1;
const JITTER: u64 = 2;

/// Message indices within a tick, per direction: the order of sending.
pub const GOAL_INDEX: u32 = 0;
pub const DROP_INDEX: u32 = 1;
pub const TELEMETRY_INDEX: u32 = 0;

impl Radio {
    fn draw(seed: u64, purpose: u64, link: UavId, d: Direction, tick: Tick, index: u32) -> u64 {
        let mut h = splitmix(seed ^ purpose.wrapping_mul(0xd6e8_feb8_6659_fd93));
        h = splitmix(h ^ u64::from(link.0));
        h = splitmix(h ^ (d as u64));
        h = splitmix(h ^ u64::from(tick.0));
        splitmix(h ^ u64::from(index))
    }

    /// The fate of message `index` (0-based, in sending order within the
    /// tick) sent at `tick` on the link of drone `link` in direction `d`, with
    /// the drone at `drone` and the base at `base`; `seed` is
    /// [`Radio::seed_for`] of the run.
    #[allow(clippy::too_many_arguments)]
    pub fn deliver(
        &self,
        seed: u64,
        link: UavId,
        d: Direction,
        tick: Tick,
        index: u32,
        drone: Cell,
        base: Cell,
    ) -> Fate {
        if self.outages.iter().any(|o| {
            (o.from..=o.to).contains(&tick.0) && o.uav.is_none_or(|u| u == link.0) && o.ways.cuts(d)
        }) {
            return Fate::Outage;
        }
        if self.per_tick.is_some_and(|cap| index >= cap) {
            return Fate::Bandwidth;
        }
        let p = self.range.loss(distance(drone, base));
        if p > 0.0 {
            let u = (Self::draw(seed, LOSS, link, d, tick, index) >> 11) as f64
                * (1.0 / (1u64 << 53) as f64);
            if u < p {
                return Fate::Range;
            }
        }
        let jitter = if self.latency.jitter == 0 {
            0
        } else {
            (Self::draw(seed, JITTER, link, d, tick, index) % (u64::from(self.latency.jitter) + 1))
                as u32
        };
        // Saturating: settings built without `validate` must not overflow.
        Fate::Arrives(Tick(
            tick.0
                .saturating_add(self.latency.fixed)
                .saturating_add(jitter),
        ))
    }

    /// The link model of a fleet process from settings read from `origin`,
    /// which must carry their seed (see [`Radio::resolved`]).
    pub fn link_model(self, base: Cell, origin: &str) -> Result<LinkModel, RadioError> {
        let seed = self.seed.ok_or_else(|| {
            RadioError(format!(
                "{origin}: a fleet process needs the radio's seed (`seed = N`; launch fleet writes it)"
            ))
        })?;
        Ok(LinkModel {
            radio: self,
            seed,
            base,
        })
    }
}

/// The emulated radio as a fleet process applies it: the settings, the
/// run's radio seed (resolved: processes other than the world do not know
/// the run's seed) and the base's cell.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkModel {
    pub radio: Radio,
    pub seed: u64,
    pub base: Cell,
}

impl LinkModel {
    /// The fate of message `index` sent at `tick` on drone `uav`'s link in
    /// direction `d`, the drone being at `drone` then.
    pub fn fate(&self, uav: UavId, d: Direction, tick: Tick, index: u32, drone: Cell) -> Fate {
        self.radio
            .deliver(self.seed, uav, d, tick, index, drone, self.base)
    }
}

/// Euclidean distance between cell centres, in cells.
pub fn distance(a: Cell, b: Cell) -> f64 {
    let dx = f64::from(a.x) - f64::from(b.x);
    let dy = f64::from(a.y) - f64::from(b.y);
    (dx * dx + dy * dy).sqrt()
}
