//! What the live view shows, as JSON: the map once, then one [`Frame`] per
//! state of the world. The page draws exactly these values and exposes
//! them as DOM data attributes, and `GET /state` returns them to scripts.

use base_station::{Mode, UavReport};
use fire_world::Outcome;
use messages::radio::Fate;
use messages::wire::view::WorldView;
use messages::wire::world_to_all::{Burning, WorldTick};
use messages::{Cell, Map};
use serde::Serialize;

/// The map and the run, sent with every state (small next to a frame).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MapView {
    pub scenario: String,
    /// `sim`, `replay` or `fleet`: the page offers the player's controls
    /// for the first two.
    pub source: &'static str,
    pub uavs: u16,
    pub mode: &'static str,
    pub seed: u64,
    pub width: u8,
    pub height: u8,
    /// One terrain symbol per cell in [`Map::cells`] order (south row
    /// first): `#` border, `.` forest, `O` obstacle, `B` base.
    pub terrain: String,
    pub base: [u8; 2],
    /// The radio is emulated: each UAV has a link state.
    pub radio: bool,
}

impl MapView {
    pub fn new(
        map: &Map,
        scenario: &str,
        source: &'static str,
        uavs: u16,
        mode: Mode,
        seed: u64,
        radio: bool,
    ) -> MapView {
        let b = map.base();
        MapView {
            scenario: scenario.to_string(),
            source,
            uavs,
            mode: mode.name(),
            seed,
            width: map.width(),
            height: map.height(),
            terrain: terrain(map),
            base: [b.x, b.y],
            radio,
        }
    }
}

impl MapView {
    /// The map and run of a mission (in-process, or a fleet's).
    pub fn of_mission(m: &crate::sim::Mission, source: &'static str) -> MapView {
        MapView::new(
            &m.scenario.map,
            &m.scenario.name,
            source,
            m.uavs,
            m.mode,
            m.seed,
            m.radio.is_some(),
        )
    }
}

/// The map's terrain, one symbol per cell in map order (a forest cell as
/// unburnt).
pub(super) fn terrain(map: &Map) -> String {
    map.cells()
        .map(|c| map.terrain(c).map_or('#', |t| t.symbol()))
        .collect()
}

/// One state of the mission.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Frame {
    pub tick: u32,
    /// Mission time, 3 s a tick.
    pub time_s: u64,
    pub fuel: u32,
    pub burning: u32,
    #[serde(flatten)]
    pub counters: Counters,
    pub done: bool,
    /// One letter per cell in map order: the terrain's symbol, or for a
    /// forest cell `.` unburnt, `L`/`M`/`H` burning, `x` put out, `_` burnt out.
    pub cells: String,
    pub fires: Vec<FireView>,
    pub uavs: Vec<UavView>,
    /// The base's clusters of this state's fires, in priority order.
    pub clusters: Vec<ClusterView>,
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
pub struct FireView {
    pub x: u8,
    pub y: u8,
    /// `L`, `M` or `H`.
    pub i: char,
}

#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct UavView {
    pub id: u16,
    pub x: u8,
    pub y: u8,
    /// N, E, S, W.
    pub heading: String,
    pub water: u8,
    /// The goal it flies to at this state, if it has one.
    pub goal: Option<[u8; 2]>,
    pub landed: bool,
    /// StopSignal on: an engine failure.
    pub failure: bool,
    /// The world hears its process (always true in-process).
    pub online: bool,
    /// Its radio link at this tick, when the radio is emulated.
    pub link: Option<LinkState>,
    /// It flies on a goal older than the radio's `stale_after` ticks.
    pub stale: bool,
}

/// A radio link's state at one tick: what became of the goal the base sent
/// down it (that the drone flies on an old goal is [`UavView::stale`]).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LinkState {
    /// Arrived in its tick.
    Delivered,
    /// Arrives in a later tick.
    Late,
    /// Lost to range, the base loss or the bandwidth cap.
    Lost,
    /// Lost in a scheduled outage.
    Outage,
}

impl LinkState {
    /// The state of a link whose goal of tick `t` met `fate`.
    pub(super) fn of(t: u32, fate: Fate) -> LinkState {
        match fate {
            Fate::Arrives(a) if a.0 <= t => LinkState::Delivered,
            Fate::Arrives(_) => LinkState::Late,
            Fate::Outage => LinkState::Outage,
            Fate::Range | Fate::Bandwidth => LinkState::Lost,
        }
    }
}

/// One drone's link at a tick: its state (none without a radio) and
/// whether the drone flies on a stale goal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Link {
    pub state: Option<LinkState>,
    pub stale: bool,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ClusterView {
    /// Centroid, in cells.
    pub cx: f64,
    pub cy: f64,
    pub priority: u32,
    /// UAVs the base shares out to it.
    pub share: u32,
    pub fires: Vec<[u8; 2]>,
}

/// What a state shows that the world's frame does not carry. Each is the
/// world's own count, never inferred from frames: in sim and replay read
/// off the in-process world ([`Counters::of_outcome`]), in the fleet off
/// the world's [`WorldView`] ([`Counters::of_world`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    pub drops: u32,
    /// Refused moves in sim and replay; in the fleet, the fault events
    /// (kills, restarts, losses) seen so far.
    pub faults: u32,
    pub engine_failures: u32,
    pub put_out: u32,
    pub burnt_out: u32,
    /// Moves the world refused so far: in sim and replay the same as
    /// `faults`; in a fleet, known to a recorder only (else `null`).
    pub refused: Option<u32>,
}

