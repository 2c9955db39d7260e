//! What arrives at the world: Moves, checked and kept or refused, and
//! liveliness tokens coming and going.

use super::{Phase, WorldLine, WorldNode};
use messages::node::Command;
use messages::wire::uav_to_world::Move;
use messages::{UavId, decode, net::keys};
use std::time::Duration;

impl WorldNode {
    pub(super) fn on_move(
        &mut self,
        now: Duration,
        key: &str,
        bytes: &[u8],
        out: &mut Vec<Command>,
    ) {
        let slot = keys::uav_of(key)
            .map(|u| usize::from(u.0))
            .filter(|&i| i < self.moves.len());
        let Some(slot) = slot else {
            self.counters.moves.malformed += 1;
            tracing::warn!(%key, "move on the key of no uav of this fleet: dropped");
            return;
        };
        let m: Move = match decode(bytes) {
            Ok(m) => m,
            Err(e) => {
                self.counters.moves.malformed += 1;
                tracing::warn!(%key, uav = slot, error = %e, "malformed move: dropped");
                return;
            }
        };
        if self.phase != Phase::Ticking || m.tick < self.frame.tick {
            self.counters.moves.duplicates += 1;
            return;
        }
        if self.moves[slot].is_some() || self.held[slot] {
            // The re-sent copy of a Move already taken (or a late one).
            self.counters.moves.duplicates += 1;
            return;
        }
        let verdict = if m.uav.0 as usize != slot {
            Err(crate::validate::MoveRefused::WrongSender {
                sender: UavId(slot as u8),
                claimed: m.uav,
            })
        } else {
            self.world.validate(&m)
        };
        match verdict {
            Ok(()) => {
                self.moves[slot] = Some(m);
                self.maybe_close(now, out);
            }
            Err(reason) => {
                self.counters.moves.faults_per_uav[slot] += 1;
                tracing::warn!(uav = slot, tick = self.frame.tick.0, %reason, "move refused");
                // Only a Move that could be the agent's own answer (this
                // tick, this slot's id) counts toward holding the slot:
                // Moves for other ticks or ids are refused and forgotten.
                if m.tick != self.frame.tick || m.uav.0 as usize != slot {
                    return;
                }
                self.refusals[slot] += 1;
                if self.refusals[slot] >= self.cfg.max_refusals {
                    tracing::warn!(
                        uav = slot,
                        tick = self.frame.tick.0,
                        "too many refusals: the uav holds"
                    );
                    self.held[slot] = true;
                    self.maybe_close(now, out);
                }
            }
        }
    }

    pub(super) fn on_liveliness(
        &mut self,
        now: Duration,
        key: &str,
        present: bool,
        out: &mut Vec<Command>,
    ) {
        let tick = self.frame.tick.0;
        tracing::debug!(%key, present, tick, "token");
        if key == keys::alive_base(&self.cfg.run) {
            if self.base_present != present {
                self.base_present = present;
                if self.phase == Phase::Ticking {
                    tracing::warn!(tick, present, "base token changed");
                    Self::line(out, &WorldLine::Base { present, tick });
                }
            }
        } else if let Some(id) = keys::uav_of(key) {
            let i = usize::from(id.0);
            if i >= self.online.len() || self.online[i] == present {
                return;
            }
            self.online[i] = present;
            self.world.set_online(id, present);
            if self.phase == Phase::Ticking {
                if present {
                    tracing::info!(uav = i, tick, "uav rejoined");
                    Self::line(out, &WorldLine::Rejoined { uav: id.0, tick });
                } else {
                    self.counters.uavs_lost += 1;
                    tracing::warn!(uav = i, tick, "uav lost");
                    Self::line(out, &WorldLine::Lost { uav: id.0, tick });
                }
            }
        } else {
            return;
        }
        match self.phase {
            Phase::Waiting if self.everyone_here() => self.start(now, out),
            Phase::Ticking => self.maybe_close(now, out),
            Phase::Lingering { .. } if !self.peers_up() => self.finish(out),
            _ => {}
        }
    }
}
