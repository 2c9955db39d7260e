//! The in-process simulator: the fleet's own cores (the world's, the
//! base's and N drones') on the in-process bus (`messages::node::bus`),
//! the messages delivered typed and in sending order, no encoding, on a
//! virtual clock. There is no tick loop here: a tick is what the cores do
//! on the bus, exactly what they do as processes over Zenoh, so the
//! simulator, the chaos runs and the fleet cannot drift apart.
//!
//! Per tick t (DESIGN 6 and 8): the world draws engine failures and sends
//! the frame of state t; the base allocates from it; each drone decides its
//! Move from its inputs and its orders; the world applies the moves, puts
//! fires out, grows and spreads them, and checks the end. With an emulated
//! radio the base and the drones apply the link model at their ends, as the
//! processes do.
//!
//! What this file adds is observation: between two deliveries it reads the
//! cores (the world's frame, the moves it applied, the orders each drone
//! acted on) for the invariant checker, the pictures and the live view.

use crate::figure::{CellLook, Snapshot};
use crate::invariants::{Checker, Received, Violation};
use base_station::Mode;
use base_station::node::{BaseConfig, BaseNode};
use fire_world::node::{WorldConfig, WorldNode};
use fire_world::trace::{self, Header};
use fire_world::{CellState, Outcome, World};
use messages::node::bus::{Bus, BusError, Chooser, Perfect};
use messages::node::{Core, Host, Peer};
use messages::radio::{Direction, Fate, GOAL_INDEX, LinkModel, Radio, RadioReport};
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Scenario, Terrain, UavId};
use std::sync::Arc;
use uav_agent::agent::Agent;
use uav_agent::controllers::{ControllerKind, Controllers};
use uav_agent::node::{Allocating, Allocator, FailoverLine, UavConfig, UavNode};

/// One mission to run.
#[derive(Debug, Clone)]
pub struct Mission {
    pub scenario: Scenario,
    pub uavs: u16,
    pub mode: Mode,
    pub seed: u64,
    /// Check the invariants every tick (the default in debug builds).
    pub check: bool,
    /// Stop as soon as success is impossible (fuel below `min_fuel`: fuel
    /// never rises). For experiments, which only need success or failure.
    pub stop_when_lost: bool,
    /// Write the trace.
    pub trace: bool,
    /// States at which to take a picture.
    pub snapshots: Vec<u32>,
    /// Emulated radio links between base and drones; none: the base sees
    /// the world's frame and every order arrives at once (DESIGN 6).
    pub radio: Option<Radio>,
    /// Processes stopped for good when the world opens a tick (a base
    /// replica, or a drone: the world's core is the run itself).
    pub stops: Vec<Stop>,
    /// Base replicas, each its own core (1: the base alone).
    pub bases: u8,
}

/// A process stopped for good as the world opens tick `at`: its token
/// goes, as a killed process's does (the bus has no kill -9, so it says
/// goodbye first; nothing of the protocol reads that).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stop {
    pub who: Peer,
    pub at: u32,
}

impl Mission {
    pub fn new(scenario: Scenario, uavs: u16, mode: Mode, seed: u64) -> Mission {
        Mission {
            scenario,
            uavs,
            mode,
            seed,
            check: cfg!(debug_assertions),
            stop_when_lost: false,
            trace: false,
            snapshots: Vec::new(),
            radio: None,
            stops: Vec::new(),
            bases: 1,
        }
    }
}

/// What a mission produced.
#[derive(Debug, Clone)]
pub struct Report {
    pub outcome: Outcome,
    /// The trace text (header line included) when asked for.
    pub trace: Option<String>,
    /// Pictures at the asked states (those the run reached, and the last).
    pub snapshots: Vec<Snapshot>,
    /// UAV-ticks simulated (for throughput figures).
    pub uav_ticks: u64,
    /// The radio links' counts, when the radio was emulated.
    pub radio: Option<RadioReport>,
    /// UAVs online at the last state (the world's word: every one that
    /// took part, in-process).
    pub online: u16,
    /// Who allocated: the drones' own ticks and each hand-over.
    pub allocation: AllocationReport,
}

/// Who allocated the ticks of a run (a base, or the drones when they
/// heard none).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AllocationReport {
    /// Ticks the drones allocated for themselves (the most any drone did).
    pub by_drones: u32,
    /// Each hand-over, in order: from the frame of `tick` on, `to`
    /// allocates (as the drones said it).
    pub failovers: Vec<Failover>,
    /// Orders that differed from another source's of their tick, over all
    /// drones (two replicas, or a replica and the drones, that did not
    /// agree).
    pub divergences: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Failover {
    pub tick: u32,
    pub from: Allocating,
    pub to: Allocating,
}

