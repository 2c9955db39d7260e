//! The drone core under re-sent, early, stale and garbage messages, and
//! with its base gone, with no Zenoh.

use super::*;
use crate::controllers::{ControllerKind, controllers_for};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::{Fire, StopSignal};
use messages::{Heading, Map, UavState, WIRE_VERSION, Water};

const RUN: &str = "u1";
const ME: UavId = UavId(1);

fn node() -> UavNode {
    let ctrl = controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap();
    let mut n = UavNode::new(UavConfig::new(RUN, ME), Agent::new(ctrl));
    n.on_event(Duration::ZERO, Event::Start, &mut Vec::new());
    n
}

fn agent() -> Agent {
    Agent::new(controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap())
}

fn sense(id: u8, x: u8, y: u8, h: Heading) -> UavSense {
    UavSense {
        uav: UavId(id),
        state: UavState {
            cell: Cell::new(x, y),
            heading: h,
            water: Water::FULL,
        },
        stop_signal: StopSignal(false),
        fire: Fire(false),
        landed: false,
        online: true,
    }
}

fn frame(t: u32, me: UavSense) -> WorldTick {
    WorldTick {
        wire_version: WIRE_VERSION,
        tick: Tick(t),
        uavs: vec![sense(0, 0, 4, Heading::N), me],
        burning: Vec::new(),
        fuel: 300,
        done: false,
    }
}

fn ev(n: &mut UavNode, now: Duration, e: Event) -> Vec<Command> {
    let mut out = Vec::new();
    n.on_event(now, e, &mut out);
    out
}

fn sample(n: &mut UavNode, now: Duration, key: String, bytes: Vec<u8>) -> Vec<Command> {
    ev(n, now, Event::Sample { key, bytes })
}

fn give_frame(n: &mut UavNode, now: Duration, f: &WorldTick) -> Vec<Command> {
    sample(n, now, keys::tick(RUN), encode(f))
}

fn give_orders(n: &mut UavNode, now: Duration, t: u32, goal: Cell, on: bool) -> Vec<Command> {
    let g = Goal {
        wire_version: WIRE_VERSION,
        tick: Tick(t),
        uav: ME,
        cell: goal,
    };
    let d = DropWater {
        wire_version: WIRE_VERSION,
        tick: Tick(t),
        uav: ME,
        on,
    };
    let mut out = sample(n, now, keys::goal(RUN, ME), encode(&g));
    out.extend(sample(n, now, keys::drop_water(RUN, ME), encode(&d)));
    out
}

fn base(n: &mut UavNode, now: Duration, present: bool) -> Vec<Command> {
    ev(
        n,
        now,
        Event::Liveliness {
            key: keys::alive_base(RUN),
            present,
        },
    )
}

/// A drone that has heard its base's token at time zero.
fn with_base() -> UavNode {
    let mut n = node();
    base(&mut n, Duration::ZERO, true);
    n
}

/// A drone with its base, given the frame of tick 0 with itself at `me`;
/// also what it did with that frame.
fn first_frame(me: UavSense) -> (UavNode, Vec<Command>) {
    let mut n = with_base();
    let out = give_frame(&mut n, Duration::ZERO, &frame(0, me));
    (n, out)
}

/// The messages of type `T` published on `key`.
fn published<T: serde::de::DeserializeOwned + messages::wire::Versioned>(
    cmds: &[Command],
    key: &str,
) -> Vec<T> {
    cmds.iter()
        .filter_map(|c| match c {
            Command::Publish { key: k, bytes } if k == key => Some(decode(bytes).unwrap()),
            _ => None,
        })
        .collect()
}

fn moves(cmds: &[Command]) -> Vec<Move> {
    published(cmds, &keys::moves(RUN, ME))
}

fn telemetry(cmds: &[Command]) -> Vec<Telemetry> {
    published(cmds, &keys::telemetry(RUN, ME))
}

