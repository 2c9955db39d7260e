//! The one async shell of the fleet's processes (feature `net`): it runs a
//! [`Node`] core over a Zenoh session.
//!
//! Why one shell in `messages` and not three copies: the three process
//! binaries differ only in their core; what turns Zenoh samples into
//! events and effects into puts is the same code, and it already
//! needs this crate's `net` feature (Zenoh, which brings tokio). Keeping it
//! here keeps each process's `run` a few lines (docs/fleet.md).
//!
//! How it works: the core (in its [`Host`]) sits behind one lock
//! (`live`), and each sample is handed to it on Zenoh's receive thread,
//! in the subscriber's callback, which also puts what the core sends: no
//! hop to another thread in a lockstep tick. The shell's task hands it
//! the rest (the watched tokens' changes, its earliest named timer, the
//! stop request) and does what needs `.await` for it (declaring
//! publishers and later subscriptions). A sample is decoded once, by the
//! host, which counts what does not decode per topic. Effects run in
//! order, right after the event that made them: a put on a publisher
//! declared once per topic and reused.

mod live;

use crate::net::acl::Role;
use crate::net::config::{ConfigError, Identity, ZenohArgs, zenoh_config};
use crate::net::keys;
use live::{Arrival, Live, Notice, Shared};
use messages::UavId;
use messages::node::{Host, Hosted, MAX_BASES, Malformed, Node, Sub, Topic};
use std::collections::HashMap;
use std::collections::hash_map::Entry;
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

/// What a shell needs besides its core.
#[derive(Debug, Clone)]
pub struct ShellConfig {
    pub zenoh: ZenohArgs,
    /// Whose certificate the process presents, and the fleet its access
    /// control is written for.
    pub identity: Identity,
    /// Where [`messages::node::Effect::Trace`] text goes (ignored when `None`).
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
    #[error("stopped before its Zenoh session opened")]
    StoppedBeforeOpen,
}

impl From<zenoh::Error> for ShellError {
    fn from(e: zenoh::Error) -> Self {
        ShellError::Zenoh(e)
    }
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

/// What the shell holds for the core while it runs: Zenoh's handles, let
/// go (subscriptions undeclared, forwarders stopped) before the session
/// closes.
#[derive(Default)]
struct Held {
    subscribers: Vec<Subscription>,
    /// The subscriptions the core added ([`Effect::Subscribe`]).
    later: HashMap<Sub, Subscription>,
    forwarders: JoinSet<()>,
    token: Option<zenoh::liveliness::LivelinessToken>,
}

/// Runs `host`'s core until it finishes, and gives it back. `shutdown`
/// resolving is handed to the core as one stop request; the core decides
/// when to finish. What it put and heard, counted.
pub async fn run_node<H: Hosted + Send + 'static>(
    host: H,
    cfg: &ShellConfig,
    shutdown: impl Future<Output = ()>,
) -> (H, Result<Traffic, ShellError>) {
    let trace = match &cfg.trace {
        Some(path) => match std::fs::File::create(path) {
            Ok(f) => Some((std::io::BufWriter::new(f), path.clone())),
            Err(source) => {
                let path = path.clone();
                return (host, Err(ShellError::Trace { path, source }));
            }
        },
        None => None,
    };
    let config = match zenoh_config(&cfg.zenoh, &cfg.identity) {
        Ok(c) => c,
        Err(e) => return (host, Err(e.into())),
    };
    let mut shutdown = std::pin::pin!(shutdown);
    // Opening waits for the peers it connects to, holding the thread it
    // runs on: it runs as a task, so that a stop meanwhile (a supervisor
    // gone with the namespace of such a peer) is seen here at once.
    let opening = tokio::spawn(async move { zenoh::open(config).await });
    let session = tokio::select! {
        opened = opening => match opened {
            Ok(Ok(s)) => s,
            Ok(Err(e)) => return (host, Err(e.into())),
            Err(e) => return (host, Err(ShellError::Zenoh(Box::new(e)))),
        },
        () = shutdown.as_mut() => return (host, Err(ShellError::StoppedBeforeOpen)),
    };
    let wiring = host.wiring();
    let run = cfg.identity.run.as_str();
    let (tx, mut notices) = mpsc::unbounded_channel();
    let shared = Arc::new(Shared::new(
        Live::new(host, session.clone(), run, trace),
        tx,
    ));
    let mut held = Held::default();
    let ran = life(
        &shared,
        &session,
        cfg,
        wiring,
        &mut held,
        &mut notices,
        shutdown,
    )
    .await;
    let Some(live) = shared.take() else {
        unreachable!("the core is taken back once")
    };
    let (host, traffic, flushed) = live.finish();
    held.forwarders.abort_all();
    drop(held.later);
    drop(held.subscribers);
    drop(held.token);
    let closed = close(session).await;
    // Bounded as the close is: an aborted forwarder ends when the worker
    // next runs it, and a close left running may hold the worker.
    let joined = async { while held.forwarders.join_next().await.is_some() {} };
    let _ = tokio::time::timeout(CLOSE_WAIT, joined).await;
    (host, ran.and(flushed).and(closed).map(|()| traffic))
}

