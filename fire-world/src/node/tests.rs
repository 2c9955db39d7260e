//! The world core under dropped, duplicated, reordered and forged messages,
//! with no Zenoh: most of the protocol's correctness is proven here.

use super::*;
use crate::fire::CellState;
use crate::log::Recovered;
use crate::test_util::{SMALL, pilot, scenario};
use messages::model::scenario::Params;
use messages::node::{MOVE_WAIT, RESEND, WORLD_RESUME_WAIT};
use messages::{Intensity, Scenario};
use std::collections::BTreeMap;

const RUN: &str = "t1";

type Cmd = Command<WorldTimer>;

fn params(p_fail: f64, max_ticks: u32) -> Params {
    Params {
        p_fail,
        stop_ticks: 3,
        max_ticks,
        min_fuel: 0,
    }
}

fn small(p_fail: f64, max_ticks: u32) -> Scenario {
    scenario(
        Some(SMALL),
        &[(2, 2, Intensity::Low), (3, 3, Intensity::Medium)],
        params(p_fail, max_ticks),
    )
}

/// A world of `uavs` UAVs on the small map, no engine failures, 40 ticks,
/// seed 1.
fn calm_config(uavs: u16) -> WorldConfig {
    WorldConfig::new(RUN, small(0.0, 40), uavs, 1)
}

/// The core with a clock and its timers, kept as a runner keeps them.
struct Harness {
    node: WorldNode,
    now: Duration,
    out: Vec<Cmd>,
    timers: BTreeMap<WorldTimer, Duration>,
}

impl Harness {
    /// `node`, not started.
    fn of(node: WorldNode) -> Harness {
        Harness {
            node,
            now: Duration::ZERO,
            out: Vec::new(),
            timers: BTreeMap::new(),
        }
    }

    fn new(cfg: WorldConfig) -> Harness {
        let mut h = Harness::of(WorldNode::new(cfg));
        h.ev(Event::Start);
        h
    }

    /// [`Harness::new`] with the base and every UAV up.
    fn up(cfg: WorldConfig) -> Harness {
        let mut h = Harness::new(cfg);
        h.everyone_up();
        h
    }

    fn ev(&mut self, e: Event<WorldInput, WorldTimer>) -> Vec<Cmd> {
        let mut out = Vec::new();
        self.node.on_event(self.now, e, &mut out);
        for c in &out {
            match c {
                Command::SetTimer(t, at) => {
                    self.timers.insert(*t, *at);
                }
                Command::CancelTimer(t) => {
                    self.timers.remove(t);
                }
                Command::Do(_) => {}
            }
        }
        self.out.extend(out.iter().cloned());
        out
    }

    fn live(&mut self, peer: Peer, present: bool) -> Vec<Cmd> {
        self.ev(Event::Peer { peer, present })
    }

    fn everyone_up(&mut self) {
        self.live(Peer::Base(0), true);
        for i in UavId::fleet(self.node.cfg.uavs) {
            self.live(Peer::Uav(i), true);
        }
    }

    /// `m` on the topic of the UAV it names.
    fn send(&mut self, m: &Move) -> Vec<Cmd> {
        self.send_as(m.uav, m)
    }

    /// `m` on the topic of UAV `slot`.
    fn send_as(&mut self, slot: UavId, m: &Move) -> Vec<Cmd> {
        self.ev(Event::Input(WorldInput::Move { slot, mv: *m }))
    }

    /// The clock run to `at`: every timer due by then fires at its time,
    /// earliest first (ties in the order of their names), as a runner
    /// fires them. What they did.
    fn timer_at(&mut self, at: Duration) -> Vec<Cmd> {
        let mut all = Vec::new();
        while let Some((t, due)) = self
            .timers
            .iter()
            .map(|(t, due)| (*t, *due))
            .filter(|&(_, due)| due <= at)
            .min_by_key(|&(t, due)| (due, t))
        {
            self.timers.remove(&t);
            self.now = self.now.max(due);
            all.extend(self.ev(Event::Timer(t)));
        }
        self.now = at;
        all
    }

    fn tick(&self) -> u32 {
        self.node.world().tick().0
    }

    /// The tick the world is at after its timer fires at `at`.
    fn tick_after(&mut self, at: Duration) -> u32 {
        self.timer_at(at);
        self.tick()
    }

    /// The result of the run, stopped now.
    fn stopped(&mut self) -> FleetResult {
        self.ev(Event::StopRequested);
        result(self)
    }
}

