//! The base-station process's core: DESIGN 6's allocation step, sans I/O.
//!
//! How it works: [`BaseNode`] answers each tick frame of the world with one
//! `Goal` and one `DropWater` per UAV, computed once per tick by [`Base`]
//! and cached, so a re-sent frame (the world re-sends until it has every
//! Move) gets the same orders again, byte for byte; frames of earlier
//! ticks are ignored. Offline UAVs (the world's frame says so) are
//! unavailable, so the base re-allocates without a lost UAV on the first
//! frame that shows it gone.
//!
//! Start and restart are one path: before its first allocation the base
//! waits (bounded by `resume_wait`) for the Telemetry of that tick from
//! every online UAV, and takes each UAV's goal and "entered since assigned"
//! flag from it. At tick 0 that is "no goal" for everyone, as in
//! `Base::new`; mid-run it is exactly what the base would remember had it
//! never stopped (the drones kept their last goals meanwhile), so a
//! restarted base resumes from the world's frame and the UAVs' word.
//!
//! Lines for the supervisor on stdout: [`BaseLine`].

use crate::assign::{Mode, Order};
use crate::base::{Base, BaseSnapshot, UavMemory};
use messages::base_to_uav::{DropWater, Goal};
use messages::node::{Command, Event, Node};
use messages::uav_to_base::Telemetry;
use messages::world_to_all::WorldTick;
use messages::{Map, Tick, UavId, WIRE_VERSION, decode, encode, keys};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How long a starting base waits for the UAVs' telemetry of its first
/// frame. The UAVs publish it on every copy of a frame, and the world
/// re-sends frames every 100 ms, so a few hundred ms is plenty; after it
/// the UAVs that said nothing start with no goal.
pub const RESUME_WAIT: Duration = Duration::from_millis(1000);

/// The base process's configuration.
#[derive(Debug, Clone)]
pub struct BaseConfig {
    pub run: String,
    pub map: Map,
    pub mode: Mode,
    pub uavs: u8,
    pub resume_wait: Duration,
}

/// One JSON line of the base on stdout (docs/fleet.md).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BaseLine {
    /// The first allocation, at `tick` (> 0: a restarted base), with the
    /// number of UAVs whose goal came from telemetry.
    Resumed { tick: u32, from_telemetry: u8 },
    /// The set of offline UAVs changed: from `tick` on the base allocates
    /// without these.
    Reallocated { tick: u32, offline: Vec<u8> },
    /// The world's last frame came, or a stop request: the base stops.
    Done {
        tick: u32,
        allocations: u32,
        malformed: u32,
    },
}

/// The base process's core (see the module doc).
#[derive(Debug)]
pub struct BaseNode {
    cfg: BaseConfig,
    base: Base,
    tick_key: String,
    goal_keys: Vec<String>,
    drop_keys: Vec<String>,
    /// The last tick allocated and its orders, encoded, for re-sends.
    last: Option<Tick>,
    cached: Vec<(usize, Vec<u8>, Vec<u8>)>,
    orders: Vec<Order>,
    /// The newest telemetry of each UAV.
    telemetry: Vec<Option<Telemetry>>,
    /// The first frame, waiting for telemetry; when it came.
    pending: Option<(WorldTick, Duration)>,
    primed: bool,
    offline: Vec<u8>,
    allocations: u32,
    malformed: u32,
    finished: bool,
}

impl BaseNode {
    pub fn new(cfg: BaseConfig) -> BaseNode {
        let n = usize::from(cfg.uavs);
        BaseNode {
            base: Base::new(&cfg.map, cfg.mode, cfg.uavs),
            tick_key: keys::tick(&cfg.run),
            goal_keys: (0..cfg.uavs)
                .map(|i| keys::goal(&cfg.run, UavId(i)))
                .collect(),
            drop_keys: (0..cfg.uavs)
                .map(|i| keys::drop_water(&cfg.run, UavId(i)))
                .collect(),
            last: None,
            cached: Vec::with_capacity(n),
            orders: Vec::with_capacity(n),
            telemetry: vec![None; n],
            pending: None,
            primed: false,
            offline: Vec::new(),
            allocations: 0,
            malformed: 0,
            finished: false,
            cfg,
        }
    }

