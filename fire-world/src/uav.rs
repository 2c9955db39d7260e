//! What the world knows about each UAV, and the engine failures of DESIGN 3.
//!
//! How it works: a failure turns StopSignal on and restarts the landing
//! count. Each accepted Stop while StopSignal is on adds one landed tick, and
//! StopSignal goes off during the `stop_ticks`-th one, so the UAV spends
//! exactly `stop_ticks` ticks on the ground. A move (forced up by fire)
//! leaves the count as it is; so does a hold (a missed or refused Move),
//! which is not a Stop.
//!
//! The failure draws come from one [`EngineFailures`] generator per run:
//! ChaCha8 seeded with the run's seed on its own stream, [`ENGINE_STREAM`],
//! so other random purposes of the same run (radio loss, ...) take other
//! streams and cannot shift these draws.

use messages::wire::world_to_all::{Fire, StopSignal, UavSense};
use messages::{Cell, Heading, UavId, UavState, Water};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

/// The ChaCha8 stream of the engine-failure draws. Stream 0 is left unused,
/// so that a generator that forgot its `set_stream` cannot replay these
/// draws by accident; other purposes take 2, 3, ...
pub const ENGINE_STREAM: u64 = 1;

/// One UAV as the world tracks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavStatus {
    pub id: UavId,
    pub state: UavState,
    pub stop_signal: StopSignal,
    /// The UAV's last tick was an accepted Stop. A hold leaves it as it was.
    pub landed: bool,
    /// Stop ticks spent on the ground since the last engine failure.
    pub landed_ticks: u32,
    pub engine_failures: u32,
    /// Accepted moves that dropped water.
    pub drops: u32,
    /// Refused moves.
    pub faults: u32,
    /// Ticks with no Move (missed deadline, lost UAV): it held its state.
    pub missed: u32,
    /// Its agent is heard (liveliness); set by the fleet's world process.
    pub online: bool,
}

impl UavStatus {
    /// A UAV at the base with a full tank (DESIGN 8, state 0), heading `heading`
    /// (N on the default map: see `Map::start_heading`).
    pub fn at_base(id: UavId, base: Cell, heading: Heading) -> UavStatus {
        UavStatus {
            id,
            state: UavState {
                cell: base,
                heading,
                water: Water::FULL,
            },
            stop_signal: StopSignal(false),
            landed: false,
            landed_ticks: 0,
            engine_failures: 0,
            drops: 0,
            faults: 0,
            missed: 0,
            online: true,
        }
    }

    /// Online and not landed by an engine failure: the base may allocate it
    /// (DESIGN 6, 8).
    pub fn is_available(&self) -> bool {
        self.sense(false).is_available()
    }

    /// What the tick frame says about this UAV; `fire` = its cell is burning.
    pub fn sense(&self, fire: bool) -> UavSense {
        UavSense {
            uav: self.id,
            state: self.state,
            stop_signal: self.stop_signal,
            fire: Fire(fire),
            landed: self.landed,
            online: self.online,
        }
    }

    /// The engine fails now: StopSignal on, landing count restarts.
    pub(crate) fn fail_engine(&mut self) {
        self.stop_signal = StopSignal(true);
        self.landed_ticks = 0;
        self.engine_failures += 1;
    }

    /// An accepted Stop or move took the UAV to `next`.
    pub(crate) fn accept(&mut self, next: UavState, stopped: bool, dropped: bool, stop_ticks: u32) {
        self.state = next;
        self.landed = stopped;
        if dropped {
            self.drops += 1;
        }
        if stopped && self.stop_signal.0 {
            self.landed_ticks += 1;
            if self.landed_ticks >= stop_ticks {
                self.stop_signal = StopSignal(false);
            }
        }
    }
}

/// The engine-failure generator of one run (see the module doc).
#[derive(Debug, Clone)]
pub struct EngineFailures {
    rng: ChaCha8Rng,
    p_fail: f64,
}

impl EngineFailures {
    pub fn new(seed: u64, p_fail: f64) -> EngineFailures {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(ENGINE_STREAM);
        EngineFailures { rng, p_fail }
    }

    /// One draw: does this UAV's engine fail this tick? With `p_fail <= 0`
    /// nothing is drawn, so a run without failures uses no randomness at all.
    ///
    /// The rule uses the top 53 bits of one `u64` as a uniform in [0, 1), so
    /// it does not depend on how a `rand` version maps bits to floats.
    pub fn draw(&mut self) -> bool {
        if self.p_fail <= 0.0 {
            return false;
        }
        let u = (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        u < self.p_fail
    }

    /// How far the stream has been drawn (in 32-bit words).
    pub fn position(&self) -> u128 {
        self.rng.get_word_pos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_engine_stream_is_pinned_for_seed_zero() {
        // Pins the generator: ChaCha8, seed_from_u64(0), stream 1, the top
        // 53 bits as the uniform. A change here changes every run with
        // failures, so it must be deliberate.
        let mut e = EngineFailures::new(0, 0.5);
        let draws: String = (0..16).map(|_| if e.draw() { '1' } else { '0' }).collect();
        assert_eq!(draws, "0000101101101111");
        // At DESIGN's 0.01: the first failures of seed 1's stream.
        let mut e = EngineFailures::new(1, 0.01);
        let first: Vec<usize> = (0..1000).filter(|_| e.draw()).take(3).collect();
        assert_eq!(first, [270, 272, 579]);
    }

    #[test]
    fn certain_failure_always_fails_and_zero_never_draws() {
        // u is in [0, 1), so u < 1.0 always holds.
        let mut e = EngineFailures::new(7, 1.0);
        assert!((0..1000).all(|_| e.draw()));
        let mut z = EngineFailures::new(7, 0.0);
        let before = z.rng.get_word_pos();
        assert!((0..1000).all(|_| !z.draw()));
        assert_eq!(z.rng.get_word_pos(), before);
    }

    #[test]
    fn stop_signal_goes_off_during_the_last_stop_tick() {
        // stop_ticks = 3: Stops 1 and 2 keep it on, Stop 3 turns it off.
        let mut u = UavStatus::at_base(UavId(0), Cell::new(0, 4), Heading::N);
        u.fail_engine();
        let s = u.state;
        for n in 1..=2 {
            u.accept(s, true, false, 3);
            assert_eq!((u.landed_ticks, u.stop_signal), (n, StopSignal(true)));
        }
        u.accept(s, true, false, 3);
        assert_eq!((u.landed_ticks, u.stop_signal), (3, StopSignal(false)));
        assert!(u.landed);
    }
}
