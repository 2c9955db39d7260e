//! The node cores on the bus equal `launch sim`, tick for tick, with and
//! without the emulated radio, on a perfect and on a bad network.

use super::*;
use crate::trace_frames::{ends_with_radio_counts, frames};
use base_station::Mode;
use base_station::node::BaseLine;
use launch::sim::{self, FIRST_UAV};
use messages::Scenario;
use messages::radio::{Latency, Outage, Radio, Range, Ways};
use uav_agent::controllers::ControllerKind;
use uav_agent::node::UavLine;

const MAX_EVENTS: u64 = 20_000_000;

pub(super) fn controllers(s: &Scenario) -> Arc<Controllers> {
    uav_agent::controllers_for(&s.map, ControllerKind::Whole).expect("S1..S6 synthesize")
}

pub(super) fn lossy() -> Radio {
    Radio {
        seed: None,
        range: Range {
            reliable: Some(3.0),
            lost: Some(7.0),
            base_loss: 0.05,
        },
        latency: Latency {
            fixed: 1,
            jitter: 2,
        },
        outages: vec![
            Outage {
                from: 40,
                to: 70,
                uav: Some(1),
                ways: Ways::Down,
            },
            Outage {
                from: 100,
                to: 110,
                uav: None,
                ways: Ways::Both,
            },
        ],
        per_tick: Some(1),
        stale_after: Some(3),
    }
}

pub(super) fn mission(
    name: &str,
    uavs: u16,
    mode: Mode,
    seed: u64,
    radio: Option<Radio>,
) -> Mission {
    let s = Scenario::builtin(name)
        .expect("a builtin scenario")
        .expect("it parses");
    let mut m = Mission::new(s, uavs, mode, seed);
    m.trace = true;
    m.radio = radio;
    m
}

/// Whether a bus run is the simulator's run `want`: the same trace,
/// outcome and radio counts, every core within its role's rights, and
/// nobody having given up waiting (what the network lost, the re-sends
/// brought). The first difference, said.
pub(super) fn judge(m: &Mission, want: &sim::Report, got: &BusReport) -> Result<(), String> {
    let want_trace = want
        .trace
        .as_deref()
        .expect("the simulator was asked for a trace");
    if let Some(line) = fire_world::trace::first_mismatch(want_trace, &got.trace) {
        return Err(format!(
            "{} {:?} seed {}: the bus trace differs from the simulator's at line {line:?}",
            m.scenario.name, m.mode, m.seed
        ));
    }
    if got.result.outcome != want.outcome {
        return Err(format!(
            "outcome {:?}, not {:?}",
            got.result.outcome, want.outcome
        ));
    }
    if got.radio != want.radio {
        return Err(format!(
            "radio counts {:?}, not {:?}",
            got.radio, want.radio
        ));
    }
    // Every core kept to its role's rights (fleet_runtime::net::acl).
    if got.denied != 0 {
        return Err(format!(
            "{} puts or subscriptions outside a role's rights",
            got.denied
        ));
    }
    let drones = FIRST_UAV..FIRST_UAV + usize::from(m.uavs);
    for l in got.lines[drones].iter().flatten() {
        // A hand-over line says who allocates; the done line what it did.
        if serde_json::from_str::<uav_agent::node::FailoverLine>(l).is_ok() {
            continue;
        }
        let u: UavLine = serde_json::from_str(l).map_err(|e| format!("a UAV's line {l}: {e}"))?;
        if (u.stats.without_orders, u.stats.missing) != (0, 0) {
            return Err(format!("a UAV gave up waiting: {l}"));
        }
    }
    for l in &got.lines[1] {
        if let Ok(BaseLine::Done { missing, .. }) = serde_json::from_str(l)
            && missing != 0
        {
            return Err(format!("the base gave up waiting: {l}"));
        }
    }
    Ok(())
}

/// Runs `m` in the simulator and on the bus and compares everything.
fn same_as_sim(m: &Mission, net: Network) -> BusReport {
    let ctrl = controllers(&m.scenario);
    let want = sim::run(m, &ctrl).expect("the invariants hold");
    let got = run(m, &ctrl, net, MAX_EVENTS).expect("the bus run ends");
    if let Err(e) = judge(m, &want, &got) {
        panic!("{e}");
    }
    got
}

