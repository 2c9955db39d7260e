//! The base core under re-sent, stale and ill-fitting messages, and
//! restarted mid-run, with no Zenoh.

use super::*;
use crate::assign::UavReport;
use crate::test_util::{fires, frame, map, sense};
use messages::Cell;
use messages::node::Hosted;
use messages::node::{Effect, Host};
use messages::wire::world_to_all::UavSense;

type Cmds = Vec<Command<BaseTimer>>;

fn cfg(uavs: u16) -> BaseConfig {
    BaseConfig::new(map(), Mode::NonSync, uavs)
}

fn on(node: &mut BaseNode, now: Duration, ev: Event<BaseInput, BaseTimer>) -> Cmds {
    let mut out = Vec::new();
    node.on_event(now, ev, &mut out);
    out
}

fn send_frame(node: &mut BaseNode, now: Duration, f: &WorldTick) -> Cmds {
    on(
        node,
        now,
        Event::Input(BaseInput::Frame(Arc::new(f.clone()))),
    )
}

fn telemetry(
    uav: u16,
    tick: u32,
    state: &UavSense,
    goal: Option<Cell>,
    entered: bool,
) -> Telemetry {
    Telemetry {
        wire_version: WIRE_VERSION,
        tick: Tick(tick),
        uav: UavId(uav),
        state: state.state,
        goal,
        entered_goal: entered,
        stop_signal: state.stop_signal.0,
        landed: state.landed,
    }
}

/// Telemetry on its own UAV's topic.
fn send_tel(node: &mut BaseNode, now: Duration, t: &Telemetry) -> Cmds {
    let ev = Event::Input(BaseInput::Telemetry { slot: t.uav, t: *t });
    on(node, now, ev)
}

fn timer(node: &mut BaseNode, now: Duration, t: BaseTimer) -> Cmds {
    on(node, now, Event::Timer(t))
}

/// The messages sent, in order.
fn sent(cmds: &[Command<BaseTimer>]) -> Vec<Msg> {
    cmds.iter().filter_map(|c| c.sent().cloned()).collect()
}

/// The (goal, drop) orders sent, by UAV.
fn orders(cmds: &[Command<BaseTimer>]) -> Vec<(u16, Cell, bool)> {
    sent(cmds)
        .into_iter()
        .map(|m| match m {
            Msg::Orders(_, o) => (o.uav.0, o.goal, o.drop_water),
            other => panic!("the base sends orders only: {other:?}"),
        })
        .collect()
}

fn base_lines(cmds: &[Command<BaseTimer>]) -> Vec<BaseLine> {
    cmds.iter()
        .filter_map(|c| match c {
            Command::Do(Effect::Stdout(l)) => Some(serde_json::from_str(l).unwrap()),
            _ => None,
        })
        .collect()
}

/// The timers set, by name and when.
fn timers_set(cmds: &[Command<BaseTimer>]) -> Vec<(BaseTimer, Duration)> {
    cmds.iter()
        .filter_map(|c| match c {
            Command::SetTimer(t, at) => Some((*t, *at)),
            _ => None,
        })
        .collect()
}

const FIRES: &str = "1,1,H;2,1,M;7,7,M;8,7,L";

/// A little fleet walking one cell a tick toward its goal, keeping goal
/// and "entered" the way a drone does: the frames and the telemetry.
struct Walkers {
    uavs: Vec<UavSense>,
    goal: Vec<Option<Cell>>,
    entered: Vec<bool>,
}

impl Walkers {
    fn new() -> Walkers {
        Walkers {
            uavs: vec![sense(0, 0, 4, false, false), sense(1, 5, 5, false, false)],
            goal: vec![None; 2],
            entered: vec![false; 2],
        }
    }

    fn telemetry(&self, tick: u32) -> Vec<Telemetry> {
        (0..2)
            .map(|i| telemetry(i as u16, tick, &self.uavs[i], self.goal[i], self.entered[i]))
            .collect()
    }