#[test]
fn the_move_waits_for_both_orders_of_its_tick_and_is_the_agents() {
    let me = sense(1, 0, 4, Heading::N);
    let (mut n, out) = first_frame(me);
    assert!(moves(&out).is_empty());
    // Telemetry of tick 0 goes out with its frame (a starting base waits
    // for it): the goal before tick 0's orders (none).
    let t = telemetry(&out);
    assert_eq!(
        (t[0].tick, t[0].goal, t[0].state),
        (Tick(0), None, me.state)
    );
    // Orders of another tick, or for another UAV, do not count.
    give_orders(&mut n, Duration::ZERO, 5, Cell::new(5, 5), true);
    let other = Goal {
        wire_version: WIRE_VERSION,
        tick: Tick(0),
        uav: UavId(0),
        cell: Cell::new(2, 7),
    };
    sample(&mut n, Duration::ZERO, keys::goal(RUN, ME), encode(&other));
    assert_eq!(n.stats().malformed, 1);
    let goal = Cell::new(2, 7);
    let out = give_orders(&mut n, Duration::ZERO, 0, goal, true);
    let expected = agent().decide(Tick(0), &me, Some(goal), true);
    assert_eq!(moves(&out), vec![expected]);
    assert!(telemetry(&out).is_empty(), "sent with the frame already");
    assert_eq!(n.goal(), (Some(goal), false));
}

#[test]
fn orders_may_come_first_and_a_resent_frame_gets_the_cached_move() {
    let mut n = with_base();
    let goal = Cell::new(6, 6);
    give_orders(&mut n, Duration::ZERO, 0, goal, true);
    let me = sense(1, 0, 4, Heading::N);
    let first = moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me)));
    assert_eq!(first.len(), 1);
    let again = give_frame(&mut n, Duration::from_millis(100), &frame(0, me));
    assert_eq!(moves(&again), first, "the same move, not a second decision");
    assert_eq!(n.stats().moves, 1);
    // Orders of tick 0 again change nothing; a later frame is a new tick.
    assert!(moves(&give_orders(&mut n, Duration::ZERO, 0, goal, true)).is_empty());
    let mut next = me;
    next.state = first[0].next;
    give_frame(&mut n, Duration::ZERO, &frame(1, next));
    // A stale frame of tick 0 is ignored now.
    assert!(moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me))).is_empty());
    let m1 = moves(&give_orders(&mut n, Duration::ZERO, 1, goal, true));
    assert_eq!(m1[0].tick, Tick(1));
}

#[test]
fn a_tick_played_again_after_a_torn_log_gets_its_cached_move() {
    let mut n = with_base();
    let goal = Cell::new(6, 6);
    let me = sense(1, 0, 4, Heading::N);
    give_orders(&mut n, Duration::ZERO, 0, goal, true);
    let m0 = moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me)));
    let mut next = me;
    next.state = m0[0].next;
    give_orders(&mut n, Duration::ZERO, 1, goal, true);
    let m1 = moves(&give_frame(&mut n, Duration::ZERO, &frame(1, next)));
    assert_eq!((m0.len(), m1.len()), (1, 1));
    // The world lost its record of tick 0 and plays it again: tick 0's
    // Move, then tick 1's, and nothing is decided twice.
    assert_eq!(
        moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me))),
        m0
    );
    assert_eq!(
        moves(&give_frame(&mut n, Duration::ZERO, &frame(1, next))),
        m1
    );
    assert_eq!(n.stats().moves, 2);
    // Two ticks behind is no log's loss: ignored.
    let mut after = next;
    after.state = m1[0].next;
    give_orders(&mut n, Duration::ZERO, 2, goal, true);
    assert_eq!(
        moves(&give_frame(&mut n, Duration::ZERO, &frame(2, after))).len(),
        1
    );
    assert!(moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me))).is_empty());
}

