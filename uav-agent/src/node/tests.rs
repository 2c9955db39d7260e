//! The drone core under re-sent, early and stale messages, and with its
//! base or world gone, with no Zenoh.

use super::*;
use crate::controllers::{ControllerKind, controllers_for};
use messages::node::{Effect, Hosted};
use messages::wire::world_to_all::{Fire, StopSignal};
use messages::{Heading, Map, UavState, WIRE_VERSION, Water};

const ME: UavId = UavId(1);

type Ev = Event<UavInput, UavTimer>;

fn node() -> UavNode {
    let ctrl = controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap();
    let mut n = UavNode::new(UavConfig::new(ME, 3), Agent::new(ctrl));
    n.on_event(Duration::ZERO, Event::Start, &mut Vec::new());
    n
}

fn agent() -> Agent {
    Agent::new(controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap())
}

fn sense(id: u16, x: u8, y: u8, h: Heading) -> UavSense {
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

fn ev(n: &mut UavNode, now: Duration, e: Ev) -> Out {
    let mut out = Vec::new();
    n.on_event(now, e, &mut out);
    out
}

fn timer(n: &mut UavNode, now: Duration, t: UavTimer) -> Out {
    ev(n, now, Event::Timer(t))
}

/// This drone's part of frame `f`, as the world sends it.
fn give_frame(n: &mut UavNode, now: Duration, f: &WorldTick) -> Out {
    let mine = f.of_uav(ME).expect("a frame of a fleet holding this drone");
    ev(n, now, Event::Input(UavInput::Tick(mine)))
}

/// The whole frame `f`, as the world relays it while no base is up.
fn give_whole(n: &mut UavNode, now: Duration, f: &WorldTick) -> Out {
    ev(n, now, Event::Input(UavInput::Frame(Arc::new(f.clone()))))
}

/// The orders of tick `t` for `uav`, as a replica sends them.
fn orders_for(uav: UavId, t: u32, goal: Cell, drop_water: bool) -> Orders {
    Orders {
        wire_version: WIRE_VERSION,
        tick: Tick(t),
        uav,
        goal,
        drop_water,
    }
}

fn give_orders(n: &mut UavNode, now: Duration, t: u32, goal: Cell, on: bool) -> Out {
    let o = orders_for(ME, t, goal, on);
    ev(n, now, Event::Input(UavInput::Orders(0, o)))
}

fn peer(n: &mut UavNode, now: Duration, peer: Peer, present: bool) -> Out {
    ev(n, now, Event::Peer { peer, present })
}

fn base(n: &mut UavNode, now: Duration, present: bool) -> Out {
    peer(n, now, Peer::Base(0), present)
}

fn world(n: &mut UavNode, now: Duration, present: bool) -> Out {
    peer(n, now, Peer::World, present)
}

/// A drone that has heard its base's token at time zero.
fn with_base() -> UavNode {
    let mut n = node();
    base(&mut n, Duration::ZERO, true);
    n
}

/// A drone with its base, given the frame of tick 0 with itself at `me`;
/// also what it did with that frame.
fn first_frame(me: UavSense) -> (UavNode, Out) {
    let mut n = with_base();
    let out = give_frame(&mut n, Duration::ZERO, &frame(0, me));
    (n, out)
}

/// The messages of one kind among the commands, in order.
fn sent<T>(cmds: &Out, pick: impl Fn(&Msg) -> Option<T>) -> Vec<T> {
    cmds.iter()
        .filter_map(|c| c.sent().and_then(&pick))
        .collect()
}

fn moves(cmds: &Out) -> Vec<Move> {
    sent(cmds, |m| if let Msg::Move(m) = m { Some(*m) } else { None })
}

fn telemetry(cmds: &Out) -> Vec<Telemetry> {
    sent(cmds, |m| {
        if let Msg::Telemetry(t) = m {
            Some(*t)
        } else {
            None
        }
    })
}

fn set(t: UavTimer, at: Duration) -> Command<UavTimer> {
    Command::SetTimer(t, at)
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
    let other = orders_for(UavId(0), 0, Cell::new(2, 7), true);
    ev(
        &mut n,
        Duration::ZERO,
        Event::Input(UavInput::Orders(0, other)),
    );
    assert_eq!(n.stats().malformed, 1);
    let goal = Cell::new(2, 7);
    let out = give_orders(&mut n, Duration::ZERO, 0, goal, true);
    let expected = agent().decide(Tick(0), &me, Some(goal), true);
    assert_eq!(moves(&out), vec![expected]);
    assert!(telemetry(&out).is_empty(), "sent with the frame already");
    // Answered: the wait for orders is over.
    assert!(out.contains(&Command::CancelTimer(UavTimer::GoalWait)));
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
    assert_eq!(out, vec![set(UavTimer::BaseGrace, BASE_GONE_GRACE)]);
    let m1 = moves(&timer(&mut n, BASE_GONE_GRACE, UavTimer::BaseGrace));
    assert_eq!(m1[0], a.decide(Tick(1), &s1, Some(goal), true));
    // Tick 2 with no base: the frame alone.
    let mut s2 = s1;
    s2.state = m1[0].next;
    let m2 = moves(&give_frame(&mut n, BASE_GONE_GRACE, &frame(2, s2)));
    assert_eq!(m2[0], a.decide(Tick(2), &s2, Some(goal), true));
    assert_eq!(n.stats().without_orders, 2);
    // The base is back: orders are awaited again.
    let out = base(&mut n, Duration::ZERO, true);
    assert!(out.contains(&Command::CancelTimer(UavTimer::BaseGrace)));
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
    assert!(out.contains(&set(UavTimer::GoalWait, GOAL_WAIT)));
    // The base heard before the frame: no presence wait.
    assert!(!out.contains(&set(UavTimer::PresenceWait, PRESENCE_WAIT)));
    let m = moves(&timer(&mut n, GOAL_WAIT, UavTimer::GoalWait));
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
    let out = give_frame(&mut lone, Duration::ZERO, &frame(0, me));
    assert!(out.contains(&set(UavTimer::PresenceWait, PRESENCE_WAIT)));
    let out = timer(&mut lone, PRESENCE_WAIT, UavTimer::PresenceWait);
    assert_eq!(moves(&out).len(), 1);
    // The wait counts from the first frame: a large fleet's world may open
    // tick 0 long after a drone started.
    let mut late = node();
    let first = Duration::from_secs(30);
    let out = give_frame(&mut late, first, &frame(0, me));
    assert!(out.contains(&set(UavTimer::PresenceWait, first + PRESENCE_WAIT)));
    let half = first + PRESENCE_WAIT / 2;
    let out = base(&mut late, half, true);
    assert_eq!(out, vec![Command::CancelTimer(UavTimer::PresenceWait)]);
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
fn frames_without_this_uav_are_counted_and_the_last_frame_finishes() {
    let mut n = node();
    // Another UAV's part of a frame, on this drone's topic.
    let f = frame(0, sense(1, 0, 4, Heading::N));
    let other = f.of_uav(UavId(0)).unwrap();
    assert!(ev(&mut n, Duration::ZERO, Event::Input(UavInput::Tick(other))).is_empty());
    assert_eq!(n.stats().malformed, 1);
    // A whole frame of a fleet too small to hold this UAV.
    let mut f = frame(0, sense(1, 0, 4, Heading::N));
    f.uavs.truncate(1);
    assert!(give_whole(&mut n, Duration::ZERO, &f).is_empty());
    assert_eq!(n.stats().malformed, 2);
    // One whose slot of this UAV holds another.
    let f = frame(0, sense(0, 0, 4, Heading::N));
    assert!(give_whole(&mut n, Duration::ZERO, &f).is_empty());
    assert_eq!(n.stats().malformed, 3);
    let mut done = frame(7, sense(1, 0, 4, Heading::N));
    done.done = true;
    let out = give_frame(&mut n, Duration::ZERO, &done);
    assert_eq!(out.last(), Some(&Command::finish()));
    assert!(
        give_frame(
            &mut n,
            Duration::ZERO,
            &frame(8, sense(1, 0, 4, Heading::N))
        )
        .is_empty()
    );
}

#[test]
fn run_args_round_trip_through_the_parser() {
    use crate::cli::RunArgs;
    use fleet_runtime::process::parse_flags;
    let a = RunArgs {
        process: fleet_runtime::process::ProcessArgs::launched(
            "r-3",
            "S2",
            4,
            Some("/tmp/r.toml".into()),
        ),
        id: 2,
        controller: ControllerKind::Rh,
        mode: base_station::Mode::NonSync,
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
    let mut cfg = UavConfig::new(ME, 3);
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
    // Orders far ahead of the frames, or of another drone, are refused:
    // one message, counted once.
    give_orders(&mut n, Duration::ZERO, 9, Cell::new(7, 7), true);
    assert_eq!(n.stats().malformed, 1);
}

#[test]
fn with_the_world_gone_the_drone_decides_nothing_and_waits_bounded() {
    let me = sense(1, 0, 4, Heading::N);
    let (mut n, _) = first_frame(me);
    // The world and the base go (in either order): no Move without
    // orders for a world that will ask again, however long it takes.
    let gone = Duration::from_millis(5);
    let out = world(&mut n, gone, false);
    assert_eq!(out, vec![set(UavTimer::WorldWait, gone + WORLD_WAIT)]);
    let base_gone = Duration::from_millis(8);
    assert!(moves(&base(&mut n, base_gone, false)).is_empty());
    let grace_over = base_gone + BASE_GONE_GRACE;
    assert!(moves(&timer(&mut n, grace_over, UavTimer::BaseGrace)).is_empty());
    assert!(moves(&timer(&mut n, GOAL_WAIT, UavTimer::GoalWait)).is_empty());
    assert_eq!(n.stats().without_orders, 0);
    // Both come back; the re-sent frame gets its orders and the Move. The
    // waits for orders start again, the base's grace with them.
    let back = GOAL_WAIT * 3;
    let out = world(&mut n, back, true);
    assert_eq!(
        out,
        vec![
            Command::CancelTimer(UavTimer::WorldWait),
            set(UavTimer::GoalWait, back + GOAL_WAIT),
            set(UavTimer::BaseGrace, back + BASE_GONE_GRACE),
        ]
    );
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
    let out = timer(&mut lone, WORLD_WAIT, UavTimer::WorldWait);
    assert_eq!(out.last(), Some(&Command::finish()), "{out:?}");
    assert_eq!(lone.stats().world_wait_ms, ms(WORLD_WAIT));
}

#[test]
fn the_drone_takes_its_frames_and_its_own_orders_only() {
    let n = node();
    let w = n.wiring();
    assert_eq!(w.token, Peer::Uav(ME));
    assert_eq!(w.watches, Watch::WorldAndBase);
    assert_eq!(w.announce_after, Some(Watch::Base));
    // No allocator (as over the radio): nothing relayed either.
    let relayed = [Sub::Relayed, Sub::One(Topic::RelayedTick)];
    assert!(relayed.iter().all(|s| !w.subs.contains(s)));
    let subs = allocating().wiring().subs;
    assert!(relayed.iter().all(|s| subs.contains(s)));
    let subs = w.subs;
    let hears = |t: Topic| subs.iter().any(|s| s.matches(t));
    assert!(hears(Topic::UavTick(ME)) && hears(Topic::Orders(ME, 0)));
    assert!(hears(Topic::Orders(ME, 7)));
    // Neither the whole frame the bases get nor another drone's part.
    assert!(!hears(Topic::Tick) && !hears(Topic::UavTick(UavId(0))));
    assert!(!hears(Topic::Orders(UavId(0), 0)) && !hears(Topic::Move(ME)));
    let f = Arc::new(frame(0, sense(1, 0, 4, Heading::N)));
    let mine = f.of_uav(ME).unwrap();
    let got = UavInput::accept(Topic::UavTick(ME), Msg::UavTick(mine));
    assert_eq!(got, Some(UavInput::Tick(mine)));
    let got = UavInput::accept(Topic::RelayedTick, Msg::RelayedFrame(Arc::clone(&f)));
    assert_eq!(got, Some(UavInput::Frame(Arc::clone(&f))));
    assert_eq!(UavInput::accept(Topic::Tick, Msg::Frame(f)), None);
    let mv = agent().decide(Tick(0), &sense(1, 0, 4, Heading::N), None, false);
    assert_eq!(UavInput::accept(Topic::Move(ME), Msg::Move(mv)), None);
}

/// Under a Host the waits run by name: the earliest one set is the one that
/// fires, and a wait that is over is not left behind.
#[test]
fn under_a_host_each_wait_fires_by_name() {
    use messages::node::{Effect, Host};
    let mut h = Host::new(node());
    let mut fx = Vec::new();
    let me = sense(1, 0, 4, Heading::N);
    h.peer(Duration::ZERO, Peer::Base(0), true, &mut fx);
    let mine = frame(0, me).of_uav(ME).unwrap();
    h.message(
        Duration::ZERO,
        Topic::UavTick(ME),
        Msg::UavTick(mine),
        &mut fx,
    );
    assert_eq!(h.next_timer(), Some((GOAL_WAIT, UavTimer::GoalWait)));
    let gone = Duration::from_millis(40);
    h.peer(gone, Peer::Base(0), false, &mut fx);
    let grace_over = gone + BASE_GONE_GRACE;
    assert_eq!(h.next_timer(), Some((grace_over, UavTimer::BaseGrace)));
    fx.clear();
    h.fire(grace_over, &mut fx);
    let sent: Vec<&Msg> = fx
        .iter()
        .filter_map(|e| match e {
            Effect::Send(m) => Some(m),
            _ => None,
        })
        .collect();
    let mv = agent().decide(Tick(0), &me, None, false);
    assert_eq!(sent.first(), Some(&&Msg::Move(mv)));
    assert_eq!(h.next_timer(), None, "the wait for orders is over");
}

/// A drone that allocates for itself when it hears no base.
fn allocating() -> UavNode {
    let ctrl = controllers_for(&Map::default_map(), ControllerKind::Whole).unwrap();
    let mut cfg = UavConfig::new(ME, 3);
    cfg.allocator = Some(Allocator {
        map: Map::default_map(),
        mode: base_station::Mode::Sync,
    });
    let mut n = UavNode::new(cfg, Agent::new(ctrl));
    n.on_event(Duration::ZERO, Event::Start, &mut Vec::new());
    base(&mut n, Duration::ZERO, true);
    n
}

fn burning(mut f: WorldTick) -> WorldTick {
    use messages::Intensity;
    use messages::wire::world_to_all::Burning;
    f.burning = vec![
        Burning {
            cell: Cell::new(6, 6),
            intensity: Intensity::High,
        },
        Burning {
            cell: Cell::new(2, 7),
            intensity: Intensity::Medium,
        },
    ];
    f
}

/// This drone's failover line: from the frame of `tick` on, `to`.
fn handed(tick: u32, from: Allocating, to: Allocating) -> Vec<FailoverLine> {
    vec![FailoverLine {
        uav: ME.0,
        tick,
        from,
        to,
    }]
}

/// The failover lines among `out`.
fn said(out: &Out) -> Vec<FailoverLine> {
    effects(out)
        .iter()
        .filter_map(|e| match e {
            Effect::Stdout(l) => serde_json::from_str(l).ok(),
            _ => None,
        })
        .collect()
}

fn effects(out: &Out) -> Vec<&Effect> {
    out.iter()
        .filter_map(|c| match c {
            Command::Do(e) => Some(e),
            _ => None,
        })
        .collect()
}

#[test]
fn with_no_base_heard_the_drones_allocate_as_the_base_would() {
    let mut n = allocating();
    let mut oracle = base_station::Base::new(&Map::default_map(), base_station::Mode::Sync, 2);
    let me = sense(1, 0, 4, Heading::N);
    let f0 = burning(frame(0, me));
    give_frame(&mut n, Duration::ZERO, &f0);
    // Tick 0: the base's orders, as the oracle base gives them.
    let o0 = oracle.on_tick(&f0);
    let mine = o0[usize::from(ME.0)];
    let m0 = moves(&give_orders(
        &mut n,
        Duration::ZERO,
        0,
        mine.goal,
        mine.drop_water,
    ))[0];
    // Tick 1: the base is gone; the drone takes over at once.
    let mut s1 = me;
    s1.state = m0.next;
    let mut f1 = burning(frame(1, s1));
    f1.uavs[0].state.cell = Cell::new(1, 4);
    give_frame(&mut n, Duration::ZERO, &f1);
    let out = base(&mut n, BASE_GONE_GRACE, false);
    assert!(
        moves(&out).is_empty(),
        "the other drone's telemetry is waited for"
    );
    assert!(said(&out).is_empty(), "said when its orders are acted on");
    let own = telemetry(&out);
    assert_eq!(
        (own.len(), own[0].tick),
        (1, Tick(1)),
        "it says where it is"
    );
    assert!(out.contains(&set(
        UavTimer::TelemetryWait,
        BASE_GONE_GRACE + TELEMETRY_WAIT
    )));
    // Another drone's telemetry on the wrong topic is refused.
    let other = Telemetry {
        wire_version: WIRE_VERSION,
        tick: Tick(1),
        uav: UavId(0),
        state: f1.uavs[0].state,
        goal: Some(o0[0].goal),
        entered_goal: false,
        stop_signal: false,
        landed: false,
    };
    let wrong = UavInput::Telemetry {
        slot: UavId(1),
        t: other,
    };
    assert!(moves(&ev(&mut n, BASE_GONE_GRACE, Event::Input(wrong))).is_empty());
    assert_eq!(n.stats().malformed, 1);
    // Drone 0's telemetry of tick 1, then the whole frame, both relayed
    // by the world: the orders are the base's of tick 1.
    let heard = UavInput::Telemetry {
        slot: UavId(0),
        t: other,
    };
    let out = ev(&mut n, BASE_GONE_GRACE, Event::Input(heard));
    assert!(moves(&out).is_empty(), "the whole frame is waited for");
    let out = give_whole(&mut n, BASE_GONE_GRACE, &f1);
    assert_eq!(
        said(&out),
        handed(1, Allocating::Base(0), Allocating::Drones)
    );
    let m1 = moves(&out);
    let o1 = oracle.on_tick(&f1)[usize::from(ME.0)];
    let mut a = agent();
    a.decide(Tick(0), &me, Some(mine.goal), mine.drop_water);
    assert_eq!(
        m1,
        vec![a.decide(Tick(1), &s1, Some(o1.goal), o1.drop_water)]
    );
    assert_eq!(n.acted_on(), (Some(o1.goal), o1.drop_water));
    assert_eq!((n.stats().allocated, n.stats().without_orders), (1, 0));
    // The base is back: it allocates again, from the next orders on.
    base(&mut n, BASE_GONE_GRACE, true);
    let mut s2 = s1;
    s2.state = m1[0].next;
    give_frame(&mut n, BASE_GONE_GRACE, &burning(frame(2, s2)));
    let out = give_orders(&mut n, BASE_GONE_GRACE, 2, o1.goal, false);
    assert_eq!(
        said(&out),
        handed(2, Allocating::Drones, Allocating::Base(0))
    );
}

#[test]
fn a_drone_without_an_allocator_flies_on_its_last_goal() {
    // The drone of `node()` has none (as over the radio).
    let mut n = with_base();
    let me = sense(1, 0, 4, Heading::N);
    give_frame(&mut n, Duration::ZERO, &frame(0, me));
    give_orders(&mut n, Duration::ZERO, 0, Cell::new(6, 6), true);
    give_frame(&mut n, Duration::ZERO, &frame(1, me));
    base(&mut n, Duration::ZERO, false);
    // Its orders are waited for during the grace (the world may be going
    // down with the base), then it flies on.
    assert!(
        moves(&timer(
            &mut n,
            Duration::from_millis(10),
            UavTimer::GoalWait
        ))
        .is_empty()
    );
    let out = timer(&mut n, BASE_GONE_GRACE, UavTimer::BaseGrace);
    assert_eq!(moves(&out).len(), 1);
    assert_eq!(n.stats().allocated, 0);
}

#[test]
fn while_one_replica_is_up_the_drone_waits_for_the_bases_orders() {
    let mut n = allocating();
    peer(&mut n, Duration::ZERO, Peer::Base(1), true);
    let me = sense(1, 0, 4, Heading::N);
    give_frame(&mut n, Duration::ZERO, &burning(frame(0, me)));
    // Replica 0 goes: replica 1 is still up, so nothing changes.
    let out = base(&mut n, Duration::from_millis(5), false);
    assert!(
        moves(&out).is_empty() && telemetry(&out).is_empty(),
        "{out:?}"
    );
    assert_eq!(n.stats().failovers, 0);
    let out = timer(&mut n, BASE_GONE_GRACE * 2, UavTimer::BaseGrace);
    assert!(moves(&out).is_empty(), "{out:?}");
    // The other drone's telemetry, relayed before this drone saw the last
    // replica go, is kept; with the last one gone the drones allocate.
    let other = Telemetry {
        wire_version: WIRE_VERSION,
        tick: Tick(0),
        uav: UavId(0),
        state: sense(0, 0, 4, Heading::N).state,
        goal: None,
        entered_goal: false,
        stop_signal: false,
        landed: false,
    };
    let heard = UavInput::Telemetry {
        slot: UavId(0),
        t: other,
    };
    assert!(moves(&ev(&mut n, BASE_GONE_GRACE * 2, Event::Input(heard))).is_empty());
    let out = peer(&mut n, BASE_GONE_GRACE * 2, Peer::Base(1), false);
    assert!(moves(&out).is_empty(), "the whole frame is waited for");
    let out = give_whole(&mut n, BASE_GONE_GRACE * 2, &burning(frame(0, me)));
    assert_eq!(moves(&out).len(), 1, "{out:?}");
    assert_eq!((n.stats().failovers, n.stats().allocated), (1, 1));
}

#[test]
fn orders_of_one_tick_that_differ_are_counted_and_the_first_is_kept() {
    let mut n = with_base();
    let mut a = agent();
    let me = sense(1, 0, 4, Heading::N);
    give_frame(&mut n, Duration::ZERO, &frame(0, me));
    let (first, other) = (Cell::new(6, 6), Cell::new(2, 7));
    let m = moves(&give_orders(&mut n, Duration::ZERO, 0, first, true));
    assert_eq!(m, vec![a.decide(Tick(0), &me, Some(first), true)]);
    // A copy changes nothing; other orders for the same tick are counted
    // (goal and DropWater each) and change nothing either.
    assert!(give_orders(&mut n, Duration::ZERO, 0, first, true).is_empty());
    assert_eq!(n.stats().divergent, 0);
    assert!(give_orders(&mut n, Duration::ZERO, 0, other, true).is_empty());
    assert_eq!(n.stats().divergent, 1);
    assert!(give_orders(&mut n, Duration::ZERO, 0, other, false).is_empty());
    assert_eq!(n.stats().divergent, 3);
    assert_eq!(n.goal().0, Some(first));
    assert_eq!(n.stats().malformed, 0);
}

/// Two replicas up: the drone follows base-0, whichever arrives first, and
/// counts base-1's orders that differ; with base-0 gone it follows base-1.
#[test]
fn the_drone_follows_the_lowest_replica_up_and_counts_the_others() {
    let mut n = allocating();
    peer(&mut n, Duration::ZERO, Peer::Base(1), true);
    let me = sense(1, 0, 4, Heading::N);
    let (honest, other) = (Cell::new(6, 6), Cell::new(2, 7));
    let orders = |k: u8, t: u32, cell: Cell| [UavInput::Orders(k, orders_for(ME, t, cell, false))];
    let give = |n: &mut UavNode, k, t, cell| -> Vec<Move> {
        orders(k, t, cell)
            .into_iter()
            .flat_map(|i| moves(&ev(n, Duration::ZERO, Event::Input(i))))
            .collect()
    };
    give_frame(&mut n, Duration::ZERO, &frame(0, me));
    assert!(give(&mut n, 1, 0, other).is_empty(), "base-0 is waited for");
    let m = give(&mut n, 0, 0, honest);
    let mut a = agent();
    assert_eq!(m, vec![a.decide(Tick(0), &me, Some(honest), false)]);
    assert_eq!(n.stats().divergent, 1);
    // base-0 goes: base-1's orders are taken, with nothing to compare.
    let s1 = UavSense {
        state: m[0].next,
        ..me
    };
    give_frame(&mut n, Duration::ZERO, &frame(1, s1));
    base(&mut n, Duration::ZERO, false);
    let out: Vec<_> = orders(1, 1, other)
        .into_iter()
        .flat_map(|i| ev(&mut n, Duration::ZERO, Event::Input(i)))
        .collect();
    assert_eq!(
        moves(&out),
        vec![a.decide(Tick(1), &s1, Some(other), false)]
    );
    assert_eq!((n.stats().divergent, n.stats().failovers), (1, 0));
    assert_eq!(
        said(&out),
        handed(1, Allocating::Base(0), Allocating::Base(1))
    );
    let text = serde_json::to_string(&said(&out)[0]).unwrap();
    assert!(text.contains(r#""from":"base-0","to":"base-1""#), "{text}");
}
