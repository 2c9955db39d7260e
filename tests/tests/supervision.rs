//! The supervision ladder of `launch fleet`: ctrl-c, its own death, and
//! start-up errors leave no process behind and say what happened.

use crate::support::{
    all_gone_within, args, bin_dir, descendants, ensure_built, fleet_test, start, start_with_env,
    test_dir,
};
use std::process::Command;
use std::time::{Duration, Instant};

/// A long, slow fleet (paced), so that it is surely running when hit.
fn slow_fleet(name: &str) -> (std::path::PathBuf, crate::support::Guard) {
    let (dir, a) = fleet_test(name, "S4", 2, &["--tick-ms", "100"]);
    let g = start(&dir, "fleet", "launch", &a);
    (dir, g)
}

/// A generated scenario of side `size` with `fires` fires (seed 3), in `dir`.
fn generated_map(dir: &std::path::Path, size: u8, fires: u8) -> std::path::PathBuf {
    let map = dir.join(format!("gen-{size}.toml"));
    let made = Command::new(bin_dir().join("launch"))
        .args(["scenarios", "--generate", "--size", &size.to_string()])
        .args(["--fires", &fires.to_string(), "--seed", "3", "--out"])
        .arg(&map)
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    map
}

/// The arguments of `launch fleet` of `uavs` UAVs with whole-grid
/// controllers and `extra` on a generated map (side `size`, `fires` fires)
/// in `dir`, its controller cache in `dir/cache`.
fn whole_grid_fleet(
    dir: &std::path::Path,
    size: u8,
    fires: u8,
    uavs: &str,
    extra: &[&str],
) -> Vec<String> {
    let map = generated_map(dir, size, fires);
    let mut a = args(&["fleet", "--uavs", uavs, "--controller", "whole"]);
    a.extend(args(extra));
    a.push("--scenario".into());
    a.push(map.display().to_string());
    a.push("--cache-dir".into());
    a.push(dir.join("cache").display().to_string());
    a
}

/// Waits until launch has its 4 children (world, base, 2 UAVs) and the
/// world has started ticking (its trace of progress is not needed: two
/// seconds after the children exist, synthesis and start-up are done).
fn children_up(pid: u32) -> Vec<u32> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let d = descendants(pid);
        if d.len() >= 4 {
            std::thread::sleep(Duration::from_secs(2));
            return descendants(pid);
        }
        assert!(Instant::now() < deadline, "the fleet did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn ctrl_c_to_launch_fleet_leaves_no_child_running() {
    let (_dir, mut g) = slow_fleet("ctrl_c");
    let kids = children_up(g.pid());
    let pid = nix::unistd::Pid::from_raw(g.pid() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
    let status = g
        .wait_for(Duration::from_secs(20))
        .expect("launch stops after ctrl-c");
    assert_eq!(status.code(), Some(130));
    // Reaped by launch: not even zombies.
    all_gone_within(&kids, Duration::from_secs(1));
}

#[test]
fn a_killed_launch_leaves_no_orphan_behind() {
    let (_dir, mut g) = slow_fleet("launch_killed");
    let kids = children_up(g.pid());
    g.child.kill().unwrap();
    g.wait_for(Duration::from_secs(5))
        .expect("SIGKILL ends launch");
    // Their stdin closed with launch: each stops by itself.
    all_gone_within(&kids, Duration::from_secs(10));
}

/// A child whose supervisor is gone before its session is open (the peer
/// it connects to takes the connection and never answers, as a host whose
/// namespace is being deleted may) stops on its stdin's end at once, and
/// says so, instead of running on until the session opens.
#[test]
fn a_stop_while_the_session_opens_ends_the_process_and_says_so() {
    let dir = test_dir("stop_while_opening");
    // Listening, never accepting: the kernel completes the TCP handshake,
    // and Zenoh's own handshake waits for an answer that never comes.
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let connect = format!("tcp/{}", silent.local_addr().unwrap());
    let listen = format!("tcp/127.0.0.1:{}", crate::support::free_port());
    let a = args(&[
        "run",
        "--run",
        "opening",
        "--insecure",
        "--scenario",
        "S1",
        "--uavs",
        "1",
        "--watch-stdin",
        "--connect",
        &connect,
        "--listen",
        &listen,
    ]);
    let mut g = start(&dir, "world", "fire-world", &a);
    drop(g.child.stdin.take());
    let status = g
        .wait_for(Duration::from_secs(30))
        .expect("the world stops when its stdin closes");
    let err = std::fs::read_to_string(dir.join("world.err")).unwrap();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("stopped before its Zenoh session opened"),
        "{err}"
    );
}

#[test]
fn missing_binaries_are_a_start_up_error_that_says_to_build() {
    ensure_built();
    let out = Command::new(bin_dir().join("launch"))
        .args(["fleet", "--scenario", "S1"])
        .env("FLEET_BIN_DIR", "/nonexistent-fleet-bin-dir")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cargo build"), "{err}");
}

#[test]
fn a_bad_fault_spec_is_a_usage_error() {
    ensure_built();
    for bad in ["moon@10", "uav:9@10", "uav:1", "base@soon"] {
        let out = Command::new(bin_dir().join("launch"))
            .args(["fleet", "--uavs", "3", "--kill", bad])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
    }
}

