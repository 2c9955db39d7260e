//! What the misbehaving fixture binaries (`garbage`, `replay`) share: the
//! fleet they join, and a plain Zenoh session in it.
//!
//! They are foreign peers, not fleet processes: they put bytes on key
//! strings (malformed, forged, recorded), which the fleet's typed shell
//! (`fleet_runtime::shell`) never sends, and hold a token no fleet process
//! declares. So they run no core: each binary reads its subscriptions in
//! its own small loop over a [`Joined`] session, and [`run`] gives them the
//! fleet processes' stop requests, exit line and exit codes.

use fleet_runtime::net::acl::Role;
use fleet_runtime::net::config::{Identity, ZenohArgs, zenoh_config};
use fleet_runtime::net::keys;
use fleet_runtime::shell::{CLOSE_WAIT, ExitLine, ShellError, stop_requests};
use messages::node::{Malformed, Msg, Topic};
use messages::wire::world_to_all::WorldTick;
use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::future::Future;
use std::io::Write;
use std::pin::Pin;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

/// Samples waiting for a fixture's loop: several ticks' traffic of a
/// 256-UAV fleet. When full, a sample is dropped (counted, logged).
const EVENT_CAPACITY: usize = 8192;

/// The fleet a fixture joins.
#[derive(Debug, clap::Args)]
pub struct FleetArgs {
    #[arg(long)]
    pub run: String,
    #[arg(long)]
    pub uavs: u16,
    /// Stop when stdin closes (as the fleet's processes do).
    #[arg(long)]
    pub watch_stdin: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// The liveliness token of fixture `name` in run `run`: a key under the
/// run's, which no fleet process declares.
pub fn token(run: &str, name: &str) -> String {
    format!("{}/{name}", keys::everything(run).trim_end_matches("/**"))
}

/// The frames a fixture of `role` may hear: a UAV's own part of each
/// frame, the whole frame for any other role.
pub fn frame_topic(role: Role) -> Topic {
    match role {
        Role::Uav(id) => Topic::UavTick(id),
        _ => Topic::Tick,
    }
}

/// The frame a sample on `topic` carries, if it decodes. A UAV's part
/// reads as a frame that holds that UAV only, with no fire.
pub fn frame(topic: Topic, bytes: &[u8]) -> Option<Arc<WorldTick>> {
    match Msg::decode(topic, bytes) {
        Ok(Msg::Frame(f)) => Some(f),
        Ok(Msg::UavTick(t)) => Some(Arc::new(WorldTick {
            wire_version: t.wire_version,
            tick: t.tick,
            uavs: vec![t.sense],
            burning: Vec::new(),
            fuel: 0,
            done: t.done,
        })),
        _ => None,
    }
}

/// One line for the supervisor on stdout.
pub fn say(line: &str) {
    let mut o = std::io::stdout().lock();
    // A supervisor that went away is no reason to crash.
    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
}

/// What [`Joined::next`] hands a fixture.
#[derive(Debug)]
pub enum Heard {
    /// A sample on one of its subscriptions.
    Sample { key: String, bytes: Vec<u8> },
    /// Stdin closed, SIGINT or SIGTERM: say what it did, and stop.
    Stop,
    /// Every subscriber is gone (the session closed): stop.
    Gone,
}

/// A fixture's session in its fleet: its subscribers feeding one channel,
/// one publisher per key it puts on, its token, and its stop requests.
pub struct Joined {
    session: zenoh::Session,
    rx: mpsc::Receiver<(String, Vec<u8>)>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    watch: zenoh::pubsub::Subscriber<()>,
    token: zenoh::liveliness::LivelinessToken,
    /// Declared on first use and reused, as the fleet's processes do.
    publishers: HashMap<String, zenoh::pubsub::Publisher<'static>>,
    stop: Pin<Box<dyn Future<Output = ()>>>,
    stopped: bool,
}

impl std::fmt::Debug for Joined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Joined")
            .field("publishers", &self.publishers.len())
            .field("stopped", &self.stopped)
            .finish_non_exhaustive()
    }
}

impl Joined {
    /// Joins `fleet` as `identity`, subscribed to `subscriptions`, holding
    /// fixture `name`'s token. Must be called inside a tokio runtime.
    pub async fn open(
        fleet: &FleetArgs,
        identity: &Identity,
        name: &str,
        subscriptions: &[String],
    ) -> Result<Joined, ShellError> {
        // First, as the fleet's processes do: a signal during start-up is
        // a stop request too, not the default handler's death.
        let stop = Box::pin(stop_requests(fleet.watch_stdin));
        let session = zenoh::open(zenoh_config(&fleet.zenoh, identity)?).await?;
        let (tx, rx) = mpsc::channel(EVENT_CAPACITY);
        let dropped = Arc::new(AtomicU64::new(0));
        let mut subscribers = Vec::new();
        for key in subscriptions {
            let tx = tx.clone();
            let dropped = Arc::clone(&dropped);
            // The callback runs on Zenoh's receive thread and must not
            // block it: a full channel drops the sample (the fleet re-sends).
            let s = session
                .declare_subscriber(key.clone())
                .callback(move |s| {
                    let got = (
                        s.key_expr().as_str().to_string(),
                        s.payload().to_bytes().into_owned(),
                    );
                    if let Err(mpsc::error::TrySendError::Full(_)) = tx.try_send(got) {
                        let n = dropped.fetch_add(1, Ordering::Relaxed) + 1;
                        tracing::warn!(dropped = n, "event queue full: sample dropped");
                    }
                })
                .await?;
            subscribers.push(s);
        }
        // The world's token is watched (and ignored) as when the fixtures
        // ran in the fleet's shell: what the fleet's access control sees of
        // them stays the same.
        let watch = session
            .liveliness()
            .declare_subscriber(keys::alive_world(&fleet.run))
            .history(true)
            .callback(|_| {})
            .await?;
        // Declared last: a peer that sees the token knows our subscribers exist.
        let token = session
            .liveliness()
            .declare_token(token(&fleet.run, name))
            .await?;
        Ok(Joined {
            session,
            rx,
            subscribers,
            watch,
            token,
            publishers: HashMap::new(),
            stop,
            stopped: false,
        })
    }

