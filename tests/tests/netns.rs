//! `launch fleet --netns`: the fleet across network namespaces,
//! the world and the base in a hub namespace and each UAV in its own,
//! joined by veth links that drop 10% of the packets each way and are
//! capped at 1 mbit/s. Root only: elsewhere each test prints
//! `skipped: <reason>` and passes; as root a set-up that fails is a failure.
//!
//! What is guaranteed about the namespaces (`uavf<launch pid>x<n>-...`):
//! - a run that ends, normally or with an error or ctrl-c, has deleted
//!   them by the time launch exits, after its children were stopped;
//! - a launch killed by SIGKILL cannot clean up; its reaper (a `sh` blocked
//!   on a pipe launch held) deletes them as soon as launch is gone, and its
//!   children stop by themselves (their stdin closes). Only if the reaper
//!   is killed too does it fall to the next `--netns` run (`sweep_stale`).

use crate::support::{
    Guard, alive, all_gone_within, args, assert_same_trace, assert_sim_keys, descendants, launch,
    start, test_dir,
};
use std::process::Command;
use std::time::{Duration, Instant};

const DEADLINE: Duration = Duration::from_secs(180);

/// Whether a namespace test skips: only where it is not root and so cannot
/// make namespaces. As root (CI) a namespace that cannot be made (a tool
/// missing, a container that refuses them) fails the test: there, these
/// tests must run.
fn skipped() -> bool {
    // launch's own check: not root, a tool missing, or a refusing container.
    let Some(why) = ::launch::netns::unavailable() else {
        return false;
    };
    assert!(
        !nix::unistd::geteuid().is_root(),
        "running as root, yet {why}: the namespace tests must run here (.ci/run installs iproute2 and nftables)"
    );
    eprintln!("skipped: {why}");
    true
}

/// A namespace test's folder, the binaries built; `None` where it skips.
fn netns_test(name: &str) -> Option<std::path::PathBuf> {
    if skipped() {
        return None;
    }
    Some(test_dir(name))
}

/// The namespaces that exist now whose name starts with the prefix of the
/// runs of launch process `pid`.
fn namespaces_of(pid: u32) -> Vec<String> {
    let prefix = format!("uavf{pid}x");
    let out = Command::new("ip")
        .args(["netns", "list"])
        .output()
        .expect("running ip netns list");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| n.starts_with(&prefix))
        .map(str::to_string)
        .collect()
}

/// The network namespace a process is in (`ip netns identify`).
fn namespace_of_pid(pid: u32) -> String {
    let out = Command::new("ip")
        .args(["netns", "identify", &pid.to_string()])
        .output()
        .expect("running ip netns identify");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// launch's fleet processes and its namespace reaper, by what they run:
/// ("world" | "base" | "uav-<id>" | "reaper", pid). A child seen while
/// `ip netns exec` still runs in it (before it execs the program) is left
/// out until it is the program.
fn fleet_procs(launch_pid: u32) -> Vec<(String, u32)> {
    let mut v = Vec::new();
    for pid in descendants(launch_pid) {
        let Ok(raw) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
            continue;
        };
        let argv: Vec<String> = raw
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let prog = argv
            .first()
            .and_then(|a| a.rsplit('/').next())
            .unwrap_or("");
        let role = match prog {
            "fire-world" => "world".to_string(),
            "base-station" => "base".to_string(),
            "uav-agent" => {
                let id = argv
                    .iter()
                    .position(|a| a == "--id")
                    .and_then(|i| argv.get(i + 1))
                    .cloned()
                    .unwrap_or_default();
                format!("uav-{id}")
            }
            "sh" if argv.iter().any(|a| a == "uavf-reaper") => "reaper".to_string(),
            _ => continue,
        };
        v.push((role, pid));
    }
    v
}

/// Waits until launch runs the world, the base, `uavs` agents and the
/// reaper; returns them.
fn wait_for_fleet(g: &mut Guard, uavs: usize) -> Vec<(String, u32)> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let procs = fleet_procs(g.pid());
        if procs.len() == uavs + 3 {
            return procs;
        }
        if let Some(s) = g.wait_for(Duration::from_millis(100)) {
            panic!("launch exited ({s}) before its fleet was up");
        }
        assert!(Instant::now() < deadline, "the fleet did not start");
    }
}