/// The frames sent, as shared, and to which UAVs each went: a frame
/// goes with UAVs' parts of it, in id order, and is relayed whole only
/// while no base is up.
fn sent_to(cmds: &[Cmd]) -> Vec<(Arc<WorldTick>, Vec<u16>)> {
    let mut frames: Vec<(Arc<WorldTick>, Vec<u16>)> = Vec::new();
    for m in cmds.iter().filter_map(|c| c.sent()) {
        match (m, frames.last_mut()) {
            (Msg::Frame(f), _) => frames.push((Arc::clone(f), Vec::new())),
            (Msg::UavTick(t), Some((l, to))) => {
                let id = t.sense.uav;
                assert_eq!(Some(*t), l.of_uav(id));
                assert!(to.last().is_none_or(|&i| i < id.0), "in id order");
                to.push(id.0);
            }
            (Msg::RelayedFrame(f), Some((l, _))) => assert!(Arc::ptr_eq(f, l)),
            (other, _) => panic!("the world sends frames only, each first whole: {other:?}"),
        }
    }
    frames
}

/// The frames sent, as shared; each to every UAV.
fn sent_frames(cmds: &[Cmd]) -> Vec<Arc<WorldTick>> {
    let every = |f: &WorldTick| (0..f.uavs.len() as u16).collect::<Vec<u16>>();
    sent_to(cmds)
        .into_iter()
        .map(|(f, to)| {
            assert_eq!(to, every(&f), "every uav's part of the frame");
            f
        })
        .collect()
}

fn frames(cmds: &[Cmd]) -> Vec<WorldTick> {
    sent_frames(cmds).iter().map(|f| (**f).clone()).collect()
}

fn lines(cmds: &[Cmd]) -> Vec<WorldLine> {
    cmds.iter()
        .filter_map(|c| match c {
            Command::Do(Effect::Stdout(l)) => Some(serde_json::from_str(l).expect("json lines")),
            _ => None,
        })
        .collect()
}

fn trace_text(cmds: &[Cmd]) -> String {
    cmds.iter()
        .filter_map(|c| match c {
            Command::Do(Effect::Trace(t)) => Some(t.as_str()),
            _ => None,
        })
        .collect()
}

fn finished(cmds: &[Cmd]) -> bool {
    cmds.contains(&Command::finish())
}

fn result(h: &Harness) -> FleetResult {
    h.node.result().cloned().expect("the run has a result")
}

/// The same mission driven directly, with the same pilot, as `launch
/// sim` drives it: its trace.
fn direct_trace(cfg: &WorldConfig, choice: impl Fn(u32, u16) -> usize) -> String {
    let mut w = World::new(&cfg.scenario, cfg.uavs, cfg.seed);
    let mut text = serde_json::to_string(&cfg.header()).unwrap();
    text.push('\n');
    loop {
        let frame = w.begin_tick();
        trace::frame_lines(&frame, &mut text);
        if frame.done || (cfg.stop_when_lost && w.success_impossible()) {
            break;
        }
        let t = w.tick().0;
        let moves: Vec<Option<Move>> = UavId::fleet(cfg.uavs)
            .map(|UavId(i)| Some(pilot(&w, i, choice(t, i), true)))
            .collect();
        w.apply(&moves);
    }
    text
}

#[test]
fn tick_zero_opens_only_when_the_base_and_every_uav_are_up() {
    let mut cfg = WorldConfig::new(RUN, small(0.0, 50), 2, 1);
    cfg.trace = true;
    let mut h = Harness::new(cfg);
    assert!(frames(&h.out).is_empty());
    h.live(Peer::Uav(UavId(0)), true);
    h.live(Peer::Uav(UavId(1)), true);
    // A world's token and unknown ids change nothing.
    h.live(Peer::World, true);
    h.live(Peer::Uav(UavId(9)), true);
    assert!(frames(&h.out).is_empty());
    let out = h.live(Peer::Base(0), true);
    let f = frames(&out);
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].tick, Tick(0));
    assert!(f[0].uavs.iter().all(|u| u.online));
    assert!(matches!(lines(&out)[0], WorldLine::Started { uavs: 2 }));
}

