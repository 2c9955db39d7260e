//! The one async shell of the fleet's processes (feature `net`): it runs a
//! [`Node`] core over a Zenoh session.
//!
//! Why one shell in `messages` and not three copies: the three process
//! binaries differ only in their core; what turns Zenoh samples into
//! events and effects into puts is the same code, and it already
//! needs this crate's `net` feature (Zenoh, which brings tokio). Keeping it
//! here keeps each process's `run` a few lines (docs/fleet.md).
//!
//! How it works: one task owns the core (in its [`Host`]) and reads one
//! bounded channel, fed by the subscribers' callbacks (samples, by topic)
//! and a forwarding task (liveliness, in a `JoinSet`), plus the core's
//! earliest named timer and the stop future, in one `select!`. No state is
//! shared between tasks. A sample is decoded once, by the host, which
//! counts what does not decode per topic. Effects run in order, right
//! after the event that made them: a put on a publisher declared once per
//! topic and reused.

use crate::net::acl::Role;
use crate::net::config::{ConfigError, Identity, ZenohArgs, zenoh_config};
use crate::net::keys;
use messages::node::{Effect, Host, Hosted, Malformed, Msg, Node, Peer, Topic, VIEW_EVERY};
use std::collections::HashMap;
use std::future::Future;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tokio::time::Instant;
use zenoh::qos::CongestionControl;

/// Events waiting for the core. 8192 holds several ticks' traffic of a
/// 256-UAV fleet (a Move and a Telemetry per UAV, a frame), and the start-up
/// burst of every UAV's liveliness token arriving at once, on a loaded
/// machine where a core drains it slowly (1024 overflowed with 200 UAVs on
/// a debug build). When full, a sample is dropped (counted, logged; the
/// protocol re-sends) and a liveliness change waits for room.
pub const EVENT_CAPACITY: usize = 8192;

/// What a shell needs besides its core.
#[derive(Debug, Clone)]
pub struct ShellConfig {
    pub zenoh: ZenohArgs,
    /// Whose certificate the process presents, and the fleet its access
    /// control is written for.
    pub identity: Identity,
    /// Where [`Effect::Trace`] text goes (ignored when `None`).
    pub trace: Option<PathBuf>,
    /// Start the core only once the run's recorder holds its token
    /// (`keys::recorder`, declared after its subscribers), waiting at most
    /// this long: the world, so that a recording misses no state.
    pub wait_for_recorder: Option<Duration>,
}

impl ShellConfig {
    /// The shell of a fleet process playing `role` in the fleet its flags
    /// `process` name, on the Zenoh flags `zenoh`; no trace.
    pub fn of_process(
        zenoh: &ZenohArgs,
        role: Role,
        process: &crate::process::ProcessArgs,
    ) -> ShellConfig {
        ShellConfig {
            zenoh: zenoh.clone(),
            identity: Identity::new(role, &process.run, process.uavs),
            trace: None,
            wait_for_recorder: None,
        }
    }
}

/// Why a shell could not run.
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    #[error("zenoh: {0}")]
    Zenoh(zenoh::Error),
    /// Bad credentials or flags: found before the session opens.
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("trace file {path}: {source}")]
    Trace {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("log file {path}: {source}")]
    Append {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl From<zenoh::Error> for ShellError {
    fn from(e: zenoh::Error) -> Self {
        ShellError::Zenoh(e)
    }
}

/// What reaches the core's task: a sample on a topic (decoded there, by
/// the core's [`Host`]) or a watched token's change.
#[derive(Debug)]
enum Arrival {
    Sample(Topic, Vec<u8>),
    Peer(Peer, bool),
}

/// What a process put and heard: samples and their payload bytes (Zenoh's
/// own framing, TLS and declarations not counted).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Traffic {
    pub sent: u64,
    pub sent_bytes: u64,
    pub received: u64,
    pub received_bytes: u64,
}

