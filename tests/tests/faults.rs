//! Crash, Recover and garbage (STYLE 10's fault words): kill -9 a UAV or
//! the base mid-mission and start it again; a fixture that publishes
//! malformed bytes and illegal Moves on every key of the fleet.

use crate::support::{args, ensure_built, first_difference, free_port, launch, scratch, start};
use std::time::Duration;

const DEADLINE: Duration = Duration::from_secs(240);

fn fleet(name: &str, extra: &[&str]) -> serde_json::Value {
    ensure_built();
    let dir = scratch(name);
    let mut a = args(&[
        "fleet",
        "--scenario",
        "S1",
        "--uavs",
        "3",
        "--seed",
        "7",
        "--json",
        "--log-dir",
    ]);
    a.push(dir.join("logs").display().to_string());
    a.extend(args(extra));
    let f = launch(&dir, "fleet", &a, DEADLINE);
    assert!(
        matches!(f.status.code(), Some(0 | 1)),
        "{name}: exit {:?}, stderr: {}",
        f.status.code(),
        f.stderr
    );
    f.json()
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
    assert!(realloc >= detect && realloc < 1500.0, "{realloc} ms");
    assert_eq!(r["injected"].as_array().unwrap().len(), 2);
    assert_eq!(r["base_lost"], 0);
}

/// eventually "every fire is out" with the base killed and restarted: the
/// UAVs keep their last goals meanwhile, and the new base resumes from the
/// world's frame and the UAVs' telemetry.
#[test]
fn the_fleet_carries_on_without_its_base_and_a_restarted_base_resumes() {
    let r = fleet("kill_base", &["--kill", "base@40", "--restart", "base@100"]);
    assert_eq!(r["success"], true, "{r}");
    assert_eq!(r["base_lost"], 1, "{r}");
    assert_eq!(r["uavs_lost"], 0, "{r}");
    assert!(r["ticks"].as_u64().unwrap() > 100, "{r}");
}

/// always "no process panics on input": garbage and illegal Moves on every
/// key are counted, refused and dropped, and the run is the one without them.
/// Over `--insecure`, where a plain peer gets in (the secure fleet's
/// refusals are in `security`).
#[test]
fn garbage_and_illegal_moves_are_counted_and_change_nothing() {
    ensure_built();
    let dir = scratch("garbage");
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
    // Counted where they landed.
    assert!(
        r["faults"].as_u64().unwrap() > 0,
        "illegal moves refused: {r}"
    );
    assert!(r["malformed"].as_u64().unwrap() > 0, "world: {r}");
    assert!(r["malformed_base"].as_u64().unwrap() > 0, "base: {r}");
    assert!(r["malformed_uavs"].as_u64().unwrap() > 0, "uavs: {r}");
    assert_eq!(r["security"], "none", "{r}");
    // Nobody died, nothing changed.
    assert_eq!(
        (r["uavs_lost"].clone(), r["base_lost"].clone()),
        (0.into(), 0.into())
    );
    let a = std::fs::read_to_string(&sim_trace).unwrap();
    let b = std::fs::read_to_string(&fleet_trace).unwrap();
    assert_eq!(first_difference(&a, &b), None);
    for (k, v) in sim.as_object().unwrap() {
        if k != "faults" {
            assert_eq!(&r[k], v, "key {k}");
        }
    }
}