fn netns_fleet(extra: &[&str], log_dir: &std::path::Path) -> Vec<String> {
    let mut a = args(&[
        "fleet",
        "--netns",
        "--netns-loss",
        "10",
        "--netns-rate",
        "1mbit",
        "--scenario",
        "S1",
        "--seed",
        "1",
    ]);
    a.extend(args(extra));
    a.push("--log-dir".into());
    a.push(log_dir.display().to_string());
    a
}

fn read(dir: &std::path::Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_default()
}

/// always "a lockstep fleet run is the run of `launch sim`", also over
/// links that lose packets: the run ends, in the namespaces it was meant
/// to, with the simulator's trace when no process was lost on the way
/// (else with a trace that keeps every rule of the model), and leaves
/// neither a process nor a namespace behind.
#[test]
fn a_fleet_over_lossy_capped_links_ends_like_the_simulator_and_leaves_nothing() {
    let Some(dir) = netns_test("netns_run") else {
        return;
    };
    let sim_trace = dir.join("sim.jsonl");
    let fleet_trace = dir.join("fleet.jsonl");
    // The emulated radio rides on the real, lossy links: what the kernel
    // drops, the re-sends make good; what the radio drops, both runners drop.
    let radio = ["--radio-range", "3,7", "--radio-latency", "1,1"];
    let common = ["--scenario", "S1", "--uavs", "3", "--seed", "1"];
    let mut s = args(&["sim"]);
    s.extend(args(&common));
    s.extend(args(&radio));
    s.extend(args(&["--json", "--trace", sim_trace.to_str().unwrap()]));
    let sim = launch(&dir, "sim", &s, DEADLINE);
    let f = netns_fleet(
        &[
            "--uavs",
            "3",
            "--json",
            "--trace",
            fleet_trace.to_str().unwrap(),
            radio[0],
            radio[1],
            radio[2],
            radio[3],
        ],
        &dir.join("logs"),
    );
    let mut g = start(&dir, "fleet", "launch", &f);
    let launch_pid = g.pid();

    // Every process runs where the plan says: world and base in the hub,
    // UAV i in namespace d<i>.
    let procs = wait_for_fleet(&mut g, 3);
    let made = namespaces_of(launch_pid);
    assert_eq!(made.len(), 4, "a hub and 3 drone namespaces: {made:?}");
    for (role, pid) in &procs {
        let want = match role.as_str() {
            "world" | "base" => Some("-hub".to_string()),
            "reaper" => None,
            r => Some(format!("-d{}", r.trim_start_matches("uav-"))),
        };
        if let Some(suffix) = want {
            let ns = namespace_of_pid(*pid);
            assert!(
                ns.starts_with(&format!("uavf{launch_pid}x")) && ns.ends_with(&suffix),
                "{role} (pid {pid}) runs in '{ns}', not in *{suffix}"
            );
        }
    }

    let status = g
        .wait_for(DEADLINE)
        .unwrap_or_else(|| panic!("launch fleet --netns did not end within {DEADLINE:?}"));
    let stderr = read(&dir, "fleet.err");
    // Gone when launch has exited: nothing to wait for.
    assert_eq!(
        namespaces_of(launch_pid),
        Vec::<String>::new(),
        "namespaces left"
    );
    let pids: Vec<u32> = procs.iter().map(|p| p.1).collect();
    all_gone_within(&pids, Duration::from_secs(1));

    assert!(
        matches!(status.code(), Some(0 | 1)),
        "exit {:?}, stderr: {stderr}",
        status.code()
    );
    let out = read(&dir, "fleet.out");
    let r: serde_json::Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {out}\nstderr: {stderr}"));
    assert_eq!(r["net"], "netns loss 10% rate 1mbit, peer to peer", "{r}");
    assert_eq!(r["stopped"], false, "the mission ran to its end: {r}");
    assert!(r["ticks"].as_u64().unwrap_or(0) > 0, "{r}");
    // The links did lose packets: frames were re-sent and answered again.
    assert!(r["duplicates"].as_u64().unwrap_or(0) > 0, "{r}");
    // A link can stall for longer than a lease (TCP's retransmit back-off),
    // and then a UAV is lost and the run is another one. Without that,
    // lockstep makes loss invisible: the very run of the simulator.
    // A shorter stall can outlast a lockstep wait (a UAV's for its orders,
    // the base's for radioed telemetry); the report counts those, and then
    // too the run has left the simulator's.
    let in_step = r["moves_without_orders"] == 0 && r["telemetry_given_up"] == 0;
    // Either way, a run the model allows: every state follows from the one
    // before by DESIGN's rules, to the tick the report gives.
    let b = std::fs::read_to_string(&fleet_trace).expect("the fleet wrote its trace");
    let s1 = messages::Scenario::builtin("S1")
        .expect("S1 is shipped")
        .expect("S1 reads");
    let c = launch::invariants::check_trace(&b, &s1)
        .unwrap_or_else(|v| panic!("the fleet's trace breaks a rule: {v}\n{r}"));
    assert_eq!(Some(u64::from(c.ticks)), r["ticks"].as_u64(), "{r}");
    if r["uavs_lost"] == 0 && r["base_lost"] == 0 && in_step {
        assert_eq!(status.code(), sim.status.code(), "{stderr}");
        let a = std::fs::read_to_string(&sim_trace).unwrap();
        assert_same_trace(&a, &b);
        assert_sim_keys(&sim.json(), &r, &[]);
    } else {
        eprintln!("a process was lost or a wait ran out over the lossy links: {r}");
    }
}

