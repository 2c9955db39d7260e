//! The in-process simulator: world, base station and N controllers in one
//! loop, tick by tick in the order of DESIGN 6 and 8, re-implementing none of
//! their rules.
//!
//! Per tick t: the world draws engine failures and publishes the frame of
//! state t; the base allocates from it; each agent decides its Move from its
//! inputs and the order it received; the world applies the moves, puts fires
//! out, grows and spreads them, and checks the end. The fleet over Zenoh runs
//! the same cores in separate processes, and a lockstep fleet run gives this
//! loop's trace exactly.

use crate::figure::{CellLook, Snapshot};
use crate::invariants::{Checker, Received, Violation};
use base_station::{Base, Mode, Order, UavReport};
use fire_world::trace::{self, Header};
use fire_world::{CellState, Outcome, World};
use messages::radio::{
    BaseRadio, DROP_INDEX, Direction, DroneRadio, Fate, GOAL_INDEX, LinkReport, Radio, RadioReport,
    TELEMETRY_INDEX,
};
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Scenario, Terrain};
use std::sync::Arc;
use uav_agent::agent::Agent;
use uav_agent::controllers::{ControllerKind, Controllers};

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

/// Runs one mission with the given controllers.
pub fn run(m: &Mission, controllers: &Arc<Controllers>) -> Result<Report, Violation> {
    run_observed(m, controllers, &mut |_| {})
}

/// [`run`], showing every state to `observe` (the live view's timeline):
/// after the orders of the state are known, before the world steps.
pub fn run_observed(
    m: &Mission,
    controllers: &Arc<Controllers>,
    observe: &mut dyn FnMut(Step<'_>),
) -> Result<Report, Violation> {
    let map = m.scenario.map.clone();
    let mut world = World::new(&m.scenario, m.uavs, m.seed);
    let mut base = Base::new(&map, m.mode, m.uavs);
    let mut agents: Vec<Agent> = (0..m.uavs)
        .map(|_| Agent::new(Arc::clone(controllers)))
        .collect();
    let mut checker = m.check.then(|| Checker::new(&map));
    let mut trace_text = m.trace.then(|| {
        let mut s = serde_json::to_string(&header(m, controllers.kind()))
            .expect("a header always serializes");
        s.push('\n');
        s
    });
    let mut frame = WorldTick {
        wire_version: messages::WIRE_VERSION,
        tick: messages::Tick(0),
        uavs: Vec::new(),
        burning: Vec::new(),
        fuel: 0,
        done: false,
    };
    let mut next = frame.clone();
    let mut orders: Vec<Order> = Vec::with_capacity(usize::from(m.uavs));
    let mut received = vec![
        Received {
            goal: None,
            drop_water: false
        };
        usize::from(m.uavs)
    ];
    let mut moves: Vec<Option<Move>> = vec![None; usize::from(m.uavs)];
    let mut snapshots = Vec::new();
    let mut trails: Vec<Vec<Cell>> = vec![vec![map.base()]; usize::from(m.uavs)];
    let mut uav_ticks = 0u64;
    let mut links = m.radio.as_ref().map(|r| Links {
        radio: r,
        seed: r.seed_for(m.seed),
        drones: vec![DroneRadio::default(); usize::from(m.uavs)],
        base: BaseRadio::new(m.uavs),
        reports: Vec::with_capacity(usize::from(m.uavs)),
        fates: vec![(Fate::Outage, false); usize::from(m.uavs)],
    });
    world.begin_tick_into(&mut frame);
    loop {
        if let Some(t) = trace_text.as_mut() {
            trace::frame_lines(&frame, t);
        }
        for (trail, u) in trails.iter_mut().zip(&frame.uavs) {
            if trail.last() != Some(&u.state.cell) {
                trail.push(u.state.cell);
            }
        }
        if m.snapshots.contains(&frame.tick.0) {
            snapshots.push(snapshot(&world, &frame, &mut trails));
        }
        if frame.done || (m.stop_when_lost && world.success_impossible()) {
            observe(Step {
                world: &world,
                frame: &frame,
                received: &received,
                links: links.as_ref().map(|l| l.fates.as_slice()),
            });
            break;
        }
        match links.as_mut() {
            None => {
                base.on_tick_into(&frame, &mut orders);
                for o in &orders {
                    received[usize::from(o.uav.0)] = Received {
                        goal: Some(o.goal),
                        drop_water: o.drop_water,
                    };
                }
                for ((agent, sense), (slot, r)) in agents
                    .iter_mut()
                    .zip(&frame.uavs)
                    .zip(moves.iter_mut().zip(&received))
                {
                    *slot = Some(agent.decide(frame.tick, sense, r.goal, r.drop_water));
                }
            }
            Some(l) => {
                l.exchange(&map, &frame, &mut base, &mut orders);
                // Each drone acts on the newest orders its link let through.
                let stale_after = l.radio.stale_after();
                let each = agents
                    .iter_mut()
                    .zip(&frame.uavs)
                    .zip(moves.iter_mut().zip(received.iter_mut()))
                    .zip(l.drones.iter_mut());
                for ((((agent, sense), (slot, r)), d), f) in each.zip(l.fates.iter_mut()) {
                    let stale_before = d.stale_ticks;
                    let (mv, goal, drop_water) =
                        agent.decide_over(d, frame.tick, sense, stale_after);
                    *slot = Some(mv);
                    *r = Received { goal, drop_water };
                    f.1 = d.stale_ticks > stale_before;
                }
            }
        }
        observe(Step {
            world: &world,
            frame: &frame,
            received: &received,
            links: links.as_ref().map(|l| l.fates.as_slice()),
        });
        uav_ticks += u64::from(m.uavs);
        world.apply(&moves);
        world.begin_tick_into(&mut next);
        if let Some(c) = checker.as_mut() {
            c.check(&world, &frame, &received, &moves, &next)?;
        }
        std::mem::swap(&mut frame, &mut next);
    }
    if snapshots.last().map(|s| s.tick) != Some(frame.tick.0) && !m.snapshots.is_empty() {
        snapshots.push(snapshot(&world, &frame, &mut trails));
    }
    let radio = links.map(|l| l.report());
    if let (Some(t), Some(r)) = (trace_text.as_mut(), radio.as_ref()) {
        trace::radio_line(r, t);
    }
    Ok(Report {
        outcome: world.outcome(),
        trace: trace_text,
        snapshots,
        uav_ticks,
        radio,
    })
}

/// Both ends of every emulated link, driven by the simulator.
struct Links<'a> {
    radio: &'a Radio,
    seed: u64,
    drones: Vec<DroneRadio>,
    base: BaseRadio,
    reports: Vec<UavReport>,
    /// This tick's Goal fate and stale flag per drone, for observers.
    fates: Vec<(Fate, bool)>,
}

