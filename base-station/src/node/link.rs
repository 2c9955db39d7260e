//! How the drones' telemetry reaches the base: the one interface the
//! node's single path runs over, and the perfect link, where the base
//! allocates from the world's frame and reads telemetry only to resume
//! (the emulated radio is in `radio.rs`).

use super::{BaseConfig, Sent};
use crate::assign::Order;
use crate::base::{Base, BaseSnapshot, UavMemory};
use crate::heard::Heard;
use messages::radio::LinkStats;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::WorldTick;
use messages::{Map, Tick};
use std::fmt;
use std::time::Duration;

/// What a frame newer than the last allocated does to the wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Wait {
    /// The frame waited for came again: re-send the orders a drone may
    /// still wait for, and wait on.
    Resend,
    /// Keep waiting for the frame held.
    Keep,
    /// Wait for this frame instead: from the held frame's start if
    /// `keep_since` (else from now), arming a timer at the link's wait if
    /// `arm`.
    Start { keep_since: bool, arm: bool },
}

/// The base's end of the links to the drones.
pub(super) trait Uplink: fmt::Debug + Send {
    /// Each uplink's counts (an emulated radio only).
    fn radio_up(&self) -> Option<Vec<LinkStats>>;

    /// Telemetry due that never came in time, in all.
    fn missing_total(&self) -> u32;

    /// A frame newer than the last allocated; `held` is the one waited for.
    fn on_frame(&mut self, frame: &WorldTick, held: Option<&WorldTick>, primed: bool) -> Wait;

    /// Telemetry of the drone `t.uav` came in; `newest` is the newest frame.
    fn on_telemetry(&mut self, t: Telemetry, newest: Option<Tick>);

    /// How many of the messages the frame waits for are not in.
    fn missing(&self, frame: &WorldTick, primed: bool) -> u32;

    /// How long a frame waits for them.
    fn wait(&self, cfg: &BaseConfig) -> Duration;

    /// The frame waited for is allocated now, `missing` messages short:
    /// takes what was heard, and says from how many drones when the base
    /// is not yet primed.
    fn hear(
        &mut self,
        base: &mut Base,
        map: &Map,
        frame: &WorldTick,
        primed: bool,
        missing: u32,
    ) -> u16;

    /// The orders of the frame.
    fn allocate(&mut self, base: &mut Base, frame: &WorldTick, orders: &mut Vec<Order>);

    /// The orders of `tick` went out: kept if they may be re-sent.
    fn keep(&mut self, tick: Tick, orders: &Sent);

    /// The orders to send again on a re-sent frame; `last` are those of the
    /// last tick allocated.
    fn resend(&self, last: &Sent, publish: &mut dyn FnMut(&Sent));
}

/// The perfect link: the base allocates each frame at once from the frame
/// (DESIGN 6); only its first allocation waits, for every online UAV's
/// telemetry of that tick, to resume from it.
#[derive(Debug)]
pub(super) struct Perfect {
    /// The newest telemetry of each UAV.
    telemetry: Heard,
}

impl Perfect {
    pub(super) fn new(uavs: u16) -> Perfect {
        Perfect {
            telemetry: Heard::new(uavs),
        }
    }
}

impl Uplink for Perfect {
    fn radio_up(&self) -> Option<Vec<LinkStats>> {
        None
    }

    fn missing_total(&self) -> u32 {
        0
    }

    fn on_frame(&mut self, frame: &WorldTick, held: Option<&WorldTick>, primed: bool) -> Wait {
        if primed {
            return Wait::Start {
                keep_since: false,
                arm: false,
            };
        }
        match held {
            None => Wait::Start {
                keep_since: false,
                arm: true,
            },
            // A newer frame (paced mode closed the one waited on): wait
            // for its telemetry instead, bounded from the first frame.
            Some(f) if f.tick < frame.tick => Wait::Start {
                keep_since: true,
                arm: false,
            },
            Some(_) => Wait::Keep,
        }
    }

    fn on_telemetry(&mut self, t: Telemetry, _: Option<Tick>) {
        self.telemetry.hear(t);
    }

    fn missing(&self, frame: &WorldTick, primed: bool) -> u32 {
        if primed {
            return 0;
        }
        self.telemetry.missing(frame)
    }

    fn wait(&self, cfg: &BaseConfig) -> Duration {
        cfg.resume_wait
    }

    /// Before the first allocation: each UAV's goal and "entered since
    /// assigned" from its telemetry, exactly what the base would remember
    /// had it never stopped.
    fn hear(&mut self, base: &mut Base, map: &Map, frame: &WorldTick, primed: bool, _: u32) -> u16 {
        if primed {
            return 0;
        }
        let mut from_telemetry = 0u16;
        let uavs: Vec<UavMemory> = self
            .telemetry
            .iter()
            .map(|t| match t {
                Some(t) => {
                    from_telemetry += 1;
                    UavMemory {
                        goal: t.goal.filter(|&g| map.is_flyable(g)),
                        entered_goal: t.entered_goal,
                    }
                }
                None => UavMemory::default(),
            })
            .collect();
        let snap = BaseSnapshot {
            base: map.base(),
            mode: base.mode(),
            tick: None,
            uavs,
        };
        match Base::restore(map, snap) {
            Ok(b) => *base = b,
            Err(e) => tracing::warn!(error = %e, "telemetry does not fit the map: starting afresh"),
        }
        tracing::info!(tick = frame.tick.0, from_telemetry, "first allocation");
        from_telemetry
    }

    fn allocate(&mut self, base: &mut Base, frame: &WorldTick, orders: &mut Vec<Order>) {
        base.on_tick_into(frame, orders);
    }

    fn keep(&mut self, _: Tick, _: &Sent) {}

    fn resend(&self, last: &Sent, publish: &mut dyn FnMut(&Sent)) {
        publish(last);
    }
}