impl std::ops::AddAssign for Traffic {
    fn add_assign(&mut self, o: Traffic) {
        self.sent += o.sent;
        self.sent_bytes += o.sent_bytes;
        self.received += o.received;
        self.received_bytes += o.received_bytes;
    }
}

/// Runs `host`'s core until it finishes. `shutdown` resolving is handed to
/// the core as one stop request; the core decides when to finish. What it
/// put and heard, counted.
pub async fn run_node(
    host: &mut impl Hosted,
    cfg: &ShellConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<Traffic, ShellError> {
    let mut trace = match &cfg.trace {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|source| ShellError::Trace {
                path: path.clone(),
                source,
            })?,
        )),
        None => None,
    };
    let run = cfg.identity.run.as_str();
    let session = zenoh::open(zenoh_config(&cfg.zenoh, &cfg.identity)?).await?;
    // Who sends: the subscribers' callbacks and the liveliness forwarder;
    // who receives: this task. It closes when every sender is gone (the
    // session closed).
    let (tx, mut rx) = mpsc::channel::<Arrival>(EVENT_CAPACITY);
    let wiring = host.wiring();
    let subscribers = subscribe(&session, run, wiring.subs, &tx).await?;
    let mut forwarders = JoinSet::new();
    let announce_after = wiring.announce_after;
    watch_peers(&session, run, wiring.watches, &tx, &mut forwarders).await?;
    // The channel closes when the session's callbacks are gone: the outlet
    // holds only a weak sender, for the subscriptions a core adds later.
    let events = tx.downgrade();
    drop(tx);
    let mut shutdown = std::pin::pin!(shutdown);
    // A stop asked for while waiting to announce is handed on first thing,
    // and what came meanwhile right after the core's start.
    let mut stop_sent = false;
    let mut early = Vec::new();
    if let Some(peers) = announce_after {
        stop_sent = wait_to_announce(peers, &mut rx, &mut early, shutdown.as_mut()).await;
    }
    if let (Some(wait), false) = (cfg.wait_for_recorder, stop_sent) {
        stop_sent =
            wait_for_recorder(&session, run, wait, &mut rx, &mut early, shutdown.as_mut()).await?;
    }
    // Declared last: a peer that sees the token knows our subscribers exist.
    let token = session
        .liveliness()
        .declare_token(keys::of_peer(run, wiring.token))
        .await?;

    let mut out = Outlet {
        session: &session,
        run,
        events,
        later: HashMap::new(),
        publishers: HashMap::new(),
        appends: HashMap::new(),
        trace: trace.as_mut().zip(cfg.trace.as_ref()),
        finished: false,
        traffic: Traffic::default(),
    };
    drive(host, &mut out, &mut rx, early, shutdown, stop_sent).await?;
    let traffic = out.traffic;
    drop(out);
    if let (Some(mut w), Some(path)) = (trace.take(), &cfg.trace) {
        w.flush().map_err(|source| ShellError::Trace {
            path: path.clone(),
            source,
        })?;
    }
    forwarders.abort_all();
    drop(subscribers);
    drop(token);
    close(session).await?;
    while forwarders.join_next().await.is_some() {}
    Ok(traffic)
}

/// Closes the session, bounded: a link that stalls must not keep a
/// stopping process alive. Zenoh's close waits (10 s) to say goodbye over
/// every link, and a link whose far end has vanished (its network namespace
/// deleted, in `--netns` mode) never answers. Close blocks the thread it
/// runs on, so it runs as a task on the runtime's worker, and this future
/// (on the thread of `block_on`) stops waiting for it after `CLOSE_WAIT`.
async fn close(session: zenoh::Session) -> Result<(), ShellError> {
    let closing = tokio::spawn(async move { session.close().await });
    match tokio::time::timeout(CLOSE_WAIT, closing).await {
        Ok(Ok(r)) => r?,
        Ok(Err(e)) => tracing::warn!(error = %e, "closing the Zenoh session failed"),
        Err(_) => tracing::warn!("the Zenoh session did not close within {CLOSE_WAIT:?}: leaving"),
    }
    Ok(())
}

