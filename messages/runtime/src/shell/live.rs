//! The core as the shell shares it between threads: behind one lock, and
//! handed each arrival on the thread it arrives on. A sample is handled on
//! Zenoh's receive thread, in its callback, and what the core sends is put
//! from there too: in a lockstep tick every message is a hop, and a hop to
//! the shell's own thread and back cost two thread switches per sample
//! (BENCHMARKS, "Where a 10-UAV lockstep tick goes"). Timers, tokens and
//! stop requests come from the shell's task, the same way.
//!
//! Whoever holds the lock handles everything queued before letting it go,
//! and an arrival that finds the lock taken is queued for the holder: so
//! no thread waits on another's core work, and a sample that arrives
//! while the core is sending (a subscriber in the same session) is handled
//! after, not inside, the event that sent it. Arrivals are handled in the
//! order they were queued.
//!
//! What needs `.await` (declaring a publisher or a subscriber) is asked of
//! the shell's task with a [`Notice`]; meanwhile a message on a topic with
//! no publisher yet is put through the session.

use super::{ShellError, Traffic};
use crate::net::keys;
use messages::node::{Effect, Hosted, Msg, Peer, Sub, Topic, VIEW_EVERY};
use std::collections::{HashMap, HashSet, VecDeque};
use std::io::Write;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::Wait;
use zenoh::qos::CongestionControl;

/// What reaches the core, in the order it came.
pub(super) enum Arrival {
    Sample(Topic, Vec<u8>),
    Peer(Peer, bool),
    /// The earliest timer may be due.
    Fire,
    Stop,
    /// The publisher the shell's task declared for a topic the core sent on.
    Publisher(Topic, zenoh::pubsub::Publisher<'static>),
}

/// What the core's side asks of the shell's task.
pub(super) enum Notice {
    /// Before the core starts: a sample came (`None`) or a watched token
    /// changed.
    Early(Option<(Peer, bool)>),
    /// The earliest timer is now earlier than the one the task sleeps for.
    Rearm,
    Declare(Topic),
    Subscribe(Sub),
    Unsubscribe(Sub),
    Finished,
    /// A trace or log file could not be written: the process stops.
    Failed(ShellError),
    /// The core panicked (on whichever thread): the shell's task panics
    /// with it, as it would have had the core run there.
    Panicked(Box<dyn std::any::Any + Send>),
    /// The liveliness subscriber ended: the session is gone.
    SessionGone,
}

/// When the earliest timer is due, and the deadline the shell's task
/// sleeps for: only a timer earlier than that one wakes the task.
#[derive(Debug, Default)]
struct Timing {
    due: Option<Duration>,
    armed: Option<Duration>,
}

/// `a` is a deadline before `b` (no deadline is the latest).
fn earlier(a: Option<Duration>, b: Option<Duration>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a < b,
        (Some(_), None) => true,
        (None, _) => false,
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Nothing panics while holding these: the core's work is caught.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The core, its queue of arrivals and its timer, shared by every thread
/// that hands it something.
pub(super) struct Shared<H> {
    core: Mutex<Option<Live<H>>>,
    inbox: Mutex<VecDeque<Arrival>>,
    /// Set once the core has started: until then arrivals are only queued.
    running: AtomicBool,
    timing: Mutex<Timing>,
    notices: mpsc::UnboundedSender<Notice>,
    /// The core's clock starts with it.
    started: OnceLock<Instant>,
}

impl<H: Hosted> Shared<H> {
    pub fn new(live: Live<H>, notices: mpsc::UnboundedSender<Notice>) -> Shared<H> {
        Shared {
            core: Mutex::new(Some(live)),
            inbox: Mutex::new(VecDeque::new()),
            running: AtomicBool::new(false),
            timing: Mutex::new(Timing::default()),
            notices,
            started: OnceLock::new(),
        }
    }

    pub fn notices(&self) -> &mpsc::UnboundedSender<Notice> {
        &self.notices
    }

    /// When the core's clock started (once it has).
    pub fn started(&self) -> Option<Instant> {
        self.started.get().copied()
    }

    fn now(&self) -> Duration {
        self.started.get().map_or(Duration::ZERO, Instant::elapsed)
    }

    /// Starts the core (and hands it a stop asked for before), then
    /// everything that arrived meanwhile, in order.
    pub fn start(&self, stop: bool) {
        let mut core = lock(&self.core);
        self.started.get_or_init(Instant::now);
        let now = self.now();
        if let Some(live) = core.as_mut() {
            let notices = &self.notices;
            let started = std::panic::catch_unwind(AssertUnwindSafe(|| {
                live.host.start(now, &mut live.fx);
                if stop {
                    live.host.stop(now, &mut live.fx);
                }
                live.carry_out(now, notices);
            }));
            if let Err(p) = started {
                live.panicked(p, notices);
            }
        }
        self.running.store(true, Ordering::SeqCst);
        self.work(&mut core, None);
        drop(core);
        self.drain();
    }

    /// A sample from Zenoh's receive thread: handled at once if the core is
    /// free (its bytes borrowed), else queued for whoever holds it.
    pub fn sample(&self, topic: Topic, bytes: &[u8]) {
        if self.running.load(Ordering::SeqCst) {
            if let Ok(mut core) = self.core.try_lock() {
                self.work(&mut core, Some((topic, bytes)));
                drop(core);
                self.drain();
                return;
            }
        }
        self.offer(Arrival::Sample(topic, bytes.to_vec()));
    }

    /// Queues an arrival and, once the core runs, handles the queue unless
    /// another thread is doing so.
    pub fn offer(&self, a: Arrival) {
        let early = match &a {
            Arrival::Sample(..) => Some(None),
            Arrival::Peer(p, present) => Some(Some((*p, *present))),
            _ => None,
        };
        lock(&self.inbox).push_back(a);
        // Queued before reading `running`: if the core is not running yet,
        // its start (which sets `running`, then handles the queue) finds it.
        if self.running.load(Ordering::SeqCst) {
            self.drain();
        } else if let Some(e) = early {
            let _ = self.notices.send(Notice::Early(e));
        }
    }

    /// Handles the queue while the lock is free and the queue is not
    /// empty: an arrival queued while another thread held the lock is
    /// seen by that thread's check, after it let the lock go.
    fn drain(&self) {
        while !lock(&self.inbox).is_empty() {
            let Ok(mut core) = self.core.try_lock() else {
                return;
            };
            self.work(&mut core, None);
        }
    }

    /// With the core's lock held: the queue, then `sample`, then what was
    /// queued meanwhile; then the timer the shell's task must sleep for.
    fn work(&self, core: &mut Option<Live<H>>, sample: Option<(Topic, &[u8])>) {
        let Some(live) = core.as_mut() else {
            lock(&self.inbox).clear();
            return;
        };
        let notices = &self.notices;
        let worked = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let pending = |live: &mut Live<H>| {
                loop {
                    let next = lock(&self.inbox).pop_front();
                    let Some(a) = next else { break };
                    live.handle(self.now(), a, notices);
                }
            };
            pending(live);
            if let Some((topic, bytes)) = sample {
                live.sample(self.now(), topic, bytes, notices);
                pending(live);
            }
        }));
        if let Err(p) = worked {
            live.panicked(p, notices);
        }
        let due = if live.finished { None } else { live.host.due() };
        let mut t = lock(&self.timing);
        t.due = due;
        if earlier(due, t.armed) {
            t.armed = due;
            let _ = notices.send(Notice::Rearm);
        }
    }

    /// The deadline the shell's task sleeps for next: the earliest timer.
    pub fn arm(&self) -> Option<Duration> {
        let mut t = lock(&self.timing);
        t.armed = t.due;
        t.armed
    }

    /// The core, taken back once the shell is done with it.
    pub fn take(&self) -> Option<Live<H>> {
        self.running.store(false, Ordering::SeqCst);
        lock(&self.core).take()
    }
}