/// The bus routes by `Sub::matches`; Zenoh by key expressions: they agree
/// on every subscription and topic of a fleet, so the bus delivers what a
/// process would get.
#[test]
fn the_bus_routes_as_zenohs_key_expressions_do() {
    use messages::UavId;
    use messages::node::{Sub, Topic};
    let (a, b) = (UavId(3), UavId(200));
    let topics = [
        Topic::Tick,
        Topic::Orders(a, 0),
        Topic::Orders(a, 7),
        Topic::Orders(b, 1),
        Topic::Orders(b, 0),
        Topic::Orders(a, 2),
        Topic::Move(a),
        Topic::Telemetry(b),
        Topic::Relayed(a),
        Topic::WorldView,
        Topic::BaseView,
    ];
    let subs = [
        Sub::Moves,
        Sub::Telemetry,
        Sub::Relayed,
        Sub::Orders,
        Sub::OrdersOf(a),
        Sub::OrdersOf(b),
        Sub::Views,
        Sub::One(Topic::Tick),
        Sub::One(Topic::Orders(a, 0)),
        Sub::One(Topic::Orders(a, 2)),
    ];
    let mut matched = 0;
    for s in subs {
        for t in topics {
            let by_key =
                fleet_runtime::net::acl::covers(&keys::of_sub("r", s), &keys::of_topic("r", t));
            assert_eq!(s.matches(t), by_key, "{s:?} on {t:?}");
            matched += usize::from(by_key);
        }
    }
    // Moves 1, telemetry 1, relayed 1, orders 5, orders of a 3, orders of
    // b 2, views 2, tick 1, two single orders topics 1 each.
    assert_eq!(matched, 18);
}

#[test]
fn without_a_radio_the_cores_on_a_perfect_bus_are_the_simulator() {
    for mode in [Mode::Sync, Mode::NonSync] {
        let r = same_as_sim(&mission("S1", 3, mode, 11, None), Network::default());
        assert_eq!(r.dropped, 0);
        assert!(r.radio.is_none());
        // Every publisher a core has the shell declare ahead is one it
        // sends on (and, judged above, one its rights let it put on).
        assert_eq!(r.unsent, [], "declared ahead and never sent");
    }
}

#[test]
fn with_a_lossy_radio_the_cores_are_the_simulator_on_two_scenarios_and_both_modes() {
    for (name, uavs) in [("S1", 3), ("S4", 4)] {
        for mode in [Mode::Sync, Mode::NonSync] {
            let m = mission(name, uavs, mode, 5, Some(lossy()));
            let r = same_as_sim(&m, Network::default());
            let radio = r.radio.expect("a radio run reports its links");
            let lost: u32 = radio.links.iter().map(|l| l.down.lost + l.up.lost).sum();
            let late: u32 = radio.links.iter().map(|l| l.down.late + l.up.late).sum();
            assert!(
                lost > 0 && late > 0,
                "{name}: the radio lost {lost}, delayed {late}"
            );
        }
    }
}

#[test]
fn a_shuffling_duplicating_dropping_network_changes_nothing() {
    // The radio decides what the base and the drones hear; the network's own
    // losses are made good by the re-sends, so the run is the same.
    let net = Network {
        seed: 3,
        shuffle: true,
        duplicate: 0.2,
        drop: 0.1,
    };
    let r = same_as_sim(&mission("S2", 3, Mode::Sync, 8, Some(lossy())), net);
    assert!(r.dropped > 100, "{} samples dropped", r.dropped);
    for seed in 10..14 {
        let net = Network { seed, ..net };
        same_as_sim(&mission("S1", 3, Mode::NonSync, seed, Some(lossy())), net);
    }
    let r = same_as_sim(&mission("S1", 2, Mode::NonSync, 9, None), net);
    assert!(r.dropped > 100, "{} samples dropped", r.dropped);
}

/// What a drone hears in a tick does not grow with the fleet: its own part
/// of the frame and its orders (about 20 bytes); only the
/// bases hear the whole frame. With every frame carrying every UAV, a
/// drone of 32 heard 9 bytes per UAV of the fleet, 288 and more, a tick.
#[test]
fn a_drone_hears_the_same_bytes_a_tick_in_a_fleet_of_8_and_of_32() {
    let perfect = Network {
        seed: 0,
        shuffle: false,
        duplicate: 0.0,
        drop: 0.0,
    };
    let per_tick = |n: u16| {
        let mut m = mission("S6", n, Mode::Sync, 3, None);
        m.scenario.params.max_ticks = 40;
        let r = same_as_sim(&m, perfect);
        let ticks = u64::from(r.result.outcome.ticks) + 1;
        let uavs = &r.heard[FIRST_UAV..FIRST_UAV + usize::from(n)];
        let most = uavs.iter().max().copied().unwrap_or(0) as f64 / ticks as f64;
        (
            most,
            r.heard[sim::BASE] as f64 / ticks as f64 / f64::from(n),
        )
    };
    let (small, base_small) = per_tick(8);
    let (large, base_large) = per_tick(32);
    assert!(
        small < 30.0 && large < 30.0,
        "{small} and {large} bytes a tick"
    );
    assert!((large - small).abs() < 1.0, "{small} against {large}");
    // The base hears the whole frame: linear in the fleet, so the same
    // bytes per UAV at both sizes (give or take the fire map).
    assert!(
        base_large / base_small < 1.5,
        "{base_small} against {base_large}"
    );
}

