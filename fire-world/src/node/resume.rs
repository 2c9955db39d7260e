//! A world started again from its log (see the parent module's doc): the
//! log checked against the mission, the closed ticks replayed.

use super::{WorldConfig, WorldNode};
use crate::log::{self, Entry, Recovered};
use crate::trace;
use messages::UavId;
use std::sync::Arc;

/// What a world resumed from its log still has to do at start.
#[derive(Debug)]
pub(super) struct Resumed {
    /// The UAVs online in the last closed tick's frame: waited for.
    pub(super) expect: Vec<bool>,
    pub(super) dropped: u64,
    /// The trace of states 0..T (header first), written again.
    pub(super) trace: String,
}

/// Why a log cannot be resumed from.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResumeError {
    #[error("the log does not start with its header")]
    NoHeader,
    #[error(
        "the log is of version {found}, this world writes version {}",
        log::LOG_VERSION
    )]
    Version { found: u32 },
    #[error("the log is of another mission: {found} (this one: {expected})")]
    OtherMission { found: String, expected: String },
    #[error("the log's record {index} is of tick {found}, tick {expected} was due")]
    OutOfOrder {
        index: usize,
        found: u32,
        expected: u32,
    },
    #[error("the log's record of tick {tick} does not fit a fleet of {uavs} UAVs")]
    FleetSize { tick: u32, uavs: u16 },
}

impl WorldNode {
    /// The world re-made from what its log holds: a fresh world if the log
    /// is empty, else the state after the last closed tick (see the module
    /// doc). The replay runs `World::apply` on the logged Moves, so the
    /// world and its engine-failure stream are those of a world that never
    /// stopped.
    pub fn resume(cfg: WorldConfig, log: &Recovered) -> Result<WorldNode, ResumeError> {
        let mut node = WorldNode::new(cfg);
        let Some((first, ticks)) = log.entries.split_first() else {
            return Ok(node);
        };
        let Entry::Header(h) = first else {
            return Err(ResumeError::NoHeader);
        };
        if h.version != log::LOG_VERSION {
            return Err(ResumeError::Version { found: h.version });
        }
        let expected = node.cfg.mission();
        if h.mission != expected {
            return Err(ResumeError::OtherMission {
                found: h.mission.clone(),
                expected,
            });
        }
        let n = usize::from(node.cfg.uavs);
        let mut trace = String::new();
        if node.cfg.trace {
            trace = node.cfg.header().line();
        }
        let mut expect = vec![true; n];
        let mut last = None;
        for (i, e) in ticks.iter().enumerate() {
            let Entry::Tick(e) = e else {
                return Err(ResumeError::NoHeader);
            };
            let due = node.world.tick().0;
            if e.tick != due {
                return Err(ResumeError::OutOfOrder {
                    index: i + 1,
                    found: e.tick,
                    expected: due,
                });
            }
            if e.moves.len() != n
                || e.online.len() != n
                || e.counters.moves.faults_per_uav.len() != n
                || e.counters.moves.missed_per_uav.len() != n
            {
                return Err(ResumeError::FleetSize {
                    tick: e.tick,
                    uavs: node.cfg.uavs,
                });
            }
            for (u, &on) in UavId::fleet(node.cfg.uavs).zip(&e.online) {
                node.world.set_online(u, on);
            }
            // Nobody else holds the frame yet: written over in place.
            node.world.begin_tick_into(Arc::make_mut(&mut node.frame));
            if node.cfg.trace {
                trace::frame_lines(&node.frame, &mut trace);
            }
            node.world.apply(&e.moves);
            expect.clone_from(&e.online);
            last = Some(e);
        }
        for u in UavId::fleet(node.cfg.uavs) {
            node.world.set_online(u, false);
        }
        if let Some(e) = last {
            node.counters.clone_from(&e.counters);
            node.last_moves.clone_from(&e.moves);
        }
        node.counters.restarts += 1;
        node.resumed = Some(Resumed {
            expect,
            dropped: log.dropped,
            trace,
        });
        Ok(node)
    }
}