impl Links<'_> {
    /// One tick over the radio: each drone radios its telemetry of state t;
    /// the base allocates from the newest telemetry it has (the fire map it
    /// takes from the world's frame); the orders go down the links.
    fn exchange(&mut self, map: &Map, frame: &WorldTick, base: &mut Base, orders: &mut Vec<Order>) {
        let t = frame.tick;
        let home = map.base();
        for (d, s) in self.drones.iter().zip(&frame.uavs) {
            let fate = self.radio.deliver(
                self.seed,
                s.uav,
                Direction::Up,
                t,
                TELEMETRY_INDEX,
                s.state.cell,
                home,
            );
            self.base.telemetry_sent(fate, d.telemetry(t, s));
        }
        base_station::assign::radio_reports(&mut self.base, frame, home, &mut self.reports);
        base.allocate_from_into(t, &frame.burning, &self.reports, orders);
        for o in orders.iter() {
            let i = usize::from(o.uav.0);
            let cell = frame.uavs[i].state.cell;
            let d = &mut self.drones[i];
            let fate = |index| {
                self.radio
                    .deliver(self.seed, o.uav, Direction::Down, t, index, cell, home)
            };
            let goal_fate = fate(GOAL_INDEX);
            self.fates[i].0 = goal_fate;
            d.goal_sent(t, goal_fate, o.goal);
            d.drop_sent(t, fate(DROP_INDEX), o.drop_water);
        }
    }

    fn report(self) -> RadioReport {
        RadioReport {
            links: self
                .drones
                .iter()
                .zip(&self.base.up)
                .enumerate()
                .map(|(i, (d, up))| LinkReport {
                    uav: i as u8,
                    down: d.down,
                    up: *up,
                    stale_ticks: d.stale_ticks,
                })
                .collect(),
            stale_after: self.radio.stale_after(),
        }
    }
}
