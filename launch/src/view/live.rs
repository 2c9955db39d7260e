//! The fleet's live view: a Zenoh peer that connects to the world and the
//! base and only subscribes, plus the fault events
//! launch's supervisor reports. It keeps the latest state and publishes it
//! to the server a few times a second; it never answers, never publishes,
//! and its subscribers only queue what they hear (the fleet publishes with
//! congestion control `Drop`), so the lockstep never waits for it.
//!
//! With a recorder (`--mcap`, `--foxglove`) the world and the base send
//! their every state and every tick's goals, in batches, and each state
//! goes to the recorder once the goals of its tick are in ([`Seen`]).
//!
//! The state shown is the world's own view of itself (`Node::view`: its
//! latest frame, cells and counts), at most ten a second, so the
//! lockstep's messages go to the processes that need them and no further.
//! Without a radio the goals shown are the base's view (the goals it last
//! sent), read as often.
//!
//! With the radio on it also reads every frame and goal: each link's state
//! is the fate the radio's own rule gives the goal the base sent (the seed
//! is the run's, the drone's cell that of the goal's frame), and the goal
//! drawn is the one the drone received. The counts are still the world's.
//!
//! Keys are built here and only here (`net::keys`, from the [`Sub`]s it
//! takes); each sample is read once, by its key's topic
//! ([`Msg::decode`]), and handed to the tracker typed.

use super::server::{self, Bound};
use super::state::{EventView, Frame, MapView};
use super::tracker::{Snapshot, Tracker};
use anyhow::{Context, Result};
use base_station::Mode;
use fleet_runtime::net::config::ZenohArgs;
use fleet_runtime::net::keys;
use messages::Map;
use messages::Tick;
use messages::node::{Msg, Sub, Topic};
use messages::radio::Radio;
use messages::wire::view::WorldState;
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};

/// How often the page of a lockstep fleet gets a new state at most. Such a
/// fleet runs as fast as the machine lets it, and every state a browser
/// draws costs it about 15 ms of CPU, which the lockstep feels several
/// times over (every tick waits for all its processes): at two states a
/// second a browser on the same 2-core machine slowed it by 8 %, at one by
/// 2 % (BENCHMARKS.md, "Live view"). A fleet to be watched tick by tick is
/// paced (`--tick-ms`).
const LOCKSTEP_EVERY: Duration = Duration::from_millis(1000);
/// The same for a paced fleet (`--tick-ms`), which leaves the machine idle
/// between ticks: four a second.
const PACED_EVERY: Duration = Duration::from_millis(250);

/// How often the page gets a new state at most, for a fleet paced at
/// `tick_ms` (none: lockstep).
pub fn publish_every(tick_ms: Option<u64>) -> Duration {
    match tick_ms {
        None => LOCKSTEP_EVERY,
        Some(_) => PACED_EVERY,
    }
}
/// Fault events waiting to be shown; more are dropped (never waited for).
const EVENT_QUEUE: usize = 256;
/// How long the view waits for its Zenoh session to open or close.
const SESSION_WAIT: Duration = Duration::from_secs(5);

/// What the fleet's view needs to know of the run.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    pub run: String,
    pub map: Map,
    pub scenario: String,
    pub uavs: u16,
    pub mode: Mode,
    pub seed: u64,
    /// The radio with the run's seed resolved, when it is emulated.
    pub radio: Option<Radio>,
    /// The fleet's endpoints to connect to (the world's and the base's).
    pub zenoh: ZenohArgs,
    /// See [`publish_every`].
    pub publish_every: Duration,
}

/// Opens the view's Zenoh session: a peer connecting to the endpoints it
/// is given, as the fleet's read-only `observer` (with `args.keys`, mutual
/// TLS and the access control that lets it subscribe and put nothing).
async fn open_session(args: &ZenohArgs, run: &str, uavs: u16) -> anyhow::Result<zenoh::Session> {
    let me = fleet_runtime::net::config::Identity::new(
        fleet_runtime::net::acl::Role::Observer,
        run,
        uavs,
    );
    let cfg = fleet_runtime::net::config::zenoh_config(args, &me)?;
    zenoh::open(cfg)
        .await
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))
}