/// Holds a process's token back until one of the tokens `peers` sees is
/// up, or until a sample comes (a drone hears its part of a frame only
/// once the world's run is on: it then joins as a restarted drone does,
/// base or none). Everything that arrived meanwhile is kept, in order, in
/// `early`. True if a stop was asked for meanwhile.
///
/// No time bound: before tick 0 the world waits for this token (bounded
/// by its own start timeout, which names who is missing), so the world
/// opens tick 0 only on drones that hear a base, however long the links
/// of a large fleet take to come up.
async fn wait_to_announce(
    peers: messages::node::Watch,
    rx: &mut mpsc::Receiver<Arrival>,
    early: &mut Vec<Arrival>,
    mut shutdown: std::pin::Pin<&mut impl Future<Output = ()>>,
) -> bool {
    loop {
        tokio::select! {
            () = shutdown.as_mut() => return true,
            got = rx.recv() => {
                let Some(a) = got else { return false };
                let go = match a {
                    Arrival::Sample(..) => true,
                    Arrival::Peer(p, present) => present && peers.sees(p),
                };
                early.push(a);
                if go {
                    return false;
                }
            }
        }
    }
}

/// Waits until the run's recorder holds its token, at most `wait` (then
/// the run starts without it, and says so), keeping what arrives
/// meanwhile in `early`. True if a stop was asked for meanwhile.
async fn wait_for_recorder(
    session: &zenoh::Session,
    run: &str,
    wait: Duration,
    rx: &mut mpsc::Receiver<Arrival>,
    early: &mut Vec<Arrival>,
    mut shutdown: std::pin::Pin<&mut impl Future<Output = ()>>,
) -> Result<bool, ShellError> {
    let recorder = session
        .liveliness()
        .declare_subscriber(keys::recorder(run))
        .history(true)
        .await?;
    let deadline = tokio::time::sleep(wait);
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            () = shutdown.as_mut() => return Ok(true),
            () = &mut deadline => {
                tracing::warn!("no recorder within {wait:?}: starting without it");
                return Ok(false);
            }
            s = recorder.recv_async() => match s {
                Ok(s) if s.kind() == zenoh::sample::SampleKind::Put => return Ok(false),
                Ok(_) => {}
                Err(_) => return Ok(false),
            },
            got = rx.recv() => match got {
                Some(a) => early.push(a),
                None => return Ok(false),
            },
        }
    }
}

/// Forwards the watched tokens' changes to the core's channel, by peer.
/// Liveliness changes are rare and never re-sent: the forwarding task (in
/// `forwarders`, aborted when the core finishes) waits for room instead of
/// dropping.
async fn watch_peers(
    session: &zenoh::Session,
    run: &str,
    watch: messages::node::Watch,
    tx: &mpsc::Sender<Arrival>,
    forwarders: &mut JoinSet<()>,
) -> Result<(), ShellError> {
    let live = session
        .liveliness()
        .declare_subscriber(keys::of_watch(run, watch))
        .history(true)
        .await?;
    let tx = tx.clone();
    let run = run.to_string();
    forwarders.spawn(async move {
        while let Ok(s) = live.recv_async().await {
            let present = s.kind() == zenoh::sample::SampleKind::Put;
            let Some(peer) = keys::peer_of(&run, s.key_expr().as_str()) else {
                tracing::warn!(key = %s.key_expr(), "a token of no fleet process: ignored");
                continue;
            };
            if tx.send(Arrival::Peer(peer, present)).await.is_err() {
                break;
            }
        }
    });
    Ok(())
}

