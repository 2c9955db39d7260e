//! A state of the mission in Foxglove's well-known schemas: the map and
//! its fires as a `foxglove.Grid`, the UAVs and the base's clusters as
//! `foxglove.SceneUpdate`s, the counters as a schema of our own, events as
//! `foxglove.Log`. Coordinates are cells: cell (x, y) spans [x, x+1) x
//! [y, y+1) on the ground plane of frame [`FRAME`], north up (+y).
//!
//! Each UAV entity also carries its state as metadata (`x`, `y`,
//! `heading`, `water`, ...), the exact values the trace holds, so a reader
//! never has to invert a pose.

use crate::view::{ClusterView, EventView, Frame, MapView, UavView};
use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, Grid, KeyValuePair, LinePrimitive, Log,
    PackedElementField, Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector2, Vector3, line_primitive, log,
    packed_element_field, scene_entity_deletion,
};

/// The frame every message is drawn in.
pub const FRAME: &str = "map";

/// The codes of the grid's `cell` field, in order: a forest cell unburnt,
/// burning low, medium or high, put out, burnt out; then the other terrain.
pub const CELL_CODES: [char; 9] = ['.', 'L', 'M', 'H', 'x', '_', 'O', 'B', '#'];

/// Bytes per grid cell: `cell` (a [`CELL_CODES`] index) and `fire` (the
/// intensity, 0 none to 3 high, for a colour map of the fires alone).
const CELL_STRIDE: u32 = 2;

/// Nanoseconds of mission time at `tick`: 3 s a tick.
pub fn log_time(tick: u32) -> u64 {
    u64::from(tick) * u64::from(messages::Tick::SECONDS) * 1_000_000_000
}

fn stamp(tick: u32) -> Timestamp {
    Timestamp::new(tick * messages::Tick::SECONDS, 0)
}

/// The code of a cell letter of [`Frame::cells`] (an unknown letter reads
/// as the border's).
pub fn cell_code(letter: char) -> u8 {
    CELL_CODES
        .iter()
        .position(|&c| c == letter)
        .map_or(8, |i| i as u8)
}

fn fire_level(letter: char) -> u8 {
    match letter {
        'L' => 1,
        'M' => 2,
        'H' => 3,
        _ => 0,
    }
}

/// The map with this state's fires, put-out and burnt-out cells.
pub fn grid(map: &MapView, f: &Frame) -> Grid {
    let width = u32::from(map.width);
    let data: Vec<u8> = f
        .cells
        .chars()
        .flat_map(|c| [cell_code(c), fire_level(c)])
        .collect();
    let field = |name: &str, offset| PackedElementField {
        name: name.into(),
        offset,
        r#type: packed_element_field::NumericType::Uint8 as i32,
    };
    Grid {
        timestamp: Some(stamp(f.tick)),
        frame_id: FRAME.into(),
        pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
        column_count: width,
        cell_size: Some(Vector2 { x: 1.0, y: 1.0 }),
        row_stride: width * CELL_STRIDE,
        cell_stride: CELL_STRIDE,
        fields: vec![field("cell", 0), field("fire", 1)],
        data: data.into(),
    }
}

/// A pose at (x, y, z) turned `yaw` radians from +x.
fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    let half = yaw / 2.0;
    Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }),
    }
}

/// The yaw of a heading (N is +y).
fn yaw(heading: &str) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    match heading {
        "N" => FRAC_PI_2,
        "W" => PI,
        "S" => -FRAC_PI_2,
        _ => 0.0,
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// A UAV's colour: lost (offline), engine failure, landed, on a stale
/// goal, or flying (the live view's palette).
fn uav_color(u: &UavView) -> Color {
    if !u.online {
        rgba(0.2, 0.2, 0.2, 0.4)
    } else if u.failure {
        rgba(0.85, 0.1, 0.1, 1.0)
    } else if u.landed {
        rgba(0.55, 0.55, 0.55, 1.0)
    } else if u.stale {
        rgba(1.0, 0.6, 0.0, 1.0)
    } else {
        rgba(0.1, 0.45, 0.95, 1.0)
    }
}

fn pair(key: &str, value: impl ToString) -> KeyValuePair {
    KeyValuePair {
        key: key.into(),
        value: value.to_string(),
    }
}

/// A text facing the camera, the same size at any zoom.
fn label(x: f64, y: f64, z: f64, color: Color, text: &str) -> TextPrimitive {
    TextPrimitive {
        pose: Some(pose(x, y, z, 0.0)),
        billboard: true,
        font_size: 12.0,
        scale_invariant: true,
        color: Some(color),
        text: text.into(),
    }
}

const WHITE: Color = Color {
    r: 1.0,
    g: 1.0,
    b: 1.0,
    a: 1.0,
};
const AMBER: Color = Color {
    r: 1.0,
    g: 0.85,
    b: 0.1,
    a: 1.0,
};

/// The UAV entity's id.
pub fn uav_entity(id: u16) -> String {
    format!("uav-{id}")
}

fn uav(tick: u32, u: &UavView) -> SceneEntity {
    let (cx, cy) = (f64::from(u.x) + 0.5, f64::from(u.y) + 0.5);
    let color = uav_color(u);
    let goal = u.goal.map(|[gx, gy]| LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
        thickness: 0.08,
        scale_invariant: false,
        points: vec![
            Point3 {
                x: cx,
                y: cy,
                z: 0.5,
            },
            Point3 {
                x: f64::from(gx) + 0.5,
                y: f64::from(gy) + 0.5,
                z: 0.05,
            },
        ],
        color: Some(rgba(color.r, color.g, color.b, 0.6)),
        colors: Vec::new(),
        indices: Vec::new(),
    });
    let mut metadata = vec![
        pair("id", u.id),
        pair("x", u.x),
        pair("y", u.y),
        pair("heading", &u.heading),
        pair("water", u.water),
        pair("landed", u.landed),
        pair("failure", u.failure),
        pair("online", u.online),
        pair("stale", u.stale),
    ];
    if let Some([gx, gy]) = u.goal {
        metadata.push(pair("goal", format!("{gx},{gy}")));
    }
    if let Some(l) = u.link {
        let name = serde_json::to_value(l).map_or_else(|_| String::new(), |v| v.to_string());
        metadata.push(pair("link", name.trim_matches('"')));
    }
    SceneEntity {
        timestamp: Some(stamp(tick)),
        frame_id: FRAME.into(),
        id: uav_entity(u.id),
        lifetime: None,
        frame_locked: false,
        metadata,
        arrows: vec![ArrowPrimitive {
            pose: Some(pose(cx, cy, 0.5, yaw(&u.heading))),
            shaft_length: 0.35,
            shaft_diameter: 0.08,
            head_length: 0.25,
            head_diameter: 0.2,
            color: Some(WHITE),
        }],
        cubes: vec![CubePrimitive {
            pose: Some(pose(cx, cy, 0.35, yaw(&u.heading))),
            size: Some(Vector3 {
                x: 0.7,
                y: 0.7,
                z: 0.25,
            }),
            color: Some(color),
        }],
        lines: goal.into_iter().collect(),
        texts: vec![label(cx, cy, 1.0, WHITE, &format!("{} w{}", u.id, u.water))],
        ..SceneEntity::default()
    }
}

