//! The counts of a run's links, for its JSON result.

use super::link::Fate;
use crate::model::types::Tick;
use serde::{Deserialize, Serialize};

/// Counts of one link direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    pub sent: u32,
    pub delivered: u32,
    /// Lost to outages, the bandwidth cap or range.
    pub lost: u32,
    pub lost_outage: u32,
    pub lost_bandwidth: u32,
    pub lost_range: u32,
    /// Delivered after the tick they were sent in.
    pub late: u32,
}

impl LinkStats {
    /// Counts one message's fate.
    pub fn record(&mut self, sent: Tick, fate: Fate) {
        self.sent += 1;
        match fate {
            Fate::Arrives(at) => {
                self.delivered += 1;
                if at > sent {
                    self.late += 1;
                }
            }
            Fate::Outage => {
                self.lost += 1;
                self.lost_outage += 1;
            }
            Fate::Bandwidth => {
                self.lost += 1;
                self.lost_bandwidth += 1;
            }
            Fate::Range => {
                self.lost += 1;
                self.lost_range += 1;
            }
        }
    }
}

/// Radio counts of one run, for its JSON result.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RadioReport {
    /// Per drone, in id order.
    pub links: Vec<LinkReport>,
    /// A goal is stale when sent more than this many ticks before it is used.
    pub stale_after: u32,
}

/// One base-drone link's counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkReport {
    pub uav: u16,
    pub down: LinkStats,
    pub up: LinkStats,
    pub stale_ticks: u32,
}

/// A drone's side of its link's counts (a fleet UAV process reports it;
/// the base reports the uplinks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DroneLinkReport {
    pub down: LinkStats,
    pub stale_ticks: u32,
}