#[test]
fn a_run_with_duplicated_reordered_stale_and_stray_messages_equals_the_direct_run() {
    let mut cfg = WorldConfig::new(RUN, small(0.05, 40), 3, 11);
    cfg.trace = true;
    let expected = direct_trace(&cfg, |t, i| (t as usize + usize::from(i)) % 3);
    let mut h = Harness::up(cfg);
    let mut previous: Vec<Move> = Vec::new();
    while !h.node.world().is_done() {
        let t = h.tick();
        let w = h.node.world().clone();
        let moves: Vec<Move> = (0..3)
            .map(|i| pilot(&w, i, (t as usize + usize::from(i)) % 3, true))
            .collect();
        // Moves on the topics of UAVs of no such fleet, stale copies of
        // last tick's moves, then this tick's in reverse order, each twice.
        h.send_as(UavId(3), &moves[1]);
        h.send_as(UavId(200), &moves[2]);
        for m in &previous {
            h.send(m);
        }
        for m in moves.iter().rev() {
            h.send(m);
            if h.tick() == t {
                h.send(m);
            }
        }
        assert_eq!(h.tick(), t + 1, "the tick closes once every move is in");
        previous = moves;
    }
    assert_eq!(trace_text(&h.out), expected);
    let r = result(&h);
    assert_eq!(r.outcome.faults, 0);
    assert!(r.moves.malformed >= 2 * r.outcome.ticks);
    assert!(r.moves.duplicates > 0);
    assert_eq!(r.moves.missed_per_uav, vec![0, 0, 0]);
    assert!(matches!(lines(&h.out).last(), Some(WorldLine::Result(_))));
}

#[test]
fn a_forged_or_illegal_move_is_refused_and_does_not_preempt_the_real_one() {
    let mut h = Harness::up(calm_config(2));
    let w = h.node.world().clone();
    let real = pilot(&w, 0, 0, false);
    // A jump (illegal), one with water from nowhere (water rule), one for a
    // future tick, and UAV 1's move sent in slot 0 (wrong sender).
    let mut jump = real;
    jump.next.cell = messages::Cell::new(3, 3);
    let mut water = real;
    water.next.water = messages::Water(4);
    water.dropped = true;
    let mut future = real;
    future.tick = Tick(7);
    let mut other = pilot(&w, 1, 0, false);
    for m in [jump, water, future] {
        h.send(&m);
    }
    other.uav = UavId(1);
    h.send_as(UavId(0), &other);
    assert_eq!(h.tick(), 0, "no forged move took slot 0");
    h.send(&pilot(&w, 1, 0, false));
    assert_eq!(h.tick(), 0, "still waiting for uav 0's own move");
    h.send(&real);
    assert_eq!(h.tick(), 1);
    assert_eq!(h.node.world().uav(UavId(0)).unwrap().state, real.next);
    let r = h.stopped();
    assert_eq!(r.moves.faults_per_uav, vec![4, 0]);
    assert_eq!(r.outcome.faults, 4);
    assert!(r.stopped);
}

#[test]
fn a_slot_flooded_with_refusals_holds_instead_of_hanging_the_fleet() {
    let mut cfg = calm_config(1);
    cfg.max_refusals = 3;
    let mut h = Harness::up(cfg);
    let mut bad = pilot(h.node.world(), 0, 0, false);
    bad.next.cell = messages::Cell::new(3, 3);
    // Moves for another tick, however many, are refused and forgotten.
    let mut later = bad;
    later.tick = Tick(1000);
    for _ in 0..5 {
        h.send(&later);
    }
    assert_eq!(h.tick(), 0, "not held for moves of another tick");
    for _ in 0..3 {
        h.send(&bad);
    }
    assert_eq!(h.tick(), 1, "held after 3 refusals of its own tick");
    let r = h.stopped();
    assert_eq!(
        (r.moves.faults_per_uav[0], r.moves.missed_per_uav[0]),
        (8, 1)
    );
}

#[test]
fn a_lost_uav_is_not_waited_for_and_is_shown_offline_then_rejoins() {
    let mut h = Harness::up(calm_config(2));
    let w = h.node.world().clone();
    h.send(&pilot(&w, 0, 0, false));
    assert_eq!(h.tick(), 0);
    let out = h.live(Peer::Uav(UavId(1)), false);
    assert_eq!(h.tick(), 1, "the lost uav's move is no longer awaited");
    let f = frames(&out);
    assert!(f[0].uavs[0].online && !f[0].uavs[1].online);
    assert!(lines(&out).contains(&WorldLine::Lost { uav: 1, tick: 0 }));
    // Its airframe holds; the others go on alone.
    let held = f[0].uavs[1].state;
    h.send(&pilot(h.node.world(), 0, 0, false));
    assert_eq!(h.tick(), 2);
    // A new process with its id takes over at its last state.
    let out = h.live(Peer::Uav(UavId(1)), true);
    assert!(lines(&out).contains(&WorldLine::Rejoined { uav: 1, tick: 2 }));
    assert_eq!(h.tick(), 2, "it is awaited again");
    let w = h.node.world().clone();
    assert_eq!(w.uav(UavId(1)).unwrap().state, held);
    h.send(&pilot(&w, 0, 0, false));
    assert_eq!(h.tick(), 2);
    h.send(&pilot(&w, 1, 0, false));
    assert_eq!(h.tick(), 3);
    assert!(frames(&h.out).last().unwrap().uavs[1].online);
    assert_eq!(h.stopped().uavs_lost, 1);
}

