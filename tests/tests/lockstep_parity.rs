//! always "a lockstep fleet run is the run of `launch sim` with the same
//! seed, tick for tick": the full traces are compared line by line, and
//! the result's keys.

use crate::support::{
    OUTCOME_KEYS, assert_keys, assert_same_trace, assert_sim_keys, first_difference, sim_and_fleet,
};

fn parity(name: &str, scenario: &str, mode: &str, extra: &[&str]) {
    parity_over(name, scenario, mode, extra, &[]);
}

/// [`parity`], with flags of the fleet's alone (how it links).
fn parity_over(
    name: &str,
    scenario: &str,
    mode: &str,
    extra: &[&str],
    fleet_only: &[&str],
) -> serde_json::Value {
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
    let (sim, fleet, a, b, _) = sim_and_fleet(name, &common, fleet_only);
    assert_eq!(
        fleet.status.code(),
        sim.status.code(),
        "exit codes: fleet stderr: {}",
        fleet.stderr
    );
    let (sj, fj) = (sim.json(), fleet.json());
    assert_same_trace(&a, &b);
    assert_sim_keys(&sj, &fj, &[]);
    // What each kind put and heard: every UAV hears every tick's frame
    // and the world every UAV's Move of it, and the base sends each UAV
    // its orders of every tick.
    let t = &fj["traffic"];
    let ticks = fj["ticks"].as_u64().unwrap();
    let n = |who: &str, what: &str| t[who][what].as_u64().unwrap_or(0);
    assert!(n("uavs", "received") >= 3 * ticks, "{t}");
    assert!(n("world", "received") >= 3 * ticks, "{t}");
    assert!(
        n("world", "sent_bytes") > 0 && n("bases", "sent") >= 3 * ticks,
        "{t}"
    );
    assert!(
        n("uavs", "received_bytes") > n("world", "received_bytes"),
        "{t}"
    );
    assert_eq!(fj["uavs_lost"], 0);
    assert_eq!(fj["faults"], 0);
    assert_eq!(fj["moves_without_orders"], 0, "{fj}");
    assert_eq!(fj["telemetry_given_up"], 0, "{fj}");
    fj
}

/// One `#[test]` per case, `test => (scratch folder, scenario, mode,
/// extra arguments)`, each calling `$check`: every case is a fleet run of
/// a minute or more, so each stays its own test, run and reported by name
/// (a loop over the cases would run them one after the other and stop at
/// the first failure).
macro_rules! parity_tests {
    ($check:ident: $($test:ident => ($name:literal, $scenario:literal, $mode:literal, [$($extra:literal),*]),)*) => {
        $(
            #[test]
            fn $test() {
                $check($name, $scenario, $mode, &[$($extra),*]);
            }
        )*
    };
}

// S4 cut at 400 ticks: the first scenario where Sync and NonSync part ways.
parity_tests! { parity:
    s1_sync_fleet_equals_sim => ("s1_sync", "S1", "sync", []),
    s1_nonsync_fleet_equals_sim => ("s1_nonsync", "S1", "nonsync", []),
    s2_sync_fleet_equals_sim => ("s2_sync", "S2", "sync", []),
    s2_nonsync_fleet_equals_sim => ("s2_nonsync", "S2", "nonsync", []),
    s3_sync_fleet_equals_sim => ("s3_sync", "S3", "sync", []),
    s3_nonsync_fleet_equals_sim => ("s3_nonsync", "S3", "nonsync", []),
    s4_sync_fleet_equals_sim_for_400_ticks => ("s4_sync", "S4", "sync", ["--max-ticks", "400"]),
    s4_nonsync_fleet_equals_sim_for_400_ticks => ("s4_nonsync", "S4", "nonsync", ["--max-ticks", "400"]),
}

/// eventually "how the processes link does not change the run": one
/// router (every process its client), and a router per host with three
/// hosts (the routers of hosts 1 and 2 linked to host 0's), as the peer
/// to peer links of the cases above (a small fleet's default).
#[test]
fn s1_fleet_through_one_router_equals_sim() {
    let r = parity_over("s1_router", "S1", "sync", &[], &["--hosts", "1"]);
    assert_eq!(r["net"], "loopback, 1 router", "{r}");
}

#[test]
fn s2_fleet_over_three_hosts_equals_sim() {
    let r = parity_over("s2_hosts3", "S2", "nonsync", &[], &["--hosts", "3"]);
    assert_eq!(r["net"], "loopback, 3 hosts", "{r}");
}

/// eventually "a paced fleet ticks every T ms": with T = 50 ms, long
/// against a lockstep tick (a few ms), no Move misses its deadline and the
/// run is the simulator's, trace for trace. (The frame of tick 0 must
/// bring the drones' telemetry at once: a starting base waits for it, and
/// a 50 ms tick closes before the world's first re-send at 100 ms.)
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
    let (sim, fleet, a, b, _) = sim_and_fleet("paced", &common, &["--tick-ms", "50"]);
    let fj = fleet.json();
    assert_eq!(fj["ticks"], 60, "{}", fleet.stderr);
    assert!(fj["wall_s"].as_f64().unwrap() >= 60.0 * 0.05, "{fj}");
    assert_eq!(fj["missed_per_uav"], serde_json::json!([0, 0]), "{fj}");
    assert_eq!(fj["moves_without_orders"], 0, "{fj}");
    assert_eq!(first_difference(&a, &b), None);
    assert_keys(&sim.json(), &fj, &OUTCOME_KEYS);
}

/// eventually "a lockstep fleet with an emulated radio is the run of
/// `launch sim` with the same seed and radio": losses, latency, an outage
/// of one drone's link and of all links, a bandwidth cap. The radio's
/// counts (in the JSON and the trace's last line) must match too.
const RADIO: [&str; 14] = [
    "--radio-range",
    "3,7",
    "--radio-loss",
    "0.05",
    "--radio-latency",
    "1,2",
    "--radio-outage",
    "40-70:1",
    "--radio-outage",
    "100-110",
    "--radio-per-tick",
    "2",
    "--radio-seed",
    "11",
];

fn radio_parity(name: &str, scenario: &str, mode: &str, extra: &[&str]) {
    let mut all: Vec<&str> = RADIO.to_vec();
    all.extend_from_slice(extra);
    parity(name, scenario, mode, &all);
    let fleet = std::fs::read_to_string(scratch_trace(name)).unwrap();
    let last = fleet.lines().last().unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(last).expect("a JSON line");
    let links = v["radio"]["links"].as_array().expect("the radio's counts");
    let total =
        |dir: &str, k: &str| -> u64 { links.iter().map(|l| l[dir][k].as_u64().unwrap()).sum() };
    assert!(total("down", "lost_outage") > 0 && total("up", "lost_range") > 0);
    assert!(total("down", "late") > 0 && total("up", "late") > 0);
    assert!(
        total("down", "lost_bandwidth") == 0,
        "two messages down a tick fit"
    );
}

fn scratch_trace(name: &str) -> std::path::PathBuf {
    crate::support::bin_dir()
        .join("..")
        .join("fleet-tests")
        .join(name)
        .join("fleet.jsonl")
}

parity_tests! { radio_parity:
    s1_sync_fleet_with_a_lossy_radio_equals_sim => ("s1_sync_radio", "S1", "sync", []),
    s4_nonsync_fleet_with_a_lossy_radio_equals_sim_for_400_ticks => ("s4_nonsync_radio", "S4", "nonsync", ["--max-ticks", "400"]),
}
