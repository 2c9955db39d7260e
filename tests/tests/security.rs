//! always "only the fleet's certificates open a session, and each role
//! puts only its own keys" (docs/security.md). Each test runs a secure
//! fleet with outside peers (the `garbage` fixture) that every fleet
//! process connects to (`launch fleet --connect`), and compares the trace
//! with `launch sim`'s for the same seed: what the access control refuses
//! changes nothing. The `--insecure` garbage test in `faults` is the
//! other side: there the same fixture gets in.

use crate::support::{
    Finished, Guard, args, assert_garbage_counted, assert_same_trace, assert_sim_keys, free_port,
    launch, start, test_dir,
};
use fleet_runtime::net::acl::Role;
use fleet_runtime::net::security::{self, Authority};
use messages::UavId;
use std::path::{Path, PathBuf};
use std::time::Duration;

const DEADLINE: Duration = Duration::from_secs(240);
const COMMON: [&str; 6] = ["--scenario", "S1", "--uavs", "3", "--seed", "7"];

/// `launch keys --out dir/name` for 3 UAVs (with the CA's key).
fn keys(dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let f = launch(
        dir,
        &format!("keys-{name}"),
        &args(&[
            "keys",
            "--out",
            out.to_str().unwrap(),
            "--uavs",
            "3",
            "--bases",
            "2",
        ]),
        Duration::from_secs(30),
    );
    assert_eq!(f.status.code(), Some(0), "launch keys: {}", f.stderr);
    out
}

/// `launch sim`'s trace and result for [`COMMON`].
fn sim(dir: &Path) -> (String, serde_json::Value) {
    let trace = dir.join("sim.jsonl");
    let mut s = args(&["sim"]);
    s.extend(args(&COMMON));
    s.extend(args(&["--json", "--trace", trace.to_str().unwrap()]));
    let r = launch(dir, "sim", &s, DEADLINE).json();
    (std::fs::read_to_string(&trace).unwrap(), r)
}

/// A `garbage` fixture of run `run` listening on a fresh loopback port;
/// returns it and the endpoint the fleet is to connect to.
fn fixture(dir: &Path, name: &str, run: &str, scheme: &str, extra: &[&str]) -> (Guard, String) {
    let endpoint = format!("{scheme}/127.0.0.1:{}", free_port());
    let mut a = args(&[
        "--run",
        run,
        "--uavs",
        "3",
        "--until-tick",
        "150",
        "--watch-stdin",
        "--listen",
        &endpoint,
    ]);
    a.extend(args(extra));
    (start(dir, name, "garbage", &a), endpoint)
}

/// Stops a fixture (closes its stdin); the number `field` of its one
/// `kind` line on stdout.
fn stopped_count(dir: &Path, name: &str, mut g: Guard, kind: &str, field: &str) -> u64 {
    drop(g.child.stdin.take());
    let status = g
        .wait_for(Duration::from_secs(10))
        .unwrap_or_else(|| panic!("{name} stops when its stdin closes"));
    let read =
        |ext: &str| std::fs::read_to_string(dir.join(format!("{name}.{ext}"))).unwrap_or_default();
    let (out, err) = (read("out"), read("err"));
    let tag = format!(r#""kind":"{kind}""#);
    let line = out
        .lines()
        .find(|l| l.contains(&tag))
        .unwrap_or_else(|| panic!("{name} ({status}): stdout {out:?}, stderr {err:?}"));
    serde_json::from_str::<serde_json::Value>(line).unwrap()[field]
        .as_u64()
        .unwrap()
}

/// Stops a `garbage` fixture; returns how many messages it sent.
fn sent(dir: &Path, name: &str, g: Guard) -> u64 {
    stopped_count(dir, name, g, "garbage", "sent")
}

/// `launch fleet` for [`COMMON`] in run `run`, connecting to `connect`.
fn fleet(dir: &Path, run: &str, connect: &[String], extra: &[&str]) -> (Finished, String) {
    let trace = dir.join("fleet.jsonl");
    let mut f = args(&["fleet"]);
    f.extend(args(&COMMON));
    f.extend(args(&[
        "--json",
        "--run-id",
        run,
        "--trace",
        trace.to_str().unwrap(),
        "--log-dir",
        dir.join("logs").to_str().unwrap(),
    ]));
    for c in connect {
        f.extend(args(&["--connect", c]));
    }
    f.extend(args(extra));
    let out = launch(dir, "fleet", &f, DEADLINE);
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "exit {:?}: {}",
        out.status.code(),
        out.stderr
    );
    let t = std::fs::read_to_string(&trace).unwrap_or_default();
    (out, t)
}

