//! The live view (`--view`) in a real browser: headless Chromium driven
//! over WebDriver (chromedriver). The page's UAVs and fires, read from its
//! canvas's data attributes (and its fires' colours from its pixels), must be the world's frame at the tick it shows
//! (compared with the run's trace), the tick must advance, a paused replay
//! must step one state per click, and a screenshot is written.
//!
//! Without `/usr/bin/chromedriver` and `/usr/bin/chromium` (Debian's
//! chromium-driver and chromium, which `.ci/run` installs) the browser
//! tests are skipped with a message, but not as root: there they fail. The
//! bad-input test needs no browser and always runs.

use crate::support::{Guard, args, fleet_args, free_port, launch, start, test_dir};
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{Value, json};
use std::collections::BTreeSet;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const CHROMIUM: &str = "/usr/bin/chromium";

/// The browser's binaries, or why the test is skipped. Only where it is
/// not root: as root (CI), which installs them (`.ci/run`), a missing
/// binary fails the test, as a missing tool fails the namespace tests.
fn browser() -> Option<()> {
    let missing: Vec<&str> = [CHROMEDRIVER, CHROMIUM]
        .into_iter()
        .filter(|p| !Path::new(p).is_file())
        .collect();
    if missing.is_empty() {
        return Some(());
    }
    let why = format!(
        "{} not found (apt-get install chromium chromium-driver; .ci/run does)",
        missing.join(" and ")
    );
    assert!(
        !nix::unistd::geteuid().is_root(),
        "running as root, yet {why}: the browser tests must run here"
    );
    eprintln!("skipped: {why}");
    None
}

/// Waits for `launch ... --view` to say where its page is.
fn view_url(dir: &Path, name: &str, g: &mut Guard) -> String {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let err = std::fs::read_to_string(dir.join(format!("{name}.err"))).unwrap_or_default();
        if let Some(rest) = err.split("live view at ").nth(1) {
            return rest.split_whitespace().next().unwrap().to_string();
        }
        if let Ok(Some(s)) = g.child.try_wait() {
            panic!("launch {name} exited ({s}) before serving: {err}");
        }
        assert!(Instant::now() < deadline, "no view URL: {err}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `host:port` of the view at `url`.
fn host_of(url: &str) -> String {
    url.trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string()
}

/// `launch sim` on S1 with 3 UAVs cut at 300 ticks, and `extra`.
fn short_s1(extra: &[&str]) -> Vec<String> {
    let mut a = args(&[
        "sim",
        "--scenario",
        "S1",
        "--uavs",
        "3",
        "--max-ticks",
        "300",
    ]);
    a.extend(args(extra));
    a
}

/// Polls `done` every `every_ms` until it holds; fails with `failure`
/// after 30 s.
fn within_30_s(failure: &str, every_ms: u64, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !done() {
        assert!(Instant::now() < deadline, "{failure}");
        std::thread::sleep(Duration::from_millis(every_ms));
    }
}

/// One HTTP/1.0 request on loopback; the status code and the body.
fn http(url: &str, method: &str, path: &str) -> (u16, String) {
    let host = host_of(url);
    let mut s = TcpStream::connect(&host).expect("connecting to the view");
    // The address is bound before the mission is run, and served after.
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(s, "{method} {path} HTTP/1.0\r\nHost: {host}\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).expect("reading the answer");
    let code = out
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = out
        .split_once("\r\n\r\n")
        .map_or("", |(_, b)| b)
        .to_string();
    (code, body)
}

/// The status line's first 12 bytes of a `GET /events` (the stream is
/// left unread and closed).
fn events_status(host: &str) -> [u8; 12] {
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(s, "GET /events HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).expect("a status line");
    head
}

fn state(url: &str) -> Value {
    let (code, body) = http(url, "GET", "/state");
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).expect("/state is JSON")
}

/// A chromedriver on a free port, killed with its browser at the end.
struct Driver {
    _guard: Guard,
    port: u16,
}

fn chromedriver(dir: &Path) -> Driver {
    let port = free_port();
    let out = std::fs::File::create(dir.join("chromedriver.log")).unwrap();
    let child = std::process::Command::new(CHROMEDRIVER)
        .arg(format!("--port={port}"))
        .arg("--verbose")
        // The browser gets a plain environment, not the test runner's.
        .env_clear()
        .env("PATH", "/usr/local/bin:/usr/bin:/bin")
        .env(
            "HOME",
            std::env::var_os("HOME").unwrap_or_else(|| "/tmp".into()),
        )
        .stdin(std::process::Stdio::null())
        .stdout(out.try_clone().unwrap())
        .stderr(out)
        .spawn()
        .expect("starting chromedriver");
    let g = Guard { child };
    let deadline = Instant::now() + Duration::from_secs(20);
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "chromedriver did not listen");
        std::thread::sleep(Duration::from_millis(50));
    }
    Driver { _guard: g, port }
}

async fn browse(d: &Driver, dir: &Path) -> Client {
    // A plain absolute path: chromedriver reads the browser's port file
    // back from it, and a path through `..` made that fail.
    let profile = std::fs::canonicalize(dir)
        .expect("the scratch folder exists")
        .join("profile");
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": CHROMIUM,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                "--no-first-run", "--disable-background-networking",
                "--disable-component-update", "--disable-sync",
                "--window-size=1400,900",
                format!("--user-data-dir={}", profile.display()),
            ]
        }),
    );
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    tokio::time::timeout(
        Duration::from_secs(60),
        ClientBuilder::new(connector)
            .capabilities(caps)
            .connect(&format!("http://127.0.0.1:{}", d.port)),
    )
    .await
    .expect("the browser starts within a minute")
    .expect("a WebDriver session")
}

