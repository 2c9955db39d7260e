//! What the allocation reads and writes: the [`Mode`], what the base knows
//! of each UAV ([`UavReport`], from the world's frame or the drone's own
//! telemetry) and what it tells it ([`Order`]).

use crate::error::{Error, Result};
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_base::Telemetry;
use messages::{Cell, Heading, Tick, UavId, UavState, WIRE_VERSION, Water};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How a cluster's UAVs are given fires (section V.B of the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The UAV nearest the centroid picks; the whole cluster follows it.
    Sync,
    /// Each UAV picks a fire of its own while the cluster has one left.
    NonSync,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Sync => "sync",
            Mode::NonSync => "nonsync",
        }
    }
}

/// The command-line spelling is [`Mode::name`]: one name per mode.
impl clap::ValueEnum for Mode {
    fn value_variants<'a>() -> &'a [Self] {
        &[Mode::Sync, Mode::NonSync]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = Error;

    /// `sync` or `nonsync` (also `non-sync`, `non_sync`), any case.
    fn from_str(s: &str) -> Result<Mode> {
        match s.trim().to_ascii_lowercase().as_str() {
            "sync" => Ok(Mode::Sync),
            "nonsync" | "non-sync" | "non_sync" => Ok(Mode::NonSync),
            other => Err(Error::Input(format!(
                "unknown mode '{other}' (use sync or nonsync)"
            ))),
        }
    }
}

/// What the base knows of one UAV when it allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavReport {
    pub uav: UavId,
    /// Its state: the cell is the `x` of the cost; heading and water are
    /// carried for the caller, DESIGN 5 does not use them.
    pub state: UavState,
    /// Not (StopSignal on and landed), DESIGN 8: see
    /// `StopSignal::allows_allocation`.
    pub available: bool,
    /// The goal it is flying to, if it was given one.
    pub goal: Option<Cell>,
    /// It has entered that goal since it was assigned (DESIGN 8).
    pub entered_goal: bool,
}

impl UavReport {
    /// An available UAV at `cell` with no goal, heading N with a full tank.
    pub fn new(uav: UavId, cell: Cell) -> UavReport {
        UavReport {
            uav,
            state: UavState {
                cell,
                heading: Heading::N,
                water: Water::FULL,
            },
            available: true,
            goal: None,
            entered_goal: false,
        }
    }

    /// The same with a goal, entered since assigned or not.
    pub fn with_goal(mut self, goal: Cell, entered: bool) -> UavReport {
        self.goal = Some(goal);
        self.entered_goal = entered;
        self
    }

    /// The same, landed by an engine failure (not available).
    pub fn landed(mut self) -> UavReport {
        self.available = false;
        self
    }

    /// The goal the switching penalty measures from: the goal while it has
    /// not been entered since it was assigned. A goal on the base is no fire
    /// goal (it is what "no fires" sends) and carries no penalty.
    pub fn penalty_goal(&self, base: Cell) -> Option<Cell> {
        self.goal.filter(|&g| g != base && !self.entered_goal)
    }

    /// What an unavailable UAV keeps: its goal (the base before any), with
    /// DropWater on exactly for a fire goal.
    pub(super) fn kept_order(&self, base: Cell) -> Order {
        let goal = self.goal.unwrap_or(base);
        Order {
            uav: self.uav,
            goal,
            drop_water: goal != base,
        }
    }
}

/// From the drone's own radioed telemetry (the emulated radio's path).
impl From<&Telemetry> for UavReport {
    fn from(t: &Telemetry) -> UavReport {
        UavReport {
            uav: t.uav,
            state: t.state,
            available: t.is_available(),
            goal: t.goal,
            entered_goal: t.entered_goal,
        }
    }
}

/// The reports the base allocates tick `frame.tick` from over an emulated
/// radio: each UAV's newest telemetry `links` has let through, or
/// for a UAV never heard from, the base's cell with no goal (where every UAV
/// starts); unavailable when the world's frame says it is offline. Returns
/// how many were heard from. The simulator and the base process both take
/// this one path.
pub fn radio_reports(
    links: &mut fleet_runtime::BaseRadio,
    frame: &messages::wire::world_to_all::WorldTick,
    home: Cell,
    out: &mut Vec<UavReport>,
) -> u16 {
    out.clear();
    let mut heard = 0u16;
    for s in &frame.uavs {
        let mut r = match links.newest(s.uav, frame.tick) {
            Some(tel) => {
                heard += 1;
                UavReport::from(&tel)
            }
            None => UavReport::new(s.uav, home),
        };
        r.available &= s.online;
        out.push(r);
    }
    heard
}

/// What the base tells one UAV for a tick: its Goal and its DropWater.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Order {
    pub uav: UavId,
    pub goal: Cell,
    pub drop_water: bool,
}

impl Order {
    /// The wire message of this order for `tick`.
    pub fn message(&self, tick: Tick) -> Orders {
        Orders {
            wire_version: WIRE_VERSION,
            tick,
            uav: self.uav,
            goal: self.goal,
            drop_water: self.drop_water,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_parse_in_any_case_and_refuse_others() {
        assert_eq!("Sync".parse::<Mode>(), Ok(Mode::Sync));
        assert_eq!("non-sync".parse::<Mode>(), Ok(Mode::NonSync));
        assert_eq!(
            "fast".parse::<Mode>().unwrap_err().to_string(),
            "unknown mode 'fast' (use sync or nonsync)"
        );
    }

    #[test]
    fn telemetry_reads_as_a_report() {
        let t = Telemetry {
            wire_version: WIRE_VERSION,
            tick: Tick(3),
            uav: UavId(2),
            state: UavState::default(),
            goal: Some(Cell::new(5, 5)),
            entered_goal: true,
            stop_signal: true,
            landed: false,
        };
        let r = UavReport::from(&t);
        assert!(r.available, "flying with StopSignal on is still available");
        assert_eq!((r.goal, r.entered_goal), (Some(Cell::new(5, 5)), true));
        assert!(!UavReport::from(&Telemetry { landed: true, ..t }).available);
    }

    #[test]
    fn the_largest_fleet_heard_over_the_radio_counts_every_drone() {
        use fleet_runtime::BaseRadio;
        use messages::radio::Fate;
        use messages::wire::world_to_all::{Fire, StopSignal, UavSense, WorldTick};
        let n = UavId::MAX_FLEET;
        let home = Cell::new(0, 4);
        let uavs: Vec<UavSense> = UavId::fleet(n)
            .map(|uav| UavSense {
                uav,
                state: UavState {
                    cell: home,
                    ..UavState::default()
                },
                stop_signal: StopSignal(false),
                fire: Fire(false),
                landed: false,
                online: true,
            })
            .collect();
        let frame = WorldTick {
            wire_version: WIRE_VERSION,
            tick: Tick(0),
            uavs,
            burning: Vec::new(),
            fuel: 300,
            done: false,
        };
        let mut links = BaseRadio::new(n);
        for s in &frame.uavs {
            let t = messages::wire::uav_to_base::GoalMemory::default().telemetry(Tick(0), s);
            links.receive(Fate::Arrives(Tick(0)), t);
        }
        let mut out = Vec::new();
        assert_eq!(radio_reports(&mut links, &frame, home, &mut out), n);
        assert_eq!(out.len(), usize::from(n));
    }
}