    /// Takes the orders of a tick and moves.
    fn step(&mut self, orders: &[(u16, Cell, bool)]) {
        for &(i, g, _) in orders {
            let i = usize::from(i);
            if self.goal[i] != Some(g) {
                self.goal[i] = Some(g);
                self.entered[i] = false;
            }
            let c = &mut self.uavs[i].state.cell;
            if c.x != g.x {
                c.x = if c.x < g.x { c.x + 1 } else { c.x - 1 };
            } else if c.y != g.y {
                c.y = if c.y < g.y { c.y + 1 } else { c.y - 1 };
            }
            if *c == g {
                self.entered[i] = true;
            }
        }
    }
}

#[test]
fn the_first_allocation_waits_for_telemetry_then_matches_the_plain_core() {
    let f = fires(FIRES);
    let uavs = [sense(0, 0, 4, false, false), sense(1, 5, 5, false, false)];
    let fr = frame(0, &f, &uavs);
    let mut node = BaseNode::new(cfg(2));
    let out = send_frame(&mut node, Duration::ZERO, &fr);
    assert!(orders(&out).is_empty(), "waits for the uavs' word");
    assert_eq!(node.view(), None, "no orders yet, nothing to show");
    send_tel(
        &mut node,
        Duration::ZERO,
        &telemetry(0, 0, &uavs[0], None, false),
    );
    let out = send_tel(
        &mut node,
        Duration::ZERO,
        &telemetry(1, 0, &uavs[1], None, false),
    );
    let mut plain = Base::new(&map(), Mode::NonSync, 2);
    let expected: Vec<(u16, Cell, bool)> = plain
        .on_tick(&fr)
        .iter()
        .map(|o| (o.uav.0, o.goal, o.drop_water))
        .collect();
    assert_eq!(orders(&out), expected);
    assert_eq!(
        base_lines(&out),
        vec![BaseLine::Resumed {
            tick: 0,
            from_telemetry: 2
        }]
    );
    // The live view's sample: the goals just sent, by UAV.
    let view = node.view().expect("orders were sent");
    assert_eq!(view.topic(), Topic::BaseView);
    let Msg::BaseView(v) = view else {
        panic!("{view:?}")
    };
    assert_eq!(v.tick, Tick(0));
    let mut want = vec![None, None];
    for (i, g, _) in &expected {
        want[usize::from(*i)] = Some(*g);
    }
    assert_eq!(v.goals, want);
}

#[test]
fn a_resent_frame_gets_the_same_orders_and_a_stale_one_nothing() {
    let f = fires(FIRES);
    let w = Walkers::new();
    let mut node = BaseNode::new(cfg(2));
    for t in w.telemetry(0) {
        send_tel(&mut node, Duration::ZERO, &t);
    }
    let f0 = frame(0, &f, &w.uavs);
    let first = send_frame(&mut node, Duration::ZERO, &f0);
    let f1 = frame(1, &f, &w.uavs);
    let second = send_frame(&mut node, Duration::ZERO, &f1);
    let again = send_frame(&mut node, Duration::ZERO, &f1);
    assert_eq!(sent(&again), sent(&second), "the same messages");
    assert_eq!(orders(&again).len(), 2);
    assert!(send_frame(&mut node, Duration::ZERO, &f0).is_empty());
    assert_eq!(orders(&first).len(), 2);
    assert_eq!(node.allocations(), 2);
}