/// How a run in `a_failed_or_interrupted_...` is ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    /// The test kills the world: launch fails (exit 1, or 2 if the world
    /// had not yet seen everyone up).
    WorldKilled,
    /// ctrl-c to launch (exit 130).
    CtrlC,
    /// `--timeout-s 1` passes, wherever the start-up is by then (exit 1).
    Timeout,
}

/// A run that fails (its world dies, its `--timeout-s` passes) or is
/// interrupted (ctrl-c) has stopped its children and deleted its
/// namespaces when launch exits.
#[test]
fn a_failed_or_interrupted_netns_run_deletes_its_namespaces_before_it_exits() {
    let Some(dir) = netns_test("netns_fail") else {
        return;
    };
    for (end, codes, says) in [
        (End::WorldKilled, &[1, 2][..], "fire-world exited"),
        (End::CtrlC, &[130][..], "interrupted"),
        (End::Timeout, &[1][..], "did not end within 1 s"),
    ] {
        let name = format!("{end:?}");
        let extra: &[&str] = if end == End::Timeout {
            &["--uavs", "2", "--timeout-s", "1"]
        } else {
            &["--uavs", "2"]
        };
        let a = netns_fleet(extra, &dir.join(format!("logs-{name}")));
        let mut g = start(&dir, &name, "launch", &a);
        let mut pids = Vec::new();
        if end != End::Timeout {
            let procs = wait_for_fleet(&mut g, 2);
            assert_eq!(namespaces_of(g.pid()).len(), 3, "{name}: hub and 2 drones");
            let (victim, sig) = match end {
                End::WorldKilled => (
                    procs.iter().find(|p| p.0 == "world").expect("a world").1,
                    nix::sys::signal::Signal::SIGKILL,
                ),
                _ => (g.pid(), nix::sys::signal::Signal::SIGINT),
            };
            nix::sys::signal::kill(nix::unistd::Pid::from_raw(victim as i32), sig).unwrap();
            pids = procs.iter().map(|p| p.1).collect();
        }
        let status = g
            .wait_for(Duration::from_secs(60))
            .unwrap_or_else(|| panic!("{name}: launch did not end"));
        let stderr = read(&dir, &format!("{name}.err"));
        assert!(
            status.code().is_some_and(|c| codes.contains(&c)),
            "{name}: {status}: {stderr}"
        );
        assert!(stderr.contains(says), "{name}: {stderr}");
        assert_eq!(
            namespaces_of(g.pid()),
            Vec::<String>::new(),
            "{name}: namespaces left when launch exited"
        );
        all_gone_within(&pids, Duration::from_secs(1));
    }
}

