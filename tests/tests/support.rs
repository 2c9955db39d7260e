//! Building the binaries once, running them under a deadline, and the
//! guard that kills and reaps whatever a failed test leaves behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Once;
use std::time::{Duration, Instant};

/// The folder of the binaries: the one this test binary was built in
/// (`target/debug/deps/..` -> `target/debug`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary has a path");
    let deps = exe.parent().expect("target/debug/deps");
    deps.parent().expect("target/debug").to_path_buf()
}

/// Builds the process binaries, `launch` and the fixtures once per test
/// run (a no-op when they are up to date; `cargo test` alone does not
/// build other packages' binaries).
pub fn ensure_built() {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args([
                "build",
                "--bins",
                "-p",
                "fire-world",
                "-p",
                "base-station",
                "-p",
                "uav-agent",
                "-p",
                "launch",
                "-p",
                "fleet-tests",
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("running cargo build");
        assert!(
            status.success(),
            "cargo build of the fleet's binaries failed"
        );
    });
}

/// A fresh folder for a test's artefacts.
pub fn scratch(name: &str) -> PathBuf {
    let d = bin_dir().join("..").join("fleet-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("creating the test folder");
    d
}

/// The binaries built, and a fresh folder for test `name`'s artefacts.
pub fn test_dir(name: &str) -> PathBuf {
    ensure_built();
    scratch(name)
}

/// A loopback port nobody listens on (bound to 127.0.0.1:0, read, released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("binding loopback");
    l.local_addr()
        .expect("a bound socket has an address")
        .port()
}

/// Is `pid` running (not gone, not a zombie)?
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => s
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| !rest.starts_with('Z') && !rest.starts_with('X')),
        Err(_) => false,
    }
}

/// Every descendant of `pid`, from /proc.
pub fn descendants(pid: u32) -> Vec<u32> {
    let mut parent_of: Vec<(u32, u32)> = Vec::new();
    if let Ok(rd) = std::fs::read_dir("/proc") {
        for e in rd.flatten() {
            let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
                continue;
            };
            if let Ok(s) = std::fs::read_to_string(format!("/proc/{p}/stat")) {
                if let Some((_, rest)) = s.rsplit_once(") ") {
                    if let Some(pp) = rest.split_whitespace().nth(1).and_then(|x| x.parse().ok()) {
                        parent_of.push((p, pp));
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    let mut frontier = vec![pid];
    while let Some(q) = frontier.pop() {
        for &(c, pp) in &parent_of {
            if pp == q && !out.contains(&c) {
                out.push(c);
                frontier.push(c);
            }
        }
    }
    out
}

/// A child process that is killed (with everything under it) and reaped
/// when the guard goes, so a failing test leaves nothing running.
#[derive(Debug)]
pub struct Guard {
    pub child: Child,
}

impl Guard {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for the exit, at most `d`; `None` on timeout (the guard still owns it).
    pub fn wait_for(&mut self, d: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + d;
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        let below = descendants(self.child.id());
        let _ = self.child.kill();
        let _ = self.child.wait();
        for p in below {
            let pid = nix::unistd::Pid::from_raw(p as i32);
            let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL);
        }
    }
}

/// Starts a binary of `bin_dir()` with stdout and stderr in `dir`.
pub fn start(dir: &Path, name: &str, bin: &str, args: &[String]) -> Guard {
    start_with_env(dir, name, bin, args, &[])
}

/// [`start`] with extra environment variables (the fleet's children
/// inherit them).
pub fn start_with_env(
    dir: &Path,
    name: &str,
    bin: &str,
    args: &[String],
    env: &[(&str, &str)],
) -> Guard {
    let out = std::fs::File::create(dir.join(format!("{name}.out"))).expect("stdout file");
    let err = std::fs::File::create(dir.join(format!("{name}.err"))).expect("stderr file");
    // The controller cache goes under the target dir, never into ~/.cache.
    let child = Command::new(bin_dir().join(bin))
        .env(
            "XDG_CACHE_HOME",
            bin_dir().join("..").join("fleet-tests-cache"),
        )
        .envs(env.iter().copied())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(out)
        .stderr(err)
        .spawn()
        .unwrap_or_else(|e| panic!("starting {bin}: {e}"));
    Guard { child }
}

/// What a finished `launch` run left.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Finished {
    /// The one JSON object of `--json`.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(self.stdout.trim()).unwrap_or_else(|e| {
            panic!(
                "not one JSON object ({e}):\nstdout: {}\nstderr: {}",
                self.stdout, self.stderr
            )
        })
    }
}

/// Runs `launch ARGS` to its end within `deadline`; panics on timeout
/// (the guard reaps everything).
pub fn launch(dir: &Path, name: &str, args: &[String], deadline: Duration) -> Finished {
    launch_with_env(dir, name, args, deadline, &[])
}

