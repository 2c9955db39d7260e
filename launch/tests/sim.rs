//! The in-process simulator: determinism, seeds, invariants, replay.

use base_station::Mode;
use launch::invariants::{Checker, Received};
use launch::sim::{self, Mission};
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::WorldTick;
use messages::{Scenario, Water};
use std::sync::{Arc, OnceLock};
use uav_agent::controllers::{ControllerKind, Controllers, controllers_for};

// The fleet's in-memory bus tests compare traces the same way.
#[path = "../../tests/src/trace_frames.rs"]
mod trace_frames;
use trace_frames::{ends_with_radio_counts, frames};

fn whole() -> &'static Arc<Controllers> {
    static C: OnceLock<Arc<Controllers>> = OnceLock::new();
    C.get_or_init(|| controllers_for(&messages::Map::default_map(), ControllerKind::Whole).unwrap())
}

/// One hand-over: from `tick` on, `to` allocates, not `from`.
fn handed(
    tick: u32,
    from: uav_agent::node::Allocating,
    to: uav_agent::node::Allocating,
) -> Vec<sim::Failover> {
    vec![sim::Failover { tick, from, to }]
}

fn mission(s: &str, n: u16, mode: Mode, seed: u64) -> Mission {
    let mut m = Mission::new(Scenario::load(s).unwrap(), n, mode, seed);
    m.check = true;
    m
}

#[test]
fn two_runs_with_one_seed_give_identical_traces() {
    let mut m = mission("S4", 3, Mode::NonSync, 11);
    m.trace = true;
    let a = sim::run(&m, whole()).unwrap();
    let b = sim::run(&m, whole()).unwrap();
    assert_eq!(a.outcome, b.outcome);
    let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
    assert!(ta.lines().count() > 1000, "a real mission trace");
    assert_eq!(ta, tb);
    // Engine failures are drawn: with another seed the run differs.
    m.seed = 12;
    let c = sim::run(&m, whole()).unwrap();
    assert_ne!(c.trace.unwrap(), ta);
}

#[test]
fn without_engine_failures_the_seed_does_not_matter() {
    for s in ["S1", "S5"] {
        let mut sc = Scenario::load(s).unwrap();
        sc.params.p_fail = 0.0;
        let run = |seed| {
            let mut m = Mission::new(sc.clone(), 2, Mode::Sync, seed);
            m.trace = true;
            sim::run(&m, whole()).unwrap()
        };
        let a = run(1);
        assert_eq!(a.outcome.engine_failures, 0);
        for seed in [2, 99, u64::MAX] {
            let b = run(seed);
            assert_eq!(a.outcome, b.outcome, "{s} seed {seed}");
            // The header names the seed; everything after it is the same.
            let body = |t: &str| t.lines().skip(1).collect::<Vec<_>>().join("\n");
            assert_eq!(
                body(a.trace.as_ref().unwrap()),
                body(b.trace.as_ref().unwrap())
            );
        }
    }
}

#[test]
fn no_uavs_burn_every_forest_cell() {
    for s in Scenario::all_builtin() {
        let m = Mission::new(s.clone(), 0, Mode::Sync, 1);
        let o = sim::run(&m, whole()).unwrap().outcome;
        assert!(!o.success, "{}", s.name);
        assert_eq!(
            (o.fuel, o.burnt_out, o.extinguished),
            (0, 50, 0),
            "{}",
            s.name
        );
    }
}

#[test]
fn the_invariants_hold_over_many_seeds_for_every_scenario_and_both_modes() {
    let mut runs = 0;
    for s in Scenario::all_builtin() {
        for mode in [Mode::Sync, Mode::NonSync] {
            for seed in 1..=4u64 {
                for n in [1u16, 3, 6] {
                    let mut m = Mission::new(s.clone(), n, mode, seed * 1000 + u64::from(n));
                    m.check = true;
                    // A higher failure rate exercises landing and take-off.
                    m.scenario.params.p_fail = if seed % 2 == 0 { 0.05 } else { 0.01 };
                    if let Err(v) = sim::run(&m, whole()) {
                        panic!("{} {:?} seed {} n {}: {v}", s.name, mode, m.seed, n);
                    }
                    runs += 1;
                }
            }
        }
    }
    assert_eq!(runs, 6 * 2 * 4 * 3);
}

