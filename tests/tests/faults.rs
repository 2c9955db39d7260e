//! Crash, Recover and garbage (STYLE 10's fault words): kill -9 a UAV or
//! the base mid-mission and start it again; a fixture that publishes
//! malformed bytes and illegal Moves on every key of the fleet.

use crate::support::{
    args, assert_garbage_counted, assert_same_trace, assert_sim_keys, fleet_test, free_port,
    launch, launch_with_env, start, test_dir,
};
use std::time::Duration;

const DEADLINE: Duration = Duration::from_secs(240);

fn fleet(name: &str, extra: &[&str]) -> serde_json::Value {
    fleet_with_env(name, extra, &[]).0
}

/// [`fleet`] with environment variables for launch and its children; also
/// the folder of the run's logs.
fn fleet_with_env(
    name: &str,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (serde_json::Value, std::path::PathBuf) {
    let mut seeded = vec!["--seed", "7", "--json"];
    seeded.extend_from_slice(extra);
    let (dir, a) = fleet_test(name, "S1", 3, &seeded);
    let logs = dir.join("logs");
    let f = launch_with_env(&dir, "fleet", &a, DEADLINE, env);
    assert!(
        matches!(f.status.code(), Some(0 | 1)),
        "{name}: exit {:?}, stderr: {}",
        f.status.code(),
        f.stderr
    );
    (f.json(), logs)
}

/// The base's first allocations, from its log (each base process logs one
/// as it writes its `resumed` line): (tick, UAVs whose goal came from
/// telemetry).
fn first_allocations(base_log: &str) -> Vec<(u64, u64)> {
    let field = |l: &str, k: &str| -> u64 {
        l.split_whitespace()
            .find_map(|w| w.strip_prefix(k))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {k} in {l:?}"))
    };
    base_log
        .lines()
        .filter(|l| l.contains("first allocation"))
        .map(|l| (field(l, "tick="), field(l, "from_telemetry=")))
        .collect()
}

/// eventually "a lost UAV is re-allocated around, and a new process with
/// its id takes the airframe over".
#[test]
fn a_killed_uav_is_detected_reallocated_around_and_a_restarted_one_rejoins() {
    let r = fleet(
        "kill_uav",
        &["--kill", "uav:2@40", "--restart", "uav:2@120"],
    );
    assert_eq!(r["uavs_lost"], 1, "{r}");
    assert_eq!(r["rejoined"], 1, "{r}");
    assert!(
        r["ticks"].as_u64().unwrap() > 120,
        "the mission went on: {r}"
    );
    let detect = r["detect_ms"][0].as_f64().expect("the world saw the loss");
    let realloc = r["realloc_ms"][0].as_f64().expect("the base re-allocated");
    assert!(
        detect < 1000.0,
        "kill -9 detected within a second: {detect} ms"
    );
    // The world and the base each watch the UAV's token: either may
    // notice first.
    assert!(realloc < 1500.0, "{realloc} ms");
    assert_eq!(r["injected"].as_array().unwrap().len(), 2);
    assert_eq!(r["base_lost"], 0);
}

/// A drone restarted mid-run while its base is down joins at once (the
/// drones allocate without a base, and it joins them): its token follows
/// its first frame. Before tick 0 it follows a base's token instead, which
/// is what makes a world that starts on every drone's token start on
/// drones that hear a base.
#[test]
fn a_drone_restarted_while_its_base_is_down_joins_before_the_base_is_back() {
    let (r, logs) = fleet_with_env(
        "restart_without_base",
        &[
            "--tick-ms",
            "50",
            "--max-ticks",
            "200",
            "--kill",
            "base@20",
            "--kill",
            "uav:2@25",
            "--restart",
            "uav:2@30",
            "--restart",
            "base@100",
        ],
        &[("RUST_LOG", "warn,fire_world=info,zenoh=error")],
    );
    assert_eq!(
        (r["rejoined"].as_u64(), r["base_lost"].as_u64()),
        (Some(1), Some(1)),
        "{r}"
    );
    let log = std::fs::read_to_string(logs.join("world.log")).expect("the world's log");
    let tick_of = |what: &str| -> u64 {
        let line = log
            .lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no {what:?} in {log}"));
        line.split_whitespace()
            .find_map(|w| w.strip_prefix("tick="))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no tick in {line:?}"))
    };
    let lost = tick_of("uav lost");
    let back = tick_of("present=true");
    let rejoined = tick_of("uav rejoined");
    assert!(
        lost < rejoined && rejoined < back,
        "lost {lost}, rejoined {rejoined}, base back {back}"
    );
}

/// eventually "every fire is out" with the base killed and restarted: the
/// UAVs keep their last goals meanwhile, and the new base resumes from the
/// world's frame and the UAVs' telemetry.
#[test]
fn the_fleet_carries_on_without_its_base_and_a_restarted_base_resumes() {
    // The base's info lines, for its first allocations.
    let (r, logs) = fleet_with_env(
        "kill_base",
        &["--kill", "base@40", "--restart", "base@100"],
        &[("RUST_LOG", "warn,base_station=info,zenoh=error")],
    );
    assert_eq!(r["success"], true, "{r}");
    assert_eq!(r["base_lost"], 1, "{r}");
    assert_eq!(r["uavs_lost"], 0, "{r}");
    assert!(r["ticks"].as_u64().unwrap() > 100, "{r}");
    let log = std::fs::read_to_string(logs.join("base-0.log")).expect("the base's log");
    let firsts = first_allocations(&log);
    assert_eq!(
        firsts.len(),
        2,
        "the first base and the restarted one: {log}"
    );
    assert_eq!(firsts[0].0, 0, "the first base starts at the beginning");
    // The new base resumed from the three UAVs' telemetry, after its restart.
    let (tick, from_telemetry) = firsts[1];
    assert!(tick >= 100, "resumed at tick {tick}");
    assert_eq!(from_telemetry, 3, "resumed at tick {tick}");
}

/// always "no process panics on input": garbage and illegal Moves on every
/// key are counted, refused and dropped, and the run is the one without them.
/// Over `--insecure`, where a plain peer gets in (the secure fleet's
/// refusals are in `security`).
#[test]
fn garbage_and_illegal_moves_are_counted_and_change_nothing() {
    let dir = test_dir("garbage");
    let run = format!("garbage-{}", std::process::id());
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut fixture = start(
        &dir,
        "garbage",
        "garbage",
        &args(&[
            "--run",
            &run,
            "--uavs",
            "3",
            "--until-tick",
            "150",
            "--watch-stdin",
            "--insecure",
            "--listen",
            &endpoint,
        ]),
    );
    let common = ["--scenario", "S1", "--uavs", "3", "--seed", "7"];
    let sim_trace = dir.join("sim.jsonl");
    let fleet_trace = dir.join("fleet.jsonl");
    let mut s = args(&["sim"]);
    s.extend(args(&common));
    s.extend(args(&["--json", "--trace", sim_trace.to_str().unwrap()]));
    let sim = launch(&dir, "sim", &s, DEADLINE).json();
    let mut f = args(&["fleet"]);
    f.extend(args(&common));
    f.extend(args(&[
        "--json",
        "--run-id",
        &run,
        "--insecure",
        "--connect",
        &endpoint,
        "--trace",
        fleet_trace.to_str().unwrap(),
        "--mcap",
        dir.join("fleet.mcap").to_str().unwrap(),
        "--log-dir",
        dir.join("logs").to_str().unwrap(),
    ]));
    let out = launch(&dir, "fleet", &f, DEADLINE);
    let r = out.json();
    drop(fixture.child.stdin.take());
    assert!(
        fixture.wait_for(Duration::from_secs(10)).is_some(),
        "the fixture stops"
    );
    let sent = std::fs::read_to_string(dir.join("garbage.out")).unwrap_or_default();
    assert!(sent.contains("\"sent\":"), "the fixture ran: {sent}");
    assert_garbage_counted(&r);
    assert_eq!(r["security"], "none", "{r}");
    // Nobody died, nothing changed.
    assert_eq!(
        (r["uavs_lost"].clone(), r["base_lost"].clone()),
        (0.into(), 0.into())
    );
    let a = std::fs::read_to_string(&sim_trace).unwrap();
    let b = std::fs::read_to_string(&fleet_trace).unwrap();
    assert_same_trace(&a, &b);
    assert_sim_keys(&sim, &r, &["faults"]);
    // Every refused Move is in the recording's log.
    let refused: u64 = crate::recording::logged(&dir.join("fleet.mcap"))
        .iter()
        .filter_map(|(_, t)| t.strip_suffix(" move(s) refused"))
        .map(|n| n.parse::<u64>().unwrap())
        .sum();
    assert_eq!(refused, r["faults"].as_u64().unwrap(), "{r}");
}