/// The fleet's run is the simulator's: same trace, same result.
fn unchanged(sim: &(String, serde_json::Value), trace: &str, r: &serde_json::Value) {
    assert_same_trace(&sim.0, trace);
    assert_sim_keys(&sim.1, r, &[]);
    assert_eq!(r["security"], "mtls+acl", "{r}");
    assert_eq!(
        (r["uavs_lost"].as_u64(), r["base_lost"].as_u64()),
        (Some(0), Some(0))
    );
}

fn run_id(name: &str) -> String {
    format!("{name}-{}", std::process::id())
}

/// A secure fleet's test: its folder, its run id, the fleet's keys.
struct Secure {
    dir: PathBuf,
    run: String,
    keys: PathBuf,
}

impl Secure {
    /// The binaries built, the folder `test` fresh, the run `run` (made
    /// unique), the fleet's keys made.
    fn new(test: &str, run: &str) -> Secure {
        let dir = test_dir(test);
        let keys = keys(&dir, "fleet");
        Secure {
            run: run_id(run),
            dir,
            keys,
        }
    }

    fn keys_arg(&self) -> &str {
        self.keys.to_str().unwrap()
    }

    /// A `garbage` fixture over TLS holding `role`'s certificate from
    /// `keys`, with `extra`.
    fn peer(&self, name: &str, keys: &Path, role: &str, extra: &[&str]) -> (Guard, String) {
        let mut a = vec!["--keys", keys.to_str().unwrap(), "--role", role];
        a.extend_from_slice(extra);
        fixture(&self.dir, name, &self.run, "tls", &a)
    }

    /// The secure fleet with the fleet's keys, connecting to `connect`: its
    /// result and trace.
    fn fleet(&self, connect: &[String]) -> (serde_json::Value, String) {
        let (out, trace) = fleet(&self.dir, &self.run, connect, &["--keys", self.keys_arg()]);
        (out.json(), trace)
    }

    /// Stops the fixture `name`; how many messages it sent.
    fn sent(&self, name: &str, g: Guard) -> u64 {
        sent(&self.dir, name, g)
    }
}

/// always "a peer without a certificate opens no session": a plain peer
/// the fleet connects to hears no frame and sends nothing.
#[test]
fn a_peer_without_a_certificate_is_refused_and_the_run_is_unchanged() {
    let dir = test_dir("sec_no_cert");
    let run = run_id("nocert");
    let (g, ep) = fixture(&dir, "plain", &run, "tcp", &["--insecure"]);
    let s = sim(&dir);
    // The fleet asks for TLS at the plain peer's port: no session.
    let tls_ep = ep.replacen("tcp/", "tls/", 1);
    let (out, trace) = fleet(&dir, &run, &[tls_ep], &[]);
    let r = out.json();
    assert_eq!(
        sent(&dir, "plain", g),
        0,
        "the plain peer never saw a frame"
    );
    unchanged(&s, &trace, &r);
    assert_eq!(r["malformed"], 0, "{r}");
    // Every message of the run passed the access control: none denied.
    assert_eq!(r["denied"], 0, "{r}");
}

/// always "a valid certificate of UAV 1 cannot move UAV 2, order UAV 0 or
/// forge a frame": its well-formed forgeries are dropped by the receivers'
/// access control (the fixture runs none of its own). Through a router
/// (the fixture linked to it): the router refuses them.
#[test]
fn uav_1s_certificate_cannot_move_uav_2_order_uav_0_or_forge_a_frame() {
    let t = Secure::new("sec_forged", "forged");
    let (g, ep) = t.peer("forger", &t.keys, "uav-1", &["--forge"]);
    let s = sim(&t.dir);
    let (out, trace) = fleet(
        &t.dir,
        &t.run,
        &[ep],
        &["--keys", t.keys_arg(), "--hosts", "1"],
    );
    let r = out.json();
    assert_eq!(r["net"], "loopback, 1 router", "{r}");
    let n = t.sent("forger", g);
    assert!(n >= 4 * 100, "the forger heard the frames and forged: {n}");
    unchanged(&s, &trace, &r);
    // Not even counted as malformed or refused: they never reached a core.
    assert_eq!(
        (r["malformed"].as_u64(), r["faults"].as_u64()),
        (Some(0), Some(0)),
        "{r}"
    );
    // The receivers' access control counted what it dropped.
    assert!(r["denied"].as_u64().unwrap() > 0, "{r}");
}

