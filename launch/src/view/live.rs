//! The fleet's live view: a Zenoh peer that connects to the world and the
//! base and only subscribes, plus the fault events
//! launch's supervisor reports. It keeps the latest state and publishes it
//! to the server a few times a second; it never answers, never publishes,
//! and its subscribers drop the oldest samples when it falls behind
//! (`RingChannel`), so the lockstep never waits for it.
//!
//! Without a radio it reads only the world's and the base's view samples
//! (`Node::view`: the latest frame with the world's own counts and cells,
//! and the goals last sent), at most ten a second each, so the lockstep's
//! messages go to the processes that need them and no further.
//!
//! With the radio on it reads every frame and goal: each link's state is
//! the fate the radio's own rule gives the goal the base sent (the seed is
//! the run's), and the goal drawn is the one the drone received. What the
//! frame does not carry is then counted from what is seen: a drop is a
//! UAV's water going down; a cell that stops burning after a drop on it was
//! put out, else it burnt out; an engine failure is a StopSignal turning on.

use crate::view::server::{self, Bound};
use crate::view::state::{EventView, MapView};
use crate::view::tracker::Tracker;
use anyhow::{Context, Result};
use base_station::Mode;
use messages::net::config::ZenohArgs;
use messages::radio::Radio;
use messages::{Map, net::keys};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};

/// Samples each subscriber holds while the view is busy; older ones are
/// dropped (counts and put-out inference then skip those states).
pub const RING: usize = 256;
/// How often the page of a lockstep fleet gets a new state at most. Such a
/// fleet runs as fast as the machine lets it, and every state a browser
/// draws costs it about 15 ms of CPU, which the lockstep feels several
/// times over (every tick waits for all its processes): at two states a
/// second a browser on the same 2-core machine slowed it by 8 %, at one by
/// 2 % (BENCHMARKS.md, "Live view"). A fleet to be watched tick by tick is
/// paced (`--tick-ms`).
pub const LOCKSTEP_EVERY: Duration = Duration::from_millis(1000);
/// The same for a paced fleet (`--tick-ms`), which leaves the machine idle
/// between ticks: four a second.
pub const PACED_EVERY: Duration = Duration::from_millis(250);

/// How often the page gets a new state at most, for a fleet paced at
/// `tick_ms` (none: lockstep).
pub fn publish_every(tick_ms: Option<u64>) -> Duration {
    match tick_ms {
        None => LOCKSTEP_EVERY,
        Some(_) => PACED_EVERY,
    }
}
/// Fault events waiting to be shown; more are dropped (never waited for).
pub const EVENT_QUEUE: usize = 256;
/// How long the view waits for its Zenoh session to open or close.
pub const SESSION_WAIT: Duration = Duration::from_secs(5);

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
pub async fn open_session(
    args: &ZenohArgs,
    run: &str,
    uavs: u16,
) -> anyhow::Result<zenoh::Session> {
    let me = messages::net::config::Identity::new(messages::net::acl::Role::Observer, run, uavs);
    let cfg = messages::net::config::zenoh_config(args, &me)?;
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

async fn watch_fleet(
    session: &zenoh::Session,
    cfg: &LiveConfig,
    map_view: &MapView,
    tracker: &mut Tracker,
    tx: &watch::Sender<Arc<str>>,
    events: &mut mpsc::Receiver<(EventView, bool)>,
    stop: &mut oneshot::Receiver<()>,
) -> zenoh::Result<()> {
    // Without a radio the world and the base offer their latest state a
    // few times a second (`Node::view`), and that is all the page needs.
    // With one, each link's state is the radio's fate of every goal the
    // base sent, so every frame and goal is read.
    let every = cfg.radio.is_some();
    let (frame_key, goal_key) = if every {
        (keys::tick(&cfg.run), keys::all_goals(&cfg.run))
    } else {
        (keys::view_world(&cfg.run), keys::view_base(&cfg.run))
    };
    let frames = session
        .declare_subscriber(frame_key)
        .with(zenoh::handlers::RingChannel::new(RING))
        .await?;
    let goals = session
        .declare_subscriber(goal_key)
        .with(zenoh::handlers::RingChannel::new(RING))
        .await?;
    let mut publish = tokio::time::interval(cfg.publish_every);
    publish.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut dirty = false;
    loop {
        tokio::select! {
            _ = &mut *stop => break,
            s = frames.recv_async() => {
                dirty |= tracker.on_world_sample(&s?.payload().to_bytes(), every);
            }
            s = goals.recv_async() => {
                dirty |= tracker.on_base_sample(&s?.payload().to_bytes(), every);
            }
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
    while let Ok(Some(s)) = frames.try_recv() {
        tracker.on_world_sample(&s.payload().to_bytes(), every);
    }
    tx.send_replace(tracker.json(map_view));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lockstep_fleet_gets_fewer_states_than_a_paced_one() {
        assert_eq!(publish_every(None), Duration::from_millis(1000));
        assert_eq!(publish_every(Some(200)), Duration::from_millis(250));
        assert!(publish_every(None) > publish_every(Some(1)));
    }
}