#[test]
fn the_frame_is_resent_until_its_tick_closes() {
    let mut h = Harness::up(calm_config(2));
    let first = sent_frames(&h.out);
    let out = h.timer_at(RESEND);
    let again = sent_frames(&out);
    assert_eq!(again, first, "the same frame again");
    assert!(Arc::ptr_eq(&again[0], &first[0]), "shared, not copied");
    assert!(Arc::ptr_eq(&again[0], h.node.frame()));
    assert_eq!(h.timers.get(&WorldTimer::Resend), Some(&(RESEND * 2)));
    assert_eq!(h.timers.get(&WorldTimer::MoveWait), Some(&MOVE_WAIT));
    // A drone that moved gets copies too (its telemetry may be what a
    // base or the other drones still wait for).
    h.send(&pilot(h.node.world(), 1, 0, false));
    let out = h.timer_at(RESEND * 2);
    assert_eq!(sent_frames(&out).len(), 1);
    // A replica come up mid-tick gets the frame at once, and every drone
    // its part: each says where it is.
    let out = h.live(Peer::Base(1), true);
    assert_eq!(sent_to(&out)[0].1, vec![0, 1]);
    h.send(&pilot(h.node.world(), 0, 0, false));
    // Tick 1 opened at 2 RESEND: its first copy is due at 3 RESEND, not
    // before.
    let out = h.timer_at(RESEND * 5 / 2);
    assert!(frames(&out).is_empty());
    let out = h.timer_at(RESEND * 3);
    assert_eq!(frames(&out)[0].tick, Tick(1));
    assert_eq!(
        h.timers.get(&WorldTimer::MoveWait),
        Some(&(RESEND * 2 + MOVE_WAIT))
    );
}

#[test]
fn a_live_but_silent_uav_holds_after_the_per_tick_bound() {
    let mut h = Harness::up(calm_config(2));
    h.send(&pilot(h.node.world(), 0, 0, false));
    assert_eq!(h.tick_after(MOVE_WAIT / 2), 0);
    assert_eq!(h.tick_after(MOVE_WAIT), 1);
    assert_eq!(h.stopped().moves.missed_per_uav, vec![0, 1]);
}

#[test]
fn paced_mode_closes_each_tick_at_its_deadline_and_counts_missed_moves() {
    let mut cfg = calm_config(2);
    cfg.tick_ms = Some(250);
    let mut h = Harness::up(cfg);
    // Both moves in early: the tick still waits for its deadline.
    let w = h.node.world().clone();
    h.send(&pilot(&w, 0, 0, false));
    h.send(&pilot(&w, 1, 0, false));
    assert_eq!(h.tick(), 0);
    assert_eq!(h.tick_after(Duration::from_millis(100)), 0);
    assert_eq!(h.tick_after(Duration::from_millis(250)), 1);
    // Tick 1: only UAV 0 answers in time.
    h.send(&pilot(h.node.world(), 0, 0, false));
    assert_eq!(h.tick_after(Duration::from_millis(500)), 2);
    assert_eq!(h.stopped().moves.missed_per_uav, vec![0, 1]);
}

#[test]
fn a_fleet_that_never_comes_up_is_a_start_up_error() {
    let mut cfg = calm_config(2);
    cfg.start_timeout = Duration::from_millis(1500);
    let mut h = Harness::new(cfg);
    h.live(Peer::Uav(UavId(0)), true);
    assert!(!finished(&h.timer_at(Duration::from_millis(1499))));
    let out = h.timer_at(Duration::from_millis(1500));
    assert!(finished(&out));
    assert!(h.timers.is_empty(), "every wait is over");
    let err = h.node.start_error().unwrap();
    assert_eq!(
        err,
        "not every process came up within 1.5 s: missing uav 1, base-0"
    );
}

#[test]
fn after_the_last_frame_the_world_lingers_until_its_peers_are_gone() {
    let cfg = WorldConfig::new(RUN, small(0.0, 1), 1, 1);
    let mut h = Harness::up(cfg);
    h.send(&pilot(h.node.world(), 0, 0, false));
    let last = frames(&h.out).pop().unwrap();
    assert!(last.done);
    assert!(h.node.result().is_some());
    assert!(!h.node.is_finished());
    let out = h.timer_at(RESEND);
    assert_eq!(frames(&out), vec![last], "the last frame is re-sent");
    h.live(Peer::Uav(UavId(0)), false);
    assert!(!h.node.is_finished());
    let out = h.live(Peer::Base(0), false);
    assert!(finished(&out));
    assert_eq!(result(&h).uavs_lost, 0, "leaving after the end is no loss");
}