#[test]
fn a_base_restarted_mid_run_gives_the_orders_of_one_that_never_stopped() {
    let f = fires(FIRES);
    let mut w = Walkers::new();
    let mut steady = BaseNode::new(cfg(2));
    let mut restarted: Option<BaseNode> = None;
    let mut compared = 0;
    for t in 0..12u32 {
        let fr = frame(t, &f, &w.uavs);
        let tel = w.telemetry(t);
        for x in &tel {
            send_tel(&mut steady, Duration::ZERO, x);
        }
        let a = orders(&send_frame(&mut steady, Duration::ZERO, &fr));
        if t == 6 {
            restarted = Some(BaseNode::new(cfg(2)));
        }
        if let Some(r) = restarted.as_mut() {
            // The restarted base hears the frame first, then the telemetry.
            let mut out = send_frame(r, Duration::ZERO, &fr);
            for x in &tel {
                out.extend(send_tel(r, Duration::ZERO, x));
            }
            assert_eq!(orders(&out), a, "tick {t}");
            compared += 1;
        }
        w.step(&a);
    }
    assert_eq!(compared, 6);
    assert!(w.entered.iter().any(|&e| e), "the walk entered a goal");
}

#[test]
fn an_offline_uav_is_allocated_around_and_said_so() {
    let f = fires("5,5,M");
    let mut node = BaseNode::new(cfg(2));
    let mut uavs = [sense(0, 4, 4, false, false), sense(1, 6, 6, false, false)];
    for (i, u) in uavs.iter().enumerate() {
        send_tel(
            &mut node,
            Duration::ZERO,
            &telemetry(i as u16, 0, u, None, false),
        );
    }
    let out = send_frame(&mut node, Duration::ZERO, &frame(0, &f, &uavs));
    assert_eq!(
        orders(&out),
        vec![(0, Cell::new(5, 5), true), (1, Cell::new(5, 5), true)]
    );
    uavs[1].online = false;
    let out = send_frame(
        &mut node,
        Duration::ZERO,
        &frame(1, &fires("5,5,M;1,1,H"), &uavs),
    );
    assert_eq!(
        base_lines(&out),
        vec![BaseLine::Reallocated {
            tick: 1,
            offline: vec![1]
        }]
    );
    let o = orders(&out);
    // The offline UAV keeps its goal; the other is the only one to share out.
    assert_eq!(o[1], (1, Cell::new(5, 5), true));
}

#[test]
fn messages_that_do_not_fit_are_counted_and_dropped() {
    let mut node = BaseNode::new(cfg(2));
    // Telemetry in the wrong slot, telemetry of a UAV beyond the fleet (on
    // its own topic), and a frame of another fleet size.
    let u = sense(1, 1, 1, false, false);
    let t = telemetry(1, 0, &u, None, false);
    let wrong_slot = Event::Input(BaseInput::Telemetry { slot: UavId(0), t });
    assert!(on(&mut node, Duration::ZERO, wrong_slot).is_empty());
    let beyond = telemetry(2, 0, &u, None, false);
    assert!(send_tel(&mut node, Duration::ZERO, &beyond).is_empty());
    let f = frame(0, &fires("5,5,M"), &[u]);
    assert!(send_frame(&mut node, Duration::ZERO, &f).is_empty());
    assert_eq!(node.malformed(), 3);
    assert_eq!(node.allocations(), 0);
    // None of them was taken: the first frame still waits for both UAVs.
    let uavs = [sense(0, 0, 4, false, false), u];
    let out = send_frame(&mut node, Duration::ZERO, &frame(0, &fires("5,5,M"), &uavs));
    assert!(orders(&out).is_empty());
    send_tel(
        &mut node,
        Duration::ZERO,
        &telemetry(0, 0, &uavs[0], None, false),
    );
    assert_eq!(
        node.allocations(),
        0,
        "UAV 1's telemetry came on the wrong topic"
    );
}

