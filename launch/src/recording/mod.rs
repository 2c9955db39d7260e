//! Recordings and live streams in Foxglove's formats (docs/foxglove.md):
//! `--mcap FILE` writes a mission to an MCAP file, `--foxglove [ADDR]`
//! serves it over Foxglove's WebSocket protocol on loopback; both with
//! the Foxglove SDK, on the same channels:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/map` | `foxglove.Grid` | terrain and fires, one per state |
//! | `/uavs` | `foxglove.SceneUpdate` | a shape per UAV, its heading, a line to its goal |
//! | `/clusters` | `foxglove.SceneUpdate` | the base's clusters with their shares |
//! | `/counters` | `counters.Counters` | fuel, burning, drops, faults, ... (Plot) |
//! | `/log` | `foxglove.Log` | kills, hand-overs, engine failures, refusals |
//!
//! Log time is mission time: 3 s a tick from 0. The run's header (the
//! trace's, with the build's version) is the MCAP metadata record
//! [`METADATA`], and the server's info; `launch replay` re-runs a
//! recording from it and compares each state ([`read`]).
//!
//! The states come from the view's [`Frame`]s: in sim and replay read off
//! the in-process run, in a fleet off the subscriber-only observer.

pub mod read;
pub mod scene;

use crate::view::{EventView, Frame, MapView};
use anyhow::{Context as _, Result};
use fire_world::trace::Header;
use foxglove::messages::{Grid, Log, SceneUpdate};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, McapWriterHandle, WebSocketServerHandle};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The MCAP metadata record that makes a file one of our recordings.
pub const METADATA: &str = "uav-fleet";
/// `--foxglove`'s address when none is given: Foxglove's usual port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Where a mission's states go, besides the trace.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct RecordArgs {
    /// Record the mission to this MCAP file, for Foxglove (map, UAVs,
    /// clusters, counters, log; docs/foxglove.md).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve the mission over Foxglove's WebSocket protocol on 127.0.0.1
    /// (default: port 8765; 0 for a free one), until ctrl-c.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_ADDR)]
    pub foxglove: Option<String>,
}

impl RecordArgs {
    /// `--foxglove`'s address checked (a loopback one), before the mission.
    pub fn live_addr(&self) -> Result<Option<std::net::SocketAddr>> {
        self.foxglove
            .as_deref()
            .map(|a| crate::view::parse_addr("--foxglove", a))
            .transpose()
    }

    pub fn any(&self) -> bool {
        self.mcap.is_some() || self.foxglove.is_some()
    }
}

/// The run's header as metadata: the trace's header line (what `replay`
/// reads) and its parts, for a person reading the file.
pub fn metadata(header: &Header, source: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("header".into(), header.json()),
        ("scenario".into(), header.scenario.clone()),
        ("seed".into(), header.seed.to_string()),
        ("mode".into(), header.mode.clone()),
        ("controller".into(), header.controller.clone()),
        ("uavs".into(), header.uavs.to_string()),
        ("source".into(), source.into()),
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        (
            "seconds_per_tick".into(),
            messages::Tick::SECONDS.to_string(),
        ),
    ])
}

/// The channels of one context.
struct Channels {
    map: Channel<Grid>,
    uavs: Channel<SceneUpdate>,
    clusters: Channel<SceneUpdate>,
    counters: Channel<scene::Counters>,
    log: Channel<Log>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Channels {
        Channels {
            map: ctx.channel_builder("/map").build(),
            uavs: ctx.channel_builder("/uavs").build(),
            clusters: ctx.channel_builder("/clusters").build(),
            counters: ctx.channel_builder("/counters").build(),
            log: ctx.channel_builder("/log").build(),
        }
    }
}

pub use crate::view::Written;

impl crate::view::StateSink for Recorder {
    fn frame(&mut self, f: &Frame) {
        Recorder::frame(self, f);
    }
    fn event(&mut self, e: &EventView) {
        Recorder::event(self, e);
    }
    fn mission(&mut self, frames: &[Frame], events: &[EventView]) {
        Recorder::mission(self, frames, events);
    }
    fn live(&self) -> bool {
        self.port().is_some()
    }
    fn close(self: Box<Self>) -> Result<Written> {
        Recorder::close(*self)
    }
}