/// The property the checker finds broken by one doctored step of UAV 0,
/// from `before` to `after` on S1.
fn broken(
    world: &fire_world::World,
    before: &WorldTick,
    received: Received,
    mv: Option<Move>,
    after: &WorldTick,
) -> &'static str {
    let mut c = Checker::new(&Scenario::load("S1").unwrap().map);
    c.check(world, before, &[received], &[mv], after)
        .unwrap_err()
        .property
}

#[test]
fn the_checker_catches_a_refill_away_from_the_base() {
    // A world at state 0, and a doctored next frame where UAV 0 gained water
    // in the middle of the map.
    let s = Scenario::load("S1").unwrap();
    let mut world = fire_world::World::new(&s, 1, 1);
    let mut before = world.begin_tick();
    before.uavs[0].state.water = Water(2);
    let mut after = before.clone();
    after.tick = before.tick.next();
    after.uavs[0].state.cell = messages::Cell::new(1, 5);
    after.uavs[0].state.water = Water(3);
    let none = Received {
        goal: None,
        drop_water: false,
    };
    assert_eq!(
        broken(&world, &before, none, None, &after),
        "a refill only at the base"
    );
}

#[test]
fn the_checker_catches_a_drop_without_drop_water() {
    let s = Scenario::load("S1").unwrap();
    let mut world = fire_world::World::new(&s, 1, 1);
    let before = world.begin_tick();
    let mut after = before.clone();
    after.tick = before.tick.next();
    after.uavs[0].state.cell = messages::Cell::new(1, 5);
    after.uavs[0].state.water = Water(3);
    let mv = Move {
        wire_version: messages::WIRE_VERSION,
        tick: before.tick,
        uav: messages::UavId(0),
        next: after.uavs[0].state,
        dropped: true,
    };
    let goal_only = Received {
        goal: Some(messages::Cell::new(1, 5)),
        drop_water: false,
    };
    assert_eq!(
        broken(&world, &before, goal_only, Some(mv), &after),
        "a drop only on entering the goal with DropWater and water"
    );
}

fn radio(loss: f64, latency: (u32, u32)) -> messages::radio::Radio {
    let mut r = messages::radio::Radio::perfect();
    r.range.base_loss = loss;
    r.latency = messages::radio::Latency {
        fixed: latency.0,
        jitter: latency.1,
    };
    r
}

#[test]
fn a_perfect_radio_gives_the_same_run_as_no_radio() {
    // The telemetry path (base allocates from radioed drone reports, drones
    // act on received orders) must equal the frame path when nothing is lost
    // or late: engine failures (S4 has many) exercise availability too.
    for (s, mode) in [
        ("S4", Mode::Sync),
        ("S6", Mode::NonSync),
        ("S1", Mode::NonSync),
    ] {
        let mut a = mission(s, 3, mode, 21);
        a.trace = true;
        let mut b = a.clone();
        b.radio = Some(radio(0.0, (0, 0)));
        let (ra, rb) = (
            sim::run(&a, whole()).unwrap(),
            sim::run(&b, whole()).unwrap(),
        );
        assert_eq!(ra.outcome, rb.outcome, "{s}");
        // Equal but for the header (which names the radio) and the radio's
        // closing line of counts.
        let tb = rb.trace.clone().unwrap();
        assert!(ends_with_radio_counts(&tb), "{s}");
        assert!(
            frames(&ra.trace.unwrap()) == frames(&tb),
            "{s}: the frames differ"
        );
        let rep = rb.radio.unwrap();
        assert!(
            rep.links
                .iter()
                .all(|l| l.down.lost == 0 && l.up.lost == 0 && l.stale_ticks == 0)
        );
        // Two messages down (Goal, DropWater) and one up per UAV per tick.
        let ticks = ra.outcome.ticks;
        assert!(
            rep.links
                .iter()
                .all(|l| l.down.sent == 2 * ticks && l.up.sent == ticks)
        );
    }
}