/// A core and where its effects go: Zenoh puts, stdout, the trace,
/// appended files.
pub(super) struct Live<H> {
    pub host: H,
    fx: Vec<Effect>,
    session: zenoh::Session,
    run: String,
    /// One publisher per topic, declared by the shell's task on first use.
    publishers: HashMap<Topic, zenoh::pubsub::Publisher<'static>>,
    declaring: HashSet<Topic>,
    appends: HashMap<PathBuf, std::fs::File>,
    trace: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    /// What it put and heard.
    pub traffic: Traffic,
    next_view: Duration,
    finished: bool,
}

impl<H: Hosted> Live<H> {
    pub fn new(
        host: H,
        session: zenoh::Session,
        run: &str,
        trace: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    ) -> Live<H> {
        Live {
            host,
            fx: Vec::with_capacity(256),
            session,
            run: run.to_string(),
            publishers: HashMap::new(),
            declaring: HashSet::new(),
            appends: HashMap::new(),
            trace,
            traffic: Traffic::default(),
            next_view: Duration::ZERO,
            finished: false,
        }
    }

    /// Flushes the trace; the core and its counts, with Zenoh's handles
    /// let go (before the session closes).
    pub fn finish(mut self) -> (H, Traffic, Result<(), ShellError>) {
        self.publishers.clear();
        let flushed = match self.trace.as_mut() {
            Some((w, path)) => w.flush().map_err(|source| ShellError::Trace {
                path: path.clone(),
                source,
            }),
            None => Ok(()),
        };
        (self.host, self.traffic, flushed)
    }

