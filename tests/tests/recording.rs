//! Recordings (`--mcap`) and the live stream (`--foxglove`) in Foxglove's
//! formats. A recording is read back with the mcap crate (not the SDK that
//! wrote it) and its messages decoded with the SDK's schemas; every state's
//! UAVs and fires must be the run's JSONL trace. The live stream is read
//! by a client of Foxglove's WebSocket protocol written here.

use crate::support::{Guard, args, free_port, launch, start, test_dir};
use foxglove::Decode;
use foxglove::messages::{Grid, SceneUpdate};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::{Duration, Instant};

const DEADLINE: Duration = Duration::from_secs(120);
const NS_PER_TICK: u64 = 3_000_000_000;
/// S1's map is 10 cells wide (its border included).
const S1_WIDTH: usize = 10;
/// The grid's `cell` codes (docs/foxglove.md).
const CELLS: [char; 9] = ['.', 'L', 'M', 'H', 'x', '_', 'O', 'B', '#'];

/// What a trace says of one state: each UAV's (x, y, heading, water,
/// landed) by id, and each burning cell's intensity letter.
#[derive(Debug, Default, PartialEq, Eq)]
struct Traced {
    uavs: BTreeMap<u64, (u64, u64, String, u64, bool)>,
    fires: BTreeMap<(u64, u64), char>,
}

fn traced(trace: &str) -> BTreeMap<u64, Traced> {
    let mut states: BTreeMap<u64, Traced> = BTreeMap::new();
    for line in trace.lines().skip(1) {
        let v: Value = serde_json::from_str(line).unwrap();
        let Some(t) = v["t"].as_u64() else { continue };
        let s = states.entry(t).or_default();
        if let Some(id) = v["uav"].as_u64() {
            let n = |k: &str| v[k].as_u64().unwrap();
            let h = v["h"].as_str().unwrap().to_string();
            let landed = v["landed"].as_bool().unwrap();
            s.uavs.insert(id, (n("x"), n("y"), h, n("w"), landed));
        } else {
            let c = &v["fire"];
            let i = v["i"].as_str().unwrap().chars().next().unwrap();
            s.fires
                .insert((c[0].as_u64().unwrap(), c[1].as_u64().unwrap()), i);
        }
    }
    states
}

