//! Spawning, watching and stopping the fleet's processes (STYLE 13).
//!
//! Every child gets a piped stdin that launch holds: closing it is the
//! stop request, and if launch itself dies (even by SIGKILL) the pipe
//! closes and every child stops by itself, so no orphan outlives it. The
//! stop ladder is: close stdin, wait [`STOP_GRACE`], SIGTERM, wait
//! [`TERM_GRACE`], SIGKILL; every child is reaped. [`Supervisor`]'s `Drop`
//! runs the ladder, so every way out of `launch fleet` (an error, a panic
//! unwinding) stops the fleet.
//!
//! Each child's stdout is read by one thread that forwards its lines to one
//! bounded channel, read by the supervising loop.
//!
//! The supervisor owns the run's [`Net`]: children are started in their
//! namespaces (a restart in the same one), and a [`crate::netns::Topology`]
//! is dropped, deleting the namespaces, only after every child has been
//! stopped and reaped (the `Drop` runs the ladder before the fields go).

use crate::fleet::lines::Line;
use crate::fleet::net::{self, Net};
use crate::fleet::report::Traffic;
use crate::fleet::role::{Placement, Ports, Role, Size};
use anyhow::{Context, Result};
use base_station::node::BaseLine;
use nix::sys::signal::Signal;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Zenoh's own runtimes (ZENOH_RUNTIME, a RON value) of the fleet's
/// processes: all on one thread. By default a process runs six (receive
/// on two, transmit, accept, network, application), and a sample hops
/// between them; a drone handles a few samples a tick. On one thread,
/// three pairs of runs ticked 4-19 % faster at 10 and at 256 UAVs
/// (BENCHMARKS). The routers keep Zenoh's defaults: they carry every
/// sample of their host.
pub const ONE_THREAD: &str = "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app), app: (worker_threads: 1))";
const ZENOH_RUNTIME: &str = "ZENOH_RUNTIME";

/// How long children get to stop after their stdin closes: a clean stop
/// closes a Zenoh session, well under a second.
pub const STOP_GRACE: Duration = Duration::from_secs(3);
/// How long after SIGTERM before SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_secs(2);
/// How often a stopping child is polled.
const POLL: Duration = Duration::from_millis(10);

/// Lines waiting for the supervising loop. The world writes one per tick
/// and the loop drains them every few ms; if it lags, a full channel makes
/// the reader threads wait, and then the children's stdout: nothing is lost.
const LINE_CAPACITY: usize = 4096;

/// What the supervising loop hears.
#[derive(Debug)]
pub enum Output {
    /// A line a child wrote on stdout (one of its kinds: others are
    /// skipped; the kind says who wrote it).
    Line(Line),
    /// A child (not one launch killed) exited.
    Exited(Role, ExitStatus),
}

#[derive(Debug)]
struct Proc {
    role: Role,
    generation: u32,
    child: Child,
    /// Held open for the child's life; dropping it is the stop request.
    stdin: Option<ChildStdin>,
}

impl Proc {
    /// Sends `sig` to the child (one already gone is no error).
    fn signal(&self, sig: Signal) {
        let pid = nix::unistd::Pid::from_raw(i32::try_from(self.child.id()).unwrap_or(i32::MAX));
        let _ = nix::sys::signal::kill(pid, sig);
    }
}

/// A line from a reader thread: `None` at end of file.
type Msg = (u32, Role, Option<String>);

/// The fleet's children (see the module doc).
#[derive(Debug)]
pub struct Supervisor {
    dir: PathBuf,
    placement: Placement,
    ports: Ports,
    log_dir: Option<PathBuf>,
    extra: Vec<String>,
    procs: Vec<Proc>,
    generation: u32,
    /// Who sends: one reader thread per child's stdout; who receives: the
    /// supervising loop. Never closes while the supervisor lives (it keeps
    /// a sender to clone).
    tx: SyncSender<Msg>,
    rx: Receiver<Msg>,
    readers: Vec<JoinHandle<()>>,
    peak_rss_kb: u64,
    /// Access-control denials, summed over the exit lines.
    denied: u64,
    /// What each kind of process put and heard, from the exit lines.
    traffic: Traffic,
    /// Malformed samples counted by the base / by all UAVs.
    malformed: (u64, u64),
    /// Samples the world's shells could not decode (a killed world's are
    /// lost with it).
    malformed_world: u64,
    /// The radio counts the base (uplinks) and the UAVs (downlinks) reported.
    radio_up: Option<Vec<messages::radio::LinkStats>>,
    radio_down: Vec<(u16, messages::radio::DroneLinkReport)>,
    /// Moves the UAVs decided without their orders, and telemetry the base
    /// gave up waiting for (radio only): lockstep waits that ran out.
    waits_expired: (u64, u64),
    /// Each UAV done line's count of ticks it allocated, and the drones'
    /// failover lines.
    allocated: Vec<(u32, u32)>,
    failovers: Vec<uav_agent::node::FailoverLine>,
    /// `--keys DIR` or `--insecure`, given to every child, and whether its
    /// endpoints are `tls/`.
    security: Vec<String>,
    tls: bool,
    /// Dropped after `Drop::drop` has stopped every child.
    net: Net,
}