#[test]
fn with_its_peers_still_up_the_world_stops_lingering_after_linger() {
    let cfg = WorldConfig::new(RUN, small(0.0, 1), 1, 1);
    let mut h = Harness::up(cfg);
    h.send(&pilot(h.node.world(), 0, 0, false));
    assert!(!finished(&h.timer_at(LINGER - Duration::from_millis(1))));
    let out = h.timer_at(LINGER);
    assert!(finished(&out));
    // Frames 0 and 1 (the last), then a copy every RESEND before LINGER;
    // none at LINGER itself: the end of the wait comes first.
    assert_eq!(frames(&h.out).len(), 2 + 19);
    assert!(h.timers.is_empty());
}

/// The records a run appended to its log, as bytes on file.
fn log_bytes(cmds: &[Cmd]) -> Vec<u8> {
    cmds.iter()
        .filter_map(|c| match c {
            Command::Do(Effect::Append { bytes, .. }) => Some(bytes.clone()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// Drives `h` with the pilot until the world reaches state `until`.
fn fly(h: &mut Harness, until: u32) {
    while h.tick() < until && !h.node.world().is_done() && !h.node.is_finished() {
        let t = h.tick();
        let w = h.node.world().clone();
        for UavId(i) in UavId::fleet(h.node.cfg.uavs) {
            h.send(&pilot(&w, i, (t as usize + usize::from(i)) % 3, true));
        }
    }
}

#[test]
fn a_world_resumed_from_its_log_is_the_world_that_never_stopped() {
    // Engine failures on: the resumed world must draw the same stream.
    let mut cfg = WorldConfig::new(RUN, small(0.2, 40), 3, 5);
    cfg.trace = true;
    cfg.log = Some("/state/world.log".into());
    let mut h = Harness::up(cfg.clone());
    // UAV 2 is lost for a while: the log keeps who was online.
    fly(&mut h, 6);
    h.live(Peer::Uav(UavId(2)), false);
    h.timer_at(MOVE_WAIT);
    fly(&mut h, 9);
    h.live(Peer::Uav(UavId(2)), true);
    fly(&mut h, 17);
    let bytes = log_bytes(&h.out);
    let log = log::read(&bytes);
    // The world that never stops, for comparison.
    fly(&mut h, u32::MAX);
    let expected = trace_text(&h.out);
    assert_eq!(
        (log.entries.len(), log.torn),
        (18, None),
        "a header and 17 ticks"
    );
    assert!(h.out.iter().all(|c| !matches!(
        c,
        Command::Do(Effect::Append { path, .. }) if path != cfg.log.as_ref().unwrap()
    )));
    // Every record went out before the frame that follows it.
    let first_append = h
        .out
        .iter()
        .position(|c| matches!(c, Command::Do(Effect::Append { .. })))
        .unwrap();
    let first_frame = h.out.iter().position(|c| c.sent().is_some()).unwrap();
    assert!(
        first_append < first_frame,
        "the header is on file before tick 0"
    );

    // Killed here; a new process reads the log.
    let mut r = Harness::of(WorldNode::resume(cfg.clone(), &log).expect("the log resumes"));
    assert_eq!(r.tick(), 17);
    assert_eq!(r.node.restarts(), 1);
    let out = r.ev(Event::Start);
    assert!(matches!(
        lines(&out)[..],
        [WorldLine::Resumed {
            tick: 17,
            restarts: 1,
            dropped: 0
        }]
    ));
    assert!(frames(&out).is_empty(), "it waits for the fleet first");
    r.everyone_up();
    fly(&mut r, u32::MAX);
    // The trace was written again from state 0: the whole trace is the
    // one of the world that never stopped.
    assert!(trace_text(&r.out) == expected, "the traces differ");
    let (a, b) = (result(&r), result(&h));
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.moves.missed_per_uav, b.moves.missed_per_uav);
    assert_eq!(a.uavs_lost, 1);
    assert_eq!((a.world_restarts, b.world_restarts), (1, 0));
}

#[test]
fn a_torn_record_is_played_again_and_a_foreign_log_is_refused() {
    let mut cfg = WorldConfig::new(RUN, small(0.2, 30), 2, 9);
    cfg.trace = true;
    cfg.log = Some("/state/world.log".into());
    let expected = direct_trace(&cfg, |t, i| (t as usize + usize::from(i)) % 3);
    let mut h = Harness::up(cfg.clone());
    fly(&mut h, 10);
    let mut bytes = log_bytes(&h.out);
    // The last record (tick 9) is cut short: state 9 is re-made, tick 9 replayed.
    bytes.truncate(bytes.len() - 5);
    let log = log::read(&bytes);
    assert_eq!(log.dropped, bytes.len() as u64 - log.valid_len);
    let mut r = Harness::of(WorldNode::resume(cfg.clone(), &log).unwrap());
    assert_eq!(r.tick(), 9);
    r.ev(Event::Start);
    r.everyone_up();
    // The drones answer frame 9 again (from their caches: the same Moves).
    fly(&mut r, u32::MAX);
    assert!(trace_text(&r.out) == expected, "the traces differ");

    // A resumed world waits for its fleet at most `resume_wait`.
    let mut lone = Harness::of(WorldNode::resume(cfg.clone(), &log).unwrap());
    lone.ev(Event::Start);
    assert!(frames(&lone.timer_at(WORLD_RESUME_WAIT / 2)).is_empty());
    // Then it re-opens tick 9 with nobody online (and the fire goes on).
    let f = frames(&lone.timer_at(WORLD_RESUME_WAIT));
    assert_eq!(f[0].tick, Tick(9));
    assert!(f[0].uavs.iter().all(|u| !u.online));

    // Another mission's log, another version, records out of order.
    let mut other = cfg.clone();
    other.seed = 10;
    assert!(matches!(
        WorldNode::resume(other, &log),
        Err(ResumeError::OtherMission { .. })
    ));
    let mut entries = log.entries.clone();
    entries.remove(3);
    let gap = Recovered {
        entries,
        ..log.clone()
    };
    assert!(matches!(
        WorldNode::resume(cfg.clone(), &gap),
        Err(ResumeError::OutOfOrder {
            index: 3,
            found: 3,
            expected: 2
        })
    ));
    let mut entries = log.entries.clone();
    entries[0] = Entry::Header(LogHeader {
        version: 99,
        mission: cfg.mission(),
    });
    let old = Recovered { entries, ..log };
    assert!(matches!(
        WorldNode::resume(cfg, &old),
        Err(ResumeError::Version { found: 99 })
    ));
}

/// The view sample is the opened frame with the world's own counts and
/// cells, on every state of a run, and there is none before tick 0.
#[test]
fn the_view_sample_is_the_frame_with_the_worlds_own_counts() {
    let cfg = WorldConfig::new(RUN, small(0.1, 60), 3, 5);
    let mut h = Harness::new(cfg);
    assert_eq!(h.node.view(), None, "nothing to show before tick 0");
    h.everyone_up();
    let mut fire_seen = 0;
    while !h.node.world().is_done() {
        let view = h.node.view().expect("a sample once ticking");
        assert_eq!(view.topic(), Topic::WorldView);
        let Msg::WorldView(v) = view else {
            panic!("a world view: {view:?}");
        };
        let w = h.node.world();
        let o = w.outcome();
        assert_eq!(v.frame.tick, w.tick());
        assert_eq!(v.frame, *frames(&h.out).last().unwrap());
        assert_eq!(
            (v.drops, v.put_out, v.burnt_out, v.engine_failures),
            (o.drops, o.extinguished, o.burnt_out, o.engine_failures)
        );
        for (c, letter) in w.map().cells().zip(v.cells.chars()) {
            let want = match w.cell_state(c) {
                CellState::Burning { intensity, .. } => intensity.letter(),
                CellState::Extinguished => 'x',
                CellState::BurntOut => '_',
                CellState::Unburnt => '.',
                CellState::NotForest => w.map().terrain(c).map_or('#', |t| t.symbol()),
            };
            assert_eq!(letter, want, "{c}");
        }
        fire_seen += v.cells.chars().filter(|c| "LMHx_".contains(*c)).count();
        let t = h.tick();
        let world = h.node.world().clone();
        for i in 0..3 {
            h.send(&pilot(&world, i, (t as usize + usize::from(i)) % 3, true));
        }
    }
    assert!(fire_seen > 0, "the samples showed fire");
}

#[test]
fn a_move_is_taken_from_its_topic_only() {
    let w = World::new(&small(0.0, 40), 2, 1);
    let m = pilot(&w, 1, 0, false);
    assert_eq!(
        WorldInput::accept(Topic::Move(UavId(0)), Msg::Move(m)),
        Some(WorldInput::Move {
            slot: UavId(0),
            mv: m
        })
    );
    assert_eq!(WorldInput::accept(Topic::Tick, Msg::Move(m)), None);
    let frame = Msg::Frame(Arc::new(w.clone().begin_tick()));
    assert_eq!(WorldInput::accept(Topic::Move(UavId(1)), frame), None);
    let n = WorldNode::new(calm_config(2));
    assert_eq!(
        n.wiring(),
        Wiring {
            token: Peer::World,
            subs: vec![Sub::Moves],
            watches: Watch::All,
            announce_after: None,
            publishes: vec![
                Topic::Tick,
                Topic::UavTick(UavId(0)),
                Topic::UavTick(UavId(1))
            ],
        }
    );
}

/// The fleet's advertised largest size: every UAV up is that many alive.
#[test]
fn a_world_of_the_largest_fleet_all_up_reports_every_one_alive() {
    let n = UavId::MAX_FLEET;
    let mut h = Harness::up(calm_config(n));
    let alive: Vec<u32> = lines(&h.out)
        .iter()
        .filter_map(|l| match l {
            WorldLine::Progress { uavs_alive, .. } => Some(u32::from(*uavs_alive)),
            _ => None,
        })
        .collect();
    assert_eq!(alive, vec![u32::from(n)]);
    let out = h.live(Peer::Uav(UavId(n - 1)), false);
    assert!(lines(&out).contains(&WorldLine::Lost {
        uav: n - 1,
        tick: 0
    }));
}

/// What the simulator reads of the core: the open tick's frame and the
/// Moves the last tick applied.
#[test]
fn the_open_frame_and_the_last_moves_are_there_to_read() {
    let mut h = Harness::new(calm_config(2));
    assert_eq!(h.node.last_moves(), &[None, None]);
    h.everyone_up();
    let w = h.node.world().clone();
    let m = [pilot(&w, 0, 0, false), pilot(&w, 1, 1, false)];
    h.send(&m[1]);
    h.send(&m[0]);
    assert_eq!(h.node.last_moves(), &[Some(m[0]), Some(m[1])]);
    assert_eq!(h.node.frame().tick, Tick(1));
    assert_eq!(**h.node.frame(), *frames(&h.out).last().unwrap());
    // Tick 1: UAV 1 is silent and holds at the bound.
    let m0 = pilot(h.node.world(), 0, 0, false);
    h.send(&m0);
    h.timer_at(MOVE_WAIT);
    assert_eq!(h.node.last_moves(), &[Some(m0), None]);
    assert_eq!(h.node.frame().tick, Tick(2));
}

/// A frame nobody holds any more is written over for a later tick; one
/// still held is never touched.
#[test]
fn frames_are_reused_once_released_and_never_written_over_while_held() {
    let mut node = WorldNode::new(calm_config(1));
    let mut out = Vec::new();
    let mut ev = |node: &mut WorldNode, e| {
        out.clear();
        node.on_event(Duration::ZERO, e, &mut out);
    };
    ev(&mut node, Event::Start);
    ev(
        &mut node,
        Event::Peer {
            peer: Peer::Base(0),
            present: true,
        },
    );
    ev(
        &mut node,
        Event::Peer {
            peer: Peer::Uav(UavId(0)),
            present: true,
        },
    );
    let mut step = |node: &mut WorldNode| {
        let mv = pilot(node.world(), 0, 0, false);
        ev(node, Event::Input(WorldInput::Move { slot: UavId(0), mv }));
    };
    let first = Arc::as_ptr(node.frame());
    step(&mut node);
    step(&mut node);
    assert_eq!(node.frame().tick, Tick(2));
    assert_eq!(Arc::as_ptr(node.frame()), first, "frame 0's room is reused");
    let held = Arc::clone(node.frame());
    step(&mut node);
    step(&mut node);
    assert_eq!(node.frame().tick, Tick(4));
    assert!(!Arc::ptr_eq(node.frame(), &held));
    assert_eq!(held.tick, Tick(2), "a held frame keeps its state");
}

/// The simulator's experiments stop where success became impossible: a
/// fleet core told so ends there too, with the trace of `launch sim`.
#[test]
fn with_stop_when_lost_the_run_ends_at_the_first_lost_state() {
    let mut s = scenario(Some(SMALL), &[(2, 2, Intensity::High)], params(0.0, 1000));
    // Lost at the first growth: fuel never rises.
    s.params.min_fuel = World::new(&s, 1, 3).fuel();
    let mut cfg = WorldConfig::new(RUN, s, 1, 3);
    cfg.trace = true;
    let mut on = cfg.clone();
    on.stop_when_lost = true;
    let expected = direct_trace(&on, |t, i| (t as usize + usize::from(i)) % 3);
    let mut h = Harness::up(on.clone());
    fly(&mut h, u32::MAX);
    let lost = h.tick();
    assert!(h.node.is_finished() && finished(&h.out));
    assert!(h.node.world().success_impossible() && !h.node.world().is_done());
    assert!(lost > 0 && lost < 1000, "lost at {lost}");
    assert!(trace_text(&h.out) == expected, "the traces differ");
    assert_eq!(frames(&h.out).last().unwrap().tick.0, lost - 1, "not sent");
    let r = result(&h);
    assert!(!r.stopped && !r.outcome.success);
    assert_eq!(r.outcome.ticks, lost);
    assert!(matches!(lines(&h.out).last(), Some(WorldLine::Result(_))));
    assert!(h.timers.is_empty());
    // Off (the default), the same run goes on past it.
    assert!(!cfg.stop_when_lost);
    let mut h = Harness::up(cfg);
    fly(&mut h, lost + 1);
    assert!(!h.node.is_finished() && h.node.result().is_none());
    assert_eq!(frames(&h.out).last().unwrap().tick.0, lost + 1);
    // Lost from the start: tick 0 is traced, nothing is sent.
    on.scenario.params.min_fuel += 1;
    let h = Harness::up(on);
    assert!(finished(&h.out) && frames(&h.out).is_empty());
    assert_eq!(result(&h).outcome.ticks, 0);
}

/// The drones' telemetry is heard and passed on only while no base
/// replica's token is up; the last one's loss re-sends the open frame, on
/// which the drones say where they are.
#[test]
fn the_world_relays_telemetry_and_its_frame_only_while_no_replica_is_up() {
    use messages::node::{Effect, Sub};
    use messages::wire::uav_to_base::Telemetry;
    let mut h = Harness::up(WorldConfig::new(RUN, small(0.0, 50), 2, 1));
    h.live(Peer::Base(1), true);
    let subs = |out: &[Cmd]| -> Vec<Effect> {
        out.iter()
            .filter_map(|c| match c {
                Command::Do(e @ (Effect::Subscribe(_) | Effect::Unsubscribe(_))) => Some(e.clone()),
                _ => None,
            })
            .collect()
    };
    let t = Telemetry {
        wire_version: messages::WIRE_VERSION,
        tick: Tick(0),
        uav: UavId(1),
        state: h.node.frame().uavs[1].state,
        goal: None,
        entered_goal: false,
        stop_signal: false,
        landed: false,
    };
    let relayed = |out: &[Cmd]| {
        out.iter()
            .any(|c| matches!(c, Command::Do(Effect::Send(Msg::Relayed(r))) if *r == t))
    };
    let whole = |out: &[Cmd]| {
        let is_whole = |c: &Cmd| matches!(c.sent(), Some(Msg::RelayedFrame(_)));
        out.iter().filter(|c| is_whole(c)).count()
    };
    let hear = |h: &mut Harness| h.ev(Event::Input(WorldInput::Telemetry { slot: UavId(1), t }));
    // One replica of two goes: nothing changes.
    let out = h.live(Peer::Base(0), false);
    assert!(subs(&out).is_empty() && frames(&out).is_empty(), "{out:?}");
    assert!(!relayed(&hear(&mut h)));
    // The last goes: telemetry is heard, the open frame sent again, and
    // whole to the drones too.
    let out = h.live(Peer::Base(1), false);
    assert_eq!(subs(&out), vec![Effect::Subscribe(Sub::Telemetry)]);
    assert_eq!(frames(&out).len(), 1);
    assert_eq!(frames(&out)[0].tick, Tick(0));
    assert_eq!(whole(&out), 1);
    assert!(relayed(&hear(&mut h)));
    // Telemetry on another drone's topic is not passed on.
    let out = h.ev(Event::Input(WorldInput::Telemetry { slot: UavId(0), t }));
    assert!(!relayed(&out));
    // A replica back: no more.
    let out = h.live(Peer::Base(1), true);
    assert_eq!(subs(&out), vec![Effect::Unsubscribe(Sub::Telemetry)]);
    assert!(!relayed(&hear(&mut h)));
    let out = h.ev(Event::Timer(WorldTimer::Resend));
    assert_eq!((frames(&out).len(), whole(&out)), (1, 0));
}

/// With replicas, tick 0 waits for every one (none misses the start).
#[test]
fn tick_zero_waits_for_every_base_replica() {
    let mut cfg = WorldConfig::new(RUN, small(0.0, 50), 1, 1);
    cfg.bases = 2;
    let mut h = Harness::new(cfg);
    h.live(Peer::Uav(UavId(0)), true);
    assert!(frames(&h.live(Peer::Base(1), true)).is_empty());
    let out = h.live(Peer::Base(0), true);
    assert_eq!(frames(&out).len(), 1);
}