#[test]
fn with_the_base_gone_the_drone_keeps_its_last_goal() {
    let mut n = with_base();
    let mut a = agent();
    let goal = Cell::new(6, 6);
    let me = sense(1, 0, 4, Heading::N);
    give_frame(&mut n, Duration::ZERO, &frame(0, me));
    let m0 = moves(&give_orders(&mut n, Duration::ZERO, 0, goal, true));
    assert_eq!(m0[0], a.decide(Tick(0), &me, Some(goal), true));
    // Base waiting for tick 1; then its token goes away: move once the
    // grace is over (the world did not go with it).
    let mut s1 = me;
    s1.state = m0[0].next;
    assert!(moves(&give_frame(&mut n, Duration::ZERO, &frame(1, s1))).is_empty());
    let out = base(&mut n, Duration::ZERO, false);
    assert!(moves(&out).is_empty());
    assert!(out.contains(&Command::SetTimer {
        at: BASE_GONE_GRACE
    }));
    assert!(moves(&ev(&mut n, BASE_GONE_GRACE / 2, Event::Timer)).is_empty());
    let m1 = moves(&ev(&mut n, BASE_GONE_GRACE, Event::Timer));
    assert_eq!(m1[0], a.decide(Tick(1), &s1, Some(goal), true));
    // Tick 2 with no base: the frame alone.
    let mut s2 = s1;
    s2.state = m1[0].next;
    let m2 = moves(&give_frame(&mut n, BASE_GONE_GRACE, &frame(2, s2)));
    assert_eq!(m2[0], a.decide(Tick(2), &s2, Some(goal), true));
    assert_eq!(n.stats().without_orders, 2);
    // The base is back: orders are awaited again.
    base(&mut n, Duration::ZERO, true);
    let mut s3 = s2;
    s3.state = m2[0].next;
    let out = give_frame(&mut n, Duration::ZERO, &frame(3, s3));
    assert!(moves(&out).is_empty());
    // The re-sent frame brings the telemetry a starting base waits for.
    let out = give_frame(&mut n, Duration::from_millis(100), &frame(3, s3));
    let t = telemetry(&out);
    assert_eq!((t[0].tick, t[0].goal), (Tick(3), Some(goal)));
}

#[test]
fn a_silent_base_is_waited_for_at_most_goal_wait() {
    let me = sense(1, 0, 4, Heading::N);
    let (mut n, out) = first_frame(me);
    assert!(out.iter().any(|c| matches!(c, Command::SetTimer { .. })));
    assert!(moves(&ev(&mut n, GOAL_WAIT / 2, Event::Timer)).is_empty());
    let m = moves(&ev(&mut n, GOAL_WAIT, Event::Timer));
    assert_eq!(m[0], agent().decide(Tick(0), &me, None, false));
}

#[test]
fn before_the_bases_token_is_heard_it_is_assumed_for_a_while() {
    let mut n = node();
    let me = sense(1, 0, 4, Heading::N);
    assert!(moves(&give_frame(&mut n, Duration::ZERO, &frame(0, me))).is_empty());
    // The token arrives late, then the orders: lockstep holds.
    base(&mut n, Duration::from_millis(20), true);
    let m = moves(&give_orders(
        &mut n,
        Duration::from_millis(30),
        0,
        Cell::new(2, 7),
        true,
    ));
    assert_eq!(m.len(), 1);
    // A drone that never hears of a base moves on its own after the wait.
    let mut lone = node();
    give_frame(&mut lone, Duration::ZERO, &frame(0, me));
    assert!(moves(&ev(&mut lone, PRESENCE_WAIT / 2, Event::Timer)).is_empty());
    assert_eq!(moves(&ev(&mut lone, PRESENCE_WAIT, Event::Timer)).len(), 1);
    // The wait counts from the first frame: a large fleet's world may open
    // tick 0 long after a drone started.
    let mut late = node();
    let first = Duration::from_secs(30);
    give_frame(&mut late, first, &frame(0, me));
    let half = first + PRESENCE_WAIT / 2;
    assert!(moves(&ev(&mut late, half, Event::Timer)).is_empty());
    base(&mut late, half, true);
    let m = moves(&give_orders(&mut late, half, 0, Cell::new(2, 7), true));
    assert_eq!(m.len(), 1, "moved with its orders");
    assert_eq!(late.stats().without_orders, 0);
}