    /// Ticks allocated so far.
    pub fn allocations(&self) -> u32 {
        self.allocations
    }

    /// Samples dropped because they did not decode or did not fit.
    pub fn malformed(&self) -> u32 {
        self.malformed
    }

    /// What the base remembers of a UAV.
    pub fn memory(&self, uav: UavId) -> Option<UavMemory> {
        self.base.memory(uav)
    }

    fn line(out: &mut Vec<Command>, line: &BaseLine) {
        let text = serde_json::to_string(line).expect("base lines are plain data");
        out.push(Command::Stdout(text));
    }

    fn on_frame(&mut self, now: Duration, bytes: &[u8], out: &mut Vec<Command>) {
        let frame: WorldTick = match decode(bytes) {
            Ok(f) => f,
            Err(e) => {
                self.malformed += 1;
                tracing::warn!(key = %self.tick_key, error = %e, "malformed frame: dropped");
                return;
            }
        };
        if frame.uavs.len() != usize::from(self.cfg.uavs)
            || frame
                .uavs
                .iter()
                .enumerate()
                .any(|(i, u)| usize::from(u.uav.0) != i)
        {
            self.malformed += 1;
            tracing::warn!(tick = frame.tick.0, "frame of another fleet size: dropped");
            return;
        }
        if frame.done {
            tracing::info!(tick = frame.tick.0, "the run ended");
            Self::line(
                out,
                &BaseLine::Done {
                    tick: frame.tick.0,
                    allocations: self.allocations,
                    malformed: self.malformed,
                },
            );
            self.finished = true;
            out.push(Command::Finish);
            return;
        }
        match self.last {
            Some(t) if frame.tick == t => {
                // A re-sent frame: the same orders again.
                self.publish_cached(out);
                return;
            }
            Some(t) if frame.tick < t => return,
            _ => {}
        }
        if !self.primed {
            if self
                .pending
                .as_ref()
                .is_none_or(|(f, _)| f.tick < frame.tick)
            {
                self.pending = Some((frame, now));
                out.push(Command::SetTimer {
                    at: now + self.cfg.resume_wait,
                });
            }
            self.try_prime(now, out);
            return;
        }
        self.allocate(&frame, out);
    }

    /// Takes the UAVs' goals from their telemetry of the pending frame's
    /// tick once every online UAV has sent it, or once `resume_wait` is over.
    fn try_prime(&mut self, now: Duration, out: &mut Vec<Command>) {
        let Some((frame, since)) = &self.pending else {
            return;
        };
        let all_in = frame.uavs.iter().filter(|u| u.online).all(|u| {
            self.telemetry[usize::from(u.uav.0)]
                .as_ref()
                .is_some_and(|t| t.tick >= frame.tick)
        });
        if !all_in && now < *since + self.cfg.resume_wait {
            return;
        }
        let Some((frame, _)) = self.pending.take() else {
            return;
        };
        let mut from_telemetry = 0u8;
        let uavs: Vec<UavMemory> = self
            .telemetry
            .iter()
            .map(|t| match t {
                Some(t) => {
                    from_telemetry += 1;
                    UavMemory {
                        goal: t.goal.filter(|&g| self.cfg.map.is_flyable(g)),
                        entered_goal: t.entered_goal,
                    }
                }
                None => UavMemory::default(),
            })
            .collect();
        let snap = BaseSnapshot {
            base: self.cfg.map.base(),
            mode: self.cfg.mode,
            tick: None,
            uavs,
        };
        match Base::restore(&self.cfg.map, snap) {
            Ok(b) => self.base = b,
            Err(e) => tracing::warn!(error = %e, "telemetry does not fit the map: starting afresh"),
        }
        self.primed = true;
        tracing::info!(tick = frame.tick.0, from_telemetry, "first allocation");
        Self::line(
            out,
            &BaseLine::Resumed {
                tick: frame.tick.0,
                from_telemetry,
            },
        );
        self.allocate(&frame, out);
    }