impl Supervisor {
    /// `extra`: endpoints every child also connects to; `net`: where the
    /// children run (kept until the supervisor goes).
    pub fn new(
        dir: &Path,
        size: Size,
        log_dir: Option<PathBuf>,
        extra: Vec<String>,
        net: Net,
    ) -> Result<Supervisor> {
        if let Some(d) = &log_dir {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        }
        let (tx, rx) = sync_channel(LINE_CAPACITY);
        Ok(Supervisor {
            dir: dir.to_path_buf(),
            placement: Placement::blocks(size),
            ports: Ports::reserve(size)?,
            log_dir,
            extra,
            procs: Vec::new(),
            generation: 0,
            tx,
            rx,
            readers: Vec::new(),
            peak_rss_kb: 0,
            denied: 0,
            traffic: Traffic::default(),
            malformed: (0, 0),
            malformed_world: 0,
            radio_up: None,
            radio_down: Vec::new(),
            waits_expired: (0, 0),
            allocated: Vec::new(),
            failovers: Vec::new(),
            security: vec!["--insecure".into()],
            tls: false,
            net,
        })
    }

    /// Children from now on get `flags` (`--keys DIR` / `--insecure`) and,
    /// if `tls`, `tls/` endpoints.
    pub fn secure_with(&mut self, flags: Vec<String>, tls: bool) {
        self.security = flags;
        self.tls = tls;
    }

    /// A plan's host: the processes placed as `placement` says, the
    /// routers on the plan's ports.
    pub fn place(&mut self, placement: Placement, router_ports: Vec<u16>) {
        self.placement = placement;
        self.ports.routers = router_ports;
    }

    /// The roles still running, but the routers.
    pub fn running_clients(&self) -> usize {
        let router = |r: Role| matches!(r, Role::Router(_));
        self.procs.iter().filter(|p| !router(p.role)).count()
    }

    pub fn ports(&self) -> &Ports {
        &self.ports
    }

    pub fn net(&self) -> &Net {
        &self.net
    }

    /// What a process last wrote to its log, when its stderr goes to one
    /// (`--log-dir`): the cause of an early exit, for the one line that
    /// reports it. At most the log's last 4 KiB are read.
    fn last_words(&self, role: Role) -> Option<String> {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = std::fs::File::open(self.log_dir.as_ref()?.join(role.log_name())).ok()?;
        let len = f.metadata().ok()?.len();
        f.seek(SeekFrom::Start(len.saturating_sub(4096))).ok()?;
        let mut tail = Vec::new();
        f.read_to_end(&mut tail).ok()?;
        let text = String::from_utf8_lossy(&tail);
        text.lines()
            .rev()
            .map(str::trim)
            .find(|l| !l.is_empty())
            .map(str::to_string)
    }

    /// The end of an early exit's line: " (its log ends: ...)" with the
    /// process's [`last_words`](Supervisor::last_words), or nothing.
    pub fn exit_cause(&self, role: Role) -> String {
        self.last_words(role)
            .map(|w| format!(" (its log ends: {w})"))
            .unwrap_or_default()
    }