#[test]
fn entering_the_goal_is_reported_and_a_new_cell_clears_it() {
    // At (1,4) heading N with the goal (1,5) straight ahead.
    let me = sense(1, 1, 4, Heading::N);
    let (mut n, _) = first_frame(me);
    let m = moves(&give_orders(
        &mut n,
        Duration::ZERO,
        0,
        Cell::new(1, 5),
        true,
    ));
    assert_eq!(m[0].next.cell, Cell::new(1, 5));
    assert_eq!(n.goal(), (Some(Cell::new(1, 5)), true));
    let mut s1 = me;
    s1.state = m[0].next;
    give_frame(&mut n, Duration::ZERO, &frame(1, s1));
    let t = telemetry(&give_frame(&mut n, Duration::ZERO, &frame(1, s1)));
    assert!(t[0].entered_goal);
    give_orders(&mut n, Duration::ZERO, 1, Cell::new(1, 5), true);
    assert!(n.goal().1, "the same cell again is no new assignment");
    let mut s2 = s1;
    s2.state = moves(&give_frame(&mut n, Duration::ZERO, &frame(1, s1)))[0].next;
    give_frame(&mut n, Duration::ZERO, &frame(2, s2));
    give_orders(&mut n, Duration::ZERO, 2, Cell::new(8, 8), true);
    assert_eq!(n.goal(), (Some(Cell::new(8, 8)), false));
}

#[test]
fn garbage_on_every_key_is_counted_and_the_last_frame_finishes() {
    let mut n = node();
    for key in [
        keys::tick(RUN),
        keys::goal(RUN, ME),
        keys::drop_water(RUN, ME),
    ] {
        for bytes in [vec![], vec![0xff; 5], vec![2, 0, 9, 9, 9, 9, 9, 9]] {
            assert!(moves(&sample(&mut n, Duration::ZERO, key.clone(), bytes)).is_empty());
        }
    }
    assert_eq!(n.stats().malformed, 9);
    // A frame of a fleet too small to hold this UAV.
    let mut f = frame(0, sense(1, 0, 4, Heading::N));
    f.uavs.truncate(1);
    give_frame(&mut n, Duration::ZERO, &f);
    assert_eq!(n.stats().malformed, 10);
    let mut done = frame(7, sense(1, 0, 4, Heading::N));
    done.done = true;
    assert!(give_frame(&mut n, Duration::ZERO, &done).contains(&Command::Finish));
}

#[test]
fn run_args_round_trip_through_the_parser() {
    use crate::cli::RunArgs;
    use messages::node::process::parse_flags;
    let a = RunArgs {
        process: messages::node::process::ProcessArgs::launched(
            "r-3",
            "S2",
            4,
            Some("/tmp/r.toml".into()),
        ),
        id: 2,
        controller: ControllerKind::Rh,
        controllers: Some("/tmp/c.bin".into()),
    };
    assert_eq!(parse_flags::<RunArgs>(a.to_args()).unwrap(), a);
    let bad = RunArgs { id: 4, ..a.clone() };
    assert!(bad.node().unwrap_err().contains("--id 4"));
    let fast = ["--run", "r", "--id", "0", "--controller", "fast"];
    let err = parse_flags::<RunArgs>(fast.map(String::from)).unwrap_err();
    assert!(err.to_string().contains("'fast'"), "{err}");
}

fn radio_node(radio: messages::radio::Radio) -> UavNode {
    let ctrl = controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap();
    let mut cfg = UavConfig::new(RUN, ME);
    cfg.radio = Some(
        radio
            .resolved(1)
            .link_model(Map::default_map().base(), "test")
            .unwrap(),
    );
    let mut n = UavNode::new(cfg, Agent::new(ctrl));
    n.on_event(Duration::ZERO, Event::Start, &mut Vec::new());
    base(&mut n, Duration::ZERO, true);
    n
}

