//! A recording read back (with the mcap crate, not the SDK that wrote it):
//! its header and, per state, what the trace holds of it (every cell and
//! every UAV's pose, water and flags), so `launch replay` can compare a
//! recording with its re-run state by state.

use super::scene::{CELL_CODES, uav_entity};
use super::{Frame, METADATA};
use fire_world::trace::Header;
use foxglove::Decode;
use foxglove::messages::{Grid, SceneUpdate};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// The MCAP magic: how `replay` tells a recording from a trace.
pub const MAGIC: &[u8] = mcap::MAGIC;

/// One UAV at one state, as the trace has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UavState {
    pub id: u16,
    pub x: u8,
    pub y: u8,
    pub heading: String,
    pub water: u8,
    pub landed: bool,
    pub failure: bool,
}

impl fmt::Display for UavState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "uav-{} at ({},{}) heading {} water {}",
            self.id, self.x, self.y, self.heading, self.water
        )?;
        if self.landed {
            write!(f, ", landed")?;
        }
        if self.failure {
            write!(f, ", engine failure")?;
        }
        Ok(())
    }
}

/// One state: its cells' letters (map order) and its UAVs (id order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct State {
    pub tick: u32,
    pub cells: String,
    pub uavs: Vec<UavState>,
}

impl State {
    /// The state of a view's frame.
    pub fn of(f: &Frame) -> State {
        State {
            tick: f.tick,
            cells: f.cells.clone(),
            uavs: f
                .uavs
                .iter()
                .map(|u| UavState {
                    id: u.id,
                    x: u.x,
                    y: u.y,
                    heading: u.heading.clone(),
                    water: u.water,
                    landed: u.landed,
                    failure: u.failure,
                })
                .collect(),
        }
    }

    /// What differs between this state (the recording's) and `other`
    /// (the replay's), in words; `None` if nothing.
    pub fn differs(&self, other: &State, width: u8) -> Option<String> {
        for (a, b) in self.uavs.iter().zip(&other.uavs) {
            if a != b {
                return Some(format!("recording: {a}\n  replay:    {b}"));
            }
        }
        if self.uavs.len() != other.uavs.len() {
            return Some(format!(
                "recording: {} UAVs\n  replay:    {} UAVs",
                self.uavs.len(),
                other.uavs.len()
            ));
        }
        let w = usize::from(width.max(1));
        let cell = self
            .cells
            .chars()
            .zip(other.cells.chars())
            .position(|(a, b)| a != b);
        if let Some(i) = cell {
            let letter = |s: &str| s.chars().nth(i).unwrap_or('?');
            return Some(format!(
                "recording: cell ({},{}) '{}'\n  replay:    cell ({},{}) '{}'",
                i % w,
                i / w,
                letter(&self.cells),
                i % w,
                i / w,
                letter(&other.cells)
            ));
        }
        (self.cells.len() != other.cells.len()).then(|| "the maps differ in size".to_string())
    }
}

/// A recording: its header and its states in tick order.
#[derive(Debug, Clone)]
pub struct Recording {
    pub header: Header,
    pub metadata: BTreeMap<String, String>,
    pub states: Vec<State>,
}

/// Why a file is not a recording that can be replayed; each is one line.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{0}: cannot read: {1}")]
    Io(String, std::io::Error),
    #[error("{0}: not a complete MCAP file ({1}); was the recording cut short?")]
    Mcap(String, mcap::McapError),
    #[error("{0}: an MCAP file, but not a recording of this fleet (no '{METADATA}' metadata)")]
    Foreign(String),
    #[error("{0}: the recording's header does not read: {1}")]
    Header(String, String),
    #[error("{0}: {1}")]
    Content(String, String),
}