/// What the page draws, read at one moment (one script run): the canvas's
/// record of its last picture.
const DOM: &str = r#"
const m = document.getElementById('map');
const play = document.getElementById('play');
const list = (k) => m.dataset[k] ? JSON.parse(m.dataset[k]) : [];
return {
  tick: m.dataset.tick === '' ? -1 : Number(m.dataset.tick),
  shown: document.getElementById('tick').dataset.tick,
  playing: play.dataset.playing === 'true',
  uavs: list('uavs').map(([id, x, y, h, w, online, link]) => ({ id, x, y, h, w, online, link })),
  fires: list('fires').map(([x, y, i]) => ({ x, y, i })),
  events: [...document.querySelectorAll('#events li')].map(l => l.textContent),
};
"#;

/// The fire intensities whose colours the canvas's pixels hold, with the
/// fires it says it drew: the picture itself, not only its record.
const PAINTED: &str = r#"
const m = document.getElementById('map');
const d = m.getContext('2d').getImageData(0, 0, m.width, m.height).data;
const colour = { L: [0xff, 0xd1, 0x66], M: [0xf7, 0x7f, 0x00], H: [0xd6, 0x28, 0x28] };
const seen = new Set();
for (let p = 0; p < d.length; p += 4)
  for (const k in colour)
    if (d[p] === colour[k][0] && d[p + 1] === colour[k][1] && d[p + 2] === colour[k][2]) seen.add(k);
return { painted: [...seen].sort(), fires: JSON.parse(m.dataset.fires) };
"#;

/// Checks that the canvas shows the colour of every fire intensity it
/// says it drew, and no other.
async fn painted_as_recorded(c: &Client) {
    let v = c
        .execute(PAINTED, vec![])
        .await
        .expect("reading the canvas");
    let recorded: BTreeSet<&str> = v["fires"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f[2].as_str().unwrap())
        .collect();
    let painted: BTreeSet<&str> = v["painted"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i.as_str().unwrap())
        .collect();
    assert!(!recorded.is_empty(), "no fire drawn: {v}");
    assert_eq!(painted, recorded, "{v}");
}

async fn dom(c: &Client) -> Value {
    let v = c.execute(DOM, vec![]).await.expect("reading the page");
    // The counters and the picture are of one state.
    if tick_of(&v) >= 0 {
        assert_eq!(v["shown"].as_str(), Some(&*tick_of(&v).to_string()), "{v}");
    }
    v
}

/// Clicks the page's button `id`.
async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
}

