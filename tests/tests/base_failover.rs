//! No single brain: the base killed for good, or killed and restarted, and
//! the drones allocate meanwhile with the base's own code; the lockstep
//! mission is the simulator's run in which nothing failed, trace for trace.

use crate::support::{self, OUTCOME_KEYS, assert_keys, assert_same_trace};

/// `launch sim` (no fault) and `launch fleet` with `faults`: the same
/// trace and outcome; the fleet's report.
fn parity(name: &str, faults: &[&str]) -> serde_json::Value {
    let mission = support::s1_mission("nonsync");
    let (sim, fleet, a, b, _) = support::sim_and_fleet(name, &mission, faults);
    assert_eq!(
        fleet.status.code(),
        sim.status.code(),
        "exit codes; fleet stderr: {}",
        fleet.stderr
    );
    assert_same_trace(&a, &b);
    let f = fleet.json();
    assert_keys(&sim.json(), &f, &OUTCOME_KEYS);
    f
}

/// No move without orders, no orders of a tick that differed: `r`'s
/// allocators agreed at every tick.
fn agreed(r: &serde_json::Value) {
    assert_eq!(r["moves_without_orders"], 0, "{r}");
    assert_eq!(r["allocation"]["divergences"], 0, "{r}");
}

/// Who the drones acted on after each hand-over.
fn handed_to(f: &[(u64, String)]) -> Vec<&str> {
    f.iter().map(|(_, to)| to.as_str()).collect()
}

fn failovers(r: &serde_json::Value) -> Vec<(u64, String)> {
    r["allocation"]["failovers"]
        .as_array()
        .unwrap_or_else(|| panic!("no failovers in {r}"))
        .iter()
        .map(|f| {
            (
                f["tick"].as_u64().unwrap(),
                f["to"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// eventually "with the base killed for good the drones allocate, and the
/// mission is the one with a base".
#[test]
fn with_the_base_killed_for_good_the_drones_allocate_the_simulators_run() {
    let r = parity("base_killed_for_good", &["--kill", "base@40"]);
    assert_eq!(r["base_lost"], 1, "{r}");
    agreed(&r);
    let f = failovers(&r);
    assert_eq!(f.len(), 1, "{r}");
    // From the kill on, not a few ticks later: launch kills when it reads
    // the world's line of tick 40, and a fast lockstep fleet on a loaded
    // machine has ticked on meanwhile; no tick can pass without orders or
    // a failover, which the count of the drones' ticks below checks.
    assert!(f[0].0 >= 40 && f[0].1 == "drones", "{r}");
    assert_eq!(r["failover_ms"].as_array().map(Vec::len), Some(1), "{r}");
    let by_drones = r["allocation"]["by_drones"].as_u64().unwrap();
    let ticks = r["ticks"].as_u64().unwrap();
    assert!(by_drones + f[0].0 + 1 >= ticks && by_drones > 100, "{r}");
}

/// eventually "a base killed and restarted costs no move without orders:
/// the drones allocate until it is back, then it does".
#[test]
fn a_restarted_base_takes_over_from_the_drones_and_nothing_changes() {
    let faults = ["--kill", "base@40", "--restart", "base@80"];
    let r = parity("base_killed_and_restarted", &faults);
    agreed(&r);
    let f = failovers(&r);
    assert_eq!(handed_to(&f), ["drones", "base-0"], "{r}");
    assert!(f[0].0 < f[1].0, "{r}");
}

/// Two replicas, the followed one killed: the drones act on the other's
/// orders from the next tick, never allocate, and nothing changes.
#[test]
fn with_two_replicas_one_killed_the_other_orders_and_nothing_changes() {
    let r = parity("replica_killed", &["--bases", "2", "--kill", "base-0@40"]);
    assert_eq!(r["bases"], 2, "{r}");
    agreed(&r);
    assert_eq!(r["allocation"]["by_drones"], 0, "{r}");
    assert_eq!(r["base_lost"], 0, "a base was always up: {r}");
    let f = failovers(&r);
    assert_eq!(f.len(), 1, "{r}");
    assert!(f[0].0 >= 40 && f[0].1 == "base-1", "{r}");
    assert_eq!(r["failover_ms"].as_array().map(Vec::len), Some(1), "{r}");
}

/// Two replicas killed at different ticks, the second restarted: the
/// other replica, then the drones, then the restarted one; nothing changes.
#[test]
fn with_both_replicas_killed_at_different_ticks_nothing_changes() {
    let faults = [
        "--bases",
        "2",
        "--kill",
        "base-1@30",
        "--kill",
        "base-0@60",
        "--restart",
        "base-1@90",
    ];
    let r = parity("replicas_killed", &faults);
    agreed(&r);
    let f = failovers(&r);
    assert_eq!(handed_to(&f), ["drones", "base-1"], "{r}");
    assert!(f[0].0 >= 60 && f[0].0 < f[1].0, "{r}");
    assert!(r["allocation"]["by_drones"].as_u64().unwrap() >= 28, "{r}");
}