#[test]
fn over_a_radio_with_latency_the_drone_acts_on_the_orders_of_the_tick_before() {
    use messages::radio::{Latency, Radio};
    let mut n = radio_node(Radio {
        latency: Latency {
            fixed: 1,
            jitter: 0,
        },
        ..Radio::perfect()
    });
    let me = sense(1, 0, 4, Heading::N);
    // Telemetry goes out on the frame, before any orders: the base needs it.
    let out = give_frame(&mut n, Duration::ZERO, &frame(0, me));
    assert_eq!(telemetry(&out).len(), 1);
    assert!(
        moves(&out).is_empty(),
        "the orders of tick 0 are waited for"
    );
    let first = Cell::new(2, 7);
    let out = give_orders(&mut n, Duration::ZERO, 0, first, true);
    // ...but not used: they arrive at tick 1.
    assert_eq!(moves(&out), vec![agent().decide(Tick(0), &me, None, false)]);
    let out = give_frame(&mut n, Duration::ZERO, &frame(1, me));
    assert!(moves(&out).is_empty());
    let out = give_orders(&mut n, Duration::ZERO, 1, Cell::new(7, 7), false);
    assert_eq!(
        moves(&out),
        vec![agent().decide(Tick(1), &me, Some(first), true)]
    );
    // A re-sent frame gets the move again, and both ticks' telemetry.
    let out = give_frame(&mut n, Duration::ZERO, &frame(1, me));
    assert_eq!(moves(&out).len(), 1);
    let ticks: Vec<u32> = telemetry(&out).iter().map(|t| t.tick.0).collect();
    assert_eq!(ticks, vec![0, 1]);
    let r = n.radio_report().unwrap();
    assert_eq!((r.down.sent, r.down.delivered, r.down.late), (4, 4, 4));
}

#[test]
fn over_a_radio_an_order_lost_in_an_outage_is_never_used() {
    use messages::radio::{Outage, Radio, Ways};
    let mut n = radio_node(Radio {
        outages: vec![Outage {
            from: 1,
            to: 1,
            uav: Some(ME.0),
            ways: Ways::Down,
        }],
        ..Radio::perfect()
    });
    let me = sense(1, 0, 4, Heading::N);
    let a = Cell::new(2, 7);
    give_frame(&mut n, Duration::ZERO, &frame(0, me));
    give_orders(&mut n, Duration::ZERO, 0, a, false);
    give_frame(&mut n, Duration::ZERO, &frame(1, me));
    // Lost, but still waited for (it keeps the base in step), then not used.
    let out = give_orders(&mut n, Duration::ZERO, 1, Cell::new(7, 7), true);
    assert_eq!(
        moves(&out),
        vec![agent().decide(Tick(1), &me, Some(a), false)]
    );
    assert_eq!(n.goal().0, Some(a));
    let r = n.radio_report().unwrap();
    assert_eq!((r.down.sent, r.down.lost_outage), (4, 2));
    // Orders far ahead of the frames, or of another drone, are refused.
    give_orders(&mut n, Duration::ZERO, 9, Cell::new(7, 7), true);
    assert_eq!(n.stats().malformed, 2);
}

#[test]
fn with_the_world_gone_the_drone_decides_nothing_and_waits_bounded() {
    let me = sense(1, 0, 4, Heading::N);
    let (mut n, _) = first_frame(me);
    let world = |n: &mut UavNode, now, present| {
        ev(
            n,
            now,
            Event::Liveliness {
                key: keys::alive_world(RUN),
                present,
            },
        )
    };
    // The world and the base go (in either order): no Move without
    // orders for a world that will ask again, however long it takes.
    world(&mut n, Duration::from_millis(5), false);
    assert!(moves(&base(&mut n, Duration::from_millis(8), false)).is_empty());
    assert!(moves(&ev(&mut n, GOAL_WAIT * 2, Event::Timer)).is_empty());
    assert_eq!(n.stats().without_orders, 0);
    // Both come back; the re-sent frame gets its orders and the Move.
    let back = GOAL_WAIT * 3;
    world(&mut n, back, true);
    base(&mut n, back, true);
    give_frame(&mut n, back, &frame(0, me));
    let o = give_orders(&mut n, back, 0, Cell::new(2, 7), true);
    let m = moves(&o);
    assert_eq!(
        m[0],
        agent().decide(Tick(0), &me, Some(Cell::new(2, 7)), true)
    );
    assert_eq!(n.stats().world_lost, 1);
    assert_eq!(
        n.stats().world_wait_ms,
        (back - Duration::from_millis(5)).as_millis() as u64
    );
    // A world that never comes back: the drone stops after `world_wait`.
    let mut lone = node();
    world(&mut lone, Duration::ZERO, false);
    let out = ev(&mut lone, WORLD_WAIT, Event::Timer);
    assert!(out.contains(&Command::Finish), "{out:?}");
}
