//! The world step of DESIGN 8, split so that the fleet and the simulator share it.
//!
//! How it works: tick `t` reads state `t` and makes state `t + 1`.
//! [`World::begin_tick`] does step (1), the engine failures, and returns the
//! tick frame of state `t`. Step (2), the base's allocation, happens outside.
//! [`World::apply`] takes one `Option<Move>` per UAV and does steps (3) to
//! (6): moves, stops and drops, extinguishing, growth and spread, and the end
//! check on state `t + 1`. [`World::validate`] is the check `apply` runs on
//! each Move, public so that a shell can log a refusal where it arrives.
//!
//! A UAV with no Move (`None`: missed deadline or lost) or with a refused
//! one *holds*: it keeps cell, heading and water. A hold is not a Stop: it
//! does not advance the landing count and leaves `landed` as it was.
//!
//! ```
//! use fire_world::World;
//! use messages::Scenario;
//!
//! // S3 with no UAVs: both fires burn the whole forest down.
//! let s3 = Scenario::load("S3").unwrap();
//! let mut world = World::new(&s3, 0, 1);
//! while !world.is_done() {
//!     world.begin_tick();
//!     world.apply(&[]);
//! }
//! let out = world.outcome();
//! assert_eq!((out.fuel, out.burnt_out, out.success), (0, 50, false));
//! ```

use crate::fire::{CellState, Forest};
use crate::outcome::Outcome;
use crate::uav::{EngineFailures, UavStatus};
use crate::validate::{MoveRefused, UavView, check_transition};
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Intensity, Map, Params, Scenario, Tick, UavId, Viable, WIRE_VERSION};

/// The world of one run: fire, UAVs, clock and the engine-failure draws.
#[derive(Debug, Clone)]
pub struct World {
    map: Map,
    phi: Viable,
    params: Params,
    forest: Forest,
    uavs: Vec<UavStatus>,
    engine: EngineFailures,
    tick: Tick,
    /// Step (1) has run for the current tick.
    begun: bool,
    done: bool,
    max_burning: u32,
}

/// A refused Move and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// The slot the Move came in (its sender).
    pub uav: UavId,
    pub reason: MoveRefused,
}

/// What one [`World::apply`] did. Lists are in id or cell order; they
/// allocate only when something happened.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StepReport {
    /// The tick applied: the report is about making state `tick + 1`.
    pub tick: Tick,
    /// Refused Moves: each counted as a fault, the UAV held its state.
    pub refused: Vec<Refusal>,
    /// UAVs with no Move this tick: they held their state.
    pub missed: Vec<UavId>,
    /// Drops that landed on a burning cell / on anything else.
    pub drops_on_fire: u32,
    pub drops_wasted: u32,
    pub extinguished: Vec<Cell>,
    /// Cells lit by spread, with the intensity they took.
    pub ignited: Vec<(Cell, Intensity)>,
    pub burnt_out: Vec<Cell>,
    /// The run ended at state `tick + 1` (or had ended before: nothing was applied).
    pub done: bool,
}

impl World {
    /// State 0 of a run: the scenario's fires, `n_uavs` UAVs at the base
    /// heading N with full tanks, StopSignal off, not landed.
    pub fn new(scenario: &Scenario, n_uavs: u16, seed: u64) -> World {
        let fires: Vec<(Cell, Intensity)> = scenario
            .fires
            .iter()
            .map(|f| (f.cell, f.intensity))
            .collect();
        let forest = Forest::new(&scenario.map, &fires);
        let base = scenario.map.base();
        let heading = scenario.map.start_heading();
        let max_burning = forest.burning_count() as u32;
        let done = forest.burning_count() == 0 || scenario.params.max_ticks == 0;
        World {
            phi: scenario.map.viable(),
            map: scenario.map.clone(),
            params: scenario.params,
            forest,
            uavs: UavId::fleet(n_uavs)
                .map(|i| UavStatus::at_base(i, base, heading))
                .collect(),
            engine: EngineFailures::new(seed, scenario.params.p_fail),
            tick: Tick(0),
            begun: false,
            done,
            max_burning,
        }
    }

    /// Marks a UAV's agent as heard or lost (the fleet's liveliness). An
    /// offline UAV is shown so in the frames; it holds while it sends nothing.
    /// Unknown ids are ignored.
    pub fn set_online(&mut self, id: UavId, online: bool) {
        if let Some(u) = self.uavs.get_mut(usize::from(id.0)) {
            u.online = online;
        }
    }

    /// The current state `t`: the world after `t` ticks.
    pub fn tick(&self) -> Tick {
        self.tick
    }

