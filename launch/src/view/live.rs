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
use crate::view::state::{self, Counters, EventView, Frame, Link, LinkState, MapView};
use anyhow::{Context, Result};
use base_station::Mode;
use messages::net::config::ZenohArgs;
use messages::radio::{Direction, DroneRadio, GOAL_INDEX, Radio};
use messages::wire::base_to_uav::Goal;
use messages::wire::view::{BaseView, WorldView};
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, decode, net::keys};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};

/// Samples each subscriber holds while the view is busy; older ones are
/// dropped (counts and put-out inference then skip those states).
pub const RING: usize = 256;
/// How often the page gets a new state at most.
pub const PUBLISH_EVERY: Duration = Duration::from_millis(100);
/// Fault events waiting to be shown; more are dropped (never waited for).
pub const EVENT_QUEUE: usize = 256;
/// Events listed on the page, newest last.
pub const EVENTS_SHOWN: usize = 40;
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
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LiveView {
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

/// Starts the view on its own thread and runtime.
pub fn start(bound: Bound, cfg: LiveConfig) -> Result<LiveView> {
    let (events, erx) = mpsc::channel(EVENT_QUEUE);
    let (stop, stop_rx) = oneshot::channel();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("live-view")
        .enable_all()
        .build()
        .context("starting the view's runtime")?;
    let thread = std::thread::Builder::new()
        .name("live-view".into())
        .spawn(move || rt.block_on(run(bound, cfg, erx, stop_rx)))
        .context("starting the view's thread")?;
    Ok(LiveView {
        events,
        stop: Some(stop),
        thread: Some(thread),
    })
}

async fn run(
    bound: Bound,
    cfg: LiveConfig,
    mut events: mpsc::Receiver<(EventView, bool)>,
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
    let mut tracker = Tracker::new(&cfg);
    let (tx, rx) = watch::channel(tracker.json(&map_view));
    let (server_stop, server_stopped) = oneshot::channel::<()>();
    let server = tokio::spawn(server::serve(bound, rx, None, async {
        let _ = server_stopped.await;
    }));
    let session = match tokio::time::timeout(
        SESSION_WAIT,
        open_session(&cfg.zenoh, &cfg.run, cfg.uavs),
    )
    .await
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
    };
    if let Some(session) = &session {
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
    } else {
        let _ = (&mut stop).await;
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
    let mut publish = tokio::time::interval(PUBLISH_EVERY);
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

/// The radio's rule, driven for each drone from the goals the base sent.
#[derive(Debug)]
struct RadioTrack {
    radio: Radio,
    seed: u64,
    drones: Vec<DroneRadio>,
}

/// The fleet's state as the view has seen it.
#[derive(Debug)]
pub struct Tracker {
    map: Map,
    mode: Mode,
    uavs: u16,
    last: Option<WorldTick>,
    cells: Vec<char>,
    /// A drop was seen on the cell.
    watered: Vec<bool>,
    counters: Counters,
    /// Per UAV: the tick of the newest goal seen and the goal drawn.
    goals: Vec<Option<(Tick, Option<Cell>)>>,
    links: Vec<Link>,
    radio: Option<RadioTrack>,
    events: VecDeque<EventView>,
}

impl Tracker {
    pub fn new(cfg: &LiveConfig) -> Tracker {
        let n = usize::from(cfg.uavs);
        Tracker {
            cells: cfg
                .map
                .cells()
                .map(|c| cfg.map.terrain(c).map_or('#', |t| t.symbol()))
                .collect(),
            watered: vec![false; cfg.map.cell_count()],
            map: cfg.map.clone(),
            mode: cfg.mode,
            uavs: cfg.uavs,
            last: None,
            counters: Counters::default(),
            goals: vec![None; n],
            links: vec![Link::default(); n],
            radio: cfg.radio.as_ref().map(|r| RadioTrack {
                radio: r.clone(),
                seed: r.seed_for(cfg.seed),
                drones: vec![DroneRadio::default(); n],
            }),
            events: VecDeque::new(),
        }
    }

    /// A sample of the world: a tick frame when `every` frame is read, else
    /// its [`WorldView`]; false if it showed nothing new or did not decode.
    pub fn on_world_sample(&mut self, bytes: &[u8], every: bool) -> bool {
        let got = if every {
            decode::<WorldTick>(bytes).map(|wt| self.on_frame(wt))
        } else {
            decode::<WorldView>(bytes).map(|v| self.on_world_view(v))
        };
        got.unwrap_or_else(|e| {
            tracing::debug!(error = %e, "live view: a malformed world sample");
            false
        })
    }

    /// A sample of the base: a Goal when `every` goal is read, else its
    /// [`BaseView`].
    pub fn on_base_sample(&mut self, bytes: &[u8], every: bool) -> bool {
        let got = if every {
            decode::<Goal>(bytes).map(|g| self.on_goal(g))
        } else {
            decode::<BaseView>(bytes).map(|v| self.on_base_view(v))
        };
        got.unwrap_or_else(|e| {
            tracing::debug!(error = %e, "live view: a malformed base sample");
            false
        })
    }

    /// The world's own latest state and counts; false if it is not newer
    /// than what is shown, or not this fleet's.
    pub fn on_world_view(&mut self, v: WorldView) -> bool {
        // Forest cells show the fire's letters, the others their terrain.
        let fits = v.cells.chars().count() == self.cells.len()
            && v.cells.chars().zip(self.map.cells()).all(|(new, c)| {
                if self.map.is_forest(c) {
                    matches!(new, '.' | 'L' | 'M' | 'H' | 'x' | '_')
                } else {
                    self.map.terrain(c).map_or('#', |t| t.symbol()) == new
                }
            });
        let old_frame = self.last.as_ref().map(|l| l.tick);
        let fresh = self.accepts(&v.frame);
        if !fits || !fresh || old_frame == Some(v.frame.tick) {
            return false;
        }
        self.cells = v.cells.chars().collect();
        let faults = self.counters.faults;
        self.counters = Counters {
            drops: v.drops,
            faults,
            engine_failures: v.engine_failures,
            put_out: v.put_out,
            burnt_out: v.burnt_out,
        };
        self.last = Some(v.frame);
        true
    }

    /// The goals the base last sent; false if none is newer than shown.
    pub fn on_base_view(&mut self, v: BaseView) -> bool {
        if v.goals.len() != self.goals.len() {
            return false;
        }
        let mut news = false;
        for (slot, g) in self.goals.iter_mut().zip(v.goals) {
            if slot.is_none_or(|(t, _)| t < v.tick) {
                news |= slot.map(|s| s.1) != Some(g);
                *slot = Some((v.tick, g));
            }
        }
        news
    }

    /// A frame of this fleet, newer than the one shown.
    fn accepts(&self, wt: &WorldTick) -> bool {
        wt.uavs.len() == usize::from(self.uavs)
            && self.last.as_ref().is_none_or(|l| wt.tick >= l.tick)
            && wt.burning.iter().all(|b| self.map.is_forest(b.cell))
    }

    /// A tick frame; false if it showed nothing new (a re-sent frame, or
    /// one that is not this fleet's).
    pub fn on_frame(&mut self, wt: WorldTick) -> bool {
        if wt.uavs.len() != usize::from(self.uavs)
            || self.last.as_ref().is_some_and(|l| wt.tick <= l.tick)
            || wt.burning.iter().any(|b| !self.map.is_forest(b.cell))
        {
            return false;
        }
        if let Some(prev) = &self.last {
            for (p, u) in prev.uavs.iter().zip(&wt.uavs) {
                if u.state.water.0 < p.state.water.0 {
                    self.counters.drops += 1;
                    if self.map.contains(u.state.cell) {
                        self.watered[self.map.index(u.state.cell)] = true;
                    }
                }
                if u.stop_signal.0 && !p.stop_signal.0 {
                    self.counters.engine_failures += 1;
                }
            }
        }
        let mut now = vec![false; self.cells.len()];
        for b in &wt.burning {
            now[self.map.index(b.cell)] = true;
        }
        for (i, c) in self.cells.iter_mut().enumerate() {
            if matches!(*c, 'L' | 'M' | 'H') && !now[i] {
                if self.watered[i] {
                    *c = 'x';
                    self.counters.put_out += 1;
                } else {
                    *c = '_';
                    self.counters.burnt_out += 1;
                }
            }
        }
        for b in &wt.burning {
            self.cells[self.map.index(b.cell)] = b.intensity.letter();
        }
        self.last = Some(wt);
        true
    }

    /// A goal the base sent; false if it was seen before.
    pub fn on_goal(&mut self, g: Goal) -> bool {
        let i = usize::from(g.uav.0);
        if i >= self.goals.len() || self.goals[i].is_some_and(|(t, _)| t >= g.tick) {
            return false;
        }
        let mut drawn = Some(g.cell);
        if let Some(r) = self.radio.as_mut() {
            // The drone's cell when the goal was sent: the frame of its tick.
            let cell = self
                .last
                .as_ref()
                .filter(|f| f.tick == g.tick)
                .and_then(|f| f.uavs.get(i))
                .map(|u| u.state.cell);
            if let Some(cell) = cell {
                let fate = r.radio.deliver(
                    r.seed,
                    g.uav,
                    Direction::Down,
                    g.tick,
                    GOAL_INDEX,
                    cell,
                    self.map.base(),
                );
                let d = &mut r.drones[i];
                d.receive_goal(g.tick, fate, g.cell);
                let stale_before = d.stale_ticks;
                drawn = d.orders(g.tick, r.radio.stale_after()).0;
                self.links[i] = Link {
                    state: Some(LinkState::of(g.tick.0, fate)),
                    stale: d.stale_ticks > stale_before,
                };
            } else {
                drawn = r.drones[i].goal().0;
            }
        }
        self.goals[i] = Some((g.tick, drawn));
        true
    }

    pub fn on_event(&mut self, e: EventView, fault: bool) {
        if fault {
            self.counters.faults += 1;
        }
        self.events.push_back(e);
        while self.events.len() > EVENTS_SHOWN {
            self.events.pop_front();
        }
    }

    /// The state the page gets.
    pub fn frame(&self) -> Frame {
        let cells: String = self.cells.iter().collect();
        let goals: Vec<Option<Cell>> = self.goals.iter().map(|g| g.and_then(|g| g.1)).collect();
        match &self.last {
            Some(wt) => state::frame(
                &self.map,
                self.mode,
                wt,
                cells,
                &goals,
                &self.links,
                self.counters,
            ),
            // Before the first frame: the map alone.
            None => Frame {
                tick: 0,
                time_s: 0,
                fuel: self.map.total_fuel(),
                burning: 0,
                drops: 0,
                faults: self.counters.faults,
                engine_failures: 0,
                put_out: 0,
                burnt_out: 0,
                done: false,
                cells,
                fires: Vec::new(),
                uavs: Vec::new(),
                clusters: Vec::new(),
            },
        }
    }

    pub fn json(&self, map: &MapView) -> Arc<str> {
        let events: Vec<EventView> = self.events.iter().cloned().collect();
        state::Envelope {
            map,
            frame: &self.frame(),
            player: None,
            events: &events,
        }
        .to_json()
        .into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Mission;
    use messages::Scenario;

    fn config(radio: Option<Radio>) -> LiveConfig {
        let s = Scenario::builtin("S1").unwrap().unwrap();
        LiveConfig {
            run: "r".into(),
            map: s.map.clone(),
            scenario: s.name.clone(),
            uavs: 3,
            mode: Mode::Sync,
            seed: 7,
            radio,
            zenoh: ZenohArgs::default(),
        }
    }

    /// The simulator's frames and goals, fed to the tracker as the fleet
    /// would publish them (re-sent frames and goals included), give the
    /// simulator's counts and cells.
    fn feed(radio: Option<Radio>) {
        let cfg = config(radio.clone());
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let mut m = Mission::new(s, 3, Mode::Sync, 7);
        m.radio = radio;
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let mut t = Tracker::new(&cfg);
        let mut last_sim = None;
        crate::sim::run_observed(&m, &ctrl, &mut |st| {
            assert!(t.on_frame(st.frame.clone()));
            assert!(!t.on_frame(st.frame.clone()), "a re-sent frame is no news");
            let sim_frame = crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st);
            // Goals the base sent this tick (the sim's received ones are
            // what the drones act on; without a radio they are the same).
            for (i, r) in st.received.iter().enumerate() {
                if let (Some(cell), false) = (r.goal, st.frame.done) {
                    let g = Goal {
                        wire_version: messages::WIRE_VERSION,
                        tick: st.frame.tick,
                        uav: messages::UavId(i as u8),
                        cell,
                    };
                    if st.links.is_none() {
                        assert!(t.on_goal(g));
                        assert!(!t.on_goal(g));
                    }
                }
            }
            let f = t.frame();
            assert_eq!(f.tick, sim_frame.tick);
            assert_eq!(f.uavs.len(), sim_frame.uavs.len());
            assert_eq!(f.fires, sim_frame.fires);
            assert_eq!(f.drops, sim_frame.drops, "tick {}", f.tick);
            assert_eq!(f.engine_failures, sim_frame.engine_failures);
            if st.links.is_none() && !st.frame.done {
                assert_eq!(f.uavs, sim_frame.uavs);
                assert_eq!(f.clusters, sim_frame.clusters);
            }
            last_sim = Some(sim_frame);
        })
        .unwrap();
        let (f, s) = (t.frame(), last_sim.unwrap());
        assert_eq!((f.put_out, f.burnt_out), (s.put_out, s.burnt_out));
        assert_eq!(f.cells.len(), s.cells.len());
    }

    #[test]
    fn the_tracker_counts_what_the_world_counts() {
        feed(None);
    }

    /// Fed one state in seven as the world's and the base's view samples,
    /// the tracker shows each of those states exactly.
    #[test]
    fn the_view_samples_show_the_states_they_carry() {
        let cfg = config(None);
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let m = Mission::new(s, 3, Mode::Sync, 7);
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let mut t = Tracker::new(&cfg);
        let mut shown = 0;
        crate::sim::run_observed(&m, &ctrl, &mut |st| {
            if st.frame.tick.0 % 7 != 0 && !st.frame.done {
                return;
            }
            let f = crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st);
            let w = WorldView {
                wire_version: messages::WIRE_VERSION,
                frame: st.frame.clone(),
                cells: f.cells.clone(),
                drops: f.drops,
                engine_failures: f.engine_failures,
                put_out: f.put_out,
                burnt_out: f.burnt_out,
            };
            let b = BaseView {
                wire_version: messages::WIRE_VERSION,
                tick: st.frame.tick,
                goals: st.received.iter().map(|r| r.goal).collect(),
            };
            assert!(t.on_world_sample(&messages::encode(&w), false));
            assert!(!t.on_world_sample(&messages::encode(&w), false), "no news");
            t.on_base_sample(&messages::encode(&b), false);
            let got = t.frame();
            assert_eq!(
                (
                    got.tick,
                    &got.cells,
                    &got.fires,
                    got.drops,
                    got.put_out,
                    got.burnt_out
                ),
                (f.tick, &f.cells, &f.fires, f.drops, f.put_out, f.burnt_out)
            );
            assert_eq!(got.engine_failures, f.engine_failures);
            if !st.frame.done {
                assert_eq!(got.uavs, f.uavs, "tick {}", f.tick);
            }
            shown += 1;
        })
        .unwrap();
        assert!(shown > 10, "{shown}");
        // A sample of another map, or garbage, changes nothing.
        let before = t.frame();
        assert!(!t.on_world_sample(b"junk", false));
        assert!(!t.on_base_sample(b"junk", false));
        assert_eq!(t.frame(), before);
    }

    #[test]
    fn events_are_kept_and_faults_counted() {
        let mut t = Tracker::new(&config(None));
        for i in 0..(EVENTS_SHOWN + 5) {
            t.on_event(
                EventView {
                    tick: i as u32,
                    text: "x".into(),
                },
                i % 2 == 0,
            );
        }
        assert_eq!(t.events.len(), EVENTS_SHOWN);
        assert_eq!(t.events.back().unwrap().tick as usize, EVENTS_SHOWN + 4);
        assert_eq!(t.frame().faults, 23);
    }

    #[test]
    fn foreign_frames_are_ignored() {
        let mut t = Tracker::new(&config(None));
        let wt = WorldTick {
            wire_version: messages::WIRE_VERSION,
            tick: Tick(3),
            uavs: Vec::new(),
            burning: Vec::new(),
            fuel: 0,
            done: false,
        };
        assert!(!t.on_frame(wt));
        assert_eq!(t.frame().tick, 0);
    }
}