/// A mission's states going to an MCAP file, live clients, or both.
pub struct Recorder {
    /// Held: the channels log only while their context lives.
    _ctx: Arc<Context>,
    ch: Channels,
    map: MapView,
    mcap: Option<(PathBuf, McapWriterHandle<BufWriter<File>>)>,
    server: Option<WebSocketServerHandle>,
    last: Option<Frame>,
    states: u32,
    missed: u32,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("mcap", &self.mcap.as_ref().map(|(p, _)| p))
            .field("live", &self.server.as_ref().map(|s| s.port()))
            .field("states", &self.states)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Opens the sinks asked for: the MCAP file is created now (an error
    /// if it cannot be), the server listens now. The metadata's `source`
    /// is the map view's (`sim`, `replay` or `fleet`).
    pub fn open(
        mcap: Option<&Path>,
        live: Option<std::net::SocketAddr>,
        map: &MapView,
        header: &Header,
    ) -> Result<Recorder> {
        Recorder::open_with(mcap, live, None, map, header)
    }

    fn open_with(
        mcap: Option<&Path>,
        live: Option<std::net::SocketAddr>,
        listener: Option<Arc<dyn ServerListener>>,
        map: &MapView,
        header: &Header,
    ) -> Result<Recorder> {
        let ctx = Context::new();
        let ch = Channels::new(&ctx);
        let meta = metadata(header, map.source);
        let mcap = match mcap {
            Some(path) => {
                // Replaced if it exists, as a trace is.
                let file = File::create(path)
                    .map_err(|e| anyhow::anyhow!("--mcap {}: {e}", path.display()))?;
                let w = ctx
                    .mcap_writer()
                    .create(BufWriter::new(file))
                    .map_err(|e| anyhow::anyhow!("--mcap {}: {e}", path.display()))?;
                w.write_metadata(METADATA, meta.clone())
                    .map_err(|e| anyhow::anyhow!("--mcap {}: {e}", path.display()))?;
                Some((path.to_path_buf(), w))
            }
            None => None,
        };
        let server = match live {
            Some(addr) => {
                let mut server = ctx.websocket_server();
                if let Some(l) = listener {
                    server = server.listener(l);
                }
                let s = server
                    .name(format!("uav-fleet {} {}", map.source, map.scenario))
                    .bind(addr.ip().to_string(), addr.port())
                    .server_info(meta.into_iter().collect())
                    .start_blocking()
                    .map_err(|e| anyhow::anyhow!("--foxglove {addr}: {e}"))?;
                eprintln!(
                    "launch: Foxglove at ws://{}:{} (open it in Foxglove: Open connection)",
                    addr.ip(),
                    s.port()
                );
                Some(s)
            }
            None => None,
        };
        Ok(Recorder {
            _ctx: ctx,
            ch,
            map: map.clone(),
            mcap,
            server,
            last: None,
            states: 0,
            missed: 0,
        })
    }

    /// The live server's port, if there is one.
    pub fn port(&self) -> Option<u16> {
        self.server.as_ref().map(WebSocketServerHandle::port)
    }

    /// Records one state; a state not after the last is ignored.
    pub fn frame(&mut self, f: &Frame) {
        if self.last.as_ref().is_some_and(|l| f.tick <= l.tick) {
            return;
        }
        let t = scene::log_time(f.tick);
        self.ch.map.log_with_time(&scene::grid(&self.map, f), t);
        self.ch.uavs.log_with_time(&scene::uavs(f), t);
        self.ch.clusters.log_with_time(&scene::clusters(f), t);
        self.ch.counters.log_with_time(&scene::counters(f), t);
        if let Some(before) = &self.last {
            self.missed += f.tick - before.tick - 1;
            for (level, text) in scene::changes(before, f) {
                self.ch
                    .log
                    .log_with_time(&scene::log(f.tick, level, &text), t);
            }
        }
        self.states += 1;
        self.last = Some(f.clone());
    }

    /// From the first state again (a mission played anew).
    fn rewind(&mut self) {
        self.last = None;
    }

    /// Records an event of the run at its tick.
    pub fn event(&mut self, e: &EventView) {
        self.ch
            .log
            .log_with_time(&scene::event(e), scene::log_time(e.tick));
    }

    /// Records the states of a whole in-process mission and its events, in
    /// time order.
    pub fn mission(&mut self, frames: &[Frame], events: &[EventView]) {
        let mut events = events.iter().peekable();
        for f in frames {
            while let Some(e) = events.next_if(|e| e.tick <= f.tick) {
                self.event(e);
            }
            self.frame(f);
        }
        events.for_each(|e| self.event(e));
    }

    /// Finishes the file (its index and summary) and stops the server.
    pub fn close(mut self) -> Result<Written> {
        let path = match self.mcap.take() {
            Some((path, w)) => {
                w.close()
                    .with_context(|| format!("finishing {}", path.display()))?;
                Some(path)
            }
            None => None,
        };
        if let Some(s) = self.server.take() {
            drop(s.stop());
        }
        Ok(Written {
            path,
            states: self.states,
            missed: self.missed,
        })
    }
}

/// States per second when a whole mission is played to Foxglove (the live
/// view's player starts at the same speed).
pub const PLAY_RATE: f64 = 10.0;

/// Flags a new subscription: a client that wants the mission (the
/// Foxglove app subscribes to each panel's topic in turn, so a mission
/// may restart a few times in its first milliseconds).
#[derive(Debug, Default)]
struct Subscribed(AtomicBool);

impl ServerListener for Subscribed {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Serves a whole in-process mission (sim, replay) over Foxglove's
/// protocol until `stop`: played from its first state at [`PLAY_RATE`]
/// each time a client subscribes to a channel, so a client that comes late
/// sees it from the start; its last state stays until the next.
pub fn serve_mission(
    addr: std::net::SocketAddr,
    map: &MapView,
    header: &Header,
    frames: &[Frame],
    events: &[EventView],
    stop: &AtomicBool,
) -> Result<()> {
    let wanted = Arc::new(Subscribed::default());
    let listener: Arc<dyn ServerListener> = wanted.clone();
    let mut r = Recorder::open_with(None, Some(addr), Some(listener), map, header)?;
    let step = Duration::from_secs_f64(1.0 / PLAY_RATE);
    let poll = Duration::from_millis(50);
    while !stop.load(Ordering::Relaxed) {
        if !wanted.0.swap(false, Ordering::Relaxed) {
            std::thread::sleep(poll);
            continue;
        }
        r.rewind();
        let mut due = events.iter().peekable();
        for f in frames {
            if stop.load(Ordering::Relaxed) || wanted.0.load(Ordering::Relaxed) {
                break;
            }
            while let Some(e) = due.next_if(|e| e.tick <= f.tick) {
                r.event(e);
            }
            r.frame(f);
            std::thread::sleep(step);
        }
    }
    r.close().map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::read::{State, read};
    use super::*;
    use crate::sim::Mission;

    /// S1's frames with 3 UAVs, and the view's map and the trace header.
    fn s1() -> (MapView, Header, Vec<Frame>) {
        let s = messages::Scenario::builtin("S1").unwrap().unwrap();
        let m = Mission::new(s, 3, base_station::Mode::Sync, 7);
        let kind = uav_agent::controllers::ControllerKind::Whole;
        let ctrl = uav_agent::controllers::controllers_for(&m.scenario.map, kind).unwrap();
        let (_, frames) = crate::view::run_timeline(&m, &ctrl, true).unwrap();
        (
            MapView::of_mission(&m, "sim"),
            crate::sim::header(&m, kind),
            frames,
        )
    }

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("uav-fleet-{}-{name}", std::process::id()))
    }