#[test]
fn without_telemetry_the_first_allocation_comes_after_the_bound() {
    let mut node = BaseNode::new(cfg(1));
    let u = [sense(0, 0, 4, false, false)];
    let out = send_frame(&mut node, Duration::ZERO, &frame(3, &fires("5,5,M"), &u));
    assert!(orders(&out).is_empty());
    assert_eq!(
        timers_set(&out),
        vec![(BaseTimer::AllocateWait, BASE_RESUME_WAIT)]
    );
    // The same frame again, halfway: still waiting, bounded from the first.
    let out = send_frame(
        &mut node,
        BASE_RESUME_WAIT / 2,
        &frame(3, &fires("5,5,M"), &u),
    );
    assert!(orders(&out).is_empty() && timers_set(&out).is_empty());
    let out = timer(&mut node, BASE_RESUME_WAIT, BaseTimer::AllocateWait);
    assert_eq!(orders(&out), vec![(0, Cell::new(5, 5), true)]);
    assert!(base_lines(&out).contains(&BaseLine::Resumed {
        tick: 3,
        from_telemetry: 0
    }));
}

#[test]
fn the_last_frame_finishes_the_base() {
    let mut node = BaseNode::new(cfg(1));
    let mut f = frame(9, &[], &[sense(0, 0, 4, false, false)]);
    f.done = true;
    let out = send_frame(&mut node, Duration::ZERO, &f);
    assert!(out.contains(&Command::finish()));
    assert!(matches!(
        base_lines(&out)[..],
        [BaseLine::Done { tick: 9, .. }]
    ));
    // A finished base takes nothing more.
    assert!(send_frame(&mut node, Duration::ZERO, &f).is_empty());
}

/// What a fresh NonSync base allocates at tick 0 from these reports.
fn fresh_allocation(f: &WorldTick, reports: &[UavReport]) -> Vec<(u16, Cell, bool)> {
    let mut want = Vec::new();
    Base::new(&map(), Mode::NonSync, 2).allocate_from_into(Tick(0), &f.burning, reports, &mut want);
    want.iter()
        .map(|o| (o.uav.0, o.goal, o.drop_water))
        .collect()
}

fn radio_cfg(uavs: u16, radio: messages::radio::Radio) -> BaseConfig {
    BaseConfig {
        radio: Some(radio.resolved(3).link_model(map().base(), "test").unwrap()),
        ..cfg(uavs)
    }
}

#[test]
fn over_a_radio_the_base_waits_for_due_telemetry_and_allocates_from_it() {
    use messages::radio::Radio;
    let mut node = BaseNode::new(radio_cfg(2, Radio::perfect()));
    let w = Walkers::new();
    let f = frame(0, &fires(FIRES), &w.uavs);
    // The telemetry of tick 0 is due at once: nothing before it comes.
    assert!(orders(&send_frame(&mut node, Duration::ZERO, &f)).is_empty());
    let tel = w.telemetry(0);
    assert!(orders(&send_tel(&mut node, Duration::ZERO, &tel[0])).is_empty());
    // The drone says it is somewhere else than the frame has it: the base
    // believes the radio (it allocates from telemetry, not from the world).
    let mut moved = tel[1];
    moved.state.cell = Cell::new(8, 8);
    let out = send_tel(&mut node, Duration::ZERO, &moved);
    let got = orders(&out);
    assert_eq!(got.len(), 2);
    let reports = [UavReport::from(&tel[0]), UavReport::from(&moved)];
    let want = fresh_allocation(&f, &reports);
    assert_eq!(got, want);
    // A re-sent frame gets the same orders again; a re-sent telemetry
    // changes nothing.
    assert_eq!(orders(&send_frame(&mut node, Duration::ZERO, &f)), want);
    assert!(send_tel(&mut node, Duration::ZERO, &moved).is_empty());
    let up = node.radio_up().unwrap();
    assert_eq!((up[0].sent, up[0].delivered, up[1].sent), (1, 1, 1));
}