    /// The run has ended: no cell burns, or state `max_ticks` is reached.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Fuel has fallen below `min_fuel`; since fuel never rises, the run
    /// cannot succeed any more. This does not end the run by itself:
    /// experiments may stop early on it, the fleet runs on.
    pub fn success_impossible(&self) -> bool {
        self.forest.fuel() < self.params.min_fuel
    }

    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The viable set Phi of the map, as the validator uses it.
    pub fn viable(&self) -> &Viable {
        &self.phi
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The fire model, read-only (cell states, fuel, burning list).
    pub fn forest(&self) -> &Forest {
        &self.forest
    }

    /// Shorthand for `forest().state(cell)`.
    pub fn cell_state(&self, cell: Cell) -> CellState {
        self.forest.state(cell)
    }

    /// A cell as one letter, as the live view and `WorldView::cells` show
    /// it: the terrain's symbol, or for forest `.` unburnt, `L`/`M`/`H`
    /// burning, `x` put out, `_` burnt out.
    pub fn cell_letter(&self, cell: Cell) -> char {
        match self.cell_state(cell) {
            CellState::Unburnt => '.',
            CellState::Burning { intensity, .. } => intensity.letter(),
            CellState::Extinguished => 'x',
            CellState::BurntOut => '_',
            CellState::NotForest => self.map().terrain(cell).map_or('#', |t| t.symbol()),
        }
    }

    /// Fuel left in all forest cells.
    pub fn fuel(&self) -> u32 {
        self.forest.fuel()
    }

    pub fn uav_count(&self) -> u16 {
        self.uavs.len() as u16
    }

    pub fn uav(&self, id: UavId) -> Option<&UavStatus> {
        self.uavs.get(usize::from(id.0))
    }

    pub fn uavs(&self) -> &[UavStatus] {
        &self.uavs
    }

    /// How far the engine-failure stream has been drawn: two worlds alike
    /// in everything else may differ here (a UAV under StopSignal draws
    /// nothing).
    pub fn engine_position(&self) -> u128 {
        self.engine.position()
    }

    /// Step (1) of tick `t` (engine failures, none at `t = 0` or once the
    /// run is done), then the frame of state `t`. Calling it again in the
    /// same tick draws nothing more and returns the same frame.
    pub fn begin_tick(&mut self) -> WorldTick {
        let mut frame = WorldTick {
            wire_version: WIRE_VERSION,
            tick: self.tick,
            uavs: Vec::with_capacity(self.uavs.len()),
            burning: Vec::with_capacity(self.forest.burning_count()),
            fuel: 0,
            done: self.done,
        };
        self.begin_tick_into(&mut frame);
        frame
    }

    /// [`World::begin_tick`] writing into a reused frame, for loops that
    /// run millions of ticks.
    pub fn begin_tick_into(&mut self, frame: &mut WorldTick) {
        self.engine_failures();
        self.frame_into(frame);
    }

    fn engine_failures(&mut self) {
        if self.begun || self.done {
            return;
        }
        self.begun = true;
        if self.tick.0 == 0 {
            return;
        }
        for u in &mut self.uavs {
            if !u.stop_signal.0 && self.engine.draw() {
                u.fail_engine();
            }
        }
    }

    /// The frame of the current state, without running step (1).
    pub fn frame_into(&self, frame: &mut WorldTick) {
        frame.wire_version = WIRE_VERSION;
        frame.tick = self.tick;
        frame.uavs.clear();
        frame.uavs.extend(
            self.uavs
                .iter()
                .map(|u| u.sense(self.forest.is_burning(u.state.cell))),
        );
        frame.burning.clear();
        frame.burning.extend(self.forest.burning());
        frame.fuel = self.forest.fuel();
        frame.done = self.done;
    }

    /// Checks one Move against DESIGN 3 and 8 at the current state: right
    /// tick, known UAV, a Stop iff StopSignal is on and its cell does not
    /// burn, otherwise a legal move into Phi, and the water rule.
    pub fn validate(&self, m: &Move) -> Result<(), MoveRefused> {
        self.check(m).map(|_| ())
    }

    /// As `validate`, returning whether the Move is a Stop.
    fn check(&self, m: &Move) -> Result<bool, MoveRefused> {
        if m.tick != self.tick {
            return Err(MoveRefused::WrongTick {
                expected: self.tick,
                got: m.tick,
            });
        }
        let Some(u) = self.uavs.get(usize::from(m.uav.0)) else {
            return Err(MoveRefused::UnknownUav {
                uav: m.uav,
                fleet: self.uav_count(),
            });
        };
        let view = UavView {
            state: u.state,
            stop_signal: u.stop_signal,
            fire: self.forest.is_burning(u.state.cell),
        };
        check_transition(&self.map, &self.phi, &view, m)
    }

    /// Steps (3) to (6) of the current tick; `moves[i]` is UAV `i`'s Move
    /// (missing entries count as `None`). Runs step (1) first if
    /// [`World::begin_tick`] was not called. Once the run is done nothing
    /// changes and the report says `done`.
    ///
    /// Entries past the fleet size are refused as `UnknownUav` (no fault is
    /// counted: there is no such UAV).
    pub fn apply(&mut self, moves: &[Option<Move>]) -> StepReport {
        self.apply_moves(moves, false)
    }

    /// [`World::apply`] for Moves that each passed [`World::validate`] in
    /// this state (after step (1)), as the world process checks them on
    /// arrival: they are not checked a second time. Called before step
    /// (1), it checks them as `apply` does (the failures may have changed
    /// what is valid).
    pub fn apply_validated(&mut self, moves: &[Option<Move>]) -> StepReport {
        self.apply_moves(moves, true)
    }

    fn apply_moves(&mut self, moves: &[Option<Move>], validated: bool) -> StepReport {
        let trusted = validated && self.begun;
        let mut report = StepReport {
            tick: self.tick,
            ..StepReport::default()
        };
        if self.done {
            report.done = true;
            return report;
        }
        self.engine_failures();
        // (3) Each Move is checked against state t: a UAV's check reads only
        // its own state and which cells burn, and drops change no cell's
        // burning until step (4), so the order of UAVs does not matter.
        for i in 0..self.uavs.len() {
            let id = UavId(i as u16);
            let Some(m) = moves.get(i).copied().flatten() else {
                self.uavs[i].missed += 1;
                report.missed.push(id);
                continue;
            };
            let verdict = if m.uav != id {
                Err(MoveRefused::WrongSender {
                    sender: id,
                    claimed: m.uav,
                })
            } else if trusted {
                let stopped = self.uavs[i].state.is_stop_to(m.next);
                debug_assert_eq!(self.check(&m), Ok(stopped), "a validated move");
                Ok(stopped)
            } else {
                self.check(&m)
            };
            match verdict {
                Ok(stopped) => {
                    if m.dropped {
                        if self.forest.drop_water(m.next.cell) {
                            report.drops_on_fire += 1;
                        } else {
                            report.drops_wasted += 1;
                        }
                    }
                    self.uavs[i].accept(m.next, stopped, m.dropped, self.params.stop_ticks);
                }
                Err(reason) => {
                    self.uavs[i].faults += 1;
                    report.refused.push(Refusal { uav: id, reason });
                }
            }
        }
        for (i, m) in moves.iter().enumerate().skip(self.uavs.len()) {
            if let Some(m) = m {
                report.refused.push(Refusal {
                    uav: UavId(u16::try_from(i).unwrap_or(u16::MAX)),
                    reason: MoveRefused::UnknownUav {
                        uav: m.uav,
                        fleet: self.uav_count(),
                    },
                });
            }
        }
        // (4) and (5).
        self.forest.extinguish(&mut report.extinguished);
        self.forest
            .grow_and_spread(&mut report.ignited, &mut report.burnt_out);
        // (6) End check on state t + 1.
        self.tick = self.tick.next();
        self.begun = false;
        debug_assert_eq!(self.forest.now(), self.tick);
        let burning = self.forest.burning_count() as u32;
        self.max_burning = self.max_burning.max(burning);
        self.done = burning == 0 || self.tick.0 >= self.params.max_ticks;
        report.done = self.done;
        report
    }

    /// The run's outcome so far; final once [`World::is_done`].
    pub fn outcome(&self) -> Outcome {
        let fuel = self.forest.fuel();
        Outcome {
            success: self.forest.burning_count() == 0 && fuel >= self.params.min_fuel,
            ticks: self.tick.0,
            time_s: u64::from(self.tick.0) * u64::from(Tick::SECONDS),
            fuel,
            drops: self.uavs.iter().map(|u| u.drops).sum(),
            extinguished: self.forest.extinguished_count(),
            burnt_out: self.forest.burnt_out_count(),
            max_burning: self.max_burning,
            engine_failures: self.uavs.iter().map(|u| u.engine_failures).sum(),
            faults: self.uavs.iter().map(|u| u.faults).sum(),
        }
    }
}

#[cfg(test)]
mod tests;
