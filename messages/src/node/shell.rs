//! The one async shell of the fleet's processes (feature `net`): it runs a
//! [`Node`] core over a Zenoh session.
//!
//! Why one shell in `messages` and not three copies: the three process
//! binaries differ only in their core; what turns Zenoh samples into
//! [`Event`]s and [`Command`]s into puts is the same code, and it already
//! needs this crate's `net` feature (Zenoh, which brings tokio). Keeping it
//! here keeps each process's `run` a few lines (docs/fleet.md).
//!
//! How it works: one task owns the core and reads one bounded channel of
//! events, fed by the subscribers' callbacks (samples) and a forwarding
//! task (liveliness, in a `JoinSet`), plus the core's one timer and the
//! stop future, in one `select!`. No state is
//! shared between tasks. Commands run in order, right after the event that
//! made them: a put on a publisher declared once per key and reused.

use crate::net::acl::Role;
use crate::net::config::{ConfigError, Identity, ZenohArgs, zenoh_config};
use crate::node::{ANNOUNCE_WAIT, Command, Event, Node, VIEW_EVERY};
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
    /// Where [`Command::Trace`] text goes (ignored when `None`).
    pub trace: Option<PathBuf>,
}

impl ShellConfig {
    /// The shell of a fleet process playing `role` in the fleet its flags
    /// `process` name, on the Zenoh flags `zenoh`; no trace.
    pub fn of_process(
        zenoh: &ZenohArgs,
        role: Role,
        process: &crate::node::process::ProcessArgs,
    ) -> ShellConfig {
        ShellConfig {
            zenoh: zenoh.clone(),
            identity: Identity::new(role, &process.run, process.uavs),
            trace: None,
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

/// Runs `node` until it finishes. `shutdown` resolving is handed to the core
/// as one [`Event::StopRequested`]; the core decides when to finish.
pub async fn run_node<N: Node>(
    node: &mut N,
    cfg: &ShellConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ShellError> {
    let mut trace = match &cfg.trace {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|source| ShellError::Trace {
                path: path.clone(),
                source,
            })?,
        )),
        None => None,
    };
    let session = zenoh::open(zenoh_config(&cfg.zenoh, &cfg.identity)?).await?;
    // Who sends: the forwarding tasks below; who receives: this task. It
    // closes when every forwarder has ended (the session closed).
    let (tx, mut rx) = mpsc::channel::<Event>(EVENT_CAPACITY);
    // Samples go straight from Zenoh's receive thread into the channel (one
    // hop fewer than a forwarding task: the lockstep tick is a chain of such
    // hops). The callback must not block Zenoh's thread, so a full channel
    // drops the sample, counted and logged: the protocol re-sends it.
    let dropped = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let mut subscribers = Vec::new();
    for key in node.subscriptions() {
        let tx = tx.clone();
        let dropped = std::sync::Arc::clone(&dropped);
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                let ev = Event::Sample {
                    key: s.key_expr().as_str().to_string(),
                    bytes: s.payload().to_bytes().into_owned(),
                };
                if let Err(mpsc::error::TrySendError::Full(_)) = tx.try_send(ev) {
                    let n = dropped.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    tracing::warn!(dropped = n, "event queue full: sample dropped");
                }
            })
            .await?;
        subscribers.push(sub);
    }
    // Liveliness changes are rare and never re-sent: they go through a
    // forwarding task that waits for room instead of dropping. Aborted when
    // the core finishes.
    let mut forwarders = JoinSet::new();
    let live = session
        .liveliness()
        .declare_subscriber(node.liveliness())
        .history(true)
        .await?;
    let announce_after = node.announce_after();
    let (seen_tx, mut seen) = tokio::sync::watch::channel(false);
    {
        let tx = tx.clone();
        let wanted = announce_after.clone();
        forwarders.spawn(async move {
            while let Ok(s) = live.recv_async().await {
                let key = s.key_expr().as_str().to_string();
                let present = s.kind() == zenoh::sample::SampleKind::Put;
                if present && wanted.as_ref() == Some(&key) {
                    seen_tx.send_replace(true);
                }
                if tx.send(Event::Liveliness { key, present }).await.is_err() {
                    break;
                }
            }
        });
    }
    drop(tx);
    tokio::pin!(shutdown);
    // A stop asked for while waiting to announce is handed on first thing.
    let mut stop_sent = false;
    if let Some(key) = &announce_after {
        tokio::select! {
            r = tokio::time::timeout(ANNOUNCE_WAIT, seen.wait_for(|s| *s)) => {
                if r.is_err() {
                    tracing::warn!(%key, wait_s = ANNOUNCE_WAIT.as_secs(), "not seen: announcing anyway");
                }
            }
            () = &mut shutdown => stop_sent = true,
        }
    }
    // Declared last: a peer that sees the token knows our subscribers exist.
    let token = session.liveliness().declare_token(node.token()).await?;

    let started = Instant::now();
    let mut publishers: HashMap<String, zenoh::pubsub::Publisher<'static>> = HashMap::new();
    let mut appends: HashMap<PathBuf, std::fs::File> = HashMap::new();
    let mut out = Vec::with_capacity(256);
    let mut timer: Option<Instant> = None;
    let mut stop_early = stop_sent;
    let mut finished = false;
    let mut ev = Some(Event::Start);
    let mut next_view = Duration::ZERO;
    let stdout = std::io::stdout();
    loop {
        let event = match ev.take() {
            Some(e) => e,
            None if stop_early => {
                stop_early = false;
                Event::StopRequested
            }
            None => {
                let due = timer.unwrap_or_else(|| started + Duration::from_secs(86_400 * 365));
                tokio::select! {
                    biased;
                    () = &mut shutdown, if !stop_sent => {
                        stop_sent = true;
                        Event::StopRequested
                    }
                    got = rx.recv() => match got {
                        Some(e) => e,
                        // Every sender is gone: the session is gone.
                        None => break,
                    },
                    () = tokio::time::sleep_until(due), if timer.is_some() => {
                        timer = None;
                        Event::Timer
                    }
                }
            }
        };
        node.on_event(started.elapsed(), event, &mut out);
        if started.elapsed() >= next_view || out.contains(&Command::Finish) {
            next_view = started.elapsed() + VIEW_EVERY;
            if let Some((key, bytes)) = node.view() {
                out.push(Command::Publish { key, bytes });
            }
        }
        for c in out.drain(..) {
            match c {
                Command::Publish { key, bytes } => {
                    if !publishers.contains_key(&key) {
                        // Drop, not Block: a frozen peer must not stall this
                        // process; the protocol re-sends what is lost.
                        let p = session
                            .declare_publisher(key.clone())
                            .congestion_control(CongestionControl::Drop)
                            .express(true)
                            .await?;
                        publishers.insert(key.clone(), p);
                    }
                    if let Some(p) = publishers.get(&key) {
                        if let Err(e) = p.put(bytes).await {
                            tracing::warn!(%key, error = %e, "put failed");
                        }
                    }
                }
                Command::SetTimer { at } => timer = Some(started + at),
                Command::Stdout(line) => {
                    let mut o = stdout.lock();
                    // A supervisor that went away is no reason to crash.
                    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
                }
                Command::Trace(text) => {
                    if let (Some(w), Some(path)) = (trace.as_mut(), &cfg.trace) {
                        w.write_all(text.as_bytes())
                            .map_err(|source| ShellError::Trace {
                                path: path.clone(),
                                source,
                            })?;
                    }
                }
                Command::Finish => finished = true,
                Command::Append { path, bytes } => {
                    let err = |source| ShellError::Append {
                        path: path.clone(),
                        source,
                    };
                    if !appends.contains_key(&path) {
                        let f = std::fs::OpenOptions::new()
                            .create(true)
                            .append(true)
                            .open(&path)
                            .map_err(err)?;
                        appends.insert(path.clone(), f);
                    }
                    if let Some(f) = appends.get_mut(&path) {
                        // One write: a kill cannot leave half of it. No
                        // fsync: a killed process loses nothing the kernel
                        // has; a machine that stops may tear the last
                        // record, which the reader drops.
                        f.write_all(&bytes).map_err(err)?;
                    }
                }
            }
        }
        if finished {
            break;
        }
    }
    if let (Some(mut w), Some(path)) = (trace.take(), &cfg.trace) {
        w.flush().map_err(|source| ShellError::Trace {
            path: path.clone(),
            source,
        })?;
    }
    forwarders.abort_all();
    drop(subscribers);
    drop(publishers);
    drop(token);
    // A link that stalls must not keep a stopping process alive: Zenoh's
    // close waits (10 s) to say goodbye over every link, and a link whose
    // far end has vanished (its network namespace deleted, in `--netns`
    // mode) never answers. Close blocks the thread it runs on, so it runs
    // as a task on the runtime's worker, and this future (on the thread of
    // `block_on`) stops waiting for it after `CLOSE_WAIT`.
    let closing = tokio::spawn(async move { session.close().await });
    match tokio::time::timeout(CLOSE_WAIT, closing).await {
        Ok(Ok(r)) => r?,
        Ok(Err(e)) => tracing::warn!(error = %e, "closing the Zenoh session failed"),
        Err(_) => tracing::warn!("the Zenoh session did not close within {CLOSE_WAIT:?}: leaving"),
    }
    while forwarders.join_next().await.is_some() {}
    Ok(())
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
}

impl ExitLine {
    pub fn new(role: &str) -> ExitLine {
        ExitLine {
            role: role.into(),
            peak_rss_kb: peak_rss_kb(),
            denied: crate::net::denials::denied(),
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
/// memory (for `launch fleet --bench`) and its access-control denials.
pub fn run_blocking<N: Node>(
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
    let r = rt.block_on(async {
        let stop = stop_requests(watch_stdin);
        run_node(node, cfg, stop).await
    });
    // Zenoh's threads are not waited for: a runtime that will not wind
    // down must not keep a stopped process alive.
    rt.shutdown_timeout(Duration::from_millis(500));
    let line = serde_json::to_string(&ExitLine::new(role)).unwrap_or_default();
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
    r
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