/// A recording read back: per topic its schema name and messages (log
/// time, bytes), and its metadata records.
struct Read {
    schemas: BTreeMap<String, String>,
    messages: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

fn read(path: &Path) -> Read {
    let buf = std::fs::read(path).unwrap();
    let mut r = Read {
        schemas: BTreeMap::new(),
        messages: BTreeMap::new(),
        metadata: BTreeMap::new(),
    };
    for rec in mcap::read::LinearReader::new(&buf).unwrap() {
        if let mcap::records::Record::Metadata(m) = rec.unwrap() {
            r.metadata.insert(m.name, m.metadata);
        }
    }
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        r.schemas.insert(topic.clone(), schema.to_string());
        r.messages
            .entry(topic)
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    r
}

/// The state a recording holds at each tick, in the trace's terms.
fn recorded(r: &Read, width: usize) -> BTreeMap<u64, Traced> {
    let mut states: BTreeMap<u64, Traced> = BTreeMap::new();
    for (at, bytes) in &r.messages["/map"] {
        let g = Grid::decode(bytes.as_slice()).unwrap();
        assert_eq!(g.column_count as usize, width, "the map's width");
        let s = states.entry(at / NS_PER_TICK).or_default();
        for (i, cell) in g.data.chunks(g.cell_stride as usize).enumerate() {
            let letter = CELLS[usize::from(cell[0])];
            if "LMH".contains(letter) {
                s.fires
                    .insert(((i % width) as u64, (i / width) as u64), letter);
            }
        }
    }
    for (at, bytes) in &r.messages["/uavs"] {
        let u = SceneUpdate::decode(bytes.as_slice()).unwrap();
        let s = states
            .get_mut(&(at / NS_PER_TICK))
            .expect("a grid at each UAV update's tick");
        for e in &u.entities {
            let get = |k: &str| {
                e.metadata
                    .iter()
                    .find(|p| p.key == k)
                    .map(|p| p.value.clone())
                    .unwrap()
            };
            let n = |k: &str| get(k).parse::<u64>().unwrap();
            let pose = e.cubes[0].pose.as_ref().unwrap().position.as_ref().unwrap();
            // The shape is drawn at the cell's centre.
            assert_eq!((pose.x, pose.y), (n("x") as f64 + 0.5, n("y") as f64 + 0.5));
            let landed = get("landed") == "true";
            s.uavs.insert(
                n("id"),
                (n("x"), n("y"), get("heading"), n("water"), landed),
            );
        }
    }
    states
}

/// One grid and one UAV update per state, at its mission time, and the
/// recording's states are the trace's.
fn assert_recording_is_trace(mcap: &Path, trace: &str, width: usize) -> Read {
    let r = read(mcap);
    let schemas: Vec<(&str, &str)> = r
        .schemas
        .iter()
        .map(|(t, s)| (t.as_str(), s.as_str()))
        .collect();
    for want in [
        ("/map", "foxglove.Grid"),
        ("/uavs", "foxglove.SceneUpdate"),
        ("/clusters", "foxglove.SceneUpdate"),
    ] {
        assert!(schemas.contains(&want), "{want:?} in {schemas:?}");
    }
    assert!(
        r.schemas
            .get("/counters")
            .is_some_and(|s| s.ends_with("Counters")),
        "{schemas:?}"
    );
    let header = &r.metadata["uav-fleet"];
    let first: Value = serde_json::from_str(trace.lines().next().unwrap()).unwrap();
    let theirs: Value = serde_json::from_str(&header["header"]).unwrap();
    assert_eq!(theirs, first, "the metadata's header is the trace's");
    for key in ["scenario", "seed", "mode", "controller", "version"] {
        assert!(header.contains_key(key), "{key} in {header:?}");
    }
    let want = traced(trace);
    for topic in ["/map", "/uavs", "/clusters", "/counters"] {
        let times: Vec<u64> = r.messages[topic].iter().map(|(t, _)| *t).collect();
        let ticks: Vec<u64> = want.keys().map(|t| t * NS_PER_TICK).collect();
        assert_eq!(
            times, ticks,
            "{topic}: one message per state, at 3 s a tick"
        );
    }
    let got = recorded(&r, width);
    assert_eq!(got.len(), want.len());
    for (t, w) in &want {
        assert_eq!(&got[t], w, "tick {t}");
    }
    r
}

/// `launch CMD` on S1 with 3 UAVs, seed 7, and `extra`.
fn s1(cmd: &str, extra: &[&str]) -> Vec<String> {
    let mut a = args(&[cmd, "--scenario", "S1", "--uavs", "3", "--seed", "7"]);
    a.extend(args(extra));
    a
}

fn sim_recording(name: &str, extra: &[&str]) -> (std::path::PathBuf, String) {
    let dir = test_dir(name);
    let mcap = dir.join("run.mcap");
    let trace = dir.join("run.jsonl");
    let mut a = s1("sim", extra);
    let (m, t) = (mcap.to_str().unwrap(), trace.to_str().unwrap());
    a.extend(args(&["--mcap", m, "--trace", t]));
    let r = launch(&dir, "sim", &a, DEADLINE);
    assert!(r.status.success(), "{}", r.stderr);
    (mcap, std::fs::read_to_string(&trace).unwrap())
}

#[test]
fn a_sim_recording_holds_every_traced_state() {
    let (mcap, trace) = sim_recording("recording_sim", &["--mode", "nonsync"]);
    let r = assert_recording_is_trace(&mcap, &trace, S1_WIDTH);
    // S1 with seed 7 has engine failures: each is in the log.
    let logs = &r.messages["/log"];
    let texts: Vec<String> = logs
        .iter()
        .map(|(_, b)| {
            foxglove::messages::Log::decode(b.as_slice())
                .unwrap()
                .message
        })
        .collect();
    assert!(
        texts.iter().any(|t| t.contains("engine failure")),
        "{texts:?}"
    );
}

#[test]
fn a_fleet_recording_holds_every_traced_state() {
    let dir = test_dir("recording_fleet");
    let mcap = dir.join("fleet.mcap");
    let trace = dir.join("fleet.jsonl");
    let (m, t) = (mcap.to_str().unwrap(), trace.to_str().unwrap());
    let logs = dir.join("logs");
    let a = s1(
        "fleet",
        &["--json", "--kill", "uav:2@40", "--mcap", m, "--trace", t],
    );
    let a = [a, args(&["--log-dir", logs.to_str().unwrap()])].concat();
    let r = launch(&dir, "fleet", &a, DEADLINE);
    let report = r.json();
    let trace = std::fs::read_to_string(&trace).unwrap();
    let states = trace.lines().filter(|l| l.contains(r#""uav":0,"#)).count();
    assert_eq!(report["recorded"]["states"], states as u64, "{}", r.stderr);
    assert_eq!(report["recorded"]["missed"], 0);
    let read = assert_recording_is_trace(&mcap, &trace, S1_WIDTH);
    // The kill is in the log, at the tick the world reached.
    let kills: Vec<(u64, String)> = read.messages["/log"]
        .iter()
        .map(|(t, b)| {
            let m = foxglove::messages::Log::decode(b.as_slice())
                .unwrap()
                .message;
            (t / NS_PER_TICK, m)
        })
        .filter(|(_, m)| m.contains("uav-2") && m.contains("kill"))
        .collect();
    assert!(kills.iter().any(|(t, _)| *t >= 40), "{kills:?}");
}

/// The log of a recording: each line's tick and text.
pub fn logged(mcap: &Path) -> Vec<(u64, String)> {
    read(mcap)
        .messages
        .get("/log")
        .map(|logs| {
            logs.iter()
                .map(|(t, b)| {
                    let m = foxglove::messages::Log::decode(b.as_slice())
                        .unwrap()
                        .message;
                    (t / NS_PER_TICK, m)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Copies a recording, moving UAV 1 one cell east at `tick`.
fn with_moved_uav(from: &Path, to: &Path, tick: u64) {
    let buf = std::fs::read(from).unwrap();
    let out = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::Writer::new(out).unwrap();
    for rec in mcap::read::LinearReader::new(&buf).unwrap() {
        if let mcap::records::Record::Metadata(m) = rec.unwrap() {
            w.write_metadata(&m).unwrap();
        }
    }
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let mut m = m.unwrap();
        if m.channel.topic == "/uavs" && m.log_time == tick * NS_PER_TICK {
            let mut u = SceneUpdate::decode(&*m.data).unwrap();
            let e = u.entities.iter_mut().find(|e| e.id == "uav-1").unwrap();
            let x = e.metadata.iter_mut().find(|p| p.key == "x").unwrap();
            x.value = (x.value.parse::<u32>().unwrap() + 1).to_string();
            let mut bytes = Vec::new();
            foxglove::Encode::encode(&u, &mut bytes).unwrap();
            m.data = bytes.into();
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn replay_checks_a_recording_and_names_the_first_tick_that_differs() {
    let (mcap, _) = sim_recording("recording_replay", &[]);
    let dir = mcap.parent().unwrap();
    let same = launch(
        dir,
        "same",
        &args(&["replay", mcap.to_str().unwrap()]),
        DEADLINE,
    );
    assert!(same.status.success(), "{}{}", same.stdout, same.stderr);
    assert!(same.stdout.contains("identical"), "{}", same.stdout);
    assert!(
        same.stdout.contains("(recorded by `launch sim`, version "),
        "the replay names who recorded the file: {}",
        same.stdout
    );
    let moved = dir.join("moved.mcap");
    with_moved_uav(&mcap, &moved, 17);
    let r = launch(
        dir,
        "moved",
        &args(&["replay", moved.to_str().unwrap()]),
        DEADLINE,
    );
    assert_eq!(r.status.code(), Some(1), "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("tick 17: the replay differs"),
        "{}",
        r.stdout
    );
    assert!(r.stdout.contains("uav-1"), "{}", r.stdout);
}

#[test]
fn a_truncated_or_foreign_recording_is_one_line_and_exit_2() {
    let (mcap, _) = sim_recording("recording_bad", &[]);
    let dir = mcap.parent().unwrap();
    let buf = std::fs::read(&mcap).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &buf[..buf.len() / 2]).unwrap();
    // A valid MCAP file of something else.
    let foreign = dir.join("foreign.mcap");
    {
        let out = std::io::BufWriter::new(std::fs::File::create(&foreign).unwrap());
        let mut w = mcap::Writer::new(out).unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &BTreeMap::new())
            .unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&h, br#"{"hello":1}"#).unwrap();
        w.finish().unwrap();
    }
    for (name, file, says) in [
        ("cut", &cut, "not a complete MCAP file"),
        ("foreign", &foreign, "not a recording of this fleet"),
    ] {
        let r = launch(
            dir,
            name,
            &args(&["replay", file.to_str().unwrap()]),
            DEADLINE,
        );
        assert_eq!(r.status.code(), Some(2), "{name}: {}", r.stderr);
        assert_eq!(r.stderr.trim().lines().count(), 1, "{name}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{name}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{name}: {}", r.stderr);
    }
}

/// A client of Foxglove's WebSocket protocol: connects, subscribes to
/// `topic`, and returns the ticks (log time / 3 s) of the first `n`
/// messages on it, in the order they came.
fn foxglove_ticks(port: u16, topic: &str, n: usize, g: &mut Guard) -> Vec<u64> {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::Message;
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let deadline = Instant::now() + DEADLINE;
    rt.block_on(async {
        let mut ws = loop {
            let mut req = format!("ws://127.0.0.1:{port}")
                .into_client_request()
                .unwrap();
            req.headers_mut()
                .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
            match tokio_tungstenite::connect_async(req).await {
                Ok((ws, _)) => break ws,
                Err(e) => {
                    if let Ok(Some(s)) = g.child.try_wait() {
                        panic!("launch exited ({s}) before serving Foxglove: {e}");
                    }
                    assert!(Instant::now() < deadline, "no Foxglove server: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        };
        let mut subscribed = BTreeSet::new();
        let mut ticks = Vec::new();
        while ticks.len() < n {
            let left = deadline.saturating_duration_since(Instant::now());
            let msg = tokio::time::timeout(left, ws.next())
                .await
                .expect("Foxglove messages in time")
                .expect("the stream stays open")
                .unwrap();
            match msg {
                Message::Text(t) => {
                    let v: Value = serde_json::from_str(&t).unwrap();
                    if v["op"] != "advertise" {
                        continue;
                    }
                    for c in v["channels"].as_array().unwrap() {
                        if c["topic"] == topic && subscribed.insert(c["id"].as_u64().unwrap()) {
                            let sub = serde_json::json!({
                                "op": "subscribe",
                                "subscriptions": [{"id": 7, "channelId": c["id"]}],
                            });
                            ws.send(Message::Text(sub.to_string().into()))
                                .await
                                .unwrap();
                        }
                    }
                }
                // Message data: opcode 1, subscription id, log time, payload.
                Message::Binary(b) if b.first() == Some(&1) => {
                    assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                    let at = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    SceneUpdate::decode(&b[13..]).expect("a SceneUpdate");
                    ticks.push(at / NS_PER_TICK);
                }
                _ => {}
            }
        }
        ticks
    })
}

#[test]
fn a_foxglove_client_gets_a_fleet_s_every_tick_in_order() {
    let dir = test_dir("foxglove_fleet");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let logs = dir.join("logs");
    let a = s1("fleet", &["--tick-ms", "40", "--foxglove", &addr, "--json"]);
    let a = [a, args(&["--log-dir", logs.to_str().unwrap()])].concat();
    let mut g = start(&dir, "fleet", "launch", &a);
    let ticks = foxglove_ticks(port, "/uavs", 40, &mut g);
    let first = ticks[0];
    let want: Vec<u64> = (first..first + 40).collect();
    assert_eq!(ticks, want, "every tick, in order");
    let status = g.wait_for(DEADLINE).expect("the fleet ends");
    assert!(status.success());
}

#[test]
fn a_foxglove_client_gets_a_sim_from_its_first_state() {
    let dir = test_dir("foxglove_sim");
    let port = free_port();
    let a = s1("sim", &["--foxglove", &format!("127.0.0.1:{port}")]);
    let mut g = start(&dir, "sim", "launch", &a);
    let ticks = foxglove_ticks(port, "/uavs", 15, &mut g);
    assert_eq!(ticks, (0..15).collect::<Vec<u64>>());
}

#[test]
fn foxglove_is_served_on_loopback_only() {
    let dir = test_dir("foxglove_addr");
    let r = launch(
        &dir,
        "any",
        &args(&["sim", "--scenario", "S1", "--foxglove", "0.0.0.0:8765"]),
        DEADLINE,
    );
    assert_eq!(r.status.code(), Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("not a loopback address"), "{}", r.stderr);
}
