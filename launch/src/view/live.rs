//! The fleet's live view: a Zenoh peer that connects to the world and the
//! base and only subscribes, plus the fault events
//! launch's supervisor reports. It keeps the latest state and publishes it
//! to the server a few times a second; it never answers, never publishes,
//! and its subscribers drop the oldest samples when it falls behind
//! (`RingChannel`), so the lockstep never waits for it.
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
use super::state::{EventView, MapView};
use super::tracker::Tracker;
use anyhow::{Context, Result};
use base_station::Mode;
use fleet_runtime::net::config::ZenohArgs;
use fleet_runtime::net::keys;
use messages::Map;
use messages::node::{Msg, Sub, Topic};
use messages::radio::Radio;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};

/// Samples each subscriber holds while the view is busy; older ones are
/// dropped (the page then skips those states; with the radio, a goal whose
/// frame was dropped leaves its link's state as it was).
const RING: usize = 256;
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

/// A running fleet view; dropping it stops it.
#[derive(Debug)]
pub struct LiveView {
    events: mpsc::Sender<(EventView, bool)>,
    go: Option<oneshot::Sender<()>>,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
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

impl Drop for LiveView {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts the view's server on its own thread and runtime; it watches the
/// fleet from [`LiveView::watch`] on.
pub fn start(bound: Bound, cfg: LiveConfig) -> Result<LiveView> {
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
        .spawn(move || rt.block_on(run(bound, cfg, erx, go_rx, stop_rx)))
        .context("starting the view's thread")?;
    Ok(LiveView {
        events,
        go: Some(go),
        stop: Some(stop),
        thread: Some(thread),
    })
}

async fn run(
    bound: Bound,
    cfg: LiveConfig,
    mut events: mpsc::Receiver<(EventView, bool)>,
    go: oneshot::Receiver<()>,
    mut stop: oneshot::Receiver<()>,
) {
    let map_view = MapView::new(
        &cfg.map,
        &cfg.scenario,
        "fleet",
        cfg.uavs,
        cfg.mode,
        cfg.seed,
        cfg.radio.is_some(),
    );
    let mut tracker = Tracker::new(&cfg.map, cfg.mode, cfg.uavs, cfg.seed, cfg.radio.as_ref());
    let (tx, rx) = watch::channel(tracker.json(&map_view));
    let (server_stop, server_stopped) = oneshot::channel::<()>();
    let server = tokio::spawn(server::serve(bound, rx, None, async {
        let _ = server_stopped.await;
    }));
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
                &mut tracker,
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
    let _ = tokio::time::timeout(SESSION_WAIT, server).await;
}

/// A subscriber of the view: the newest samples, the oldest dropped.
type Samples =
    zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

/// What the view subscribes to: the world's view always (the state shown);
/// with the radio every frame and goal, else the base's view.
fn subscriptions(radio: bool) -> Vec<Sub> {
    if radio {
        vec![
            Sub::One(Topic::WorldView),
            Sub::One(Topic::Tick),
            Sub::Goals,
        ]
    } else {
        vec![Sub::Views]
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

/// Hands a sample to the tracker; true if what is shown changed.
fn on_sample(tracker: &mut Tracker, run: &str, s: &zenoh::sample::Sample) -> bool {
    let bytes = s.payload().to_bytes();
    message(run, s.key_expr().as_str(), &bytes).is_some_and(|m| tracker.on_msg(m))
}

/// The next sample of the `i`th subscriber; never, if there is none.
async fn next(subs: &[Samples], i: usize) -> zenoh::Result<zenoh::sample::Sample> {
    match subs.get(i) {
        Some(s) => s.recv_async().await,
        None => std::future::pending().await,
    }
}

async fn watch_fleet(
    session: &zenoh::Session,
    cfg: &LiveConfig,
    map_view: &MapView,
    tracker: &mut Tracker,
    tx: &watch::Sender<Arc<str>>,
    events: &mut mpsc::Receiver<(EventView, bool)>,
    stop: &mut oneshot::Receiver<()>,
) -> zenoh::Result<()> {
    let mut subs = Vec::new();
    for sub in subscriptions(cfg.radio.is_some()) {
        let s = session
            .declare_subscriber(keys::of_sub(&cfg.run, sub))
            .with(zenoh::handlers::RingChannel::new(RING))
            .await?;
        subs.push(s);
    }
    let run = cfg.run.as_str();
    let mut publish = tokio::time::interval(cfg.publish_every);
    publish.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut dirty = false;
    loop {
        tokio::select! {
            _ = &mut *stop => break,
            s = next(&subs, 0) => dirty |= on_sample(tracker, run, &s?),
            s = next(&subs, 1) => dirty |= on_sample(tracker, run, &s?),
            s = next(&subs, 2) => dirty |= on_sample(tracker, run, &s?),
            Some((e, fault)) = events.recv() => {
                tracker.on_event(e, fault);
                dirty = true;
            }
            _ = publish.tick() => {
                if dirty {
                    tx.send_replace(tracker.json(map_view));
                    dirty = false;
                }
            }
        }
    }
    // What came in since the last publish, and the events left.
    while let Ok((e, fault)) = events.try_recv() {
        tracker.on_event(e, fault);
    }
    for s in &subs {
        while let Ok(Some(sample)) = s.try_recv() {
            on_sample(tracker, run, &sample);
        }
    }
    tx.send_replace(tracker.json(map_view));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_subscription_covers_what_the_tracker_reads() {
        for radio in [false, true] {
            let subs = subscriptions(radio);
            assert!(subs.len() <= 3, "watch_fleet selects on three at most");
            let reads = |t: Topic| subs.iter().any(|s| s.matches(t));
            assert!(reads(Topic::WorldView), "the state shown is the world's");
            assert_eq!(reads(Topic::Tick), radio);
            assert_eq!(reads(Topic::Goal(messages::UavId(2), 1)), radio);
            assert_eq!(reads(Topic::BaseView), !radio);
        }
    }

    #[test]
    fn a_sample_is_read_by_its_key_or_not_at_all() {
        let run = "r1";
        let g = messages::wire::base_to_uav::Goal {
            wire_version: messages::WIRE_VERSION,
            tick: messages::Tick(4),
            uav: messages::UavId(1),
            cell: messages::Cell::new(3, 4),
        };
        let bytes = Msg::Goal(1, g).encode();
        let key = |i| keys::of_topic(run, Topic::Goal(messages::UavId(i), 1));
        assert_eq!(message(run, &key(1), &bytes), Some(Msg::Goal(1, g)));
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