/// The core's loop: each arrival, stop request or due timer handed to the
/// host, its effects carried out in order, until the core finishes or the
/// session goes. What it heard is counted in `out`'s traffic.
async fn drive(
    host: &mut impl Hosted,
    out: &mut Outlet<'_>,
    rx: &mut mpsc::Receiver<Arrival>,
    early: Vec<Arrival>,
    mut shutdown: std::pin::Pin<&mut impl Future<Output = ()>>,
    mut stop_sent: bool,
) -> Result<(), ShellError> {
    let started = Instant::now();
    let mut fx = Vec::with_capacity(256);
    host.start(started.elapsed(), &mut fx);
    if stop_sent {
        host.stop(started.elapsed(), &mut fx);
    }
    for a in early {
        arrive(host, started.elapsed(), a, &mut out.traffic, &mut fx);
    }
    let mut next_view = Duration::ZERO;
    loop {
        let finishing = fx.contains(&Effect::Finish);
        if started.elapsed() >= next_view || finishing {
            next_view = started.elapsed() + VIEW_EVERY;
            if let Some(msg) = host.view() {
                fx.push(Effect::Send(msg));
            }
        }
        out.carry_out(&mut fx).await?;
        if out.finished {
            break;
        }
        let due = host.due().map(|at| started + at);
        tokio::select! {
            biased;
            () = shutdown.as_mut(), if !stop_sent => {
                stop_sent = true;
                host.stop(started.elapsed(), &mut fx);
            }
            got = rx.recv() => match got {
                Some(a) => arrive(host, started.elapsed(), a, &mut out.traffic, &mut fx),
                // Every sender is gone: the session is gone.
                None => break,
            },
            () = sleep_until_some(due) => host.fire(started.elapsed(), &mut fx),
        }
    }
    Ok(())
}

/// Hands one arrival to the host, counting what was heard.
fn arrive(
    host: &mut impl Hosted,
    now: Duration,
    a: Arrival,
    heard: &mut Traffic,
    fx: &mut Vec<Effect>,
) {
    match a {
        Arrival::Sample(topic, bytes) => {
            heard.received += 1;
            heard.received_bytes += bytes.len() as u64;
            if let Err(e) = host.bytes(now, topic, &bytes, fx) {
                tracing::warn!(%topic, error = %e, "malformed sample: dropped");
            }
        }
        Arrival::Peer(peer, present) => host.peer(now, peer, present, fx),
    }
}

/// Sleeps until `at`, or for ever when no timer is set.
async fn sleep_until_some(at: Option<Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// Declares one subscriber per subscription. Samples go straight from
/// Zenoh's receive thread into the channel (one hop fewer than a
/// forwarding task: the lockstep tick is a chain of such hops). The
/// callback must not block Zenoh's thread, so a full channel drops the
/// sample, counted and logged: the protocol re-sends it.
async fn subscribe(
    session: &zenoh::Session,
    run: &str,
    subs: Vec<messages::node::Sub>,
    tx: &mpsc::Sender<Arrival>,
) -> Result<Vec<zenoh::pubsub::Subscriber<()>>, ShellError> {
    let dropped = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let mut subscribers = Vec::new();
    for sub in subs {
        let tx = tx.clone();
        let dropped = Arc::clone(&dropped);
        let run = run.to_string();
        let s = session
            .declare_subscriber(keys::of_sub(&run, sub))
            .callback(move |s| {
                let Some(topic) = keys::topic_of(&run, s.key_expr().as_str()) else {
                    tracing::warn!(key = %s.key_expr(), "a sample on no topic of the fleet: dropped");
                    return;
                };
                let a = Arrival::Sample(topic, s.payload().to_bytes().into_owned());
                if let Err(mpsc::error::TrySendError::Full(_)) = tx.try_send(a) {
                    let n = dropped.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    tracing::warn!(dropped = n, "event queue full: sample dropped");
                }
            })
            .await?;
        subscribers.push(s);
    }
    Ok(subscribers)
}

/// Where a core's effects go: Zenoh puts, stdout, the trace, appended files.
struct Outlet<'a> {
    session: &'a zenoh::Session,
    run: &'a str,
    /// Where the subscriptions added by [`Effect::Subscribe`] send samples.
    events: mpsc::WeakSender<Arrival>,
    later: HashMap<messages::node::Sub, zenoh::pubsub::Subscriber<()>>,
    /// One publisher per topic, declared on first use and reused.
    publishers: HashMap<Topic, zenoh::pubsub::Publisher<'static>>,
    appends: HashMap<PathBuf, std::fs::File>,
    trace: Option<(&'a mut std::io::BufWriter<std::fs::File>, &'a PathBuf)>,
    finished: bool,
    /// What it put, and (counted by `drive`) what it heard.
    traffic: Traffic,
}