/// The base stopped for good on a network that shuffles, duplicates and
/// drops: the drones' own allocation (their telemetry relayed by the
/// world) still gives the run with a base, and every subscription the
/// cores add at run time is within their rights.
#[test]
fn with_the_base_stopped_a_faulty_network_still_gives_the_run_with_a_base() {
    let net = Network {
        seed: 5,
        shuffle: true,
        duplicate: 0.2,
        drop: 0.1,
    };
    for (s, mode, seed) in [("S1", Mode::Sync, 3), ("S2", Mode::NonSync, 4)] {
        let plain = mission(s, 3, mode, seed, None);
        let mut m = plain.clone();
        m.stops = vec![sim::Stop {
            who: messages::node::Peer::Base(0),
            at: 20,
        }];
        let ctrl = controllers(&m.scenario);
        let want = sim::run(&plain, &ctrl).expect("the invariants hold");
        let got = run(&m, &ctrl, net, MAX_EVENTS).expect("the bus run ends");
        if let Err(e) = judge(&plain, &want, &got) {
            panic!("{e}");
        }
        assert!(got.dropped > 0 && got.duplicated > 0);
        let failovers: Vec<&String> = got.lines[2..]
            .iter()
            .flatten()
            .filter(|l| l.contains("uav_failover"))
            .collect();
        assert_eq!(failovers.len(), 3, "each drone took over: {failovers:?}");
    }
}

#[test]
fn a_perfect_radio_in_the_fleet_is_no_radio() {
    let ctrl = controllers(&Scenario::builtin("S3").unwrap().unwrap());
    let with = run(
        &mission("S3", 3, Mode::Sync, 2, Some(Radio::perfect())),
        &ctrl,
        Network::default(),
        MAX_EVENTS,
    )
    .unwrap();
    let without = run(
        &mission("S3", 3, Mode::Sync, 2, None),
        &ctrl,
        Network::default(),
        MAX_EVENTS,
    )
    .unwrap();
    assert_eq!(with.result.outcome, without.result.outcome);
    // The traces differ only in their header (which names the radio) and
    // the radio's closing line of counts.
    assert!(ends_with_radio_counts(&with.trace));
    assert!(
        frames(&with.trace) == frames(&without.trace),
        "the frames differ"
    );
    let links = with.radio.unwrap().links;
    assert!(
        links
            .iter()
            .all(|l| l.down.lost + l.up.lost == 0 && l.down.sent > 0)
    );
}

/// A second replica with a valid identity that publishes other orders (a
/// fixture: every goal moved) is counted as a divergence by every drone it
/// orders, and changes nothing: the drones follow base-0, and the trace is
/// the run without it. The same on a shuffling, duplicating, dropping
/// network, where its orders often come first.
#[test]
fn a_replica_that_publishes_other_orders_is_counted_and_changes_nothing() {
    use base_station::node::{BaseConfig, BaseNode};
    use messages::node::Host;
    let bad = Network {
        seed: 9,
        shuffle: true,
        duplicate: 0.2,
        drop: 0.1,
    };
    for (net, s, mode, seed) in [
        (Network::default(), "S1", Mode::Sync, 3),
        (bad, "S2", Mode::NonSync, 4),
    ] {
        let m = mission(s, 3, mode, seed, None);
        let ctrl = controllers(&m.scenario);
        let want = sim::run(&m, &ctrl).expect("the invariants hold");
        let mut cfg = BaseConfig::new(m.scenario.map.clone(), m.mode, m.uavs);
        cfg.replica = 1;
        let liar = Liar {
            base: BaseNode::new(cfg),
            to: m.scenario.map.base(),
            or: m
                .scenario
                .map
                .cells()
                .find(|&c| m.scenario.map.is_forest(c))
                .unwrap(),
        };
        let fixtures: Vec<Box<dyn messages::node::Core>> = vec![Box::new(Host::new(liar))];
        let got = run_with_fixtures(&m, &ctrl, &mut net.chooser(), MAX_EVENTS, fixtures)
            .expect("the bus run ends");
        if let Err(e) = judge(&m, &want, &got) {
            panic!("{s}: {e}");
        }
        let divergent: Vec<u32> = got.lines[FIRST_UAV..FIRST_UAV + 3]
            .iter()
            .map(|ls| {
                ls.iter()
                    .find_map(|l| serde_json::from_str::<UavLine>(l).ok())
                    .expect("each drone's last line")
                    .stats
                    .divergent
            })
            .collect();
        // Each drone, about every tick it was ordered (a goal the liar
        // moved onto the honest one's cell is the only one that agrees).
        let ticks = want.outcome.ticks;
        for d in &divergent {
            assert!(
                *d >= ticks / 2,
                "{s}: divergences {divergent:?} in {ticks} ticks"
            );
        }
        assert_eq!(got.denied, 0, "the liar keeps to a replica's rights");
    }
}
