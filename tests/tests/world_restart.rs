//! The durable world: killed (-9) mid-mission and started again, it
//! resumes from its log, and the lockstep mission is still the simulator's,
//! trace for trace; a torn last record is dropped and its tick played
//! again; the world and the base killed together come back the same way.
//! And a short `launch chaos` run passes.

use crate::support::{
    self, Finished, OUTCOME_KEYS, args, assert_keys, assert_same_trace, launch, test_dir,
};
use std::path::Path;
use std::time::Duration;

const DEADLINE: Duration = Duration::from_secs(240);

/// `launch sim` and `launch fleet` (with `faults`, which restart the world
/// once) on S1 (`support::s1_mission`): the fleet's run is the simulator's
/// and its world restarted once. The fleet's result, and the world's log.
fn restarted_world(name: &str, faults: &[&str]) -> (serde_json::Value, String) {
    let (sim, fleet, a, b, dir) =
        support::sim_and_fleet(name, &support::s1_mission("sync"), faults);
    let world_log = std::fs::read_to_string(dir.join("logs").join("world.log")).unwrap_or_default();
    let r = assert_parity(&sim, &fleet, &a, &b);
    assert_eq!(r["world_restarts"], 1, "{r}");
    (r, world_log)
}

/// The fleet's run is the simulator's: exit code, trace, result.
fn assert_parity(sim: &Finished, fleet: &Finished, a: &str, b: &str) -> serde_json::Value {
    assert_eq!(
        fleet.status.code(),
        sim.status.code(),
        "exit codes; fleet stderr: {}",
        fleet.stderr
    );
    assert_same_trace(a, b);
    let (sj, fj) = (sim.json(), fleet.json());
    assert_keys(&sj, &fj, &OUTCOME_KEYS);
    assert_keys(&sj, &fj, &["engine_failures"]);
    fj
}

/// eventually "a killed world resumes from its last closed tick, and the
/// lockstep mission ends with the simulator's trace and result".
#[test]
fn a_killed_world_resumes_from_its_log_with_the_simulators_trace() {
    let (r, _) = restarted_world(
        "world_restart",
        &["--kill", "world@100", "--restart", "world@101"],
    );
    assert_eq!(r["uavs_lost"], 0, "{r}");
    assert_eq!(r["moves_without_orders"], 0, "{r}");
    assert_eq!(r["injected"].as_array().unwrap().len(), 2, "{r}");
}

/// eventually "a torn last record is detected and dropped, and that tick
/// is played again".
#[test]
fn a_torn_log_tail_is_dropped_and_its_tick_played_again() {
    let dir = test_dir("world_torn_schedule");
    let schedule = dir.join("torn.toml");
    std::fs::write(
        &schedule,
        "[[fault]]\nkind = \"kill\"\nwho = \"world\"\nat = 80\ntorn = true\n\n\
         [[fault]]\nkind = \"restart\"\nwho = \"world\"\nat = 81\n",
    )
    .unwrap();
    let (_, log) = restarted_world("world_torn", &["--faults", schedule.to_str().unwrap()]);
    assert!(
        log.contains("the log's last record was torn"),
        "the restarted world found the torn record: {log}"
    );
}

/// eventually "the world and the base killed together and restarted: the
/// mission is still the simulator's".
#[test]
fn world_and_base_killed_together_come_back_with_the_simulators_trace() {
    let (r, _) = restarted_world(
        "world_base_restart",
        &[
            "--kill",
            "world@60",
            "--kill",
            "base@60",
            "--restart",
            "base@61",
            "--restart",
            "world@61",
        ],
    );
    assert_eq!(r["injected"].as_array().unwrap().len(), 4, "{r}");
}

/// A world started on a log of another mission refuses it (exit 2, one
/// line), and `launch fleet` refuses a state folder that holds a log.
#[test]
fn a_log_of_another_mission_is_refused() {
    let dir = test_dir("world_other_log");
    let state = dir.join("state");
    std::fs::create_dir_all(&state).unwrap();
    let header = fire_world::log::Entry::Header(fire_world::log::LogHeader {
        version: fire_world::log::LOG_VERSION,
        mission: "{\"scenario\":\"S9\"}".into(),
    });
    std::fs::write(state.join("world.log"), fire_world::log::frame(&header)).unwrap();
    let mut g = crate::support::start(
        &dir,
        "world",
        "fire-world",
        &args(&[
            "run",
            "--scenario",
            "S1",
            "--uavs",
            "1",
            "--run",
            "other-log",
            "--state-dir",
            state.to_str().unwrap(),
            "--listen",
            &format!("tcp/127.0.0.1:{}", crate::support::free_port()),
        ]),
    );
    let status = g
        .wait_for(Duration::from_secs(30))
        .expect("the world exits");
    assert_eq!(status.code(), Some(2));
    let err = std::fs::read_to_string(dir.join("world.err")).unwrap();
    assert!(err.contains("another mission"), "{err}");
    let f = launch(
        &dir,
        "fleet",
        &args(&[
            "fleet",
            "--uavs",
            "1",
            "--state-dir",
            state.to_str().unwrap(),
        ]),
        DEADLINE,
    );
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(
        f.stderr.contains("already holds a world log"),
        "{}",
        f.stderr
    );
}

/// eventually "a short chaos run passes": a few missions under random
/// kills, freezes and restarts of every kind of process, every rule
/// checked, exit 0, and a table.
#[test]
fn a_short_chaos_run_passes() {
    let dir = test_dir("chaos");
    let out = dir.join("failures");
    let f = launch(
        &dir,
        "chaos",
        &args(&[
            "chaos",
            "--runs",
            "3",
            "--seed",
            "5",
            "--scenario",
            "S2",
            "--uavs",
            "2",
            "--max-ticks",
            "120",
            "--out",
            out.to_str().unwrap(),
        ]),
        DEADLINE,
    );
    assert_eq!(
        f.status.code(),
        Some(0),
        "stdout: {}\nstderr: {}",
        f.stdout,
        f.stderr
    );
    assert!(
        f.stdout.contains("runs                         3"),
        "{}",
        f.stdout
    );
    assert!(
        f.stdout.contains("missions ended               3/3"),
        "{}",
        f.stdout
    );
    assert!(
        f.stdout
            .contains("violations                   0 in 0 run(s)"),
        "{}",
        f.stdout
    );
    assert!(!Path::new(&out).exists() || std::fs::read_dir(&out).unwrap().next().is_none());
}