/// The UAVs at this state: a shape each at its cell, turned to its
/// heading, a line to its goal, its id and water.
pub fn uavs(f: &Frame) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: f.uavs.iter().map(|u| uav(f.tick, u)).collect(),
    }
}

fn cluster(tick: u32, k: usize, c: &ClusterView) -> SceneEntity {
    let (cx, cy) = (c.cx + 0.5, c.cy + 0.5);
    let size = 0.6 + 0.3 * f64::from(c.share);
    SceneEntity {
        timestamp: Some(stamp(tick)),
        frame_id: FRAME.into(),
        id: format!("cluster-{k}"),
        metadata: vec![
            pair("priority", c.priority),
            pair("share", c.share),
            pair("fires", c.fires.len()),
        ],
        spheres: vec![SpherePrimitive {
            pose: Some(pose(cx, cy, 0.1, 0.0)),
            size: Some(Vector3 {
                x: size,
                y: size,
                z: 0.1,
            }),
            color: Some(rgba(1.0, 0.85, 0.1, 0.35)),
        }],
        texts: vec![label(
            cx,
            cy,
            0.6,
            AMBER,
            &format!("#{} x{}", c.priority, c.share),
        )],
        ..SceneEntity::default()
    }
}

/// The base's clusters at this state, with their shares; the last
/// state's are deleted first (a cluster that is gone disappears).
pub fn clusters(f: &Frame) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(stamp(f.tick)),
            r#type: scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities: f
            .clusters
            .iter()
            .enumerate()
            .map(|(k, c)| cluster(f.tick, k, c))
            .collect(),
    }
}

/// The counters of a state, as Foxglove's Plot panel reads them
/// (`/counters.fuel`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, foxglove::Encode)]
pub struct Counters {
    pub tick: u32,
    pub fuel: u32,
    pub burning: u32,
    pub drops: u32,
    /// Refused moves in sim and replay; fault events in a fleet.
    pub faults: u32,
    pub engine_failures: u32,
    pub put_out: u32,
    pub burnt_out: u32,
    /// UAVs whose process the world hears.
    pub online: u32,
    pub landed: u32,
    /// Moves the world refused so far.
    pub refused: u32,
}

pub fn counters(f: &Frame) -> Counters {
    let count = |p: fn(&UavView) -> bool| f.uavs.iter().filter(|u| p(u)).count() as u32;
    Counters {
        tick: f.tick,
        fuel: f.fuel,
        burning: f.burning,
        drops: f.counters.drops,
        faults: f.counters.faults,
        engine_failures: f.counters.engine_failures,
        put_out: f.counters.put_out,
        burnt_out: f.counters.burnt_out,
        online: count(|u| u.online),
        landed: count(|u| u.landed),
        refused: f.counters.refused.unwrap_or(0),
    }
}

/// How much an event matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warning,
}

pub fn log(tick: u32, level: Level, text: &str) -> Log {
    Log {
        timestamp: Some(stamp(tick)),
        level: match level {
            Level::Info => log::Level::Info,
            Level::Warning => log::Level::Warning,
        } as i32,
        message: text.into(),
        name: "launch".into(),
        file: String::new(),
        line: 0,
    }
}

/// What happened between two states that the frames show but no event
/// names: engine failures, UAVs lost or back, and refused moves.
pub fn changes(before: &Frame, after: &Frame) -> Vec<(Level, String)> {
    let mut v = Vec::new();
    for (b, a) in before.uavs.iter().zip(&after.uavs) {
        if a.failure && !b.failure {
            v.push((Level::Warning, format!("uav-{}: engine failure", a.id)));
        }
        if b.online != a.online {
            let what = if a.online { "heard again" } else { "lost" };
            v.push((Level::Warning, format!("uav-{}: {what}", a.id)));
        }
    }
    let refused = |f: &Frame| f.counters.refused.unwrap_or(0);
    let refused = refused(after).saturating_sub(refused(before));
    if refused > 0 {
        v.push((Level::Warning, format!("{refused} move(s) refused")));
    }
    v
}

/// An event of the run as a log line.
pub fn event(e: &EventView) -> Log {
    log(e.tick, Level::Info, &e.text)
}