/// Clicks `id`, then waits for the page to show a tick other than `t`.
async fn click_off(c: &Client, id: &str, what: &str, t: i64) -> Value {
    click(c, id).await;
    until(c, what, |v| tick_of(v) != t).await
}

fn tick_of(v: &Value) -> i64 {
    v["tick"].as_i64().expect("a tick")
}

/// Waits until the page shows a tick for which `ok` holds.
async fn until(c: &Client, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let v = dom(c).await;
        if ok(&v) {
            return v;
        }
        assert!(
            Instant::now() < deadline,
            "the page never showed {what}: {v}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// A state as sets of lines, drawn from a trace or from the page: `uav
/// id x y heading water` and `fire x y intensity`.
fn drawn(v: &Value) -> BTreeSet<String> {
    let mut s = BTreeSet::new();
    for u in v["uavs"].as_array().unwrap() {
        s.insert(format!(
            "uav {} {} {} {} {}",
            u["id"],
            u["x"],
            u["y"],
            u["h"].as_str().unwrap(),
            u["w"]
        ));
    }
    for f in v["fires"].as_array().unwrap() {
        s.insert(format!(
            "fire {} {} {}",
            f["x"],
            f["y"],
            f["i"].as_str().unwrap()
        ));
    }
    s
}

fn traced(trace: &str, tick: i64) -> BTreeSet<String> {
    let mut s = BTreeSet::new();
    for line in trace.lines().skip(1) {
        let v: Value = serde_json::from_str(line).unwrap();
        if v["t"].as_i64() != Some(tick) {
            continue;
        }
        if v.get("uav").is_some() {
            s.insert(format!(
                "uav {} {} {} {} {}",
                v["uav"],
                v["x"],
                v["y"],
                v["h"].as_str().unwrap(),
                v["w"]
            ));
        } else if let Some(f) = v["fire"].as_array() {
            s.insert(format!(
                "fire {} {} {}",
                f[0],
                f[1],
                v["i"].as_str().unwrap()
            ));
        }
    }
    assert!(!s.is_empty(), "tick {tick} is not in the trace");
    s
}

async fn screenshot(c: &Client, path: &PathBuf) {
    let png = c.screenshot().await.expect("a screenshot");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
    std::fs::write(path, png).expect("writing the screenshot");
}

fn stop(mut g: Guard) -> std::process::ExitStatus {
    let pid = nix::unistd::Pid::from_raw(g.pid() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    g.wait_for(Duration::from_secs(20))
        .expect("launch stops on SIGTERM")
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// A browser test's folder and trace file, the binaries built; `None`
/// (the test skips) where there is no browser.
fn browser_test(name: &str) -> Option<(PathBuf, PathBuf)> {
    browser()?;
    let dir = test_dir(name);
    let trace = dir.join("trace.jsonl");
    Some((dir, trace))
}

/// Opens the view at `url` in Chromium and runs `f` on its page.
fn in_chromium<T>(dir: &Path, url: &str, f: impl AsyncFnOnce(Client) -> T) -> T {
    let d = chromedriver(dir);
    runtime().block_on(async {
        let c = browse(&d, dir).await;
        c.goto(url).await.unwrap();
        f(c).await
    })
}

#[test]
fn a_replay_in_chromium_shows_the_traced_states_and_steps_one_per_click() {
    let Some((dir, trace)) = browser_test("view_replay") else {
        return;
    };
    let mut a = args(&["sim", "--scenario", "S4", "--uavs", "3", "--seed", "3"]);
    a.extend(args(&[
        "--max-ticks",
        "400",
        "--radio-range",
        "3,7",
        "--trace",
    ]));
    a.push(trace.display().to_string());
    launch(&dir, "sim", &a, Duration::from_secs(120));
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut g = start(
        &dir,
        "replay",
        "launch",
        &[
            "replay".into(),
            trace.display().to_string(),
            "--view".into(),
        ],
    );
    let url = view_url(&dir, "replay", &mut g);
    in_chromium(&dir, &url, async |c| {
        // It plays: the tick shown advances.
        let first = until(&c, "a tick", |v| tick_of(v) >= 0).await;
        let later = until(&c, "a later tick", |v| tick_of(v) > tick_of(&first)).await;
        // What is drawn is the traced state of the tick shown.
        assert_eq!(drawn(&later), traced(&text, tick_of(&later)));
        // Pause, then step: one state per click.
        click(&c, "play").await;
        let paused = until(&c, "the pause", |v| !v["playing"].as_bool().unwrap()).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut t = tick_of(&dom(&c).await);
        assert!(t >= tick_of(&paused));
        for _ in 0..3 {
            let v = click_off(&c, "step", "the next state", t).await;
            assert_eq!(tick_of(&v), t + 1, "one click, one state");
            assert_eq!(drawn(&v), traced(&text, t + 1));
            t += 1;
        }
        // Paused, it stays where it is; /state says the same as the page.
        tokio::time::sleep(Duration::from_millis(500)).await;
        let v = dom(&c).await;
        assert_eq!(tick_of(&v), t);
        let s = state(&url);
        assert_eq!(s["frame"]["tick"].as_i64(), Some(t));
        assert_eq!(s["player"]["playing"], json!(false));
        assert_eq!(
            s["frame"]["uavs"].as_array().unwrap().len(),
            v["uavs"].as_array().unwrap().len()
        );
        // The radio is on: every UAV has a link state on the page.
        let links: Vec<&Value> = v["uavs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|u| &u["link"])
            .collect();
        assert!(
            links
                .iter()
                .all(|l| l.as_str().is_some_and(|l| !l.is_empty())),
            "{links:?}"
        );
        // Back one, and a scrub to a state far off.
        let v = click_off(&c, "back", "the state before", t).await;
        assert_eq!(tick_of(&v), t - 1);
        let (code, _) = http(&url, "POST", "/control?action=seek&tick=200");
        assert_eq!(code, 200);
        let v = until(&c, "tick 200", |v| tick_of(v) == 200).await;
        assert_eq!(drawn(&v), traced(&text, 200));
        painted_as_recorded(&c).await;
        screenshot(&c, &dir.join("replay.png")).await;
        c.close().await.unwrap();
    });
    let status = stop(g);
    assert_eq!(status.code(), Some(0), "the replay was identical");
}

#[test]
fn a_fleet_in_chromium_shows_the_worlds_frames_and_its_faults() {
    let Some((dir, trace)) = browser_test("view_fleet") else {
        return;
    };
    // Paced (50 ms a tick) so that the browser sees it running, and
    // started only once the page is open; through a router (the view is
    // its client, as every process is), a small fleet's other links.
    let t = trace.display().to_string();
    let a = fleet_args(
        &dir,
        "S1",
        3,
        &[
            "--hosts",
            "1",
            "--tick-ms",
            "50",
            "--max-ticks",
            "160",
            "--kill",
            "uav:2@40",
            "--view",
            "--view-wait",
            "--trace",
            &t,
        ],
    );
    let mut g = start(&dir, "fleet", "launch", &a);
    let url = view_url(&dir, "fleet", &mut g);
    // No browser yet: the page is served, and no process is started.
    within_30_s("launch never said it waits", 50, || {
        std::fs::read_to_string(dir.join("fleet.err"))
            .unwrap_or_default()
            .contains("waiting for a browser")
    });
    std::thread::sleep(Duration::from_secs(2));
    let waiting = state(&url);
    assert_eq!(waiting["frame"]["uavs"], json!([]), "{waiting}");
    assert!(
        !dir.join("logs").join("world.log").exists(),
        "the world started before a browser"
    );
    let snapshots = in_chromium(&dir, &url, async |c| {
        let first = until(&c, "a tick", |v| tick_of(v) > 0).await;
        let mut seen = vec![first.clone()];
        seen.push(until(&c, "a later tick", |v| tick_of(v) > tick_of(&first)).await);
        let after_kill = until(&c, "the kill", |v| {
            v["events"]
                .as_array()
                .unwrap()
                .iter()
                .any(|e| e.as_str().unwrap().contains("kill uav-2"))
        })
        .await;
        seen.push(after_kill);
        let lost = until(&c, "UAV 2 offline", |v| {
            v["uavs"]
                .as_array()
                .unwrap()
                .iter()
                .any(|u| u["id"] == 2 && u["online"] == false)
        })
        .await;
        seen.push(lost);
        painted_as_recorded(&c).await;
        screenshot(&c, &dir.join("fleet.png")).await;
        c.close().await.unwrap();
        seen
    });
    let status = g
        .wait_for(Duration::from_secs(120))
        .expect("the fleet ends");
    let out = std::fs::read_to_string(dir.join("fleet.out")).unwrap();
    assert!(
        status.code() == Some(0) || status.code() == Some(1),
        "{status}: {out}"
    );
    let text = std::fs::read_to_string(&trace).unwrap();
    for v in &snapshots {
        assert_eq!(drawn(v), traced(&text, tick_of(v)), "tick {}", tick_of(v));
    }
}

#[test]
fn the_view_refuses_bad_addresses_and_survives_bad_and_many_clients() {
    let dir = test_dir("view_bad_input");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let refusals = [
        (
            "public",
            short_s1(&["--view", "0.0.0.0:8080"]),
            "not a loopback address",
        ),
        ("busy", short_s1(&["--view", &port]), "the port is in use"),
        (
            "netns",
            args(&["fleet", "--netns", "--view"]),
            "--view cannot be used with --netns",
        ),
        (
            "wait",
            args(&["fleet", "--view-wait"]),
            "required arguments were not provided: --view [<ADDR>]",
        ),
    ];
    for (name, a, why) in &refusals {
        let f = launch(&dir, name, a, Duration::from_secs(60));
        assert_eq!(f.status.code(), Some(2), "{name}: {}", f.stderr);
        assert!(f.stderr.contains(why), "{name}: {}", f.stderr);
    }

    let mut g = start(&dir, "served", "launch", &short_s1(&["--view"]));
    let url = view_url(&dir, "served", &mut g);
    let host = host_of(&url);
    assert!(http(&url, "GET", "/").1.contains("<canvas id=\"map\""));
    assert_eq!(http(&url, "GET", "/nothing").0, 404);
    assert_eq!(http(&url, "POST", "/control?action=jump").0, 400);
    assert_eq!(http(&url, "POST", "/control?action=seek").0, 400);
    assert_eq!(http(&url, "POST", "/control").0, 400);
    assert_eq!(http(&url, "GET", "/control").0, 405);
    // Garbage on the socket: an error answer or a closed connection.
    {
        let mut s = TcpStream::connect(&host).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.write_all(b"\x16\x03\x01garbage\r\n\r\n").unwrap();
        let mut buf = Vec::new();
        let _ = s.read_to_end(&mut buf);
        assert!(
            buf.is_empty() || buf.starts_with(b"HTTP/1.1 400"),
            "{buf:?}"
        );
    }
    let status = stop(g);
    // S1 cut at 300 ticks: the mission's own exit code (1: not finished).
    assert!(matches!(status.code(), Some(0 | 1)), "{status}");
}

#[test]
fn many_unread_event_streams_neither_stall_the_player_nor_keep_their_places() {
    let dir = test_dir("view_many_streams");
    let mut g = start(&dir, "served", "launch", &short_s1(&["--view"]));
    let url = view_url(&dir, "served", &mut g);
    let host = host_of(&url);
    // Many event streams that never read, more than the server takes.
    let streams: Vec<TcpStream> = (0..40)
        .map(|_| {
            let mut s = TcpStream::connect(&host).unwrap();
            write!(s, "GET /events HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
            s
        })
        .collect();
    // Once the server has taken them all, one more is refused.
    within_30_s("no stream was ever refused", 100, || {
        &events_status(&host) == b"HTTP/1.1 503"
    });
    // The player goes on past them all: /state still answers, the tick moves.
    let t0 = state(&url)["frame"]["tick"].as_i64().unwrap();
    within_30_s("the player stalled", 50, || {
        state(&url)["frame"]["tick"].as_i64().unwrap() > t0
    });
    // Closed tabs free their places.
    drop(streams);
    within_30_s("the streams were never freed", 100, || {
        &events_status(&host) == b"HTTP/1.1 200"
    });
    let status = stop(g);
    assert!(matches!(status.code(), Some(0 | 1)), "{status}");
}