impl Counters {
    /// The counts of the in-process world's outcome so far.
    pub(super) fn of_outcome(o: &Outcome) -> Counters {
        Counters {
            drops: o.drops,
            faults: o.faults,
            engine_failures: o.engine_failures,
            put_out: o.extinguished,
            burnt_out: o.burnt_out,
            refused: Some(o.faults),
        }
    }

    /// The counts a fleet's world sent in its view, with the `faults`
    /// events the fleet's supervisor reported.
    pub(super) fn of_world(v: &WorldView, faults: u32) -> Counters {
        Counters {
            drops: v.drops,
            faults,
            engine_failures: v.engine_failures,
            put_out: v.put_out,
            burnt_out: v.burnt_out,
            refused: None,
        }
    }
}

/// The base's clusters and shares for a state, from its own pure
/// allocation (the UAVs as the frame shows them, with their goals).
fn clusters(map: &Map, frame: &WorldTick, goals: &[Option<Cell>], mode: Mode) -> Vec<ClusterView> {
    if frame.burning.is_empty() {
        return Vec::new();
    }
    let reports: Vec<UavReport> = frame
        .uavs
        .iter()
        .zip(goals.iter().copied().chain(std::iter::repeat(None)))
        .map(|(u, g)| UavReport {
            uav: u.uav,
            state: u.state,
            available: u.is_available(),
            goal: g,
            entered_goal: false,
        })
        .collect();
    match base_station::allocate(map, &frame.burning, &reports, mode) {
        Ok(a) => a
            .clusters
            .iter()
            .map(|c| ClusterView {
                cx: f64::from(c.centroid.x2) / 2.0,
                cy: f64::from(c.centroid.y2) / 2.0,
                priority: c.priority,
                share: c.share,
                fires: c.members.iter().map(|b| [b.cell.x, b.cell.y]).collect(),
            })
            .collect(),
        // A frame the base would refuse (a foreign fleet's) shows no clusters.
        Err(e) => {
            tracing::debug!(error = %e, "no clusters for this frame");
            Vec::new()
        }
    }
}

/// The fires of a frame, by cell.
fn fires(burning: &[Burning]) -> Vec<FireView> {
    burning
        .iter()
        .map(|b| FireView {
            x: b.cell.x,
            y: b.cell.y,
            i: b.intensity.letter(),
        })
        .collect()
}

/// The UAVs of a frame with their goals and links.
fn uavs(frame: &WorldTick, goals: &[Option<Cell>], links: &[Link]) -> Vec<UavView> {
    frame
        .uavs
        .iter()
        .enumerate()
        .map(|(i, u)| UavView {
            id: u.uav.0,
            x: u.state.cell.x,
            y: u.state.cell.y,
            heading: format!("{:?}", u.state.heading),
            water: u.state.water.0,
            goal: goals.get(i).copied().flatten().map(|g| [g.x, g.y]),
            landed: u.landed,
            failure: u.stop_signal.0,
            online: u.online,
            link: links.get(i).and_then(|l| l.state),
            stale: links.get(i).is_some_and(|l| l.stale),
        })
        .collect()
}

/// A frame from its parts.
pub(super) fn frame(
    map: &Map,
    mode: Mode,
    wt: &WorldTick,
    cells: String,
    goals: &[Option<Cell>],
    links: &[Link],
    c: Counters,
) -> Frame {
    Frame {
        tick: wt.tick.0,
        time_s: u64::from(wt.tick.0) * u64::from(messages::Tick::SECONDS),
        fuel: wt.fuel,
        burning: wt.burning.len() as u32,
        counters: c,
        done: wt.done,
        cells,
        fires: fires(&wt.burning),
        uavs: uavs(wt, goals, links),
        clusters: clusters(map, wt, goals, mode),
    }
}

/// An event of a fleet run, shown as it happens.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct EventView {
    pub tick: u32,
    pub text: String,
}

/// The sim and replay player's state.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PlayerView {
    pub playing: bool,
    /// States per second while playing.
    pub speed: f64,
    /// The frame shown, and how many there are.
    pub index: usize,
    pub len: usize,
}

/// Everything a client gets, in one JSON object.
#[derive(Debug, Serialize)]
pub struct Envelope<'a> {
    pub map: &'a MapView,
    pub frame: &'a Frame,
    pub player: Option<PlayerView>,
    pub events: &'a [EventView],
}

impl Envelope<'_> {
    pub(super) fn to_json(&self) -> String {
        serde_json::to_string(self).expect("the view's state is plain data")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::Tick;
    use messages::radio::Fate;

    #[test]
    fn a_link_state_names_what_became_of_the_goal() {
        assert_eq!(
            LinkState::of(5, Fate::Arrives(Tick(5))),
            LinkState::Delivered
        );
        assert_eq!(LinkState::of(5, Fate::Arrives(Tick(7))), LinkState::Late);
        assert_eq!(LinkState::of(5, Fate::Outage), LinkState::Outage);
        assert_eq!(LinkState::of(5, Fate::Range), LinkState::Lost);
        assert_eq!(LinkState::of(5, Fate::Bandwidth), LinkState::Lost);
        assert_eq!(
            serde_json::to_string(&LinkState::Outage).unwrap(),
            "\"outage\""
        );
    }
}
