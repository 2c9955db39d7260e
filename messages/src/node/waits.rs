//! Every wait of the fleet's protocol, in one table: each bound only makes
//! sense against the others (a drone's wait for orders against the
//! world's wait for a Move, a base's resume against the drones' re-sends),
//! so they are read, and their order tested, side by side.
//!
//! | wait | who waits | for what |
//! |---|---|---|
//! | [`RESEND`] ([`resend_for`]) | world | between copies of an open tick's frame |
//! | [`BASE_GONE_GRACE`] | drone (radio) | orders after the last base's token went |
//! | [`BASE_RESUME_WAIT`] | base | the drones' telemetry of its first frame |
//! | [`PRESENCE_WAIT`] | drone | the base's token after its first frame |
//! | [`TELEMETRY_WAIT`] | base (radio) | the telemetry due at a tick |
//! | [`GOAL_WAIT`] | drone | its orders of a tick |
//! | [`LINGER`] | world | peers, after the last frame |
//! | [`MOVE_WAIT`] | world | a live drone's Move of a tick |
//! | [`WORLD_RESUME_WAIT`] | world (resumed) | the peers that were online |
//! | [`WORLD_WAIT`] | base, drone | a world whose token went |
//! | [`START_TIMEOUT`] | world | every process, before tick 0 |
//!
//! A fleet of more than 266 UAVs waits longer for each message
//! ([`slowdown`], [`scaled`]): the base's resume and telemetry waits, a
//! drone's wait for its orders, the world's wait for a Move, and the lease.

use std::time::Duration;

/// How often a frame is re-published while its tick is open. Long against
/// a lockstep tick on loopback (about a millisecond), so it costs nothing
/// when no message is lost; short against the lease, so a message lost
/// while a link was down costs at most this much.
pub const RESEND: Duration = Duration::from_millis(100);

/// Time a UAV adds to a lockstep tick on 2 cores at least, and so to the
/// re-send period of a large fleet: 256 UAVs tick at p50 64 ms and p99
/// 90-190 ms here.
pub const RESEND_PER_UAV: Duration = Duration::from_micros(1500);

/// The re-send period of a fleet of `uavs`: [`RESEND`], or
/// [`RESEND_PER_UAV`] a UAV where that is longer (from 67 UAVs). A copy
/// sent before a tick could have closed is only load: every drone answers
/// it again, which slowed the tick, which brought more copies; 400 UAVs
/// ran at 0.6 ticks/s and heard 346 kB a tick with copies every 100 ms,
/// 5.7 and 25 kB with one every 600 ms. Fixed by the fleet's size, not by
/// the last tick's length: a lost message lengthens a tick, and a period
/// that followed would put off the copy that makes up for it.
pub fn resend_for(uavs: u16) -> Duration {
    RESEND.max(RESEND_PER_UAV * u32::from(uavs))
}

/// How many times longer than a small fleet's a large fleet's waits for
/// a message are: 1 up to 266 UAVs, then half as fast as [`resend_for`]
/// grows (3 at 400, 7 at 1024). Every process knows the fleet's size, so all scale alike and
/// keep the order the protocol needs. The waits are bounds on a tick that
/// takes milliseconds; on 2 cores 1024 UAVs tick at p50 0.4 s and p99
/// 0.9 s, and a start-up takes a minute, against which a 1 s resume wait
/// lost telemetry of the first frame, a 2 s wait for orders ran out, and
/// a 1 s lease lost links to the start-up's load. Only a frozen peer is
/// noticed later for it (a killed one closes its sockets).
pub fn slowdown(uavs: u16) -> u32 {
    (resend_for(uavs).as_millis() / (2 * RESEND.as_millis())).max(1) as u32
}

/// `wait` for a fleet of `uavs`: see [`slowdown`].
pub fn scaled(wait: Duration, uavs: u16) -> Duration {
    wait * slowdown(uavs)
}

/// How long after the last base's token goes away a drone that does not
/// allocate for itself (over the emulated radio) still waits for its
/// orders before it flies on without them. A base and a world stopped
/// together (a host going down) lose their tokens a few ms apart, in either
/// order: a drone that moved at once on the base's loss would send a Move
/// decided without orders to a world that will resume that tick, and break
/// lockstep. Short against a tick without the base (the drone flies on
/// after it), long against the spread of two tokens' loss (3-13 ms). A
/// drone that allocates needs no grace: it acts only on the telemetry of
/// every drone, which only a live world relays.
pub const BASE_GONE_GRACE: Duration = Duration::from_millis(300);

/// How long a starting base waits for the UAVs' telemetry of its first
/// frame. The UAVs publish it on every copy of a frame, and the world
/// re-sends frames every [`RESEND`], so a few hundred ms is plenty; after
/// it the UAVs that said nothing start with no goal.
pub const BASE_RESUME_WAIT: Duration = Duration::from_millis(1000);

/// How long after its first frame a drone that has heard nothing of the
/// base's token still assumes it is there. Zenoh delivers the tokens
/// already declared (history) within milliseconds of a link coming up; a
/// frame can beat them, and moving without the base's orders then would
/// break lockstep. Counted from the first frame, not from start-up: in a
/// large fleet on 2 cores the world waits tens of seconds for every link,
/// and a drone's link to the base may come up just after its first frame.
pub const PRESENCE_WAIT: Duration = Duration::from_secs(1);