    /// Starts a process with `args` (its subcommand and flags).
    pub fn spawn(&mut self, role: Role, args: &[String]) -> Result<()> {
        let bin = self.dir.join(role.binary());
        let host = self.placement.host_of(role);
        let mut cmd = self.net.command(role, host, &bin);
        cmd.args(args)
            .args(net::zenoh_flags(
                &self.net.layout(),
                &self.ports,
                host,
                role,
                &self.extra,
                self.tls,
            ))
            .args(&self.security)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn,zenoh=error");
        }
        if std::env::var_os(ZENOH_RUNTIME).is_none() && !matches!(role, Role::Router(_)) {
            cmd.env(ZENOH_RUNTIME, ONE_THREAD);
        }
        match &self.log_dir {
            Some(d) => {
                let f = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(d.join(role.log_name()))
                    .with_context(|| format!("opening the log of {}", role.name()))?;
                cmd.stderr(f);
            }
            None => {
                cmd.stderr(Stdio::inherit());
            }
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        self.generation += 1;
        let generation = self.generation;
        let stdout = child.stdout.take().context("the child's stdout is piped")?;
        let tx = self.tx.clone();
        let reader = std::thread::Builder::new()
            .name(format!("read-{}", role.name()))
            .spawn(move || {
                for line in BufReader::new(stdout).lines() {
                    let Ok(line) = line else { break };
                    if tx.send((generation, role, Some(line))).is_err() {
                        return;
                    }
                }
                let _ = tx.send((generation, role, None));
            })
            .context("starting a reader thread")?;
        self.readers.push(reader);
        tracing::debug!(who = role.name(), pid = child.id(), "started");
        self.procs.push(Proc {
            role,
            generation,
            stdin: child.stdin.take(),
            child,
        });
        Ok(())
    }

    /// The next line or exit, waiting at most `wait`.
    pub fn next_output(&mut self, wait: Duration) -> Option<Output> {
        let (generation, role, line) = self.rx.recv_timeout(wait).ok()?;
        match line {
            Some(text) => {
                let Some(l) = Line::parse(role, &text) else {
                    tracing::debug!(who = role.name(), line = text, "not a line of its kinds");
                    return None;
                };
                self.note(role, &l);
                Some(Output::Line(l))
            }
            None => {
                let i = self.procs.iter().position(|p| p.generation == generation)?;
                let mut p = self.procs.remove(i);
                // Its stdout closed: it has exited or is about to.
                let status = p.child.wait().ok()?;
                Some(Output::Exited(p.role, status))
            }
        }
    }

    /// Keeps what launch itself measures from children's lines.
    fn note(&mut self, role: Role, line: &Line) {
        match line {
            Line::Exit(e) => {
                // Bytes that did not decode, counted by each process's shell.
                let bad = u64::from(e.malformed);
                match role {
                    Role::Uav(_) => {
                        self.peak_rss_kb = self.peak_rss_kb.max(e.peak_rss_kb);
                        self.malformed.1 += bad;
                    }
                    Role::Base(_) => self.malformed.0 += bad,
                    Role::World => self.malformed_world += bad,
                    Role::Router(_) => {}
                }
                // A router refuses what its clients may not send.
                self.denied += e.denied;
                let kind = match role {
                    Role::World => &mut self.traffic.world,
                    Role::Base(_) => &mut self.traffic.bases,
                    Role::Uav(_) => &mut self.traffic.uavs,
                    Role::Router(_) => return,
                };
                *kind += e.traffic;
            }
            Line::Failover(f) => self.failovers.push(*f),
            Line::Uav(u) => {
                self.allocated.push((u.stats.allocated, u.stats.divergent));
                self.malformed.1 += u64::from(u.stats.malformed);
                self.waits_expired.0 += u64::from(u.stats.without_orders);
                if let Some(r) = u.radio {
                    self.radio_down.push((u.uav, r));
                }
            }
            Line::Base(BaseLine::Done {
                malformed,
                missing,
                radio_up,
                ..
            }) => {
                self.malformed.0 += u64::from(*malformed);
                self.waits_expired.1 += u64::from(*missing);
                if let Some(up) = radio_up {
                    self.radio_up = Some(up.clone());
                }
            }
            Line::World(_) | Line::Base(_) => {}
        }
    }

    /// Notes a line read while stopping (no one waits for it any more).
    fn note_text(&mut self, role: Role, text: &str) {
        if let Some(l) = Line::parse(role, text) {
            self.note(role, &l);
        }
    }

    /// (Moves decided without their orders, telemetry given up on.)
    pub fn waits_expired(&self) -> (u64, u64) {
        self.waits_expired
    }