/// always "a replica's certificate can order only as that replica, and
/// other orders from it change nothing": a peer with `base-1`'s
/// certificate sends every drone other orders on base-1's keys, at every
/// tick; they pass the access control, every drone counts them as
/// divergences, and the drones follow base-0: the run is the one without.
#[test]
fn a_replica_that_publishes_other_orders_is_counted_and_changes_nothing() {
    let t = Secure::new("sec_lying_replica", "liar");
    let (g, ep) = t.peer("liar", &t.keys, "base-1", &["--lie", "1"]);
    let s = sim(&t.dir);
    let (r, trace) = t.fleet(&[ep]);
    let n = t.sent("liar", g);
    // One Orders message per drone (3) and tick, for about 100 ticks.
    assert!(n >= 3 * 100, "the liar heard the frames and lied: {n}");
    assert_same_trace(&s.0, &trace);
    assert_sim_keys(&s.1, &r, &["allocation"]);
    let divergences = r["allocation"]["divergences"].as_u64().unwrap();
    assert!(divergences > 0, "{r}");
    assert_eq!(r["allocation"]["failovers"], serde_json::json!([]), "{r}");
    assert_eq!(r["moves_without_orders"], 0, "{r}");
}

/// always "only the fleet's CA and a valid date open a session": a
/// certificate of UAV 1 from another CA, and one of the fleet's CA that
/// has expired, hear nothing and change nothing.
#[test]
fn certificates_of_another_ca_or_expired_are_refused() {
    let t = Secure::new("sec_other_ca_expired", "otherca");
    let other = keys(&t.dir, "other");
    let expired = t.dir.join("expired");
    std::fs::create_dir_all(&expired).unwrap();
    std::fs::copy(
        t.keys.join(security::CA_CERT),
        expired.join(security::CA_CERT),
    )
    .unwrap();
    let u1 = Role::Uav(UavId(1));
    Authority::load(&t.keys)
        .unwrap()
        .issue_between(u1, -7200, -60)
        .unwrap()
        .write(&expired, u1)
        .unwrap();
    let (g1, e1) = t.peer("other-ca", &other, "uav-1", &[]);
    let (g2, e2) = t.peer("expired", &expired, "uav-1", &[]);
    let s = sim(&t.dir);
    let (r, trace) = t.fleet(&[e1, e2]);
    let heard = [t.sent("other-ca", g1), t.sent("expired", g2)];
    assert_eq!(
        heard,
        [0, 0],
        "another CA's peer and an expired one heard nothing"
    );
    unchanged(&s, &trace, &r);
    assert_eq!(
        (r["malformed"].as_u64(), r["malformed_base"].as_u64()),
        (Some(0), Some(0))
    );
}

/// always "no process panics on input", over mTLS: the garbage fixture
/// with UAV 1's certificate and with the base's reaches each process only
/// on the keys its role owns; there it is counted and dropped as before,
/// everything else is denied, and the run is the one without it.
#[test]
fn the_garbage_fixture_still_passes_over_mtls() {
    let t = Secure::new("sec_garbage", "secgarbage");
    let (g1, e1) = t.peer("as-uav-1", &t.keys, "uav-1", &[]);
    let (g2, e2) = t.peer("as-base", &t.keys, "base", &[]);
    let s = sim(&t.dir);
    let (r, trace) = t.fleet(&[e1, e2]);
    assert!(t.sent("as-uav-1", g1) > 0);
    assert!(t.sent("as-base", g2) > 0);
    // UAV 1's keys: junk Moves at the world, junk telemetry at the base;
    // the base's keys: junk goals and drops at the UAVs.
    assert_garbage_counted(&r);
    // What neither role owns was denied, and counted.
    assert!(r["denied"].as_u64().unwrap() > 0, "denied: {r}");
    assert_same_trace(&s.0, &trace);
    assert_sim_keys(&s.1, &r, &["faults"]);
}