#[test]
fn over_a_radio_a_drone_never_heard_from_is_at_the_base_and_silence_is_waited_out() {
    use messages::radio::{Outage, Radio, Ways};
    // Drone 1's uplink is down at tick 0; drone 0's telemetry never comes.
    let radio = Radio {
        outages: vec![Outage {
            from: 0,
            to: 0,
            uav: Some(1),
            ways: Ways::Up,
        }],
        ..Radio::perfect()
    };
    let mut node = BaseNode::new(radio_cfg(2, radio));
    let w = Walkers::new();
    let f = frame(0, &fires(FIRES), &w.uavs);
    let out = send_frame(&mut node, Duration::ZERO, &f);
    assert!(orders(&out).is_empty());
    // Drone 1's lost telemetry is not waited for, nor used.
    let out = send_tel(&mut node, Duration::from_millis(10), &w.telemetry(0)[1]);
    assert!(orders(&out).is_empty(), "drone 0's is still due");
    let out = timer(&mut node, TELEMETRY_WAIT, BaseTimer::AllocateWait);
    let got = orders(&out);
    let home = map().base();
    let reports = [
        UavReport::new(UavId(0), home),
        UavReport::new(UavId(1), home),
    ];
    let want = fresh_allocation(&f, &reports);
    assert_eq!(got, want);
    let out = on(&mut node, TELEMETRY_WAIT, Event::StopRequested);
    match &base_lines(&out)[..] {
        [
            BaseLine::Done {
                missing,
                radio_up: Some(up),
                ..
            },
        ] => {
            assert_eq!(*missing, 1);
            assert_eq!((up[1].sent, up[1].lost_outage), (1, 1));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn newer_frames_before_the_first_allocation_keep_the_wait_bounded() {
    // Paced mode: a frame every 50 ms, none re-sent, no telemetry yet.
    let mut b = BaseNode::new(cfg(1));
    let u = [sense(0, 0, 4, false, false)];
    let burning = fires("5,5,H");
    for t in 0..19u32 {
        let out = send_frame(
            &mut b,
            Duration::from_millis(50 * u64::from(t)),
            &frame(t, &burning, &u),
        );
        assert!(orders(&out).is_empty(), "tick {t}");
    }
    // The wait counts from the first frame: at 1 s the base allocates.
    assert_eq!(
        timers_set(&send_frame(&mut b, Duration::ZERO, &frame(0, &burning, &u))),
        vec![],
        "an older frame changes nothing"
    );
    let out = timer(&mut b, BASE_RESUME_WAIT, BaseTimer::AllocateWait);
    assert_eq!(orders(&out).len(), 1);
    // With telemetry on each frame (as the drones send it) it allocates at once.
    let mut b = BaseNode::new(cfg(1));
    send_frame(&mut b, Duration::ZERO, &frame(0, &burning, &u));
    let out = send_tel(
        &mut b,
        Duration::from_millis(2),
        &telemetry(0, 0, &u[0], None, false),
    );
    assert_eq!(orders(&out).len(), 1);
}

#[test]
fn the_base_waits_for_a_world_that_went_away_bounded_and_counted() {
    let mut b = BaseNode::new(cfg(1));
    let world = |b: &mut BaseNode, now, present| {
        let ev = Event::Peer {
            peer: Peer::World,
            present,
        };
        on(b, now, ev)
    };
    assert!(world(&mut b, Duration::ZERO, true).is_empty());
    let gone = world(&mut b, Duration::from_millis(100), false);
    let back_at = Duration::from_millis(100) + WORLD_WAIT;
    assert_eq!(timers_set(&gone), vec![(BaseTimer::WorldWait, back_at)]);
    let back = world(&mut b, Duration::from_millis(1100), true);
    assert_eq!(back, vec![Command::CancelTimer(BaseTimer::WorldWait)]);
    world(&mut b, Duration::from_millis(2000), false);
    let out = timer(
        &mut b,
        Duration::from_millis(2000) + WORLD_WAIT,
        BaseTimer::WorldWait,
    );
    assert!(out.contains(&Command::finish()));
    let done = base_lines(&out);
    assert!(
        matches!(
            done[..],
            [BaseLine::Done {
                world_lost: 2,
                world_wait_ms,
                ..
            }] if world_wait_ms == 1000 + WORLD_WAIT.as_millis() as u64
        ),
        "{done:?}"
    );
}

#[test]
fn the_wait_for_telemetry_and_the_wait_for_the_world_are_two_timers() {
    // Through a host, as the runners drive the core: the world goes away
    // while the first frame waits for telemetry; the base allocates at the
    // end of that wait, and still waits for the world after.
    let mut h = Host::new(BaseNode::new(cfg(1)));
    let mut fx = Vec::new();
    let u = [sense(0, 0, 4, false, false)];
    let f = Arc::new(frame(0, &fires("5,5,M"), &u));
    h.message(Duration::ZERO, Topic::Tick, Msg::Frame(f), &mut fx);
    h.peer(Duration::from_millis(10), Peer::World, false, &mut fx);
    assert!(fx.is_empty());
    assert_eq!(h.due(), Some(BASE_RESUME_WAIT));
    h.fire(BASE_RESUME_WAIT, &mut fx);
    assert_eq!(
        fx.iter().filter(|e| matches!(e, Effect::Send(_))).count(),
        1,
        "one UAV's orders"
    );
    let world_due = Duration::from_millis(10) + WORLD_WAIT;
    assert_eq!(h.due(), Some(world_due));
    // The world comes back: nothing is waited for.
    h.peer(Duration::from_secs(2), Peer::World, true, &mut fx);
    assert_eq!(h.due(), None);
    // Another token than the world's changes nothing.
    h.peer(Duration::from_secs(3), Peer::Uav(UavId(0)), false, &mut fx);
    assert_eq!(h.due(), None);
}

#[test]
fn the_largest_fleet_resumes_from_every_telemetry() {
    let n = UavId::MAX_FLEET;
    let mut node = BaseNode::new(cfg(n));
    let uavs: Vec<UavSense> = UavId::fleet(n)
        .map(|i| sense(i.0, 0, 4, false, false))
        .collect();
    let f = frame(0, &fires("5,5,M"), &uavs);
    assert!(orders(&send_frame(&mut node, Duration::ZERO, &f)).is_empty());
    let mut out = Vec::new();
    for u in &uavs {
        out = send_tel(
            &mut node,
            Duration::ZERO,
            &telemetry(u.uav.0, 0, u, None, false),
        );
    }
    assert_eq!(
        base_lines(&out),
        vec![BaseLine::Resumed {
            tick: 0,
            from_telemetry: n
        }]
    );
    assert_eq!(orders(&out).len(), usize::from(n));
}

#[test]
fn the_base_subscribes_to_frames_and_telemetry_and_watches_the_world() {
    let b = BaseNode::new(cfg(2));
    let w = b.wiring();
    assert_eq!(
        (w.token, w.watches, w.announce_after),
        (Peer::Base(0), Watch::World, None)
    );
    // A replica differs in its token only.
    let r = BaseNode::new(BaseConfig {
        replica: 2,
        ..cfg(2)
    })
    .wiring();
    assert_eq!(r.token, Peer::Base(2));
    assert_eq!((r.subs, r.watches), (w.subs.clone(), w.watches));
    let subs = w.subs;
    assert!(subs.iter().any(|s| s.matches(Topic::Tick)));
    assert!(subs.iter().any(|s| s.matches(Topic::Telemetry(UavId(1)))));
    assert!(!subs.iter().any(|s| s.matches(Topic::Move(UavId(1)))));
    // Only frames and telemetry are inputs.
    let u = sense(0, 0, 4, false, false);
    let t = telemetry(0, 0, &u, None, false);
    assert_eq!(
        BaseInput::accept(Topic::Telemetry(UavId(0)), Msg::Telemetry(t)),
        Some(BaseInput::Telemetry { slot: UavId(0), t })
    );
    assert_eq!(BaseInput::accept(Topic::Tick, Msg::Telemetry(t)), None);
}