/// A UAV killed and restarted (`--kill`, `--restart`) comes back in its
/// own namespace. Then a launch killed by SIGKILL runs no clean-up of its
/// own: its children stop when their stdin closes and its reaper deletes
/// the namespaces.
#[test]
fn a_restarted_uav_keeps_its_namespace_and_a_killed_launch_leaves_nothing() {
    let Some(dir) = netns_test("netns_killed") else {
        return;
    };
    let a = netns_fleet(
        &["--uavs", "2", "--kill", "uav:1@3", "--restart", "uav:1@6"],
        &dir.join("logs"),
    );
    let mut g = start(&dir, "fleet", "launch", &a);
    let mut procs = wait_for_fleet(&mut g, 2);
    let launch_pid = g.pid();
    assert_eq!(namespaces_of(launch_pid).len(), 3, "hub and 2 drones");
    let first = |p: &[(String, u32)]| p.iter().find(|(r, _)| r == "uav-1").map(|x| x.1);
    let old = first(&procs).expect("uav 1 runs");
    let deadline = Instant::now() + Duration::from_secs(60);
    let new = loop {
        let now = fleet_procs(launch_pid);
        if let Some(p) = first(&now).filter(|&p| p != old) {
            procs.extend(now);
            break p;
        }
        if let Some(s) = g.wait_for(Duration::from_millis(50)) {
            panic!("launch exited ({s}) before uav 1 was restarted");
        }
        assert!(Instant::now() < deadline, "uav 1 was not restarted");
    };
    assert!(!alive(old), "the killed uav is gone");
    let ns = namespace_of_pid(new);
    assert!(
        ns.starts_with(&format!("uavf{launch_pid}x")) && ns.ends_with("-d1"),
        "the restarted uav 1 runs in '{ns}'"
    );
    g.child.kill().unwrap();
    g.wait_for(Duration::from_secs(5))
        .expect("SIGKILL ends launch");
    let pids: Vec<u32> = procs.iter().map(|p| p.1).collect();
    all_gone_within(&pids, Duration::from_secs(10));
    // The reaper has exited: it has deleted them.
    assert_eq!(
        namespaces_of(launch_pid),
        Vec::<String>::new(),
        "namespaces left after a SIGKILL"
    );
}

/// A plan over the emulated hosts of `t`: `ground` (the hub: the world,
/// the base, UAV 0), `rack-a` (UAVs 1-2) and `rack-b` (UAV 3), each in its
/// namespace, reaching the hub at its end of rack-a's link.
fn plan_over(
    t: &::launch::netns::Topology,
    keys: &std::path::Path,
    trace: &std::path::Path,
) -> String {
    format!(
        r#"run = "plan-{pid}"
scenario = "S1"
uavs = 4
seed = 1
keys = "{keys}"
trace = "{trace}"

[[host]]
name = "ground"
address = "{hub}"
world = true
bases = [0]
uavs = "0"

[[host]]
name = "rack-a"
address = "{a}"
port = 7448
uavs = "1-2"

[[host]]
name = "rack-b"
address = "{b}"
port = 7449
uavs = "3"
"#,
        pid = std::process::id(),
        keys = keys.display(),
        trace = trace.display(),
        hub = t.drones[0].hub_addr,
        a = t.drones[0].drone_addr,
        b = t.drones[1].drone_addr,
    )
}

/// `launch host` in namespace `ns`, its output in `dir/<host>.out|err`.
fn host_in(
    ns: &str,
    dir: &std::path::Path,
    plan: &std::path::Path,
    host: &str,
) -> std::process::Child {
    let file = |ext: &str| std::fs::File::create(dir.join(format!("{host}.{ext}"))).unwrap();
    ::launch::netns::Topology::command(ns, &crate::support::bin_dir().join("launch"))
        .args(["host", "--plan"])
        .arg(plan)
        .args(["--host", host, "--json", "--log-dir"])
        .arg(dir.join(format!("logs-{host}")))
        .stdout(file("out"))
        .stderr(file("err"))
        .spawn()
        .expect("starting launch host")
}