/// The core's life in the session: subscribed, announced, started, and
/// driven to its end.
async fn life<H: Hosted + Send + 'static>(
    shared: &Arc<Shared<H>>,
    session: &zenoh::Session,
    cfg: &ShellConfig,
    wiring: messages::node::Wiring,
    held: &mut Held,
    notices: &mut mpsc::UnboundedReceiver<Notice>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ShellError> {
    let run = cfg.identity.run.as_str();
    held.subscribers = subscribe(session, &cfg.identity, wiring.subs, shared).await?;
    watch_peers(session, run, wiring.watches, shared, &mut held.forwarders).await?;
    let mut shutdown = std::pin::pin!(shutdown);
    // A stop asked for while waiting to announce is handed on first thing,
    // and what came meanwhile (queued) right after the core's start.
    let mut stop_sent = false;
    if let Some(peers) = wiring.announce_after {
        stop_sent = wait_to_announce(peers, notices, shutdown.as_mut()).await;
    }
    if let (Some(wait), false) = (cfg.wait_for_recorder, stop_sent) {
        stop_sent = wait_for_recorder(session, run, wait, shutdown.as_mut()).await?;
    }
    // Declared last: a peer that sees the token knows our subscribers exist.
    held.token = Some(
        session
            .liveliness()
            .declare_token(keys::of_peer(run, wiring.token))
            .await?,
    );
    for topic in wiring.publishes {
        let p = publisher(session, run, topic).await?;
        shared.offer(Arrival::Publisher(topic, p));
    }
    shared.start(stop_sent);
    drive(shared, session, cfg, held, notices, shutdown, stop_sent).await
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
/// base or none). What arrived meanwhile stays queued for the core, in
/// order. True if a stop was asked for meanwhile.
///
/// No time bound: before tick 0 the world waits for this token (bounded
/// by its own start timeout, which names who is missing), so the world
/// opens tick 0 only on drones that hear a base, however long the links
/// of a large fleet take to come up.
async fn wait_to_announce(
    peers: messages::node::Watch,
    notices: &mut mpsc::UnboundedReceiver<Notice>,
    mut shutdown: std::pin::Pin<&mut impl Future<Output = ()>>,
) -> bool {
    loop {
        tokio::select! {
            () = shutdown.as_mut() => return true,
            got = notices.recv() => match got {
                None | Some(Notice::Early(None)) => return false,
                Some(Notice::Early(Some((p, present)))) if present && peers.sees(p) => return false,
                Some(_) => {}
            },
        }
    }
}

/// Waits until the run's recorder holds its token, at most `wait` (then
/// the run starts without it, and says so); what arrives meanwhile stays
/// queued for the core. True if a stop was asked for meanwhile.
async fn wait_for_recorder(
    session: &zenoh::Session,
    run: &str,
    wait: Duration,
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
        }
    }
}

/// Hands the watched tokens' changes to the core, by peer. Liveliness
/// changes are rare: a forwarding task (in `forwarders`, aborted when the
/// core finishes) hands them over, and says when the session is gone.
async fn watch_peers<H: Hosted + Send + 'static>(
    session: &zenoh::Session,
    run: &str,
    watch: messages::node::Watch,
    shared: &Arc<Shared<H>>,
    forwarders: &mut JoinSet<()>,
) -> Result<(), ShellError> {
    let live = session
        .liveliness()
        .declare_subscriber(keys::of_watch(run, watch))
        .history(true)
        .await?;
    let shared = Arc::clone(shared);
    let run = run.to_string();
    forwarders.spawn(async move {
        while let Ok(s) = live.recv_async().await {
            let present = s.kind() == zenoh::sample::SampleKind::Put;
            let Some(peer) = keys::peer_of(&run, s.key_expr().as_str()) else {
                tracing::warn!(key = %s.key_expr(), "a token of no fleet process: ignored");
                continue;
            };
            shared.offer(Arrival::Peer(peer, present));
        }
        let _ = shared.notices().send(Notice::SessionGone);
    });
    Ok(())
}