/// Where the observer sends a fleet's every state: a recording
/// (`crate::recording::Recorder`, which this module does not name).
pub trait StateSink: Send {
    fn frame(&mut self, f: &Frame);
    fn event(&mut self, e: &EventView);
    /// A whole run's states and events at once, in time order.
    fn mission(&mut self, frames: &[Frame], events: &[EventView]);
    /// States go to live clients, so each goes as it comes (else they
    /// are kept, and handed over at the end with [`StateSink::mission`]).
    fn live(&self) -> bool;
    /// Finishes the recording.
    fn close(self: Box<Self>) -> Result<Written>;
}

/// What a recording wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    pub path: Option<std::path::PathBuf>,
    /// States written.
    pub states: u32,
    /// Ticks between the first and the last state that were never seen
    /// (a fleet's observer that fell behind; 0 in-process).
    pub missed: u32,
}

/// A sink of states, boxed.
pub type Sink = Box<dyn StateSink>;

/// What the observer's thread gives back: the recording's summary.
type Recorded = Option<Result<Written>>;

/// A running fleet view; dropping it stops it.
#[derive(Debug)]
pub struct LiveView {
    events: mpsc::Sender<(EventView, bool)>,
    go: Option<oneshot::Sender<()>>,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Recorded>>,
}

impl LiveView {
    /// Starts watching the fleet: the view's Zenoh session is opened now,
    /// once the fleet's processes are started (its open waits for their
    /// endpoints). Until then the page shows the map and no state.
    pub fn watch(&mut self) {
        if let Some(go) = self.go.take() {
            let _ = go.send(());
        }
    }

    /// Shows an event of the run; `fault` counts it in the faults counter.
    /// Never waits: with the queue full the event is dropped.
    pub fn event(&self, tick: u32, text: impl Into<String>, fault: bool) {
        let e = EventView {
            tick,
            text: text.into(),
        };
        if self.events.try_send((e, fault)).is_err() {
            tracing::debug!("live view behind: an event was dropped");
        }
    }
}