    /// The next sample, or the first stop request (which wins a tie).
    pub async fn next(&mut self) -> Heard {
        tokio::select! {
            biased;
            () = &mut self.stop, if !self.stopped => {
                self.stopped = true;
                Heard::Stop
            }
            got = self.rx.recv() => match got {
                Some((key, bytes)) => Heard::Sample { key, bytes },
                None => Heard::Gone,
            },
        }
    }

    /// Puts `bytes` on `key`, best effort.
    pub async fn put(&mut self, key: String, bytes: Vec<u8>) -> Result<(), ShellError> {
        let p = match self.publishers.entry(key) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => {
                // Drop, not Block: a frozen peer must not stall the fixture.
                let p = self
                    .session
                    .declare_publisher(e.key().clone())
                    .congestion_control(CongestionControl::Drop)
                    .express(true)
                    .await?;
                e.insert(p)
            }
        };
        if let Err(e) = p.put(bytes).await {
            tracing::warn!(key = %p.key_expr(), error = %e, "put failed");
        }
        Ok(())
    }

    /// Undeclares everything and closes the session, for at most
    /// [`CLOSE_WAIT`].
    pub async fn close(self) -> Result<(), ShellError> {
        let Joined {
            session,
            subscribers,
            watch,
            token,
            publishers,
            ..
        } = self;
        drop(watch);
        drop(subscribers);
        drop(publishers);
        drop(token);
        // Zenoh's close waits (10 s) to say goodbye over every link, and
        // blocks the thread it runs on: it runs as a task on the runtime's
        // worker, and this future stops waiting for it after `CLOSE_WAIT`.
        let closing = tokio::spawn(async move { session.close().await });
        match tokio::time::timeout(CLOSE_WAIT, closing).await {
            Ok(Ok(r)) => r?,
            Ok(Err(e)) => tracing::warn!(error = %e, "closing the Zenoh session failed"),
            Err(_) => {
                tracing::warn!("the Zenoh session did not close within {CLOSE_WAIT:?}: leaving");
            }
        }
        Ok(())
    }
}

/// The puts of one frame, in order: (key, bytes).
pub type Puts = Vec<(String, Vec<u8>)>;

/// What a fixture does with what it hears; [`drive`] runs it.
pub trait Fixture {
    /// Its name: its token's last part, its exit line's role.
    const NAME: &'static str;
    /// The keys it listens to besides the frames ([`frame_topic`]).
    fn subscriptions(&self) -> Vec<String> {
        Vec::new()
    }
    /// A frame that is not the run's last: what it puts in answer.
    fn on_frame(&mut self, f: &WorldTick, out: &mut Puts);
    /// A sample on a key other than the frames'.
    fn on_sample(&mut self, _key: &str, _bytes: &[u8]) {}
    /// What it says when it stops (at the last frame, or asked to).
    fn summary(&mut self) -> String;
}

/// Joins `fleet` as `identity` and runs `fx` until the run's last frame
/// or a stop request.
pub async fn drive<F: Fixture>(
    mut fx: F,
    fleet: &FleetArgs,
    identity: Identity,
) -> Result<(), ShellError> {
    let topic = frame_topic(identity.role);
    let tick = keys::of_topic(&fleet.run, topic);
    let mut subscriptions = fx.subscriptions();
    subscriptions.push(tick.clone());
    let mut joined = Joined::open(fleet, &identity, F::NAME, &subscriptions).await?;
    let mut out = Puts::new();
    loop {
        match joined.next().await {
            Heard::Sample { key, bytes } if key == tick => {
                let Some(f) = frame(topic, &bytes) else {
                    continue;
                };
                if f.done {
                    say(&fx.summary());
                    break;
                }
                fx.on_frame(&f, &mut out);
                for (key, bytes) in out.drain(..) {
                    joined.put(key, bytes).await?;
                }
            }
            Heard::Sample { key, bytes } => fx.on_sample(&key, &bytes),
            Heard::Stop => {
                say(&fx.summary());
                break;
            }
            Heard::Gone => break,
        }
    }
    joined.close().await
}

/// Runs fixture `name` (`fixture`, which opens its [`Joined`] session) on
/// a one-worker tokio runtime to its end, then writes the fleet
/// processes' exit line: exit 0, or 2 with one line on stderr saying why.
pub fn run(name: &str, fixture: impl Future<Output = Result<(), ShellError>>) -> ExitCode {
    // One worker: the session's close runs on it while `block_on` waits.
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("{name}: {}", ShellError::Zenoh(Box::new(e)));
            return ExitCode::from(2);
        }
    };
    let r = rt.block_on(fixture);
    // Zenoh's threads are not waited for: a runtime that will not wind
    // down must not keep a stopped fixture alive.
    rt.shutdown_timeout(Duration::from_millis(500));
    // It decodes only frames, and counts nothing it drops.
    let exit = ExitLine::new(name, &Malformed::default(), Default::default());
    say(&serde_json::to_string(&exit).unwrap_or_default());
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(2)
        }
    }
}
