//! What arrives at the world: Moves, checked and kept or refused, and
//! liveliness tokens coming and going.

use super::{Out, Phase, WorldLine, WorldNode};
use messages::UavId;
use messages::node::{Command, Effect, Msg, Peer, Sub};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use std::time::Duration;

impl WorldNode {
    /// Passes a drone's telemetry on to the drones while no base is heard.
    pub(super) fn relay(&mut self, slot: UavId, t: Telemetry, out: &mut Out) {
        if self.base_present() {
            return;
        }
        if t.uav != slot {
            self.counters.moves.malformed += 1;
            tracing::warn!(uav = %slot, "telemetry of another uav on its topic: dropped");
            return;
        }
        out.push(Command::send(Msg::Relayed(t)));
    }

    /// A Move `m` on the topic of UAV `slot`.
    pub(super) fn on_move(&mut self, now: Duration, slot: UavId, m: Move, out: &mut Out) {
        let i = usize::from(slot.0);
        if i >= self.moves.len() {
            self.counters.moves.malformed += 1;
            tracing::warn!(uav = %slot, "move on the topic of no uav of this fleet: dropped");
            return;
        }
        if self.phase != Phase::Ticking || m.tick < self.frame.tick {
            self.counters.moves.duplicates += 1;
            return;
        }
        if self.moves[i].is_some() || self.held[i] {
            // The re-sent copy of a Move already taken (or a late one).
            self.counters.moves.duplicates += 1;
            return;
        }
        let verdict = if m.uav != slot {
            Err(crate::validate::MoveRefused::WrongSender {
                sender: slot,
                claimed: m.uav,
            })
        } else {
            self.world.validate(&m)
        };
        match verdict {
            Ok(()) => {
                self.moves[i] = Some(m);
                self.maybe_close(now, out);
            }
            Err(reason) => {
                self.counters.moves.faults_per_uav[i] += 1;
                tracing::warn!(uav = i, tick = self.frame.tick.0, %reason, "move refused");
                // Only a Move that could be the agent's own answer (this
                // tick, this slot's id) counts toward holding the slot:
                // Moves for other ticks or ids are refused and forgotten.
                if m.tick != self.frame.tick || m.uav != slot {
                    return;
                }
                self.refusals[i] += 1;
                if self.refusals[i] >= self.cfg.max_refusals {
                    tracing::warn!(
                        uav = i,
                        tick = self.frame.tick.0,
                        "too many refusals: the uav holds"
                    );
                    self.held[i] = true;
                    self.maybe_close(now, out);
                }
            }
        }
    }

    pub(super) fn on_peer(&mut self, now: Duration, peer: Peer, present: bool, out: &mut Out) {
        let tick = self.frame.tick.0;
        tracing::debug!(?peer, present, tick, "token");
        match peer {
            Peer::Base(k) => {
                let was = self.base_present();
                let changed = if present {
                    self.bases.insert(k)
                } else {
                    self.bases.remove(&k)
                };
                if changed && present && self.phase == Phase::Ticking {
                    // A replica come up allocates the open tick from every
                    // drone's telemetry of it, which they re-send on a
                    // frame: at once, not at the next copy.
                    self.send_frame(out);
                }
                if was != present && self.base_present() == present {
                    // The drones allocate while no base is heard, from each
                    // other's telemetry, which the world passes on.
                    let sub = Sub::Telemetry;
                    out.push(Command::Do(if present {
                        Effect::Unsubscribe(sub)
                    } else {
                        Effect::Subscribe(sub)
                    }));
                    if self.phase == Phase::Ticking {
                        tracing::warn!(tick, present, "base token changed");
                        Self::line(out, &WorldLine::Base { present, tick });
                        if !present {
                            // The open tick's frame again, now that its
                            // telemetry is heard: the drones re-send it
                            // on a frame, and allocate from it.
                            self.send_frame(out);
                        }
                    }
                }
            }
            Peer::Uav(id) => {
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
            }
            // A world's token (its own, if a runner shows it) changes
            // nothing here.
            Peer::World => return,
        }
        match self.phase {
            Phase::Waiting if self.everyone_here() => self.start(now, out),
            Phase::Ticking => self.maybe_close(now, out),
            Phase::Lingering if !self.peers_up() => self.finish(out),
            _ => {}
        }
    }
}