    /// Who allocated, from the drones' lines.
    pub fn allocation(&self) -> crate::sim::AllocationReport {
        crate::sim::AllocationReport::gather(
            self.allocated.iter().copied(),
            self.failovers.iter().copied(),
        )
    }

    /// The radio counts of the run, merged from the processes' last lines
    /// (each UAV's last report counts; one that reported nothing, zeros).
    pub fn radio(&self, uavs: u16, stale_after: u32) -> messages::radio::RadioReport {
        messages::radio::merge_radio(
            uavs,
            stale_after,
            self.radio_up.as_deref(),
            &self.radio_down,
        )
    }

    /// Samples the world's shells could not decode.
    pub fn malformed_world(&self) -> u64 {
        self.malformed_world
    }

    /// Malformed samples the base and the UAVs counted (from their last lines).
    pub fn malformed(&self) -> (u64, u64) {
        self.malformed
    }

    /// Messages the processes' access control refused (known once they
    /// have exited).
    pub fn denied(&self) -> u64 {
        self.denied
    }

    /// What the world, the bases and the UAVs put and heard (those that
    /// exited: one killed with -9 writes no count).
    pub fn traffic(&self) -> Traffic {
        self.traffic
    }

    /// Crash: kill -9 and reap.
    pub fn kill(&mut self, role: Role) {
        if let Some(i) = self.procs.iter().position(|p| p.role == role) {
            let mut p = self.procs.remove(i);
            let _ = p.child.kill();
            let _ = p.child.wait();
        }
    }

    /// Recover: start the process again, with its old port, in its namespace.
    pub fn restart(&mut self, role: Role, args: &[String]) -> Result<()> {
        self.kill(role);
        self.spawn(role, args)
    }

    /// Freeze: SIGSTOP (the process keeps its state; its peers lose its
    /// tokens after about a lease).
    pub fn freeze(&mut self, role: Role) {
        self.signal(role, Signal::SIGSTOP);
    }

    /// Thaw a frozen process: SIGCONT.
    pub fn thaw(&mut self, role: Role) {
        self.signal(role, Signal::SIGCONT);
    }

    fn signal(&self, role: Role, sig: Signal) {
        if let Some(p) = self.procs.iter().find(|p| p.role == role) {
            p.signal(sig);
        }
    }

    /// The stop ladder for every child; returns the largest peak memory an
    /// agent reported (kB).
    pub fn stop_all(&mut self) -> u64 {
        for p in &mut self.procs {
            p.stdin = None;
            // A frozen child would sit on its stop request until SIGKILL.
            p.signal(Signal::SIGCONT);
        }
        let mut left = std::mem::take(&mut self.procs);
        left = wait_all(left, STOP_GRACE);
        for p in &left {
            tracing::warn!(who = p.role.name(), "no stop after stdin closed: SIGTERM");
            p.signal(Signal::SIGTERM);
        }
        left = wait_all(left, TERM_GRACE);
        for mut p in left {
            tracing::warn!(who = p.role.name(), "no stop after SIGTERM: SIGKILL");
            let _ = p.child.kill();
            let _ = p.child.wait();
        }
        // Every child is gone, so every reader reaches end of file; the
        // channel is drained meanwhile so that none waits on a full one.
        let deadline = Instant::now() + TERM_GRACE;
        loop {
            while let Ok((_, role, line)) = self.rx.try_recv() {
                if let Some(l) = line {
                    self.note_text(role, &l);
                }
            }
            if self.readers.iter().all(JoinHandle::is_finished) || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(POLL);
        }
        for r in std::mem::take(&mut self.readers) {
            if r.is_finished() {
                let _ = r.join();
            }
        }
        while let Ok((_, role, Some(l))) = self.rx.try_recv() {
            self.note_text(role, &l);
        }
        self.peak_rss_kb
    }
}

/// Waits up to `grace` for the children to exit; returns those still running.
fn wait_all(mut procs: Vec<Proc>, grace: Duration) -> Vec<Proc> {
    let deadline = Instant::now() + grace;
    loop {
        procs.retain_mut(|p| !matches!(p.child.try_wait(), Ok(Some(_))));
        if procs.is_empty() || Instant::now() >= deadline {
            return procs;
        }
        std::thread::sleep(POLL);
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if !self.procs.is_empty() {
            self.stop_all();
        }
        // Then the fields go, `net` with them: a topology's namespaces are
        // deleted only now, with no child left in them.
    }
}