/// eventually "a recorded valid message sent again changes nothing": an
/// observer records UAV 1's Moves and Telemetry of one run; in a second run
/// (same run id, keys and seed) a peer holding UAV 1's own certificate
/// sends each again, 1 to 20 ticks late. The protocol is idempotent by
/// tick: the second run is still `launch sim`'s.
#[test]
fn a_replayed_message_stream_changes_nothing() {
    let t = Secure::new("sec_replay", "replay");
    let dir = &t.dir;
    let s = sim(dir);
    let rec = dir.join("uav-1.rec");
    let start_replay = |name: &str, mode: &str| {
        let ep = format!("tls/127.0.0.1:{}", free_port());
        let a = args(&[
            "--run",
            &t.run,
            "--uavs",
            "3",
            "--uav",
            "1",
            mode,
            rec.to_str().unwrap(),
            "--watch-stdin",
            "--keys",
            t.keys_arg(),
            "--listen",
            &ep,
        ]);
        (start(dir, name, "replay", &a), ep)
    };
    let count = |name: &str, g: Guard| stopped_count(dir, name, g, "replay", "count");
    let (g, ep) = start_replay("recorder", "--record");
    let (r, trace) = t.fleet(&[ep]);
    let ticks = r["ticks"].as_u64().unwrap();
    unchanged(&s, &trace, &r);
    let recorded = count("recorder", g);
    assert!(
        recorded >= ticks,
        "the observer heard UAV 1's stream: {recorded} for {ticks} ticks"
    );
    let (g, ep) = start_replay("replayer", "--replay");
    let (r, trace) = t.fleet(&[ep]);
    let replayed = count("replayer", g);
    assert!(
        replayed > 10 * ticks,
        "the stream was sent again: {replayed}"
    );
    unchanged(&s, &trace, &r);
}

/// Bad credentials: one line naming the file, exit 2, before any process
/// starts (missing, unreadable, another CA's, expired, another role's).
#[test]
fn bad_credentials_name_the_file_and_exit_2_before_the_fleet_starts() {
    let dir = test_dir("sec_bad_credentials");
    let good = keys(&dir, "good");
    let other = keys(&dir, "other");
    let ca = Authority::load(&good).unwrap();
    let case = |name: &str, spoil: &dyn Fn(&Path)| -> PathBuf {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        for e in std::fs::read_dir(&good).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, d.join(p.file_name().unwrap())).unwrap();
        }
        spoil(&d);
        d
    };
    let w = Role::World;
    let u1 = Role::Uav(UavId(1));
    let cases: Vec<(PathBuf, PathBuf, &str)> = vec![
        {
            let d = case("missing", &|d| {
                std::fs::remove_file(security::key_file(d, Role::Base(0))).unwrap()
            });
            (security::key_file(&d, Role::Base(0)), d, "missing")
        },
        {
            let d = case("unreadable", &|d| {
                std::fs::remove_file(security::key_file(d, w)).unwrap();
                std::fs::create_dir(security::key_file(d, w)).unwrap();
            });
            (security::key_file(&d, w), d, "cannot be read")
        },
        {
            let d = case("wrong-ca", &|d| {
                std::fs::copy(security::cert_file(&other, u1), security::cert_file(d, u1)).unwrap();
            });
            (security::cert_file(&d, u1), d, "not issued by the fleet CA")
        },
        {
            let d = case("expired", &|d| {
                ca.issue_between(w, -7200, -60)
                    .unwrap()
                    .write(d, w)
                    .unwrap()
            });
            (security::cert_file(&d, w), d, "expired")
        },
        {
            let d = case("wrong-role", &|d| {
                std::fs::copy(
                    security::cert_file(d, Role::Uav(UavId(2))),
                    security::cert_file(d, u1),
                )
                .unwrap();
            });
            (
                security::cert_file(&d, u1),
                d,
                "is the certificate of 'uav-2'",
            )
        },
    ];
    for (file, d, why) in cases {
        let mut a = args(&["fleet"]);
        a.extend(args(&COMMON));
        a.extend(args(&[
            "--keys",
            d.to_str().unwrap(),
            "--start-timeout-s",
            "20",
        ]));
        let name = d.file_name().unwrap().to_str().unwrap().to_string();
        let f = launch(&dir, &format!("fleet-{name}"), &a, Duration::from_secs(60));
        assert_eq!(f.status.code(), Some(2), "{name}: {}", f.stderr);
        let lines: Vec<&str> = f.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{name}: one line: {}", f.stderr);
        assert!(
            lines[0].contains(&file.display().to_string()) && lines[0].contains(why),
            "{name}: {}",
            lines[0]
        );
        assert!(f.stdout.is_empty(), "{name}: nothing ran: {}", f.stdout);
    }
}
