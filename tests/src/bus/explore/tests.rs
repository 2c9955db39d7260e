//! Every interleaving of a few ticks of a small fleet, within a bound,
//! ends as `launch sim` does.

use super::*;
use crate::bus::tests::{controllers, judge, lossy, mission};
use base_station::Mode;
use launch::sim;

/// A mission cut to its first `ticks` states: short enough that every
/// path runs to the end.
fn short(uavs: u16, mode: Mode, ticks: u32, radio: bool) -> Mission {
    let mut m = mission("S1", uavs, mode, 7, radio.then(lossy));
    m.scenario.params.max_ticks = ticks;
    m
}

/// Explores `m` within `bound`, every path judged against the simulator.
fn every_path_is_the_simulator(m: &Mission, bound: Bound) -> Explored {
    let ctrl = controllers(&m.scenario);
    let want = sim::run(m, &ctrl).expect("the invariants hold");
    let found = explore(m, &ctrl, bound, |got| match got {
        Ok(r) => judge(m, &want, r),
        // DESIGN 6: every message is re-sent until it is answered, so no
        // drop may stall the fleet.
        Err(e) => Err(e.to_string()),
    })
    .unwrap_or_else(|c| panic!("path {:?}: {}", c.choices, c.reason));
    println!(
        "{} UAV(s) {:?}, {} ticks, radio {}: {} interleavings explored ({} lossy), {} choices deep",
        m.uavs,
        m.mode,
        m.scenario.params.max_ticks,
        m.radio.is_some(),
        found.paths,
        found.lossy,
        found.deepest
    );
    found
}

#[test]
fn the_explorer_enumerates_each_path_once() {
    // Two choices of three options each, at most one fault: the perfect
    // path, then each single fault (2 + 2): five paths, no repeat.
    let mut seen = Vec::new();
    let mut prefix = Some(Vec::new());
    while let Some(p) = prefix {
        let mut s = Script {
            prefix: p,
            trail: Vec::new(),
            depth: 2,
        };
        let a = s.choose(3);
        let b = s.choose(3);
        assert_eq!(s.choose(3), 0, "past the depth, the default");
        seen.push((a, b));
        prefix = s.next_path(1);
    }
    assert_eq!(seen, [(0, 0), (0, 1), (0, 2), (1, 0), (2, 0)]);
}

#[test]
fn one_uav_every_drop_duplicate_and_reorder_of_its_first_ticks_is_the_simulator() {
    let bound = Bound {
        depth: 40,
        faults: 2,
        max_events: 100_000,
    };
    let found = every_path_is_the_simulator(&short(1, Mode::Sync, 4, false), bound);
    assert!(found.lossy > 0 && found.paths > 100, "{found:?}");
}

#[test]
fn two_uavs_every_drop_duplicate_and_reorder_of_their_first_ticks_is_the_simulator() {
    for (mode, radio) in [(Mode::Sync, false), (Mode::NonSync, true)] {
        let bound = Bound {
            depth: 24,
            faults: 2,
            max_events: 100_000,
        };
        let found = every_path_is_the_simulator(&short(2, mode, 3, radio), bound);
        assert!(found.lossy > 0 && found.paths > 100, "{found:?}");
    }
}

#[test]
fn a_broken_property_gives_the_path_that_breaks_it_and_the_path_replays() {
    let m = short(1, Mode::Sync, 2, false);
    let ctrl = controllers(&m.scenario);
    let bound = Bound {
        depth: 10,
        faults: 1,
        max_events: 100_000,
    };
    let c = explore(&m, &ctrl, bound, |got| match got {
        Ok(r) if r.dropped > 0 => Err("a sample was dropped".to_string()),
        Ok(_) => Ok(()),
        Err(e) => Err(e.to_string()),
    })
    .expect_err("some path drops a sample");
    assert_eq!(c.reason, "a sample was dropped");
    // Its choices replay it: the same one sample is dropped again.
    let mut s = Script {
        prefix: c.choices.clone(),
        trail: Vec::new(),
        depth: bound.depth,
    };
    let r = crate::bus::run_with(&m, &ctrl, &mut s, bound.max_events).expect("the run ends");
    assert_eq!(r.dropped, 1);
}