/// [`launch`] with extra environment variables (its children inherit them).
pub fn launch_with_env(
    dir: &Path,
    name: &str,
    args: &[String],
    deadline: Duration,
    env: &[(&str, &str)],
) -> Finished {
    let mut g = start_with_env(dir, name, "launch", args, env);
    let status = g
        .wait_for(deadline)
        .unwrap_or_else(|| panic!("launch {name} did not end within {deadline:?}"));
    Finished {
        status,
        stdout: std::fs::read_to_string(dir.join(format!("{name}.out"))).unwrap_or_default(),
        stderr: std::fs::read_to_string(dir.join(format!("{name}.err"))).unwrap_or_default(),
    }
}

/// The mission the fault tests compare with `launch sim`: S1, 3 UAVs,
/// seed 7, in `mode`.
pub fn s1_mission(mode: &'static str) -> [&'static str; 8] {
    [
        "--scenario",
        "S1",
        "--uavs",
        "3",
        "--seed",
        "7",
        "--mode",
        mode,
    ]
}

/// `launch sim` and `launch fleet` (with `fleet_extra`) on the mission of
/// `common`, each writing its trace (`--json`, the fleet's logs in
/// `logs/`): both results, both traces, and the test's folder.
pub fn sim_and_fleet(
    name: &str,
    common: &[&str],
    fleet_extra: &[&str],
) -> (Finished, Finished, String, String, PathBuf) {
    const DEADLINE: Duration = Duration::from_secs(240);
    let dir = test_dir(name);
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
    (sim, fleet, a, b, dir)
}

/// A fleet test's folder (the binaries built, the folder fresh) and the
/// arguments of `launch fleet` on `scenario` with `uavs` UAVs, `extra`, and
/// the processes' logs in the folder's `logs/`.
pub fn fleet_test(name: &str, scenario: &str, uavs: u16, extra: &[&str]) -> (PathBuf, Vec<String>) {
    let dir = test_dir(name);
    let a = fleet_args(&dir, scenario, uavs, extra);
    (dir, a)
}

/// The arguments of `launch fleet` on `scenario` with `uavs` UAVs, `extra`,
/// and the processes' logs in `dir/logs`.
pub fn fleet_args(dir: &Path, scenario: &str, uavs: u16, extra: &[&str]) -> Vec<String> {
    let mut a = args(&["fleet", "--scenario", scenario, "--uavs", &uavs.to_string()]);
    a.extend(args(extra));
    a.push("--log-dir".into());
    a.push(dir.join("logs").display().to_string());
    a
}

/// `s` as owned arguments.
pub fn args(s: &[&str]) -> Vec<String> {
    s.iter().map(|x| x.to_string()).collect()
}

/// Line-by-line comparison of two traces (the trace's own
/// `first_mismatch`): the first difference, if any, as (line, a's, b's).
pub fn first_difference(a: &str, b: &str) -> Option<(usize, String, String)> {
    fire_world::trace::first_mismatch(a, b).map(|m| {
        let end = |l: Option<String>| l.unwrap_or_else(|| "<end>".to_string());
        (m.line, end(m.expected), end(m.found))
    })
}

/// The fleet's trace is the simulator's (which wrote one), line for line.
pub fn assert_same_trace(sim: &str, fleet: &str) {
    assert!(sim.lines().count() > 100, "the sim wrote a trace");
    if let Some((line, x, y)) = first_difference(sim, fleet) {
        panic!("traces differ at line {line}\n  sim:   {x}\n  fleet: {y}");
    }
}

/// Every key of the simulator's result but those `except` has the same
/// value in the fleet's.
pub fn assert_sim_keys(sim: &serde_json::Value, fleet: &serde_json::Value, except: &[&str]) {
    for (k, v) in sim.as_object().expect("the sim's result is an object") {
        if !except.contains(&k.as_str()) {
            assert_eq!(&fleet[k], v, "key {k}");
        }
    }
}

/// The keys of a mission's outcome.
pub const OUTCOME_KEYS: [&str; 6] = [
    "success",
    "ticks",
    "fuel",
    "drops",
    "extinguished",
    "burnt_out",
];

/// `keys` have the same values in both results.
pub fn assert_keys(sim: &serde_json::Value, fleet: &serde_json::Value, keys: &[&str]) {
    for &k in keys {
        assert_eq!(sim[k], fleet[k], "{k}");
    }
}

/// The `garbage` fixture's junk was counted where it landed, in the fleet's
/// result `r`: illegal Moves refused by the world, malformed bytes at the
/// world, the base and the UAVs.
pub fn assert_garbage_counted(r: &serde_json::Value) {
    assert!(
        r["faults"].as_u64().unwrap() > 0,
        "illegal moves refused: {r}"
    );
    assert!(r["malformed"].as_u64().unwrap() > 0, "world: {r}");
    assert!(r["malformed_base"].as_u64().unwrap() > 0, "base: {r}");
    assert!(r["malformed_uavs"].as_u64().unwrap() > 0, "uavs: {r}");
}

/// Waits up to `d` for every process of `pids` to be gone; else fails,
/// naming each survivor by its command line.
pub fn all_gone_within(pids: &[u32], d: Duration) {
    let deadline = Instant::now() + d;
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            Instant::now() < deadline,
            "still running: {:?}",
            pids.iter()
                .filter(|&&p| alive(p))
                .map(|p| {
                    let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
                    (p, String::from_utf8_lossy(&cmd).replace('\0', " "))
                })
                .collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