#[test]
fn the_invariants_hold_under_heavy_loss_and_latency() {
    for s in Scenario::all_builtin() {
        for (loss, lat) in [(0.5, (0, 0)), (0.3, (2, 3)), (0.9, (1, 0))] {
            let mut m = Mission::new(s.clone(), 4, Mode::NonSync, 5);
            m.check = true;
            m.radio = Some(radio(loss, lat));
            let rep = sim::run(&m, whole()).unwrap_or_else(|v| panic!("{} {loss}: {v}", s.name));
            let r = rep.radio.unwrap();
            let (sent, lost): (u32, u32) = r.links.iter().fold((0, 0), |a, l| {
                (a.0 + l.down.sent + l.up.sent, a.1 + l.down.lost + l.up.lost)
            });
            let share = f64::from(lost) / f64::from(sent);
            assert!(
                (share - loss).abs() < 0.05,
                "{}: lost {share} for {loss}",
                s.name
            );
        }
    }
}

#[test]
fn with_every_link_down_no_drone_gets_a_goal_and_nothing_is_put_out() {
    let mut m = mission("S3", 3, Mode::Sync, 2);
    let mut r = messages::radio::Radio::perfect();
    r.outages.push(messages::radio::Outage {
        from: 0,
        to: 100_000,
        uav: None,
        ways: messages::radio::Ways::Both,
    });
    m.radio = Some(r);
    let rep = sim::run(&m, whole()).unwrap();
    assert_eq!(
        (
            rep.outcome.drops,
            rep.outcome.extinguished,
            rep.outcome.fuel
        ),
        (0, 0, 0)
    );
    let r = rep.radio.unwrap();
    assert!(
        r.links
            .iter()
            .all(|l| l.down.delivered == 0 && l.down.lost_outage == l.down.sent)
    );
}

#[test]
fn the_largest_fleet_runs_and_reports_every_one_online() {
    // The advertised largest fleet: every count (online, alive, goals
    // heard) and every id must hold 1024, which a u8 does not.
    let n = messages::UavId::MAX_FLEET;
    let mut m = mission("S1", n, Mode::Sync, 5);
    m.scenario.params.max_ticks = 4;
    m.scenario.params.p_fail = 0.0;
    let r = sim::run(&m, whole()).unwrap();
    assert_eq!(r.online, n);
    assert_eq!(r.outcome.ticks, 4);
    assert_eq!(r.uav_ticks, 4 * u64::from(n));
}

/// The base stopped for good: the drones allocate for themselves with the
/// base's code, from the frame and each other's telemetry, and the run is
/// the one in which nothing failed, tick for tick. Every scenario, both
/// modes, two seeds, engine failures on.
#[test]
fn with_the_base_stopped_for_good_the_drones_allocate_and_nothing_changes() {
    every_mission(|mut m, plain, what| {
        assert!(plain.allocation.failovers.is_empty());
        assert_eq!(plain.allocation.by_drones, 0);
        m.stops = vec![sim::Stop {
            who: messages::node::Peer::Base(0),
            at: 15,
        }];
        let r = drones_from(&m, &plain, &what, 15);
        // Every tick from the stop on, up to the last decided.
        let decided = r.outcome.ticks - 15;
        assert!(
            r.allocation.by_drones + 1 >= decided && r.allocation.by_drones <= decided,
            "{what}: {} of {decided}",
            r.allocation.by_drones
        );
    });
}

/// Runs `check` on S1..S6, both modes, seeds 1 and 2, 4 UAVs: the mission
/// (traced), its run with nothing stopped, and its name.
fn every_mission(mut check: impl FnMut(Mission, sim::Report, String)) {
    for s in ["S1", "S2", "S3", "S4", "S5", "S6"] {
        for mode in [Mode::Sync, Mode::NonSync] {
            for seed in [1, 2] {
                let mut m = mission(s, 4, mode, seed);
                m.trace = true;
                let plain = sim::run(&m, whole()).unwrap();
                check(m, plain, format!("{s} {mode:?} seed {seed}"));
            }
        }
    }
}