    fn panicked(
        &mut self,
        p: Box<dyn std::any::Any + Send>,
        notices: &mpsc::UnboundedSender<Notice>,
    ) {
        self.finished = true;
        let _ = notices.send(Notice::Panicked(p));
    }

    fn handle(&mut self, now: Duration, a: Arrival, notices: &mpsc::UnboundedSender<Notice>) {
        if self.finished {
            return;
        }
        match a {
            Arrival::Sample(topic, bytes) => return self.sample(now, topic, &bytes, notices),
            Arrival::Peer(peer, present) => self.host.peer(now, peer, present, &mut self.fx),
            // A timer set later meanwhile is not due yet.
            Arrival::Fire => {
                if self.host.due().is_some_and(|at| at <= now) {
                    self.host.fire(now, &mut self.fx);
                }
            }
            Arrival::Stop => self.host.stop(now, &mut self.fx),
            Arrival::Publisher(topic, p) => {
                self.declaring.remove(&topic);
                self.publishers.insert(topic, p);
                return;
            }
        }
        self.carry_out(now, notices);
    }

    fn sample(
        &mut self,
        now: Duration,
        topic: Topic,
        bytes: &[u8],
        notices: &mpsc::UnboundedSender<Notice>,
    ) {
        if self.finished {
            return;
        }
        self.traffic.received += 1;
        self.traffic.received_bytes += bytes.len() as u64;
        if let Err(e) = self.host.bytes(now, topic, bytes, &mut self.fx) {
            tracing::warn!(%topic, error = %e, "malformed sample: dropped");
        }
        self.carry_out(now, notices);
    }

    /// Carries out the effects in order, right after the event that made
    /// them (with the live view's sample when one is due).
    fn carry_out(&mut self, now: Duration, notices: &mpsc::UnboundedSender<Notice>) {
        let finishing = self.fx.contains(&Effect::Finish);
        if now >= self.next_view || finishing {
            self.next_view = now + VIEW_EVERY;
            if let Some(msg) = self.host.view() {
                self.fx.push(Effect::Send(msg));
            }
        }
        let mut fx = std::mem::take(&mut self.fx);
        for e in fx.drain(..) {
            let done = match e {
                Effect::Send(msg) => {
                    self.put(&msg, notices);
                    Ok(())
                }
                Effect::Stdout(line) => {
                    let mut o = std::io::stdout().lock();
                    // A supervisor that went away is no reason to crash.
                    let _ = writeln!(o, "{line}").and_then(|()| o.flush());
                    Ok(())
                }
                Effect::Trace(text) => match self.trace.as_mut() {
                    Some((w, path)) => {
                        w.write_all(text.as_bytes())
                            .map_err(|source| ShellError::Trace {
                                path: path.clone(),
                                source,
                            })
                    }
                    None => Ok(()),
                },
                Effect::Finish => {
                    self.finished = true;
                    let _ = notices.send(Notice::Finished);
                    Ok(())
                }
                Effect::Append { path, bytes } => self.append(path, &bytes),
                Effect::Subscribe(sub) => {
                    let _ = notices.send(Notice::Subscribe(sub));
                    Ok(())
                }
                Effect::Unsubscribe(sub) => {
                    let _ = notices.send(Notice::Unsubscribe(sub));
                    Ok(())
                }
            };
            if let Err(e) = done {
                self.finished = true;
                let _ = notices.send(Notice::Failed(e));
                break;
            }
        }
        self.fx = fx;
    }

    fn put(&mut self, msg: &Msg, notices: &mpsc::UnboundedSender<Notice>) {
        let topic = msg.topic();
        let bytes = msg.encode();
        self.traffic.sent += 1;
        self.traffic.sent_bytes += bytes.len() as u64;
        let put = match self.publishers.get(&topic) {
            Some(p) => p.put(bytes).wait(),
            None => {
                if self.declaring.insert(topic) {
                    let _ = notices.send(Notice::Declare(topic));
                }
                self.session
                    .put(keys::of_topic(&self.run, topic), bytes)
                    .congestion_control(CongestionControl::Drop)
                    .wait()
            }
        };
        if let Err(e) = put {
            tracing::warn!(%topic, error = %e, "put failed");
        }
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

#[cfg(test)]
mod tests {
    use super::earlier;
    use std::time::Duration;

    #[test]
    fn only_an_earlier_deadline_rearms() {
        let s = |ms| Some(Duration::from_millis(ms));
        assert!(earlier(s(1), s(2)));
        assert!(earlier(s(1), None));
        assert!(!earlier(s(2), s(2)));
        assert!(!earlier(s(3), s(2)));
        assert!(!earlier(None, s(2)));
        assert!(!earlier(None, None));
    }
}