impl Outlet<'_> {
    /// Carries out the effects in order, right after the event that made them.
    async fn carry_out(&mut self, fx: &mut Vec<Effect>) -> Result<(), ShellError> {
        for e in fx.drain(..) {
            match e {
                Effect::Send(msg) => self.put(&msg).await?,
                Effect::Stdout(line) => {
                    let mut o = std::io::stdout().lock();
                    // A supervisor that went away is no reason to crash.
                    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
                }
                Effect::Trace(text) => {
                    if let Some((w, path)) = self.trace.as_mut() {
                        w.write_all(text.as_bytes())
                            .map_err(|source| ShellError::Trace {
                                path: path.to_path_buf(),
                                source,
                            })?;
                    }
                }
                Effect::Finish => self.finished = true,
                Effect::Append { path, bytes } => self.append(path, &bytes)?,
                Effect::Subscribe(sub) => {
                    let Some(tx) = self.events.upgrade() else {
                        // The session is closing: nothing to hear any more.
                        continue;
                    };
                    if !self.later.contains_key(&sub) {
                        let mut s = subscribe(self.session, self.run, vec![sub], &tx).await?;
                        if let Some(s) = s.pop() {
                            self.later.insert(sub, s);
                        }
                    }
                }
                // Dropping a subscriber undeclares it.
                Effect::Unsubscribe(sub) => drop(self.later.remove(&sub)),
            }
        }
        Ok(())
    }

    async fn put(&mut self, msg: &Msg) -> Result<(), ShellError> {
        let topic = msg.topic();
        if !self.publishers.contains_key(&topic) {
            // Drop, not Block: a frozen peer must not stall this process;
            // the protocol re-sends what is lost. Not express: an express
            // message takes a batch of its own, and a link's queue holds 2
            // (Zenoh's default), so the burst a router passes to the world
            // in a tick (a Move from each drone) overflowed it and was
            // dropped: 100 drones ran at 2.5 ticks/s through a router
            // against 33 with batching, which costs nothing when the link
            // is idle (a batch goes out at once then).
            let p = self
                .session
                .declare_publisher(keys::of_topic(self.run, topic))
                .congestion_control(CongestionControl::Drop)
                .await?;
            self.publishers.insert(topic, p);
        }
        if let Some(p) = self.publishers.get(&topic) {
            let bytes = msg.encode();
            self.traffic.sent += 1;
            self.traffic.sent_bytes += bytes.len() as u64;
            if let Err(e) = p.put(bytes).await {
                tracing::warn!(%topic, error = %e, "put failed");
            }
        }
        Ok(())
    }

    fn append(&mut self, path: PathBuf, bytes: &[u8]) -> Result<(), ShellError> {
        let err = |source| ShellError::Append {
            path: path.clone(),
            source,
        };
        if !self.appends.contains_key(&path) {
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(err)?;
            self.appends.insert(path.clone(), f);
        }
        if let Some(f) = self.appends.get_mut(&path) {
            // One write: a kill cannot leave half of it. No fsync: a killed
            // process loses nothing the kernel has; a machine that stops may
            // tear the last record, which the reader drops.
            f.write_all(bytes).map_err(err)?;
        }
        Ok(())
    }
}

/// How long a stopping process waits for its Zenoh session to close.
pub const CLOSE_WAIT: Duration = Duration::from_secs(2);

