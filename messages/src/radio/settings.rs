//! The radio settings of a run: outages, bandwidth, range and latency,
//! read from TOML and checked; and the two directions of a link, which an
//! outage cuts.

use crate::error::toml_line;
use serde::{Deserialize, Serialize};

/// Which way a message travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Base -> drone: Goal, DropWater.
    Down,
    /// Drone -> base: Telemetry.
    Up,
}

/// Which directions an outage cuts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ways {
    #[default]
    Both,
    Down,
    Up,
}

impl Ways {
    pub(super) fn cuts(self, d: Direction) -> bool {
        matches!(
            (self, d),
            (Ways::Both, _) | (Ways::Down, Direction::Down) | (Ways::Up, Direction::Up)
        )
    }
}

/// Loss as a function of distance from the base, in cells.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Range {
    /// Within this distance only `base_loss` applies (none: everywhere).
    pub reliable: Option<f64>,
    /// Beyond this distance every message is lost (set with `reliable`).
    pub lost: Option<f64>,
    /// Loss probability everywhere (also within `reliable`).
    pub base_loss: f64,
}

impl Range {
    /// The probability that a message over `distance` cells is lost.
    pub fn loss(&self, distance: f64) -> f64 {
        let ramp = match (self.reliable, self.lost) {
            (Some(r0), Some(r1)) if distance > r0 => {
                if distance >= r1 {
                    1.0
                } else {
                    (distance - r0) / (r1 - r0)
                }
            }
            _ => 0.0,
        };
        (self.base_loss + (1.0 - self.base_loss) * ramp).clamp(0.0, 1.0)
    }
}

/// Delivery delay in ticks: `fixed` plus a uniform draw in `0..=jitter`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Latency {
    pub fixed: u32,
    pub jitter: u32,
}

/// A scheduled outage: ticks `from..=to`, one drone or all, some directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub from: u32,
    pub to: u32,
    /// The drone whose link is down; all links when absent.
    #[serde(default)]
    pub uav: Option<u16>,
    #[serde(default)]
    pub ways: Ways,
}

/// The radio settings of a run. The default is a perfect radio.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Radio {
    /// Seed of the loss and jitter draws; the run's seed when absent.
    pub seed: Option<u64>,
    pub range: Range,
    pub latency: Latency,
    #[serde(rename = "outage")]
    pub outages: Vec<Outage>,
    /// At most this many messages per link, direction and tick (none: no cap).
    pub per_tick: Option<u32>,
    /// A drone flying on a goal sent more than this many ticks before counts
    /// a stale tick (default 5).
    pub stale_after: Option<u32>,
}

/// The most ticks a message may be delayed (`fixed + jitter`). Every fleet
/// process keeps, and re-sends, that many ticks of messages, so the delay
/// sizes memory; a tenth of a default mission (10000 ticks) is far beyond
/// any radio worth emulating.
pub const MAX_DELAY: u32 = 1_000;

/// Why a radio setting is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("radio: {0}")]
pub struct RadioError(pub String);

impl Radio {
    /// A perfect radio: everything arrives at once.
    pub fn perfect() -> Radio {
        Radio::default()
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), RadioError> {
        let r = &self.range;
        if !(0.0..=1.0).contains(&r.base_loss) {
            return Err(RadioError(format!(
                "base_loss = {} is not a probability in [0, 1]",
                r.base_loss
            )));
        }
        match (r.reliable, r.lost) {
            (None, None) => {}
            (Some(r0), Some(r1)) if r0 >= 0.0 && r1 >= r0 && r1.is_finite() => {}
            (Some(r0), Some(r1)) => {
                return Err(RadioError(format!(
                    "range: need 0 <= reliable <= lost, both finite, got reliable = {r0}, lost = {r1}"
                )));
            }
            _ => {
                return Err(RadioError(
                    "range: give both reliable and lost, or neither".into(),
                ));
            }
        }
        for o in &self.outages {
            if o.to < o.from {
                return Err(RadioError(format!(
                    "outage {}-{} ends before it starts",
                    o.from, o.to
                )));
            }
        }
        let delay = u64::from(self.latency.fixed) + u64::from(self.latency.jitter);
        if delay > u64::from(MAX_DELAY) {
            return Err(RadioError(format!(
                "latency: fixed + jitter = {delay} ticks is out of range: at most {MAX_DELAY}"
            )));
        }
        if self.per_tick == Some(0) {
            return Err(RadioError("per_tick must be at least 1".into()));
        }
        Ok(())
    }

    /// Reads radio settings from TOML text (`origin` names it in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Radio, RadioError> {
        let r: Radio = toml::from_str(text).map_err(|e| {
            let line = toml_line(text, &e);
            RadioError(format!("{origin}:{line}: {}", e.message()))
        })?;
        r.validate()
            .map_err(|e| RadioError(format!("{origin}: {}", e.0)))?;
        Ok(r)
    }

    /// Reads radio settings from a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Radio, RadioError> {
        let text = crate::model::scenario::read_input(path)
            .map_err(|e| RadioError(format!("{}: {e}", path.display())))?;
        Radio::parse(&text, &path.display().to_string())
    }

    /// The settings as TOML (what [`Radio::parse`] reads back).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("radio settings are plain data")
    }

    /// These settings with the seed a run seeded `run_seed` uses written
    /// in, so that processes that do not know the run's seed (the base, the
    /// drones) and a trace's reader take the same draws.
    pub fn resolved(&self, run_seed: u64) -> Radio {
        Radio {
            seed: Some(self.seed_for(run_seed)),
            ..self.clone()
        }
    }

    /// The most ticks a delivered message can take: `fixed + jitter`. A
    /// receiver in the fleet only needs the last this-many-plus-one ticks
    /// to know which messages are due.
    pub fn max_delay(&self) -> u32 {
        self.latency.fixed.saturating_add(self.latency.jitter)
    }

    /// See [`Radio::stale_after`](field@Radio::stale_after).
    pub fn stale_after(&self) -> u32 {
        self.stale_after.unwrap_or(5)
    }

    /// The seed of the draws for a run seeded `run_seed`.
    pub fn seed_for(&self, run_seed: u64) -> u64 {
        self.seed.unwrap_or(run_seed)
    }
}