impl LiveView {
    /// Stops watching: what was heard is handed over, the recording (if
    /// any) finished; its summary.
    pub fn finish(mut self) -> Recorded {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> Recorded {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.thread.take().and_then(|t| match t.join() {
            Ok(r) => r,
            Err(_) => Some(Err(anyhow::anyhow!("the fleet's observer panicked"))),
        })
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        let _ = self.stop_and_join();
    }
}

/// Starts the fleet's observer on its own thread and runtime, with the
/// view's server (`bound`) and a recorder, either or both; it watches the
/// fleet from [`LiveView::watch`] on.
pub fn start(bound: Option<Bound>, cfg: LiveConfig, recorder: Option<Sink>) -> Result<LiveView> {
    let (events, erx) = mpsc::channel(EVENT_QUEUE);
    let (go, go_rx) = oneshot::channel();
    let (stop, stop_rx) = oneshot::channel();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("live-view")
        .enable_all()
        .build()
        .context("starting the view's runtime")?;
    let thread = std::thread::Builder::new()
        .name("live-view".into())
        .spawn(move || rt.block_on(run(bound, cfg, recorder, erx, go_rx, stop_rx)))
        .context("starting the view's thread")?;
    Ok(LiveView {
        events,
        go: Some(go),
        stop: Some(stop),
        thread: Some(thread),
    })
}

async fn run(
    bound: Option<Bound>,
    cfg: LiveConfig,
    recorder: Option<Sink>,
    mut events: mpsc::Receiver<(EventView, bool)>,
    go: oneshot::Receiver<()>,
    mut stop: oneshot::Receiver<()>,
) -> Recorded {
    let map_view = MapView::new(
        &cfg.map,
        &cfg.scenario,
        "fleet",
        cfg.uavs,
        cfg.mode,
        cfg.seed,
        cfg.radio.is_some(),
    );
    let tracker = Tracker::new(&cfg.map, cfg.mode, cfg.uavs, cfg.seed, cfg.radio.as_ref());
    let (tx, rx) = watch::channel(tracker.json(&map_view));
    let mut seen = Seen::new(tracker, recorder);
    let (server_stop, server_stopped) = oneshot::channel::<()>();
    let server = bound.map(|bound| {
        tokio::spawn(server::serve(bound, rx, None, async {
            let _ = server_stopped.await;
        }))
    });
    // Stopped before it was told to watch: nothing to open or wait for.
    let stopped = tokio::select! {
        r = go => r.is_err(),
        _ = &mut stop => true,
    };
    let session = if stopped {
        None
    } else {
        match tokio::time::timeout(SESSION_WAIT, open_session(&cfg.zenoh, &cfg.run, cfg.uavs)).await
        {
            Ok(Ok(s)) => Some(s),
            Ok(Err(e)) => {
                tracing::warn!(error = %e, "the live view cannot open its Zenoh session");
                None
            }
            Err(_) => {
                tracing::warn!("the live view's Zenoh session did not open in time");
                None
            }
        }
    };
    match &session {
        Some(session) => {
            if let Err(e) = watch_fleet(
                session,
                &cfg,
                &map_view,
                &mut seen,
                &tx,
                &mut events,
                &mut stop,
            )
            .await
            {
                tracing::warn!(error = %e, "the live view stopped watching the fleet");
                let _ = (&mut stop).await;
            }
        }
        None if !stopped => {
            let _ = (&mut stop).await;
        }
        None => {}
    }
    // Dropping the sender ends every event stream, so the server stops at once.
    drop(tx);
    if let Some(s) = session {
        let closing = tokio::spawn(async move { s.close().await });
        let _ = tokio::time::timeout(SESSION_WAIT, closing).await;
    }
    let _ = server_stop.send(());
    if let Some(server) = server {
        let _ = tokio::time::timeout(SESSION_WAIT, server).await;
    }
    seen.finish()
}

/// What the observer subscribes to. The state shown is the world's view
/// (or, for a recorder, its every state); the orders are the base's view
/// (or its every tick's goals); with the radio, every frame and goal
/// instead, to draw each link's state.
fn subscriptions(radio: bool, recording: bool) -> Vec<Sub> {
    match (radio, recording) {
        (false, false) => vec![Sub::Views],
        (false, true) => vec![Sub::Recorded],
        (true, false) => vec![
            Sub::One(Topic::WorldView),
            Sub::One(Topic::Tick),
            Sub::Orders,
        ],
        (true, true) => vec![Sub::Recorded, Sub::One(Topic::Tick), Sub::Orders],
    }
}

/// The message a sample of run `run` carries, or `None` (logged) if its
/// key is none of the run's topics, its bytes do not decode, or the
/// message names another UAV than its topic.
fn message(run: &str, key: &str, bytes: &[u8]) -> Option<Msg> {
    let Some(topic) = keys::topic_of(run, key) else {
        tracing::debug!(key, "live view: a sample on a key of no topic");
        return None;
    };
    match Msg::decode(topic, bytes) {
        Ok(m) if m.topic() == topic => Some(m),
        Ok(_) => {
            tracing::debug!(%topic, "live view: a message on another UAV's topic");
            None
        }
        Err(e) => {
            tracing::debug!(error = %e, %topic, "live view: a malformed sample");
            None
        }
    }
}

/// States a recorder holds back at most while it waits for their orders:
/// a base that is gone sends none, and the tracker keeps this many.
const HOLD: u32 = super::tracker::ORDERS_KEPT as u32;

/// What the observer keeps of the fleet: the tracker, and with a
/// recorder the world's states not recorded yet.
///
/// A recorder gets the world's every state and the base's every tick's
/// goals in batches, each on its own path: a state is recorded once the
/// goals of its tick are in (or later ones, or [`HOLD`] states later, or
/// at the end), so that it shows the goals the drones flew on from it.
///
/// With no live client to serve (`--mcap` alone) the states are only
/// kept while the fleet runs (a [`Snapshot`] each, about 1 kB at 10 UAVs)
/// and written when it ends: building and encoding a state's messages
/// as they come cost a 2-core machine's lockstep fleet about 11 % of its
/// ticks per second (BENCHMARKS.md, "Recordings").
struct Seen {
    tracker: Tracker,
    recorder: Option<Sink>,
    pending: VecDeque<WorldState>,
    /// The newest tick whose orders are in.
    orders: Option<Tick>,
    /// States and events kept to be recorded at the end.
    kept: Vec<Snapshot>,
    events: Vec<EventView>,
}

impl Seen {
    fn new(tracker: Tracker, recorder: Option<Sink>) -> Seen {
        Seen {
            tracker,
            recorder,
            pending: VecDeque::new(),
            orders: None,
            kept: Vec::new(),
            events: Vec::new(),
        }
    }

