//! Errors of the base station: bad input to the pure entry point, the CLI
//! or a snapshot restore. The per-tick core ([`crate::Base`]) never fails.

use messages::{Cell, UavId};

/// What was wrong with the input, named after what failed.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum Error {
    /// A fire cell is off the map.
    #[error("fire at {cell} is off the {width}x{height} map")]
    FireOffMap { cell: Cell, width: u8, height: u8 },
    /// A fire sits on a cell that cannot burn (`what` names the terrain).
    #[error("fire at {cell} is on {what}")]
    FireNotForest { cell: Cell, what: &'static str },
    /// The same cell is given twice in the burning set.
    #[error("two fires at {cell}")]
    DuplicateFire { cell: Cell },
    /// A UAV, or its goal, is off the map or on an obstacle.
    #[error("UAV {uav}: {what} {cell} is not a flyable cell of the map")]
    UavCell {
        uav: UavId,
        what: &'static str,
        cell: Cell,
    },
    /// Two reports for the same UAV.
    #[error("two reports for UAV {uav}")]
    DuplicateUav { uav: UavId },
    /// More UAVs than a `UavId` can name.
    #[error("{count} UAVs given, at most {} can be named", UavId::MAX_FLEET)]
    TooManyUavs { count: usize },
    /// A snapshot that does not fit the map it is restored on.
    #[error("snapshot: {0}")]
    Snapshot(String),
    /// Command-line text that could not be read (the message says which and why).
    #[error("{0}")]
    Input(String),
}

pub type Result<T> = std::result::Result<T, Error>;