/// The stop requests of a child process: stdin reaching end of file (the
/// supervisor closed it, or died), SIGINT or SIGTERM. The first resolves the
/// returned future (a clean stop); a second signal exits at once with 130.
///
/// Must be called inside a tokio runtime.
pub fn stop_requests(watch_stdin: bool) -> impl Future<Output = ()> {
    // Who sends: the watcher task; who receives: the shell. Capacity 1: only
    // the first request matters, later ones are the "exit now" path.
    let (tx, mut rx) = mpsc::channel::<()>(1);
    if watch_stdin {
        let tx = tx.clone();
        // A plain thread: a blocking read of stdin, which tokio's stdin
        // would also do on a blocking thread.
        std::thread::Builder::new()
            .name("stdin-watch".into())
            .spawn(move || {
                let mut buf = [0u8; 256];
                let mut stdin = std::io::stdin();
                loop {
                    match std::io::Read::read(&mut stdin, &mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {}
                    }
                }
                let _ = tx.blocking_send(());
            })
            .expect("spawning a thread at start-up");
    }
    // The second signal ends the process from the signal handler itself
    // (signal-hook's conditional shutdown, armed by the first), so a stop
    // that hangs can always be cut short.
    let armed = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let ok = signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&armed))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&armed)));
        if let Err(e) = ok {
            tracing::error!(error = %e, "cannot install the second-signal exit");
        }
    }
    tokio::spawn(async move {
        use tokio::signal::unix::{SignalKind, signal};
        let (Ok(mut int), Ok(mut term)) = (
            signal(SignalKind::interrupt()),
            signal(SignalKind::terminate()),
        ) else {
            tracing::error!("cannot install signal handlers");
            return;
        };
        loop {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
            let _ = tx.try_send(());
        }
    });
    async move {
        let _ = rx.recv().await;
    }
}

/// Installs the process's log subscriber: `RUST_LOG`, or `info` with Zenoh
/// at `warn`; always on stderr, since stdout belongs to the supervisor.
///
/// Beside it, [`crate::net::denials::DenialCounter`] hears Zenoh's access-control
/// module at trace level, whatever `RUST_LOG` says, to count denials.
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::prelude::*;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_LOG_FILTER));
    let log = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_filter(filter);
    let acl = crate::net::denials::DenialCounter::default().with_filter(
        Targets::new().with_target(crate::net::denials::ACL_TARGET, LevelFilter::TRACE),
    );
    let _ = tracing_subscriber::registry()
        .with(log)
        .with(acl)
        .try_init();
}

/// The last line each process writes on stdout (`"kind":"exit"`, first).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename = "exit")]
pub struct ExitLine {
    pub role: String,
    /// Peak resident memory (VmHWM), kB.
    pub peak_rss_kb: u64,
    /// Messages Zenoh's access control refused in this process.
    pub denied: u64,
    /// Samples that did not decode, in all and by the topic they came on
    /// (`uav/3/move`: from UAV 3).
    #[serde(default)]
    pub malformed: u32,
    #[serde(default)]
    pub malformed_from: Vec<(String, u32)>,
    /// What it put and heard.
    #[serde(default)]
    pub traffic: Traffic,
}

impl ExitLine {
    pub fn new(role: &str, malformed: &Malformed, traffic: Traffic) -> ExitLine {
        ExitLine {
            traffic,
            role: role.into(),
            peak_rss_kb: peak_rss_kb(),
            denied: crate::net::denials::denied(),
            malformed: malformed.total(),
            malformed_from: malformed
                .by_topic()
                .map(|(t, n)| (t.to_string(), n))
                .collect(),
        }
    }
}

/// The log filter when `RUST_LOG` is not set (STYLE 9: Zenoh at `warn`).
pub const DEFAULT_LOG_FILTER: &str =
    "info,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn,zenoh_link_tls=warn";

