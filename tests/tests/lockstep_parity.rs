//! always "a lockstep fleet run is the run of `launch sim` with the same
//! seed, tick for tick": the full traces are compared line by line, and
//! the result's keys.

use crate::support::{Finished, args, ensure_built, first_difference, launch, scratch};
use std::time::Duration;

const DEADLINE: Duration = Duration::from_secs(240);

fn sim_and_fleet(
    name: &str,
    common: &[&str],
    fleet_extra: &[&str],
) -> (Finished, Finished, String, String) {
    ensure_built();
    let dir = scratch(name);
    let sim_trace = dir.join("sim.jsonl");
    let fleet_trace = dir.join("fleet.jsonl");
    let mut s = args(&["sim"]);
    s.extend(args(common));
    s.extend(args(&["--json", "--trace", sim_trace.to_str().unwrap()]));
    let sim = launch(&dir, "sim", &s, DEADLINE);
    let mut f = args(&["fleet"]);
    f.extend(args(common));
    f.extend(args(fleet_extra));
    f.extend(args(&[
        "--json",
        "--trace",
        fleet_trace.to_str().unwrap(),
        "--log-dir",
        dir.join("logs").to_str().unwrap(),
    ]));
    let fleet = launch(&dir, "fleet", &f, DEADLINE);
    let a = std::fs::read_to_string(&sim_trace).unwrap_or_default();
    let b = std::fs::read_to_string(&fleet_trace).unwrap_or_default();
    (sim, fleet, a, b)
}

fn parity(name: &str, scenario: &str, mode: &str, extra: &[&str]) {
    let mut common = vec![
        "--scenario",
        scenario,
        "--uavs",
        "3",
        "--mode",
        mode,
        "--seed",
        "7",
    ];
    common.extend_from_slice(extra);
    let (sim, fleet, a, b) = sim_and_fleet(name, &common, &[]);
    assert_eq!(
        fleet.status.code(),
        sim.status.code(),
        "exit codes: fleet stderr: {}",
        fleet.stderr
    );
    let (sj, fj) = (sim.json(), fleet.json());
    assert!(a.lines().count() > 100, "the sim wrote a trace");
    if let Some((line, x, y)) = first_difference(&a, &b) {
        panic!("{name}: traces differ at line {line}\n  sim:   {x}\n  fleet: {y}");
    }
    for (k, v) in sj.as_object().expect("an object") {
        assert_eq!(&fj[k], v, "{name}: key {k}");
    }
    assert_eq!(fj["uavs_lost"], 0);
    assert_eq!(fj["faults"], 0);
}

#[test]
fn s1_sync_fleet_equals_sim() {
    parity("s1_sync", "S1", "sync", &[]);
}

#[test]
fn s1_nonsync_fleet_equals_sim() {
    parity("s1_nonsync", "S1", "nonsync", &[]);
}

#[test]
fn s2_sync_fleet_equals_sim() {
    parity("s2_sync", "S2", "sync", &[]);
}

#[test]
fn s2_nonsync_fleet_equals_sim() {
    parity("s2_nonsync", "S2", "nonsync", &[]);
}

#[test]
fn s3_sync_fleet_equals_sim() {
    parity("s3_sync", "S3", "sync", &[]);
}

#[test]
fn s3_nonsync_fleet_equals_sim() {
    parity("s3_nonsync", "S3", "nonsync", &[]);
}

// S4 cut at 400 ticks: the first scenario where Sync and NonSync part ways.
#[test]
fn s4_sync_fleet_equals_sim_for_400_ticks() {
    parity("s4_sync", "S4", "sync", &["--max-ticks", "400"]);
}

#[test]
fn s4_nonsync_fleet_equals_sim_for_400_ticks() {
    parity("s4_nonsync", "S4", "nonsync", &["--max-ticks", "400"]);
}

/// eventually "a paced fleet ticks every T ms": with T long against a
/// lockstep tick no Move misses its deadline, and then the run is the
/// simulator's too.
#[test]
fn paced_mode_ticks_at_its_pace_and_counts_missed_moves() {
    let common = [
        "--scenario",
        "S3",
        "--uavs",
        "2",
        "--seed",
        "3",
        "--max-ticks",
        "60",
    ];
    let (sim, fleet, a, b) = sim_and_fleet("paced", &common, &["--tick-ms", "50"]);
    let fj = fleet.json();
    assert_eq!(fj["ticks"], 60, "{}", fleet.stderr);
    assert!(fj["wall_s"].as_f64().unwrap() >= 60.0 * 0.05, "{fj}");
    let missed: u64 = fj["missed_per_uav"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_u64().unwrap())
        .sum();
    if missed == 0 {
        assert_eq!(first_difference(&a, &b), None);
        assert_eq!(sim.json()["fuel"], fj["fuel"]);
    }
}