/// eventually "a fleet over hosts is the simulator's run": three emulated
/// hosts (network namespaces joined to the hub's by veth links), a router
/// each, the processes its clients; started by `launch fleet --hosts 3`,
/// and by `launch host` on each host over one plan file, as on machines.
#[test]
fn a_fleet_over_three_emulated_hosts_ends_like_the_simulator_both_ways() {
    let Some(dir) = netns_test("netns_hosts") else {
        return;
    };
    let common = ["--scenario", "S1", "--uavs", "4", "--seed", "1"];
    let sim_trace = dir.join("sim.jsonl");
    let mut s = args(&["sim", "--json", "--trace", sim_trace.to_str().unwrap()]);
    s.extend(args(&common));
    let sim = launch(&dir, "sim", &s, DEADLINE).json();
    let want = read(&dir, "sim.jsonl");

    let fleet_trace = dir.join("fleet.jsonl");
    let mut f = args(&[
        "fleet",
        "--netns",
        "--hosts",
        "3",
        "--netns-loss",
        "0",
        "--json",
    ]);
    f.extend(args(&["--trace", fleet_trace.to_str().unwrap()]));
    f.extend(args(&["--log-dir", dir.join("logs").to_str().unwrap()]));
    f.extend(args(&common));
    let out = launch(&dir, "fleet", &f, DEADLINE);
    let r = out.json();
    assert_eq!(r["net"], "netns loss 0%, 3 hosts", "{r}");
    assert_same_trace(&want, &read(&dir, "fleet.jsonl"));
    assert_sim_keys(&sim, &r, &[]);

    let keys = dir.join("keys");
    let k = args(&[
        "keys",
        "--out",
        keys.to_str().unwrap(),
        "--uavs",
        "4",
        "--hosts",
        "3",
    ]);
    assert!(launch(&dir, "keys", &k, DEADLINE).status.success());
    let t = ::launch::netns::Topology::create(&::launch::netns::Spec {
        drones: 2,
        loss_percent: 0,
        rate: None,
    })
    .expect("making the hosts' namespaces");
    let plan = dir.join("fleet.toml");
    let plan_trace = dir.join("plan.jsonl");
    std::fs::write(&plan, plan_over(&t, &keys, &plan_trace)).unwrap();
    // The other hosts first: their routers wait for the hub's.
    let mut others = [
        host_in(&t.drones[0].ns, &dir, &plan, "rack-a"),
        host_in(&t.drones[1].ns, &dir, &plan, "rack-b"),
    ];
    let mut ground = host_in(&t.hub, &dir, &plan, "ground");
    let deadline = Instant::now() + DEADLINE;
    let wait = |c: &mut std::process::Child, who: &str| loop {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = c.kill();
            panic!("{who} did not end: {}", read(&dir, &format!("{who}.err")));
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let s = wait(&mut ground, "ground");
    assert!(s.success(), "ground: {s}: {}", read(&dir, "ground.err"));
    for (c, who) in others.iter_mut().zip(["rack-a", "rack-b"]) {
        let s = wait(c, who);
        assert!(
            s.success(),
            "{who}: {s}: {}",
            read(&dir, &format!("{who}.err"))
        );
        assert!(read(&dir, &format!("{who}.err")).contains("processes ran to the end"));
    }
    let r: serde_json::Value = serde_json::from_str(read(&dir, "ground.out").trim()).unwrap();
    assert_same_trace(&want, &read(&dir, "plan.jsonl"));
    assert_sim_keys(&sim, &r, &[]);
}

/// A bad plan or a host not in it is one line and exit 2, before anything
/// starts (no root needed).
#[test]
fn a_bad_plan_is_one_line_and_exit_2() {
    let dir = test_dir("bad_plan");
    let plan = dir.join("fleet.toml");
    let good = "run = \"p\"\nuavs = 2\nkeys = \"keys\"\n[[host]]\nname = \"ground\"\naddress = \"127.0.0.1\"\nworld = true\nbases = [0]\nuavs = \"0-1\"\n";
    for (text, host, want) in [
        (
            good.to_string(),
            "moon",
            "no host 'moon' (the plan's hosts: ground)",
        ),
        (good.replace("0-1", "0"), "ground", "UAV 1 is on no host"),
        (good.to_string(), "ground", "keys/ca.pem"),
    ] {
        std::fs::write(&plan, text).unwrap();
        let out = launch(
            &dir,
            "host",
            &args(&["host", "--plan", plan.to_str().unwrap(), "--host", host]),
            DEADLINE,
        );
        assert_eq!(out.status.code(), Some(2), "{}", out.stderr);
        let line = out.stderr.trim();
        assert!(line.contains(want) && !line.contains('\n'), "{line:?}");
    }
}