#[test]
fn a_trace_the_world_cannot_write_is_one_line_with_its_cause() {
    // `launch fleet --trace TRACE ...`: refused (exit 2) in one line, said.
    let refused = |trace: &std::path::Path, more: &[&std::path::Path]| {
        let out = Command::new(bin_dir().join("launch"))
            .args(["fleet", "--max-ticks", "5", "--trace"])
            .arg(trace)
            .args(
                more.iter()
                    .flat_map(|p| [std::path::Path::new("--log-dir"), p]),
            )
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        err
    };
    // A missing folder is refused before any process starts.
    let dir = test_dir("trace_unwritable");
    let err = refused(&dir.join("no-such-folder").join("t.jsonl"), &[]);
    assert!(err.contains("no folder"), "{err}");
    // A folder as the trace: the world refuses it, and with the logs in
    // files launch's one line gives the world's reason from its log.
    let err = refused(&dir, &[&dir.join("logs")]);
    assert!(
        err.contains("fire-world exited") && err.contains("its log ends: fire-world: trace file"),
        "{err}"
    );
}

/// A UAV frozen with SIGSTOP is eventually lost while the others fly on: a
/// stopped process keeps its socket open, so only the lease (1 s) tells;
/// launch's stop ladder sends it SIGCONT first, then stops it like the
/// others.
#[test]
fn a_frozen_uav_is_lost_after_about_a_lease_and_the_ladder_kills_it() {
    let (dir, a) = fleet_test(
        "frozen",
        "S4",
        2,
        &[
            "--seed",
            "7",
            "--tick-ms",
            "50",
            "--max-ticks",
            "100",
            "--json",
        ],
    );
    let mut g = start(&dir, "fleet", "launch", &a);
    let kids = children_up(g.pid());
    let uav = *kids
        .iter()
        .find(|&&p| {
            std::fs::read_to_string(format!("/proc/{p}/cmdline"))
                .is_ok_and(|c| c.contains("uav-agent") && c.contains("--id\u{0}1\u{0}"))
        })
        .expect("uav 1 is running");
    let pid = nix::unistd::Pid::from_raw(uav as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).unwrap();
    let status = g
        .wait_for(Duration::from_secs(60))
        .expect("the run ends with a frozen uav");
    let out = std::fs::read_to_string(dir.join("fleet.out")).unwrap();
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(matches!(status.code(), Some(0 | 1)), "{out}");
    assert_eq!(r["uavs_lost"], 1, "{r}");
    assert_eq!(r["ticks"], 100, "the others flew on: {r}");
    all_gone_within(&kids, Duration::from_secs(1));
}

/// SIGTERM while `launch fleet` is still synthesizing (a generated 64 x 64
/// map: minutes of whole-grid games in a debug build) ends it promptly with
/// the shell's signal code, with no child started and no cache entry
/// written. The bound is generous for a loaded machine; BENCHMARKS.md has
/// the measured figure.
#[test]
fn sigterm_during_synthesis_ends_the_fleet_with_no_child_and_no_cache_entry() {
    let dir = test_dir("sigterm_during_synthesis");
    let a = whole_grid_fleet(&dir, 64, 4, "2", &[]);
    let cache = dir.join("cache");
    let mut g = start(&dir, "fleet", "launch", &a);
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        g.wait_for(Duration::ZERO).is_none(),
        "launch ended before the signal"
    );
    assert!(
        descendants(g.pid()).is_empty(),
        "children started before synthesis ended"
    );
    let pid = nix::unistd::Pid::from_raw(g.pid() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let status = g
        .wait_for(Duration::from_secs(10))
        .expect("launch ends after SIGTERM");
    assert!(
        matches!(status.code(), Some(130) | Some(143)),
        "exit {status:?}"
    );
    let left: Vec<_> = std::fs::read_dir(&cache)
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "cache entries left: {left:?}");
}

/// Every process logging at info, Zenoh's own threads too (a TLS link
/// logs a warning from Zenoh's thread on every connect): no process may
/// block on its log, and the lockstep runs its ticks with nobody lost.
#[test]
fn verbose_logs_from_every_thread_never_block_a_process() {
    let (dir, a) = fleet_test(
        "verbose_logs",
        "S1",
        2,
        &[
            "--seed",
            "7",
            "--max-ticks",
            "40",
            "--start-timeout-s",
            "60",
            "--json",
        ],
    );
    let mut g = start_with_env(&dir, "fleet", "launch", &a, &[("RUST_LOG", "info")]);
    let status = g
        .wait_for(Duration::from_secs(180))
        .expect("the fleet ends");
    let out = std::fs::read_to_string(dir.join("fleet.out")).unwrap_or_default();
    let err = std::fs::read_to_string(dir.join("fleet.err")).unwrap_or_default();
    let r: serde_json::Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("{status}: not one JSON object ({e}): {out} {err}"));
    assert_eq!(r["ticks"], 40, "{r}");
    assert_eq!(
        (r["uavs_lost"].as_u64(), r["base_lost"].as_u64()),
        (Some(0), Some(0)),
        "{r}"
    );
    assert_eq!(r["moves_without_orders"], 0, "{r}");
    let base = std::fs::read_to_string(dir.join("logs").join("base-0.log")).unwrap();
    assert!(base.contains("INFO"), "the base logged at info: {base}");
}

/// always "synthesis is not start-up": a map whose controllers take longer
/// to synthesize (about 10 s here, debug) than the fleet's start-up
/// timeout still starts, since the timeout counts from the spawn.
#[test]
fn a_long_synthesis_does_not_count_against_the_start_up_timeout() {
    let dir = test_dir("long_synthesis_start");
    let a = whole_grid_fleet(
        &dir,
        16,
        3,
        "1",
        &["--max-ticks", "3", "--start-timeout-s", "4", "--json"],
    );
    let t0 = Instant::now();
    let f = crate::support::launch(&dir, "fleet", &a, Duration::from_secs(300));
    let took = t0.elapsed();
    assert!(
        matches!(f.status.code(), Some(0) | Some(1)),
        "{:?} after {took:?}: {}",
        f.status,
        f.stderr
    );
    assert_eq!(f.json()["ticks"], 3, "{}", f.stdout);
}