    /// States are recorded as they come only for a live client.
    fn live(&self) -> bool {
        self.recorder.as_ref().is_some_and(|r| r.live())
    }

    /// Hands a sample over; true if what is shown changed.
    fn on_sample(&mut self, run: &str, s: &zenoh::sample::Sample) -> bool {
        let bytes = s.payload().to_bytes();
        let Some(m) = message(run, s.key_expr().as_str(), &bytes) else {
            return false;
        };
        match m {
            Msg::WorldStates(b) => {
                let states = Arc::unwrap_or_clone(b).states;
                self.pending.extend(states);
                self.record_ready(false)
            }
            Msg::BaseStates(b) => {
                let mut shown = false;
                for v in Arc::unwrap_or_clone(b).states {
                    self.orders = self.orders.max(Some(v.tick));
                    shown |= self.tracker.on_msg(Msg::BaseView(Arc::new(v)));
                }
                shown | self.record_ready(false)
            }
            Msg::Orders(k, o) => {
                self.orders = self.orders.max(Some(o.tick));
                self.tracker.on_msg(Msg::Orders(k, o)) | self.record_ready(false)
            }
            m => self.tracker.on_msg(m),
        }
    }

    /// Records (and shows) the states whose orders are in; with `all`,
    /// every state held.
    fn record_ready(&mut self, all: bool) -> bool {
        let mut shown = false;
        while let Some(front) = self.pending.front() {
            let t = front.view.frame.tick;
            let newest = self.pending.back().map_or(t, |b| b.view.frame.tick);
            let ready = all || self.orders.is_some_and(|o| o >= t) || newest.0 >= t.0 + HOLD;
            if !ready {
                break;
            }
            let Some(s) = self.pending.pop_front() else {
                break;
            };
            if !self.tracker.on_msg(Msg::WorldView(Arc::new(s.view))) {
                continue;
            }
            shown = true;
            let Some(mut snap) = self.tracker.snapshot() else {
                continue;
            };
            snap.refused = Some(s.refused);
            if self.live() {
                if let Some(r) = self.recorder.as_mut() {
                    r.frame(&self.tracker.frame_of(&snap));
                }
            } else if self.recorder.is_some() {
                self.kept.push(snap);
            }
        }
        shown
    }

    fn on_event(&mut self, e: EventView, fault: bool) {
        if self.live() {
            if let Some(r) = self.recorder.as_mut() {
                r.event(&e);
            }
        } else if self.recorder.is_some() {
            self.events.push(e.clone());
        }
        self.tracker.on_event(e, fault);
    }