/// Reads a recording.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let name = path.display().to_string();
    let buf = std::fs::read(path).map_err(|e| ReadError::Io(name.clone(), e))?;
    let mut metadata = None;
    for r in mcap::read::LinearReader::new(&buf).map_err(|e| ReadError::Mcap(name.clone(), e))? {
        match r.map_err(|e| ReadError::Mcap(name.clone(), e))? {
            mcap::records::Record::Metadata(m) if m.name == METADATA => {
                metadata = Some(m.metadata);
            }
            _ => {}
        }
    }
    let metadata = metadata.ok_or_else(|| ReadError::Foreign(name.clone()))?;
    let line = metadata
        .get("header")
        .ok_or_else(|| ReadError::Header(name.clone(), "no 'header' entry".into()))?;
    let header: Header =
        serde_json::from_str(line).map_err(|e| ReadError::Header(name.clone(), e.to_string()))?;
    let states = states(&buf).map_err(|e| match e {
        Bad::Mcap(e) => ReadError::Mcap(name.clone(), e),
        Bad::Content(s) => ReadError::Content(name.clone(), s),
    })?;
    Ok(Recording {
        header,
        metadata,
        states,
    })
}

enum Bad {
    Mcap(mcap::McapError),
    Content(String),
}

/// The states of a recording: each `/map` grid with the `/uavs` update of
/// the same log time.
fn states(buf: &[u8]) -> Result<Vec<State>, Bad> {
    let mut grids: BTreeMap<u64, String> = BTreeMap::new();
    let mut uavs: BTreeMap<u64, Vec<UavState>> = BTreeMap::new();
    for m in mcap::MessageStream::new(buf).map_err(Bad::Mcap)? {
        let m = m.map_err(Bad::Mcap)?;
        let at = m.log_time;
        match m.channel.topic.as_str() {
            "/map" => {
                let g = Grid::decode(&*m.data)
                    .map_err(|e| Bad::Content(format!("a /map message does not decode: {e}")))?;
                grids.insert(at, cells(&g)?);
            }
            "/uavs" => {
                let u = SceneUpdate::decode(&*m.data)
                    .map_err(|e| Bad::Content(format!("a /uavs message does not decode: {e}")))?;
                uavs.insert(at, scene_uavs(&u)?);
            }
            _ => {}
        }
    }
    let per_tick = super::scene::log_time(1);
    grids
        .into_iter()
        .map(|(at, cells)| {
            let tick = u32::try_from(at / per_tick)
                .map_err(|_| Bad::Content(format!("log time {at} is past any tick")))?;
            let uavs = uavs.remove(&at).ok_or_else(|| {
                Bad::Content(format!("tick {tick} has a /map grid but no /uavs update"))
            })?;
            Ok(State { tick, cells, uavs })
        })
        .collect()
}

/// The cell letters of a grid's `cell` field.
fn cells(g: &Grid) -> Result<String, Bad> {
    let stride = g.cell_stride.max(1) as usize;
    g.data
        .chunks(stride)
        .map(|c| {
            CELL_CODES
                .get(usize::from(c[0]))
                .copied()
                .ok_or_else(|| Bad::Content(format!("a grid cell has code {}", c[0])))
        })
        .collect()
}

/// The UAVs of a `/uavs` update, from each entity's metadata.
fn scene_uavs(u: &SceneUpdate) -> Result<Vec<UavState>, Bad> {
    u.entities
        .iter()
        .map(|e| {
            let get = |k: &str| {
                e.metadata
                    .iter()
                    .find(|p| p.key == k)
                    .map(|p| p.value.as_str())
                    .ok_or_else(|| Bad::Content(format!("entity '{}' has no '{k}'", e.id)))
            };
            let num = |k: &str| -> Result<u16, Bad> {
                get(k)?
                    .parse()
                    .map_err(|_| Bad::Content(format!("entity '{}': '{k}' is not a number", e.id)))
            };
            let small = |k: &str| -> Result<u8, Bad> {
                u8::try_from(num(k)?)
                    .map_err(|_| Bad::Content(format!("entity '{}': '{k}' is out of range", e.id)))
            };
            let id = num("id")?;
            if e.id != uav_entity(id) {
                return Err(Bad::Content(format!(
                    "entity '{}' says it is UAV {id}",
                    e.id
                )));
            }
            Ok(UavState {
                id,
                x: small("x")?,
                y: small("y")?,
                heading: get("heading")?.to_string(),
                water: small("water")?,
                landed: get("landed")? == "true",
                failure: get("failure")? == "true",
            })
        })
        .collect()
}

/// Whether a file is an MCAP file (by its magic), not a trace.
pub fn is_mcap(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == MAGIC)
}