/// The shell's side of a running core: what the core asks for that needs
/// `.await` (publishers, subscriptions), its earliest timer, stop requests;
/// until the core finishes or the session goes. Samples never pass here:
/// Zenoh's receive thread hands them to the core ([`live`]).
async fn drive<H: Hosted + Send + 'static>(
    shared: &Arc<Shared<H>>,
    session: &zenoh::Session,
    cfg: &ShellConfig,
    held: &mut Held,
    notices: &mut mpsc::UnboundedReceiver<Notice>,
    mut shutdown: std::pin::Pin<&mut impl Future<Output = ()>>,
    mut stop_sent: bool,
) -> Result<(), ShellError> {
    let run = cfg.identity.run.as_str();
    let started = shared
        .started()
        .map_or_else(Instant::now, Instant::from_std);
    loop {
        let due = shared.arm().map(|at| started + at);
        tokio::select! {
            biased;
            () = shutdown.as_mut(), if !stop_sent => {
                stop_sent = true;
                shared.offer(Arrival::Stop);
            }
            got = notices.recv() => match got {
                None | Some(Notice::Finished | Notice::SessionGone) => break,
                Some(Notice::Failed(e)) => return Err(e),
                Some(Notice::Panicked(p)) => std::panic::resume_unwind(p),
                Some(Notice::Declare(topic)) => {
                    let p = publisher(session, run, topic).await?;
                    shared.offer(Arrival::Publisher(topic, p));
                }
                Some(Notice::Subscribe(sub)) => {
                    if let Entry::Vacant(e) = held.later.entry(sub) {
                        let mut s = subscribe(session, &cfg.identity, vec![sub], shared).await?;
                        if let Some(s) = s.pop() {
                            e.insert(s);
                        }
                    }
                }
                // Dropping a subscriber undeclares it.
                Some(Notice::Unsubscribe(sub)) => drop(held.later.remove(&sub)),
                Some(Notice::Rearm | Notice::Early(_)) => {}
            },
            () = sleep_until_some(due) => shared.offer(Arrival::Fire),
        }
    }
    Ok(())
}

/// The publisher of one topic.
async fn publisher(
    session: &zenoh::Session,
    run: &str,
    topic: Topic,
) -> Result<zenoh::pubsub::Publisher<'static>, ShellError> {
    // Drop, not Block: a frozen peer must not stall this process; the
    // protocol re-sends what is lost. Not express: an express message
    // takes a batch of its own, and a link's queue holds 2 (Zenoh's
    // default), so the burst a router passes to the world in a tick (a
    // Move from each drone) overflowed it and was dropped: 100 drones ran
    // at 2.5 ticks/s through a router against 33 with batching, which
    // costs nothing when the link is idle (a batch goes out at once then).
    // A declared key travels as a number, and Zenoh routes it by its
    // cached route instead of matching the key against every subscription.
    let key = session.declare_keyexpr(keys::of_topic(run, topic)).await?;
    Ok(session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Drop)
        .await?)
}

