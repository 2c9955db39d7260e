//! World and base -> live view: what a person watching the fleet needs,
//! at most a few times a second (DESIGN 6's messages are every tick; a
//! browser redraws ten times a second at most, so the fleet sends the view
//! its latest state, not every one).

use crate::model::types::{Cell, Tick};
use crate::wire::versioned;
use crate::wire::world_to_all::WorldTick;
use serde::{Deserialize, Serialize};

/// The world's latest state and its own counts, exact where a view that
/// skips frames could only guess (which cell was put out, how many drops).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldView {
    pub wire_version: u16,
    /// The frame of the world's latest state, as the UAVs got it.
    pub frame: WorldTick,
    /// One letter per cell in map order: the terrain's symbol, or for a
    /// forest cell `.` unburnt, `L`/`M`/`H` burning, `x` put out, `_` burnt out.
    pub cells: String,
    /// Drop actions, engine failures, cells put out and burnt out so far.
    pub drops: u32,
    pub engine_failures: u32,
    pub put_out: u32,
    pub burnt_out: u32,
}

/// The goal the base last sent each UAV (`None`: none yet, or no goal).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BaseView {
    pub wire_version: u16,
    /// The tick of the orders.
    pub tick: Tick,
    pub goals: Vec<Option<Cell>>,
}

/// The world's every state since its last batch, oldest first: what a
/// recorder (launch's `--mcap`, `--foxglove`) needs of each tick, sent a
/// few times a second rather than with every tick (each sample of a
/// lockstep fleet costs a wake-up of every process that hears it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldStates {
    pub wire_version: u16,
    pub states: Vec<WorldState>,
}

/// One state for a recorder: the world's view, and the Moves it refused
/// so far (a live view does without them).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldState {
    pub view: WorldView,
    pub refused: u32,
}

/// The base's goals of every tick it allocated since its last batch.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BaseStates {
    pub wire_version: u16,
    pub states: Vec<BaseView>,
}

versioned!(WorldView, BaseView, WorldStates, BaseStates);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{WIRE_VERSION, decode, encode};

    #[test]
    fn view_samples_round_trip_and_a_cut_one_is_refused() {
        let b = BaseView {
            wire_version: WIRE_VERSION,
            tick: Tick(7),
            goals: vec![Some(Cell::new(3, 4)), None],
        };
        let bytes = encode(&b);
        assert_eq!(decode::<BaseView>(&bytes).unwrap(), b);
        assert!(decode::<BaseView>(&bytes[..bytes.len() - 1]).is_err());
        let w = WorldView {
            wire_version: WIRE_VERSION,
            frame: WorldTick {
                wire_version: WIRE_VERSION,
                tick: Tick(7),
                uavs: Vec::new(),
                burning: Vec::new(),
                fuel: 12,
                done: false,
            },
            cells: "#.Lx_B".into(),
            drops: 1,
            engine_failures: 2,
            put_out: 3,
            burnt_out: 4,
        };
        assert_eq!(decode::<WorldView>(&encode(&w)).unwrap(), w);
    }
}