/// Two base replicas: one stopped for good, then both at different
/// ticks. While one lives the drones take its orders and never allocate;
/// with both gone they do. Every scenario, both modes, two seeds: the
/// trace is the run with one base and nothing stopped, 0 divergences.
#[test]
fn with_two_replicas_any_may_stop_and_nothing_changes() {
    use messages::node::Peer;
    use uav_agent::node::Allocating;
    let stop = |k, at| sim::Stop {
        who: Peer::Base(k),
        at,
    };
    every_mission(|mut m, plain, what| {
        m.bases = 2;
        let both = sim::run(&m, whole()).unwrap();
        assert_eq!(both.trace, plain.trace, "{what}: both replicas up");
        assert_eq!(both.allocation, sim::AllocationReport::default(), "{what}");
        for first in [0, 1] {
            m.stops = vec![stop(first, 10)];
            let one = sim::run(&m, whole()).unwrap();
            assert_eq!(one.trace, plain.trace, "{what}: base-{first} stopped");
            let failovers = if first == 0 {
                handed(10, Allocating::Base(0), Allocating::Base(1))
            } else {
                Vec::new()
            };
            let want = sim::AllocationReport {
                by_drones: 0,
                failovers,
                divergences: 0,
            };
            assert_eq!(one.allocation, want, "{what}: base-{first} stopped");
        }
        m.stops = vec![stop(1, 10), stop(0, 25)];
        drones_from(&m, &plain, &format!("{what}: both stopped"), 25);
    });
}

/// Runs `m`, whose last base stops at `at`: the trace of `plain`, the
/// drones allocating from `at`, no orders that differed.
fn drones_from(m: &Mission, plain: &sim::Report, what: &str, at: u32) -> sim::Report {
    use uav_agent::node::Allocating;
    let r = sim::run(m, whole()).unwrap();
    assert_eq!(r.trace, plain.trace, "{what}");
    assert_eq!(r.allocation.divergences, 0, "{what}");
    let to_drones = handed(at, Allocating::Base(0), Allocating::Drones);
    assert_eq!(r.allocation.failovers, to_drones, "{what}");
    r
}

/// Over the emulated radio the drones do not allocate (docs/radio.md):
/// with the base gone each flies on its last orders.
#[test]
fn over_the_radio_a_drone_without_base_keeps_its_last_orders() {
    let mut m = mission("S1", 3, Mode::Sync, 3);
    m.radio = Some(messages::radio::Radio::default());
    m.stops = vec![sim::Stop {
        who: messages::node::Peer::Base(0),
        at: 10,
    }];
    let r = sim::run(&m, whole()).unwrap();
    assert!(r.allocation.failovers.is_empty());
    assert_eq!(r.allocation.by_drones, 0);
}

#[test]
fn each_hand_over_is_reported_once_at_the_first_tick_a_drone_saw_it() {
    use uav_agent::node::{Allocating, FailoverLine};
    let (b0, b1, d) = (Allocating::Base(0), Allocating::Base(1), Allocating::Drones);
    let line = |uav, tick, from, to| FailoverLine {
        uav,
        tick,
        from,
        to,
    };
    let lines = [
        line(0, 30, b0, b1),
        line(1, 31, b0, b1),
        line(0, 50, b1, d),
        line(1, 50, b1, d),
        line(1, 87, d, b0),
        line(0, 86, d, b0),
        line(2, 120, b0, d),
    ];
    let drones = [(36, 0), (40, 1), (2, 0)];
    let r = sim::AllocationReport::gather(drones.into_iter(), lines.into_iter());
    let at = |tick, from, to| sim::Failover { tick, from, to };
    assert_eq!(
        r.failovers,
        vec![at(30, b0, b1), at(50, b1, d), at(86, d, b0), at(120, b0, d)]
    );
    assert_eq!((r.by_drones, r.divergences), (40, 1));
    assert_eq!(
        r.summary().unwrap(),
        "allocation handed over: base-0 to base-1 at tick 30, base-1 to drones at tick 50, \
         drones to base-0 at tick 86, base-0 to drones at tick 120; \
         allocated by the drones for 40 ticks; \
         1 orders differed from another's of their tick (each drone kept those it follows)"
    );
}

#[test]
fn each_process_has_one_core_on_the_bus() {
    use messages::node::Peer;
    let uavs = 3;
    let peers = [
        Peer::World,
        Peer::Base(0),
        Peer::Uav(messages::UavId(0)),
        Peer::Uav(messages::UavId(2)),
        Peer::Base(1),
        Peer::Base(2),
    ];
    for (i, p) in peers.into_iter().enumerate() {
        assert_eq!(sim::core_of(p, uavs), [0, 1, 2, 4, 5, 6][i], "{p:?}");
        assert_eq!(sim::peer_at(sim::core_of(p, uavs), uavs), p);
    }
}