/// Sleeps until `at`, or for ever when no timer is set.
async fn sleep_until_some(at: Option<Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// One subscription, with the keys it hears declared.
struct Subscription {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    /// Dropping a declared key undeclares it.
    _heard: Vec<zenoh::key_expr::KeyExpr<'static>>,
}

/// The keys of a wildcard subscription that a fleet of `uavs` sends on.
/// Zenoh routes a sample by a cached route only when its key is a
/// resource of the session, which a wildcard subscription is not: each
/// sample was matched against every subscription, 7.7 % of a 10-UAV
/// fleet's time (BENCHMARKS). Left to matching: every UAV's orders from
/// every replica (a live view's thousands of keys, heard a few times a
/// second), and the relayed telemetry every drone subscribes to and hears
/// only while no base is up (N keys in each of N drones: the start-up of
/// 512 UAVs took 7 s with them, 5 s without).
fn heard_topics(sub: Sub, uavs: u16) -> Vec<Topic> {
    let each = |t: fn(UavId) -> Topic| UavId::fleet(uavs).map(t).collect();
    match sub {
        Sub::One(_) | Sub::Orders | Sub::Relayed => Vec::new(),
        Sub::Moves => each(Topic::Move),
        Sub::Telemetry => each(Topic::Telemetry),
        Sub::OrdersOf(i) => (0..MAX_BASES).map(|k| Topic::Orders(i, k)).collect(),
        Sub::Views => vec![Topic::WorldView, Topic::BaseView],
        Sub::Recorded => vec![Topic::WorldStates, Topic::BaseStates],
    }
}

/// Declares one subscriber per subscription, whose callback hands each
/// sample to the core on Zenoh's receive thread.
async fn subscribe<H: Hosted + Send + 'static>(
    session: &zenoh::Session,
    me: &Identity,
    subs: Vec<Sub>,
    shared: &Arc<Shared<H>>,
) -> Result<Vec<Subscription>, ShellError> {
    let mut subscribers = Vec::new();
    for sub in subs {
        let mut heard = Vec::new();
        for topic in heard_topics(sub, me.uavs) {
            heard.push(
                session
                    .declare_keyexpr(keys::of_topic(&me.run, topic))
                    .await?,
            );
        }
        let shared = Arc::clone(shared);
        let run = me.run.clone();
        let s = session
            .declare_subscriber(keys::of_sub(&run, sub))
            .callback(move |s| {
                let Some(topic) = keys::topic_of(&run, s.key_expr().as_str()) else {
                    tracing::warn!(key = %s.key_expr(), "a sample on no topic of the fleet: dropped");
                    return;
                };
                shared.sample(topic, &s.payload().to_bytes());
            })
            .await?;
        subscribers.push(Subscription {
            _subscriber: s,
            _heard: heard,
        });
    }
    Ok(subscribers)
}

/// How long a stopping process waits for its Zenoh session to close.
pub const CLOSE_WAIT: Duration = Duration::from_secs(2);

/// The stop requests of a child process: stdin reaching end of file (the
/// supervisor closed it, or died), SIGINT or SIGTERM. The first resolves the
/// returned future (a clean stop); a second signal exits at once with 130,
/// and a stop still going after [`STOP_DEADLINE`] exits with 1.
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
                exit_after(STOP_DEADLINE);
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
            exit_after(STOP_DEADLINE);
            let _ = tx.try_send(());
        }
    });
    async move {
        let _ = rx.recv().await;
    }
}

/// How long a process may take to stop once asked before it exits
/// regardless: its session's close ([`CLOSE_WAIT`]), the runtime's wind-down
/// and a margin. A stop request most often means the supervisor is gone,
/// and then nobody would send the second signal that cuts a stop short.
/// Later than `launch`'s own ladder (SIGTERM at 3 s, SIGKILL at 5 s), which
/// stays in charge while it is alive.
pub const STOP_DEADLINE: Duration = Duration::from_secs(6);