/// With a radio: how long the base waits for the telemetry due at a tick
/// before it allocates without it. Shorter than a UAV's wait for its orders
/// ([`GOAL_WAIT`]), so a late message costs one slow tick, not a drone
/// flying on without its orders; long against a TCP retransmission over a
/// lossy link (`--netns`), which is what it waits out in practice.
pub const TELEMETRY_WAIT: Duration = Duration::from_millis(1500);

/// How long a drone whose base is alive waits for its orders of a tick
/// before it flies on with its last goal. Shorter than the world's
/// per-tick bound ([`MOVE_WAIT`]), so a stuck base costs the fleet one slow
/// tick and not a held UAV.
pub const GOAL_WAIT: Duration = Duration::from_secs(2);

/// After the last frame, how long the world re-sends it while peers are
/// still up.
pub const LINGER: Duration = Duration::from_secs(2);

/// Lockstep: how long a live UAV may take to send a valid Move before it
/// holds for that tick. A frozen process loses its token after about one
/// lease (1 s), so this only bounds a live but stuck agent.
pub const MOVE_WAIT: Duration = Duration::from_secs(5);

/// How long a world resumed from its log waits for the base and the UAVs
/// that were online before it re-opens its tick without them. Their tokens
/// come with the subscription's history, within milliseconds when they are
/// up; a peer that is down too is not waited for long.
pub const WORLD_RESUME_WAIT: Duration = Duration::from_secs(5);

/// How long the base or a drone waits for a world whose token has gone
/// away before it stops (each keeps its memory meanwhile): a world restarts
/// from its log in about a second; past this bound it is not coming back,
/// and a process without a world has nothing to do. One bound for both, so
/// that neither gives up on a restarting world before the other.
pub const WORLD_WAIT: Duration = Duration::from_secs(30);

/// How long the world waits for the base and every UAV before tick 0:
/// 50 debug-built agent processes starting on 2 cores take several seconds.
pub const START_TIMEOUT: Duration = Duration::from_secs(60);

/// How often a process offers its [`super::Node::view`] at most: a browser
/// redraws ten times a second.
pub const VIEW_EVERY: Duration = Duration::from_millis(100);

/// How often a recorded world or base sends its batch of states at most
/// (and at the latest, after [`RECORD_BATCH`] states): as often as its
/// view, so a live recorder is as far behind as a live view.
pub const RECORD_EVERY: Duration = VIEW_EVERY;

/// The most states in one batch for a recorder.
pub const RECORD_BATCH: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    /// Each `a < b` below is a reason written in a doc above; a change of
    /// one wait that breaks it breaks the protocol, not just this test.
    #[test]
    fn the_waits_keep_the_order_the_protocol_needs() {
        let order = [
            ("RESEND", RESEND),
            ("BASE_GONE_GRACE", BASE_GONE_GRACE),
            ("BASE_RESUME_WAIT", BASE_RESUME_WAIT),
            ("TELEMETRY_WAIT", TELEMETRY_WAIT),
            ("GOAL_WAIT", GOAL_WAIT),
            ("MOVE_WAIT", MOVE_WAIT),
            ("WORLD_WAIT", WORLD_WAIT),
            ("START_TIMEOUT", START_TIMEOUT),
        ];
        for w in order.windows(2) {
            assert!(
                w[0].1 < w[1].1,
                "{} must be shorter than {}",
                w[0].0,
                w[1].0
            );
        }
        // A starting base hears the drones' re-sends several times over.
        assert!(BASE_RESUME_WAIT >= 5 * RESEND);
        // A drone waits for a silent base longer than it assumes an unheard
        // one is there, and less than the world waits for its Move.
        assert!(PRESENCE_WAIT < GOAL_WAIT && GOAL_WAIT < MOVE_WAIT);
        // A resumed world waits for its peers no longer than for a Move, and
        // they wait for it far longer than it takes to come back.
        assert!(WORLD_RESUME_WAIT <= MOVE_WAIT && WORLD_RESUME_WAIT < WORLD_WAIT);
        // The world lingers long enough to re-send its last frame.
        assert!(LINGER >= 10 * RESEND && LINGER < MOVE_WAIT);
        assert!(VIEW_EVERY <= RESEND);
    }

    #[test]
    fn a_large_fleet_is_sent_copies_less_often_but_within_a_drones_wait() {
        assert_eq!(resend_for(1), RESEND);
        assert_eq!(resend_for(66), RESEND);
        assert_eq!(resend_for(400), Duration::from_millis(600));
        // The largest fleet still gets a copy before a drone gives up on
        // its orders.
        assert!(resend_for(crate::model::types::UavId::MAX_FLEET) < GOAL_WAIT);
        // The waits are a small fleet's up to 266 UAVs, and scale alike.
        assert_eq!(scaled(GOAL_WAIT, 266), GOAL_WAIT);
        assert_eq!(slowdown(267), 2);
        assert_eq!(slowdown(400), 3);
        assert_eq!(slowdown(crate::model::types::UavId::MAX_FLEET), 7);
        assert!(resend_for(1024) < scaled(GOAL_WAIT, 1024));
    }
}