    #[test]
    fn states_read_back_as_recorded_and_a_gap_is_counted() {
        let (map, header, frames) = s1();
        let path = temp("gap.mcap");
        let mut r = Recorder::open(Some(&path), None, &map, &header).unwrap();
        for i in [0, 1, 3, 3, 2, 4] {
            r.frame(&frames[i]);
        }
        let w = r.close().unwrap();
        assert_eq!(
            (w.states, w.missed),
            (4, 1),
            "a state not after the last is dropped"
        );
        let back = read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back.header, header);
        assert_eq!(back.metadata["source"], "sim");
        let version = env!("CARGO_PKG_VERSION");
        assert_eq!(
            back.origin(),
            format!("recorded by `launch sim`, version {version}")
        );
        let mut foreign = back.clone();
        foreign.metadata.clear();
        assert_eq!(foreign.origin(), "recorded by an unnamed source");
        let ticks: Vec<u32> = back.states.iter().map(|s| s.tick).collect();
        assert_eq!(ticks, [0, 1, 3, 4]);
        for s in &back.states {
            assert_eq!(s, &State::of(&frames[s.tick as usize]));
        }
    }

    #[test]
    fn a_difference_names_the_uav_first_then_the_cell() {
        let (map, _, frames) = s1();
        let a = State::of(&frames[5]);
        let mut b = a.clone();
        assert_eq!(a.differs(&b, map.width), None);
        b.cells.replace_range(23..24, "_");
        let cell = a.differs(&b, map.width).unwrap();
        assert!(cell.contains("cell (3,2)"), "{cell}");
        b.uavs[1].x += 1;
        let uav = a.differs(&b, map.width).unwrap();
        assert!(uav.contains("uav-1 at"), "{uav}");
    }

    #[test]
    fn each_cell_letter_has_its_own_code_and_the_grid_spans_the_map() {
        for (i, &c) in scene::CELL_CODES.iter().enumerate() {
            assert_eq!(usize::from(scene::cell_code(c)), i);
        }
        let (map, _, frames) = s1();
        let g = scene::grid(&map, &frames[0]);
        assert_eq!(g.column_count, u32::from(map.width));
        let cells = usize::from(map.width) * usize::from(map.height);
        assert_eq!(g.data.len(), cells * g.cell_stride as usize);
        assert_eq!(g.row_stride, g.column_count * g.cell_stride);
    }

    #[test]
    fn a_uav_is_drawn_at_its_cell_turned_to_its_heading() {
        let (_, _, frames) = s1();
        let f = &frames[10];
        let u = scene::uavs(f);
        for (e, v) in u.entities.iter().zip(&f.uavs) {
            let pose = e.cubes[0].pose.as_ref().unwrap();
            let p = pose.position.as_ref().unwrap();
            assert_eq!((p.x, p.y), (f64::from(v.x) + 0.5, f64::from(v.y) + 0.5));
            let q = pose.orientation.as_ref().unwrap();
            let yaw = 2.0 * q.z.atan2(q.w);
            let (dx, dy) = (yaw.cos().round(), yaw.sin().round());
            let want = match v.heading.as_str() {
                "N" => (0.0, 1.0),
                "E" => (1.0, 0.0),
                "S" => (0.0, -1.0),
                _ => (-1.0, 0.0),
            };
            assert_eq!((dx + 0.0, dy + 0.0), want, "{}", v.heading);
            assert_eq!(e.lines.len(), usize::from(v.goal.is_some()));
        }
        let c = scene::counters(f);
        assert_eq!(c.online, 3);
        assert_eq!(c.tick, f.tick);
    }

    #[test]
    fn an_engine_failure_is_logged_once() {
        let (_, _, frames) = s1();
        let logged: Vec<(u32, String)> = frames
            .windows(2)
            .flat_map(|w| {
                scene::changes(&w[0], &w[1])
                    .into_iter()
                    .map(move |(_, t)| (w[1].tick, t))
            })
            .filter(|(_, t)| t.contains("engine failure"))
            .collect();
        let rises = frames
            .windows(2)
            .map(|w| {
                w[0].uavs
                    .iter()
                    .zip(&w[1].uavs)
                    .filter(|(a, b)| b.failure && !a.failure)
                    .count()
            })
            .sum::<usize>();
        assert!(rises > 0, "S1 with seed 7 has engine failures");
        assert_eq!(logged.len(), rises);
    }

    /// The layout in docs/ shows only what a recording holds: its topics,
    /// and fields of the counters' schema.
    #[test]
    fn the_foxglove_layout_names_recorded_topics_and_counters() {
        use foxglove::Encode;
        let text = include_str!("../../../docs/foxglove-layout.json");
        let layout: serde_json::Value = serde_json::from_str(text).unwrap();
        let schema = scene::Counters::get_schema().unwrap();
        let fields = String::from_utf8_lossy(&schema.data).to_string();
        let topics = ["/map", "/uavs", "/clusters", "/counters", "/log"];
        let mut named = 0;
        let mut walk = vec![&layout];
        while let Some(v) = walk.pop() {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, v) in m {
                        if k.starts_with('/') {
                            assert!(topics.contains(&k.as_str()), "{k}");
                            named += 1;
                        }
                        walk.push(v);
                    }
                }
                serde_json::Value::Array(a) => walk.extend(a),
                serde_json::Value::String(s) if s.starts_with('/') => {
                    let (topic, field) = s.split_once('.').unwrap_or((s, ""));
                    assert!(topics.contains(&topic), "{s}");
                    if !field.is_empty() {
                        assert_eq!(topic, "/counters", "{s}");
                        assert!(fields.contains(field), "{field} in the counters' schema");
                    }
                    named += 1;
                }
                _ => {}
            }
        }
        assert!(
            named >= 8,
            "the layout shows the map, the UAVs, the plots and the log"
        );
    }

    /// A fleet's refusals are known to a recorder only; a rise is logged.
    #[test]
    fn refused_moves_are_logged_when_known() {
        let (_, _, frames) = s1();
        let mut before = frames[3].clone();
        let mut after = frames[4].clone();
        before.counters.refused = None;
        after.counters.refused = None;
        let refused = |b: &Frame, a: &Frame| {
            scene::changes(b, a)
                .into_iter()
                .filter(|(_, t)| t.contains("refused"))
                .collect::<Vec<_>>()
        };
        assert!(refused(&before, &after).is_empty());
        before.counters.refused = Some(1);
        after.counters.refused = Some(3);
        assert_eq!(
            refused(&before, &after),
            [(scene::Level::Warning, "2 move(s) refused".to_string())]
        );
        assert_eq!(scene::counters(&after).refused, 3);
    }

    /// A corrupted recording, whatever byte is hit, reads as an error of
    /// one line: never an abort (a trusted chunk size once allocated
    /// petabytes) and never as states (the CRCs are checked).
    #[test]
    fn a_corrupted_recording_is_a_one_line_error_wherever_it_is_hit() {
        let (map, header, frames) = s1();
        let path = temp("corrupt-src.mcap");
        let mut r = Recorder::open(Some(&path), None, &map, &header).unwrap();
        for f in &frames[..8] {
            r.frame(f);
        }
        r.close().unwrap();
        let good = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert!(read_bytes(&good).is_ok());
        // A seeded generator: the same cases every run.
        let mut seed = 7u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 33) as usize
        };
        // Every byte flipped (by a nonzero mask), then files with 5 bytes set.
        let mut cases: Vec<Vec<(usize, u8)>> = (0..good.len())
            .map(|i| vec![(i, good[i] ^ (1 + (next() % 255) as u8))])
            .collect();
        for _ in 0..300 {
            cases.push(
                (0..5)
                    .map(|_| (next() % good.len(), next() as u8))
                    .collect(),
            );
        }
        let mut read_back = Vec::new();
        for case in cases {
            let mut buf = good.clone();
            for &(i, b) in &case {
                buf[i] = b;
            }
            if buf == good {
                continue;
            }
            match read_bytes(&buf) {
                Ok(_) => read_back.push(case),
                Err(e) => assert!(!e.to_string().contains('\n'), "{case:?}: {e}"),
            }
        }
        assert!(read_back.is_empty(), "read as states: {read_back:?}");
    }

    fn read_bytes(buf: &[u8]) -> Result<super::read::Recording, super::read::ReadError> {
        let path = temp(&format!("corrupt-{:?}.mcap", std::thread::current().id()));
        std::fs::write(&path, buf).unwrap();
        let r = read(&path);
        std::fs::remove_file(&path).unwrap();
        r
    }
}