/// Exits the process with 1 if it is still running `grace` after the first
/// call; armed where a request is seen, so that a process busy elsewhere
/// (opening its session, say) is bounded too. The core's files are written
/// when it finishes, before the session closes; what a process that stalls
/// later loses is its [`ExitLine`].
fn exit_after(grace: Duration) {
    static ARMED: std::sync::Once = std::sync::Once::new();
    ARMED.call_once(|| {
        let spawned = std::thread::Builder::new()
            .name("stop-deadline".into())
            .spawn(move || {
                std::thread::sleep(grace);
                tracing::error!("still running {grace:?} after the stop request: exiting");
                std::process::exit(1);
            });
        if let Err(e) = spawned {
            tracing::error!(error = %e, "cannot bound the stop");
        }
    });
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
pub fn run_blocking<N: Node + std::fmt::Debug + Send + 'static>(
    node: N,
    cfg: &ShellConfig,
    watch_stdin: bool,
    role: &str,
) -> (N, Result<(), ShellError>)
where
    N::Timer: Send,
{
    // One worker: the shell's task, its timers and the token forwarder;
    // samples are handled on Zenoh's own thread.
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return (node, Err(ShellError::Zenoh(Box::new(e)))),
    };
    let (host, r) = rt.block_on(async {
        let stop = stop_requests(watch_stdin);
        run_node(Host::new(node), cfg, stop).await
    });
    // Zenoh's threads are not waited for: a runtime that will not wind
    // down must not keep a stopped process alive.
    rt.shutdown_timeout(Duration::from_millis(500));
    let traffic = r.as_ref().copied().unwrap_or_default();
    let line =
        serde_json::to_string(&ExitLine::new(role, host.malformed(), traffic)).unwrap_or_default();
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
    (host.node, r.map(|_| ()))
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
    use messages::node::{Peer, Watch};

    #[tokio::test]
    async fn a_drone_announces_on_a_bases_token_not_on_the_worlds() {
        let (tx, mut rx) = mpsc::unbounded_channel();
        let mut never = std::pin::pin!(std::future::pending::<()>());
        tx.send(Notice::Early(Some((Peer::World, true)))).unwrap();
        tx.send(Notice::Early(Some((Peer::Base(1), false))))
            .unwrap();
        // Only the world, and a base going: still waiting.
        let wait = wait_to_announce(Watch::Base, &mut rx, never.as_mut());
        let r = tokio::time::timeout(Duration::from_millis(300), wait).await;
        assert!(r.is_err(), "announced without a base");
        tx.send(Notice::Early(Some((Peer::Base(1), true)))).unwrap();
        tx.send(Notice::Early(Some((Peer::World, false)))).unwrap();
        let stop = wait_to_announce(Watch::Base, &mut rx, never.as_mut()).await;
        assert!(!stop);
        // It stopped reading at the base's token.
        assert!(matches!(
            rx.try_recv(),
            Ok(Notice::Early(Some((Peer::World, false))))
        ));
    }

    /// The test runs itself again as a process whose stop stalls.
    #[test]
    fn a_stop_that_stalls_past_its_grace_exits_with_1() {
        const ME: &str = "shell::tests::a_stop_that_stalls_past_its_grace_exits_with_1";
        if std::env::var_os("FLEET_STALLED_STOP").is_some() {
            exit_after(Duration::from_millis(100));
            std::thread::sleep(Duration::from_secs(60));
            panic!("the stalled stop was not cut short");
        }
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", ME, "--test-threads", "1"])
            .env("FLEET_STALLED_STOP", "1")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert_eq!(status.code(), Some(1), "{status}");
    }

    #[tokio::test]
    async fn a_drone_started_mid_run_announces_on_its_first_sample() {
        let (tx, mut rx) = mpsc::unbounded_channel();
        let mut never = std::pin::pin!(std::future::pending::<()>());
        tx.send(Notice::Early(None)).unwrap();
        assert!(!wait_to_announce(Watch::Base, &mut rx, never.as_mut()).await);
    }

    /// Every topic a fleet of 5 sends on (the bases' eight replicas).
    fn fleet_topics() -> Vec<Topic> {
        let mut all = Topic::FLEET_WIDE.to_vec();
        for i in UavId::fleet(5) {
            all.extend([
                Topic::UavTick(i),
                Topic::Move(i),
                Topic::Telemetry(i),
                Topic::Relayed(i),
            ]);
            all.extend((0..MAX_BASES).map(|k| Topic::Orders(i, k)));
        }
        all
    }

    #[test]
    fn a_wildcard_subscription_declares_the_keys_it_hears() {
        let all = fleet_topics();
        let subs = [
            Sub::Moves,
            Sub::Telemetry,
            Sub::OrdersOf(UavId(2)),
            Sub::Views,
            Sub::Recorded,
        ];
        for sub in subs {
            let by_key = |t: &Topic| {
                crate::net::acl::covers(&keys::of_sub("r", sub), &keys::of_topic("r", *t))
            };
            let want: Vec<Topic> = all.iter().copied().filter(by_key).collect();
            assert_eq!(heard_topics(sub, 5), want, "{sub:?}");
        }
        // One key is its own resource; the rest are left to matching.
        assert!(heard_topics(Sub::One(Topic::Tick), 5).is_empty());
        assert!(heard_topics(Sub::Orders, 5).is_empty());
        assert!(heard_topics(Sub::Relayed, 5).is_empty());
        assert_eq!(heard_topics(Sub::Moves, 1024).len(), 1024);
    }

    #[tokio::test]
    async fn a_stop_while_waiting_to_announce_is_handed_on() {
        let (_tx, mut rx) = mpsc::unbounded_channel();
        let mut now = std::pin::pin!(std::future::ready(()));
        assert!(wait_to_announce(Watch::Base, &mut rx, now.as_mut()).await);
    }
}