/// What a process binary's `run` does: a small tokio runtime, the stop
/// requests of [`stop_requests`], then [`run_node`] to the end.
///
/// Last, it writes its [`ExitLine`] on stdout: the process's peak resident
/// memory (for `launch fleet --bench`), its access-control denials, the
/// samples that did not decode, and what it put and heard.
pub fn run_blocking<N: Node + std::fmt::Debug>(
    node: &mut N,
    cfg: &ShellConfig,
    watch_stdin: bool,
    role: &str,
) -> Result<(), ShellError> {
    // One worker: the core is one task; Zenoh runs its own runtimes.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| ShellError::Zenoh(Box::new(e)))?;
    let mut host = Host::new(node);
    let r = rt.block_on(async {
        let stop = stop_requests(watch_stdin);
        run_node(&mut host, cfg, stop).await
    });
    // Zenoh's threads are not waited for: a runtime that will not wind
    // down must not keep a stopped process alive.
    rt.shutdown_timeout(Duration::from_millis(500));
    let traffic = r.as_ref().copied().unwrap_or_default();
    let line =
        serde_json::to_string(&ExitLine::new(role, host.malformed(), traffic)).unwrap_or_default();
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
    r.map(|_| ())
}

/// The process's peak resident set (VmHWM of /proc/self/status), in kB; 0
/// where it cannot be read.
pub fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::node::Watch;

    fn waiting() -> (mpsc::Sender<Arrival>, mpsc::Receiver<Arrival>) {
        mpsc::channel(16)
    }

    #[tokio::test]
    async fn a_drone_announces_on_a_bases_token_not_on_the_worlds() {
        let (tx, mut rx) = waiting();
        let mut early = Vec::new();
        let mut never = std::pin::pin!(std::future::pending::<()>());
        tx.send(Arrival::Peer(Peer::World, true)).await.unwrap();
        tx.send(Arrival::Peer(Peer::Base(1), false)).await.unwrap();
        // Only the world, and a base going: still waiting.
        let wait = wait_to_announce(Watch::Base, &mut rx, &mut early, never.as_mut());
        let r = tokio::time::timeout(Duration::from_millis(300), wait).await;
        assert!(r.is_err(), "announced without a base");
        tx.send(Arrival::Peer(Peer::Base(1), true)).await.unwrap();
        tx.send(Arrival::Peer(Peer::World, false)).await.unwrap();
        let stop = wait_to_announce(Watch::Base, &mut rx, &mut early, never.as_mut()).await;
        assert!(!stop);
        // Everything that came is kept, in order, up to the base's token.
        let kept: Vec<_> = early
            .iter()
            .map(|a| match a {
                Arrival::Peer(p, up) => (*p, *up),
                Arrival::Sample(..) => panic!("no sample came"),
            })
            .collect();
        let world = Peer::World;
        assert_eq!(
            kept,
            [(world, true), (Peer::Base(1), false), (Peer::Base(1), true)]
        );
        assert!(matches!(
            rx.try_recv(),
            Ok(Arrival::Peer(Peer::World, false))
        ));
    }

    #[tokio::test]
    async fn a_drone_started_mid_run_announces_on_its_first_sample() {
        let (tx, mut rx) = waiting();
        let mut early = Vec::new();
        let mut never = std::pin::pin!(std::future::pending::<()>());
        tx.send(Arrival::Sample(Topic::UavTick(messages::UavId(2)), vec![1]))
            .await
            .unwrap();
        assert!(!wait_to_announce(Watch::Base, &mut rx, &mut early, never.as_mut()).await);
        assert_eq!(early.len(), 1);
    }

    #[tokio::test]
    async fn a_stop_while_waiting_to_announce_is_handed_on() {
        let (_tx, mut rx) = waiting();
        let mut early = Vec::new();
        let mut now = std::pin::pin!(std::future::ready(()));
        assert!(wait_to_announce(Watch::Base, &mut rx, &mut early, now.as_mut()).await);
    }
}