impl AllocationReport {
    /// Who allocated, when it changed hands, and any divergence (nothing
    /// when one base allocated throughout).
    pub fn summary(&self) -> Option<String> {
        let mut parts = Vec::new();
        if !self.failovers.is_empty() {
            let hand_overs: Vec<String> = self
                .failovers
                .iter()
                .map(|f| format!("{} to {} at tick {}", f.from.name(), f.to.name(), f.tick))
                .collect();
            parts.push(format!("allocation handed over: {}", hand_overs.join(", ")));
        }
        if self.by_drones > 0 {
            parts.push(format!(
                "allocated by the drones for {} ticks",
                self.by_drones
            ));
        }
        if self.divergences > 0 {
            parts.push(format!(
                "{} orders differed from another's of their tick (each drone kept those it follows)",
                self.divergences
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// From the drones' counts and their failover lines (each drone says
    /// each hand-over; the earliest is kept).
    /// `drones` gives each drone's (ticks allocated, divergent orders).
    pub fn gather(
        drones: impl Iterator<Item = (u32, u32)>,
        lines: impl Iterator<Item = FailoverLine>,
    ) -> AllocationReport {
        let (mut by_drones, mut divergences) = (0, 0);
        for (allocated, divergent) in drones {
            by_drones = by_drones.max(allocated);
            divergences += divergent;
        }
        let mut failovers: Vec<Failover> = lines
            .map(|f| Failover {
                tick: f.tick,
                from: f.from,
                to: f.to,
            })
            .collect();
        failovers.sort_by_key(|f| (f.tick, f.to.is_base()));
        // One hand-over, however many drones saw it (each at the tick it
        // was waiting on): the first of a run in the same direction.
        failovers.dedup_by(|later, first| (later.from, later.to) == (first.from, first.to));
        AllocationReport {
            by_drones,
            failovers,
            divergences,
        }
    }
}

/// The trace header of a mission.
pub fn header(m: &Mission, controller: ControllerKind) -> Header {
    // With the seed written in: the fleet's processes need it, and a reader
    // of the trace sees which draws were taken.
    Header::new(
        &m.scenario,
        m.uavs,
        m.mode.name(),
        m.seed,
        &controller.flag(),
        m.radio.as_ref().map(|r| r.resolved(m.seed)),
    )
}

/// The family of a short name.
pub fn controller_kind(name: &str) -> Option<ControllerKind> {
    <ControllerKind as clap::ValueEnum>::from_str(name, false).ok()
}

fn look(world: &World, map: &Map, c: Cell) -> CellLook {
    let fuel = world.forest().fuel_at(c);
    match world.cell_state(c) {
        CellState::Unburnt => CellLook::Forest { fuel },
        CellState::Burning { intensity, .. } => CellLook::Burning { intensity, fuel },
        CellState::Extinguished => CellLook::Extinguished { fuel },
        CellState::BurntOut => CellLook::BurntOut,
        CellState::NotForest => match map.terrain(c) {
            Some(Terrain::Obstacle) => CellLook::Obstacle,
            Some(Terrain::Base) => CellLook::Base,
            _ => CellLook::Border,
        },
    }
}

fn snapshot(world: &World, frame: &WorldTick, trails: &mut [Vec<Cell>]) -> Snapshot {
    let map = world.map();
    let snap = Snapshot {
        tick: frame.tick.0,
        cells: map.cells().map(|c| look(world, map, c)).collect(),
        uavs: frame.uavs.iter().map(|u| u.state).collect(),
        trails: trails.to_vec(),
    };
    for (t, u) in trails.iter_mut().zip(&frame.uavs) {
        t.clear();
        t.push(u.state.cell);
    }
    snap
}

/// One state of a run, as [`run_observed`] shows it to its observer.
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    pub world: &'a World,
    pub frame: &'a WorldTick,
    /// What each UAV acts on at this state (at the last state: what it
    /// acted on the tick before).
    pub received: &'a [Received],
    /// With a radio, per UAV: the fate of the Goal the base sent down at
    /// this tick, and whether the drone flew on a stale goal.
    pub links: Option<&'a [(Fate, bool)]>,
}

/// Why a mission on the bus did not give a report.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Violation(#[from] Violation),
    #[error("the fleet's cores on the bus: {0}")]
    Bus(#[from] BusError),
}

/// Runs one mission with the given controllers.
pub fn run(m: &Mission, controllers: &Arc<Controllers>) -> Result<Report, Violation> {
    run_with(m, controllers, None)
}

/// [`run`], showing every state to `observe` (the live view's timeline):
/// after the orders of the state are known, before the world steps.
pub fn run_observed(
    m: &Mission,
    controllers: &Arc<Controllers>,
    observe: &mut dyn FnMut(Step<'_>),
) -> Result<Report, Violation> {
    run_with(m, controllers, Some(observe))
}

/// Without an observer the world's state is not copied at each tick.
fn run_with(
    m: &Mission,
    controllers: &Arc<Controllers>,
    observe: Option<&mut dyn FnMut(Step<'_>)>,
) -> Result<Report, Violation> {
    let mut fleet = Fleet::new(m, controllers);
    match fleet.run(&mut Perfect, observe, u64::MAX) {
        Ok(r) => Ok(r),
        Err(SimError::Violation(v)) => Err(v),
        // On the perfect network the cores always reach the end: anything
        // else is a bug in a core, which the mission's checker names.
        Err(SimError::Bus(e)) => panic!("the fleet's cores stalled on a perfect bus: {e}"),
    }
}

/// The run id the cores of an in-process fleet share.
pub const RUN: &str = "sim";

/// Index of the world's and the base's (replica 0's) cores on the bus;
/// drone `i` is at `FIRST_UAV + i`, and replica `k > 0` after the drones.
pub const WORLD: usize = 0;
pub const BASE: usize = 1;
pub const FIRST_UAV: usize = 2;

/// The process at index `i` of the bus of a fleet of `uavs` drones (a
/// fixture after the fleet's own cores reads as one more replica).
pub fn peer_at(i: usize, uavs: u16) -> Peer {
    let replicas = FIRST_UAV + usize::from(uavs);
    match i {
        WORLD => Peer::World,
        BASE => Peer::Base(0),
        _ if i >= replicas => Peer::Base((i - replicas + 1) as u8),
        _ => Peer::Uav(UavId((i - FIRST_UAV) as u16)),
    }
}

/// The index of `peer`'s core on that bus ([`peer_at`]'s inverse).
pub fn core_of(peer: Peer, uavs: u16) -> usize {
    match peer {
        Peer::World => WORLD,
        Peer::Base(0) => BASE,
        Peer::Base(k) => FIRST_UAV + usize::from(uavs) + usize::from(k) - 1,
        Peer::Uav(id) => FIRST_UAV + usize::from(id.0),
    }
}

/// The cores of one mission on the bus, and what observing them keeps.
#[derive(Debug)]
pub struct Fleet<'a> {
    pub bus: Bus,
    m: &'a Mission,
    link: Option<LinkModel>,
}

/// The configurations of a mission's three kinds of core.
pub fn configs(
    m: &Mission,
    controllers: &Controllers,
) -> (WorldConfig, BaseConfig, Option<LinkModel>) {
    let radio = m.radio.as_ref().map(|r| r.resolved(m.seed));
    let link = radio.as_ref().map(|r| LinkModel {
        radio: r.clone(),
        seed: r.seed_for(m.seed),
        base: m.scenario.map.base(),
    });
    let mut w = WorldConfig::new(RUN, m.scenario.clone(), m.uavs, m.seed);
    w.mode = m.mode.name().to_string();
    w.controller = controllers.kind().flag();
    w.trace = m.trace;
    w.progress_every = 0;
    w.radio = radio;
    w.stop_when_lost = m.stop_when_lost;
    w.bases = m.bases;
    let mut b = BaseConfig::new(m.scenario.map.clone(), m.mode, m.uavs);
    b.radio = link.clone();
    (w, b, link)
}

impl<'a> Fleet<'a> {
    /// The world, the base and every drone of `m`, on a bus.
    pub fn new(m: &'a Mission, controllers: &Arc<Controllers>) -> Fleet<'a> {
        Fleet::with(m, controllers, Vec::new())
    }

    /// [`Fleet::new`], with `extra` cores after the fleet's own (a test's
    /// fixtures).
    pub fn with(
        m: &'a Mission,
        controllers: &Arc<Controllers>,
        extra: Vec<Box<dyn Core>>,
    ) -> Fleet<'a> {
        // The bus gives each replica's orders a route of their own.
        assert!(
            (1..=messages::node::MAX_BASES).contains(&m.bases),
            "1..={} base replicas",
            messages::node::MAX_BASES
        );
        let (w, b, link) = configs(m, controllers);
        let mut hosts: Vec<Box<dyn Core>> = vec![
            Box::new(Host::new(WorldNode::new(w))),
            Box::new(Host::new(BaseNode::new(b.clone()))),
        ];
        let uavs = UavId::fleet(m.uavs);
        for i in uavs {
            let mut c = UavConfig::new(i, m.uavs);
            c.radio = link.clone();
            // As the fleet's drones: with no base heard they allocate.
            c.allocator = Some(Allocator {
                map: m.scenario.map.clone(),
                mode: m.mode,
            });
            let agent = Agent::new(Arc::clone(controllers));
            hosts.push(Box::new(Host::new(UavNode::new(c, agent))));
        }
        for replica in 1..m.bases {
            let b = BaseConfig {
                replica,
                ..b.clone()
            };
            hosts.push(Box::new(Host::new(BaseNode::new(b))));
        }
        hosts.extend(extra);
        Fleet {
            bus: Bus::new(hosts),
            m,
            link,
        }
    }

    pub fn world(&self) -> &WorldNode {
        self.bus
            .host(WORLD)
            .as_any()
            .downcast_ref()
            .expect("core 0 is the world's")
    }

    pub fn base(&self) -> &BaseNode {
        self.bus
            .host(BASE)
            .as_any()
            .downcast_ref()
            .expect("core 1 is the base's")
    }

    pub fn uav(&self, i: usize) -> &UavNode {
        self.bus
            .host(FIRST_UAV + i)
            .as_any()
            .downcast_ref()
            .expect("cores from 2 on are drones'")
    }

    /// Stops the processes due at `tick` (see [`Stop`]).
    fn stop_due<C: Chooser + ?Sized>(&mut self, tick: u32, choose: &mut C) {
        for s in &self.m.stops {
            // The world's is refused where stops are read (`launch sim
            // --kill`): its core is the run itself.
            if s.who == Peer::World {
                continue;
            }
            let i = core_of(s.who, self.m.uavs);
            if s.at <= tick && i < self.bus.len() && !self.bus.is_done(i) {
                self.bus.stop(i, choose);
            }
        }
    }

    /// Who allocated: the drones' counts and their failover lines.
    pub fn allocation(&self) -> AllocationReport {
        let n = usize::from(self.m.uavs);
        AllocationReport::gather(
            (0..n).map(|i| {
                let s = self.uav(i).stats();
                (s.allocated, s.divergent)
            }),
            (0..n)
                .flat_map(|i| self.bus.stdout[FIRST_UAV + i].iter())
                .filter_map(|l| serde_json::from_str::<FailoverLine>(l).ok()),
        )
    }

    /// The orders each drone acted on in its last decision.
    fn received(&self, into: &mut [Received]) {
        for (i, r) in into.iter_mut().enumerate() {
            let (goal, drop_water) = self.uav(i).acted_on();
            *r = Received { goal, drop_water };
        }
    }

    /// Runs the mission to the world's result, `choose` making the
    /// network's choices, at most `max_events` deliveries.
    pub fn run<C: Chooser + ?Sized>(
        &mut self,
        choose: &mut C,
        mut observe: Option<&mut dyn FnMut(Step<'_>)>,
        max_events: u64,
    ) -> Result<Report, SimError> {
        let m = self.m;
        let map = m.scenario.map.clone();
        let n = usize::from(m.uavs);
        let mut watch = Watcher {
            checker: m.check.then(|| Checker::new(&map)),
            received: vec![Received::default(); n],
            fates: vec![(Fate::Outage, false); n],
            stale: vec![0; n],
            radio: self.link.is_some(),
            frame: None,
            opened: None,
            snapshots: Vec::new(),
            trails: vec![vec![map.base()]; n],
            uav_ticks: 0,
        };
        let observing = observe.is_some();
        // Only the world's events change its result or its frame.
        loop {
            if self.bus.events >= max_events {
                return Err(BusError::TooLong(self.bus.events).into());
            }
            if self.bus.step(choose)? != WORLD {
                continue;
            }
            if let Some(frame) = self.world().opened().map(Arc::clone) {
                if watch.frame.as_ref().map(|f| f.tick) != Some(frame.tick) {
                    let tick = frame.tick.0;
                    self.ticked(frame, &mut watch, &mut observe, observing)?;
                    self.stop_due(tick, choose);
                }
            }
            if self.world().result().is_some() {
                break;
            }
        }
        // The last state: shown with the orders of the tick before.
        let world = self.world().world().clone();
        let last = Arc::clone(self.world().frame());
        if let Some(o) = observe.as_mut() {
            o(watch.step(&world, &last));
        }
        if watch.snapshots.last().map(|s| s.tick) != Some(last.tick.0) && !m.snapshots.is_empty() {
            watch
                .snapshots
                .push(snapshot(&world, &last, &mut watch.trails));
        }
        let result = self
            .world()
            .result()
            .expect("the loop ends on the world's result");
        let (outcome, online) = (result.outcome, result.online);
        let radio = m.radio.as_ref().map(|r| self.radio_report(r));
        let mut trace_text = m.trace.then(|| std::mem::take(&mut self.bus.trace));
        if let (Some(t), Some(r)) = (trace_text.as_mut(), radio.as_ref()) {
            trace::radio_line(r, t);
        }
        Ok(Report {
            outcome,
            trace: trace_text,
            snapshots: watch.snapshots,
            uav_ticks: watch.uav_ticks,
            radio,
            online,
            allocation: self.allocation(),
        })
    }

    /// Tick t closed (if one was open) and t + 1 opened with `frame`.
    fn ticked(
        &self,
        frame: Arc<WorldTick>,
        watch: &mut Watcher,
        observe: &mut Option<&mut dyn FnMut(Step<'_>)>,
        observing: bool,
    ) -> Result<(), SimError> {
        let m = self.m;
        if let Some(prev) = watch.frame.take() {
            watch.uav_ticks += u64::from(m.uavs);
            self.received(&mut watch.received);
            self.links(&prev, watch);
            if let Some(c) = watch.checker.as_mut() {
                let w = self.world();
                c.check(w.world(), &prev, &watch.received, w.last_moves(), &frame)?;
            }
            if let (Some(o), Some(world)) = (observe.as_mut(), watch.opened.as_ref()) {
                o(watch.step(world, &prev));
            }
        }
        watch.open(self.world().world(), &frame, &m.snapshots);
        if observing {
            watch.opened = Some(self.world().world().clone());
        }
        watch.frame = Some(frame);
        Ok(())
    }

    /// The fate of the Goal each drone was sent at the frame's tick (a pure
    /// function of the link model), and whether it flew on a stale goal.
    fn links(&self, frame: &WorldTick, watch: &mut Watcher) {
        let Some(link) = &self.link else {
            return;
        };
        for (i, s) in frame.uavs.iter().enumerate() {
            let fate = link.fate(s.uav, Direction::Down, frame.tick, GOAL_INDEX, s.state.cell);
            let stale = self.uav(i).radio_report().map_or(0, |r| r.stale_ticks);
            watch.fates[i] = (fate, stale > watch.stale[i]);
            watch.stale[i] = stale;
        }
    }

    /// The radio counts, merged from the base and the drones as `launch
    /// fleet` merges them.
    fn radio_report(&self, r: &Radio) -> RadioReport {
        let up = self.base().radio_up();
        let downs: Vec<(u16, messages::radio::DroneLinkReport)> = (0..usize::from(self.m.uavs))
            .filter_map(|i| self.uav(i).radio_report().map(|d| (i as u16, d)))
            .collect();
        messages::radio::merge_radio(self.m.uavs, r.stale_after(), up.as_deref(), &downs)
    }
}

/// What observing a run keeps between two ticks.
struct Watcher {
    checker: Option<Checker>,
    received: Vec<Received>,
    fates: Vec<(Fate, bool)>,
    stale: Vec<u32>,
    radio: bool,
    /// The frame of the open tick.
    frame: Option<Arc<WorldTick>>,
    /// The world at the open tick's state, when an observer needs it.
    opened: Option<World>,
    snapshots: Vec<Snapshot>,
    trails: Vec<Vec<Cell>>,
    uav_ticks: u64,
}

impl Watcher {
    fn open(&mut self, world: &World, frame: &WorldTick, at: &[u32]) {
        if at.is_empty() {
            return;
        }
        for (trail, u) in self.trails.iter_mut().zip(&frame.uavs) {
            if trail.last() != Some(&u.state.cell) {
                trail.push(u.state.cell);
            }
        }
        if at.contains(&frame.tick.0) {
            self.snapshots
                .push(snapshot(world, frame, &mut self.trails));
        }
    }

    fn step<'s>(&'s self, world: &'s World, frame: &'s WorldTick) -> Step<'s> {
        Step {
            world,
            frame,
            received: &self.received,
            links: self.radio.then_some(self.fates.as_slice()),
        }
    }
}