    /// The states still held recorded, the recording finished.
    fn finish(mut self) -> Recorded {
        self.record_ready(true);
        let mut r = self.recorder?;
        let frames: Vec<_> = self.kept.iter().map(|s| self.tracker.frame_of(s)).collect();
        // Events come in as the supervisor reads them, nearly in tick order.
        self.events.sort_by_key(|e| e.tick);
        r.mission(&frames, &self.events);
        Some(r.close())
    }
}

async fn watch_fleet(
    session: &zenoh::Session,
    cfg: &LiveConfig,
    map_view: &MapView,
    seen: &mut Seen,
    tx: &watch::Sender<Arc<str>>,
    events: &mut mpsc::Receiver<(EventView, bool)>,
    stop: &mut oneshot::Receiver<()>,
) -> zenoh::Result<()> {
    // One queue for every subscription, so that samples are handled in the
    // order they came (a state before the goals of the next tick).
    let (queue, mut samples) = mpsc::unbounded_channel();
    let mut subs = Vec::new();
    for sub in subscriptions(cfg.radio.is_some(), seen.recorder.is_some()) {
        let queue = queue.clone();
        let s = session
            .declare_subscriber(keys::of_sub(&cfg.run, sub))
            .callback(move |s| {
                let _ = queue.send(s);
            })
            .await?;
        subs.push(s);
    }
    // Declared after the subscribers: the world, which opens tick 0 only
    // once it sees this token, knows they are in place.
    let token = match seen.recorder {
        Some(_) => Some(
            session
                .liveliness()
                .declare_token(keys::recorder(&cfg.run))
                .await?,
        ),
        None => None,
    };
    let run = cfg.run.as_str();
    let mut publish = tokio::time::interval(cfg.publish_every);
    publish.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut dirty = false;
    loop {
        tokio::select! {
            _ = &mut *stop => break,
            Some(s) = samples.recv() => dirty |= seen.on_sample(run, &s),
            Some((e, fault)) = events.recv() => {
                seen.on_event(e, fault);
                dirty = true;
            }
            _ = publish.tick() => {
                if dirty {
                    tx.send_replace(seen.tracker.json(map_view));
                    dirty = false;
                }
            }
        }
    }
    // What came in since the last publish, and the events left.
    drop(subs);
    drop(token);
    while let Ok((e, fault)) = events.try_recv() {
        seen.on_event(e, fault);
    }
    while let Ok(sample) = samples.try_recv() {
        seen.on_sample(run, &sample);
    }
    tx.send_replace(seen.tracker.json(map_view));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_subscription_covers_what_the_tracker_reads() {
        for (radio, recording) in [(false, false), (true, false), (false, true), (true, true)] {
            let subs = subscriptions(radio, recording);
            let reads = |t: Topic| subs.iter().any(|s| s.matches(t));
            let what = format!("radio {radio}, recording {recording}");
            // The state: the world's view, or a recorder's every state.
            assert_eq!(reads(Topic::WorldView), !recording, "{what}");
            assert_eq!(reads(Topic::WorldStates), recording, "{what}");
            // The orders: every goal sent with the radio, else the base's.
            assert_eq!(reads(Topic::Tick), radio, "{what}");
            assert_eq!(reads(Topic::Orders(messages::UavId(2), 1)), radio, "{what}");
            assert_eq!(reads(Topic::BaseView), !radio && !recording, "{what}");
            assert_eq!(reads(Topic::BaseStates), recording, "{what}");
        }
    }

    #[test]
    fn a_sample_is_read_by_its_key_or_not_at_all() {
        let run = "r1";
        let o = messages::wire::base_to_uav::Orders {
            wire_version: messages::WIRE_VERSION,
            tick: messages::Tick(4),
            uav: messages::UavId(1),
            goal: messages::Cell::new(3, 4),
            drop_water: true,
        };
        let bytes = Msg::Orders(1, o).encode();
        let key = |i| keys::of_topic(run, Topic::Orders(messages::UavId(i), 1));
        assert_eq!(message(run, &key(1), &bytes), Some(Msg::Orders(1, o)));
        assert_eq!(message(run, &key(2), &bytes), None, "another UAV's topic");
        assert_eq!(message("r2", &key(1), &bytes), None, "another run");
        assert_eq!(message(run, &key(1), b"junk"), None);
        assert_eq!(message(run, &keys::view_world(run), &bytes), None);
    }

    #[test]
    fn a_lockstep_fleet_gets_fewer_states_than_a_paced_one() {
        assert_eq!(publish_every(None), Duration::from_millis(1000));
        assert_eq!(publish_every(Some(200)), Duration::from_millis(250));
        assert!(publish_every(None) > publish_every(Some(1)));
    }
}
