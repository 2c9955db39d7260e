//! Traces: one JSON line per UAV and per burning cell per tick, so that two
//! runs can be compared line by line (`diff` works), and `launch replay` can
//! re-run a trace and say where it first differs.
//!
//! Line 1 is a header with everything needed to re-run the mission; then, for
//! every state t = 0..=T of the world, one `uav` line per UAV (id order) and
//! one `fire` line per burning cell (cell order). Only what the world
//! publishes in its tick frame goes in, so the in-process simulator and the
//! multi-process fleet write the same lines. With an emulated radio the
//! trace ends with one `radio` line: the links' counts (docs/radio.md);
//! the fleet's supervisor appends it from what the base and drones report.

use messages::wire::world_to_all::WorldTick;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The last line of a trace with an emulated radio: `{"radio":{...}}`.
pub fn radio_line(report: &messages::radio::RadioReport, out: &mut String) {
    #[derive(Serialize)]
    struct Line<'a> {
        radio: &'a messages::radio::RadioReport,
    }
    let text = serde_json::to_string(&Line { radio: report }).expect("counts are plain data");
    out.push_str(&text);
    out.push('\n');
}

/// The first line of a trace: what to run again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Format version of the trace.
    pub trace: u32,
    pub scenario: String,
    pub uavs: u16,
    pub mode: String,
    pub seed: u64,
    pub p_fail: f64,
    pub stop_ticks: u32,
    pub max_ticks: u32,
    pub controller: String,
    /// The emulated radio, when there was one (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radio: Option<messages::radio::Radio>,
}

pub const TRACE_VERSION: u32 = 1;

impl Header {
    /// The header of a mission: `scenario` with its parameters, the fleet,
    /// the base's mode and the agents' controller family by name, and the
    /// radio, if any, with its seed resolved. The simulator and the world
    /// process both write it.
    pub fn new(
        scenario: &messages::Scenario,
        uavs: u16,
        mode: &str,
        seed: u64,
        controller: &str,
        radio: Option<messages::radio::Radio>,
    ) -> Header {
        Header {
            trace: TRACE_VERSION,
            scenario: scenario.name.clone(),
            uavs,
            mode: mode.to_string(),
            seed,
            p_fail: scenario.params.p_fail,
            stop_ticks: scenario.params.stop_ticks,
            max_ticks: scenario.params.max_ticks,
            controller: controller.to_string(),
            radio,
        }
    }

    /// The scenario parameters the header carries ([`Header::new`]'s
    /// inverse), to run its mission again on the scenario it names.
    pub fn overrides(&self) -> messages::Overrides {
        messages::Overrides {
            p_fail: Some(self.p_fail),
            stop_ticks: Some(self.stop_ticks),
            max_ticks: Some(self.max_ticks),
        }
    }

    /// The header as JSON, on one line with no newline (the log's mission).
    pub fn json(&self) -> String {
        serde_json::to_string(self).expect("a header is plain data")
    }

    /// The trace's first line, newline included.
    pub fn line(&self) -> String {
        let mut s = self.json();
        s.push('\n');
        s
    }
}

/// Appends the lines of one tick frame to `out`.
pub fn frame_lines(frame: &WorldTick, out: &mut String) {
    let t = frame.tick.0;
    for u in &frame.uavs {
        let s = u.state;
        // Written by hand (not serde) because this runs every tick of every
        // traced run; the field order is fixed and documented above.
        let _ = writeln!(
            out,
            r#"{{"t":{t},"uav":{},"x":{},"y":{},"h":"{:?}","w":{},"stop":{},"fire":{},"landed":{}}}"#,
            u.uav.0, s.cell.x, s.cell.y, s.heading, s.water.0, u.stop_signal.0, u.fire.0, u.landed
        );
    }
    for b in &frame.burning {
        let _ = writeln!(
            out,
            r#"{{"t":{t},"fire":[{},{}],"i":"{}"}}"#,
            b.cell.x, b.cell.y, b.intensity
        );
    }
}

/// Where two traces first differ: 1-based line number and both lines.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    pub line: usize,
    pub expected: Option<String>,
    pub found: Option<String>,
}

/// Compares two traces line by line.
pub fn first_mismatch(expected: &str, found: &str) -> Option<Mismatch> {
    let mut a = expected.lines();
    let mut b = found.lines();
    let mut line = 0;
    loop {
        line += 1;
        match (a.next(), b.next()) {
            (None, None) => return None,
            (x, y) if x == y => continue,
            (x, y) => {
                return Some(Mismatch {
                    line,
                    expected: x.map(str::to_string),
                    found: y.map(str::to_string),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::wire::world_to_all::{Burning, Fire, StopSignal, UavSense};
    use messages::{Cell, Heading, Intensity, Tick, UavId, UavState, Water};

    #[test]
    fn a_tick_s_lines_are_pinned() {
        // The field order and spelling are the trace format (TRACE_VERSION):
        // a change here breaks every recorded trace and `launch replay`.
        let frame = WorldTick {
            wire_version: messages::WIRE_VERSION,
            tick: Tick(12),
            uavs: vec![UavSense {
                uav: UavId(1),
                state: UavState {
                    cell: Cell::new(2, 7),
                    heading: Heading::W,
                    water: Water(3),
                },
                stop_signal: StopSignal(true),
                fire: Fire(false),
                landed: true,
                online: true,
            }],
            burning: vec![Burning {
                cell: Cell::new(6, 5),
                intensity: Intensity::Medium,
            }],
            fuel: 290,
            done: false,
        };
        let mut out = String::new();
        frame_lines(&frame, &mut out);
        assert_eq!(
            out,
            "{\"t\":12,\"uav\":1,\"x\":2,\"y\":7,\"h\":\"W\",\"w\":3,\"stop\":true,\"fire\":false,\"landed\":true}\n\
             {\"t\":12,\"fire\":[6,5],\"i\":\"M\"}\n"
        );
    }

    #[test]
    fn the_header_line_is_pinned() {
        let s = messages::Scenario::load("S2").unwrap();
        assert_eq!(
            Header::new(&s, 3, "nonsync", 7, "rh", None).line(),
            "{\"trace\":1,\"scenario\":\"S2\",\"uavs\":3,\"mode\":\"nonsync\",\"seed\":7,\
             \"p_fail\":0.01,\"stop_ticks\":20,\"max_ticks\":10000,\"controller\":\"rh\"}\n"
        );
    }

    #[test]
    fn a_header_gives_back_the_parameters_it_was_written_with() {
        let mut s = messages::Scenario::load("S2").unwrap();
        s.params.p_fail = 0.25;
        s.params.stop_ticks = 7;
        s.params.max_ticks = 900;
        let h = Header::new(&s, 3, "sync", 1, "whole", None);
        let again = messages::Scenario::load("S2")
            .unwrap()
            .with_overrides(&h.overrides())
            .unwrap();
        assert_eq!(again.params, s.params);
    }

    #[test]
    fn the_first_differing_line_is_found() {
        assert_eq!(first_mismatch("a\nb\nc\n", "a\nb\nc\n"), None);
        assert_eq!(
            first_mismatch("a\nb\nc\n", "a\nx\nc\n"),
            Some(Mismatch {
                line: 2,
                expected: Some("b".into()),
                found: Some("x".into())
            })
        );
        assert_eq!(
            first_mismatch("a\nb\n", "a\n"),
            Some(Mismatch {
                line: 2,
                expected: Some("b".into()),
                found: None
            })
        );
    }
}