    fn allocate(&mut self, frame: &WorldTick, out: &mut Vec<Command>) {
        let offline: Vec<u8> = frame
            .uavs
            .iter()
            .filter(|u| !u.online)
            .map(|u| u.uav.0)
            .collect();
        if offline != self.offline {
            tracing::warn!(
                tick = frame.tick.0,
                ?offline,
                "re-allocating: offline uavs changed"
            );
            Self::line(
                out,
                &BaseLine::Reallocated {
                    tick: frame.tick.0,
                    offline: offline.clone(),
                },
            );
            self.offline = offline;
        }
        self.base.on_tick_into(frame, &mut self.orders);
        self.cached.clear();
        for o in &self.orders {
            let goal = Goal {
                wire_version: WIRE_VERSION,
                tick: frame.tick,
                uav: o.uav,
                cell: o.goal,
            };
            let drop = DropWater {
                wire_version: WIRE_VERSION,
                tick: frame.tick,
                uav: o.uav,
                on: o.drop_water,
            };
            self.cached
                .push((usize::from(o.uav.0), encode(&goal), encode(&drop)));
        }
        self.last = Some(frame.tick);
        self.allocations += 1;
        self.publish_cached(out);
    }

    fn publish_cached(&self, out: &mut Vec<Command>) {
        for (i, goal, drop) in &self.cached {
            out.push(Command::Publish {
                key: self.goal_keys[*i].clone(),
                bytes: goal.clone(),
            });
            out.push(Command::Publish {
                key: self.drop_keys[*i].clone(),
                bytes: drop.clone(),
            });
        }
    }

    fn on_telemetry(&mut self, now: Duration, key: &str, bytes: &[u8], out: &mut Vec<Command>) {
        let slot = keys::uav_of(key)
            .map(|u| usize::from(u.0))
            .filter(|&i| i < self.telemetry.len());
        let t: Telemetry = match (slot, decode::<Telemetry>(bytes)) {
            (Some(i), Ok(t)) if usize::from(t.uav.0) == i => t,
            (_, Err(e)) => {
                self.malformed += 1;
                tracing::warn!(%key, error = %e, "malformed telemetry: dropped");
                return;
            }
            _ => {
                self.malformed += 1;
                tracing::warn!(%key, "telemetry of another uav or fleet: dropped");
                return;
            }
        };
        let i = usize::from(t.uav.0);
        if self.telemetry[i].is_none_or(|old| old.tick <= t.tick) {
            self.telemetry[i] = Some(t);
        }
        if self.pending.is_some() {
            self.try_prime(now, out);
        }
    }
}

impl Node for BaseNode {
    fn token(&self) -> String {
        keys::alive_base(&self.cfg.run)
    }

    fn subscriptions(&self) -> Vec<String> {
        vec![
            keys::tick(&self.cfg.run),
            keys::all_telemetry(&self.cfg.run),
        ]
    }

    fn liveliness(&self) -> String {
        keys::alive_world(&self.cfg.run)
    }

    fn on_event(&mut self, now: Duration, ev: Event, out: &mut Vec<Command>) {
        if self.finished {
            return;
        }
        match ev {
            Event::Start => {
                tracing::info!(run = %self.cfg.run, uavs = self.cfg.uavs, "base up");
            }
            Event::Sample { key, bytes } => {
                if key == self.tick_key {
                    self.on_frame(now, &bytes, out);
                } else {
                    self.on_telemetry(now, &key, &bytes, out);
                }
            }
            Event::Liveliness { key, present } => {
                tracing::info!(%key, present, "world token");
            }
            Event::Timer => self.try_prime(now, out),
            Event::StopRequested => {
                tracing::info!("stop requested");
                Self::line(
                    out,
                    &BaseLine::Done {
                        tick: self.last.map_or(0, |t| t.0),
                        allocations: self.allocations,
                        malformed: self.malformed,
                    },
                );
                self.finished = true;
                out.push(Command::Finish);
            }
        }
    }
}

#[cfg(test)]
mod tests;
