//! Properties checked on every simulated tick (debug builds and tests),
//! independently of the world's own move validation: they look only at
//! consecutive tick frames, the base's orders and the moves.

use fire_world::{CellState, World};
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Water};

/// The base's order to one UAV for a tick, as the UAV received it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Received {
    pub goal: Option<Cell>,
    pub drop_water: bool,
}

/// A broken property: which, at which tick, and about what.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("tick {tick}: always \"{property}\" broken: {detail}")]
pub struct Violation {
    pub tick: u32,
    pub property: &'static str,
    pub detail: String,
}

/// What is remembered between ticks: cells that may never burn again.
#[derive(Debug, Clone)]
pub struct Checker {
    finished: Vec<bool>,
}

impl Checker {
    pub fn new(map: &Map) -> Checker {
        Checker {
            finished: vec![false; map.cell_count()],
        }
    }

    /// Checks the step from `before` (state t) to `after` (state t+1).
    pub fn check(
        &mut self,
        world: &World,
        before: &WorldTick,
        received: &[Received],
        moves: &[Option<Move>],
        after: &WorldTick,
    ) -> Result<(), Violation> {
        let map = world.map();
        let tick = before.tick.0;
        let fail = |property: &'static str, detail: String| Violation {
            tick,
            property,
            detail,
        };
        if after.fuel > before.fuel {
            return Err(fail(
                "fuel never rises",
                format!("{} -> {}", before.fuel, after.fuel),
            ));
        }
        for (b, a) in before.uavs.iter().zip(&after.uavs) {
            let id = b.uav;
            let (s0, s1) = (b.state, a.state);
            if !map.is_flyable(s1.cell) {
                return Err(fail(
                    "no UAV on an obstacle or off the map",
                    format!("uav {id} at {}", s1.cell),
                ));
            }
            if b.stop_signal.0
                && b.landed
                && !b.fire.0
                && (s1.cell, s1.heading) != (s0.cell, s0.heading)
            {
                return Err(fail(
                    "no move while landed",
                    format!("uav {id} moved {} -> {}", s0.cell, s1.cell),
                ));
            }
            if s1.water > s0.water && !(s1.cell == map.base() && s1.cell != s0.cell) {
                return Err(fail(
                    "a refill only at the base",
                    format!(
                        "uav {id} water {} -> {} at {}",
                        s0.water.0, s1.water.0, s1.cell
                    ),
                ));
            }
            if s1.water > Water::FULL {
                return Err(fail(
                    "water within the tank",
                    format!("uav {id} water {}", s1.water.0),
                ));
            }
            let dropped = moves
                .get(usize::from(id.0))
                .and_then(|m| m.as_ref())
                .is_some_and(|m| m.dropped && m.next == s1);
            if dropped {
                let r = received
                    .get(usize::from(id.0))
                    .copied()
                    .unwrap_or(Received {
                        goal: None,
                        drop_water: false,
                    });
                let entering = s1.cell != s0.cell && Some(s1.cell) == r.goal;
                if !(entering && r.drop_water && s0.water.0 > 0) {
                    return Err(fail(
                        "a drop only on entering the goal with DropWater and water",
                        format!(
                            "uav {id} dropped at {} (goal {:?}, DropWater {}, water {})",
                            s1.cell, r.goal, r.drop_water, s0.water.0
                        ),
                    ));
                }
            }
        }
        for c in map.forest_cells() {
            let i = map.index(c);
            match world.cell_state(c) {
                CellState::Burning { .. } if self.finished[i] => {
                    return Err(fail(
                        "an extinguished or burnt cell never burns again",
                        format!("{c} burns again"),
                    ));
                }
                CellState::Extinguished | CellState::BurntOut => self.finished[i] = true,
                _ => {}
            }
        }
        Ok(())
    }
}

/// What [`check_trace`] found in a trace that keeps every rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceCheck {
    /// The final state T.
    pub ticks: u32,
    /// The mission's end was reached (no cell burning, or `max_ticks`).
    pub ended: bool,
    /// Ticks where a UAV held (no Move: lost, late, or refused).
    pub holds: u32,
}

/// One UAV line of a trace, as `trace::frame_lines` writes it.
#[derive(Debug, serde::Deserialize)]
struct UavLine {
    x: u8,
    y: u8,
    h: String,
    w: u8,
}

/// Checks a whole trace (as `launch sim --trace` and the fleet's world
/// write them) against the model, from its header alone: replaying it
/// through a fresh [`World`] of the same mission and seed, each state
/// t + 1 must be what the world makes of state t and of the Moves the
/// trace implies (a UAV that changed state moved there; one that did not
/// stopped or held), every such Move must pass the world's validator
/// (DESIGN 3 and 8), the fire must burn, spread and go out as DESIGN 2
/// says, the engine failures must be the seed's, and [`Checker`]'s
/// properties must hold at every tick. The base's orders are not in a
/// trace: a drop is only checked to be made on entering a cell with
/// water. `Err` names the first tick and rule broken.
///
/// `scenario` is the map the mission ran on: the header only names it,
/// and a scenario file's name is no built-in one.
pub fn check_trace(text: &str, scenario: &messages::Scenario) -> Result<TraceCheck, Violation> {
    let mut lines = text.lines();
    let (header, scenario) = trace_mission(lines.next(), scenario)?;
    let states = trace_states(lines)?;
    let mut world = World::new(&scenario, header.uavs, header.seed);
    let checker = Checker::new(&scenario.map);
    let n = usize::from(header.uavs);
    let frame = world.begin_tick();
    let Some(first) = states.first() else {
        return Err(broken(0, "a trace has state 0", "no state".into()));
    };
    if let Some(d) = frame_differs(&frame, first) {
        return Err(broken(0, "state 0 is the scenario's", d));
    }
    // A hold and a Stop leave the same state, but not the same hidden
    // landing count (DESIGN 8: StopSignal clears after `stop_ticks`
    // landed ticks), and that changes which UAVs draw for engine failures
    // later. So every reading that gives state t + 1 and keeps every rule
    // is carried on (the same world twice only once), and dropped when a
    // later state refutes it.
    let mut hyps: Vec<Hypothesis> = vec![Hypothesis {
        world,
        frame,
        checker,
        holds: 0,
    }];
    for t in 0..states.len().saturating_sub(1) {
        let tick = t as u32;
        let next = &states[t + 1];
        let parsed = uav_lines(next, n, tick)?;
        hyps = next_hypotheses(&hyps, &parsed, next, tick)?;
    }
    let h = hyps
        .into_iter()
        .min_by_key(|h| h.holds)
        .expect("at least one reading is left");
    Ok(TraceCheck {
        ticks: h.world.tick().0,
        ended: h.world.is_done(),
        holds: h.holds,
    })
}

/// A broken property of a trace.
fn broken(tick: u32, property: &'static str, detail: String) -> Violation {
    Violation {
        tick,
        property,
        detail,
    }
}

/// The trace's header (its first line), and the mission it names: on
/// `scenario`, with the header's parameters.
fn trace_mission(
    first: Option<&str>,
    scenario: &messages::Scenario,
) -> Result<(fire_world::trace::Header, messages::Scenario), Violation> {
    let header: fire_world::trace::Header = first
        .and_then(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| broken(0, "a trace starts with its header", "no header".into()))?;
    let property = "a trace names the scenario it ran on";
    if header.scenario != scenario.name {
        return Err(broken(
            0,
            property,
            format!("'{}', not '{}'", header.scenario, scenario.name),
        ));
    }
    let scenario = scenario
        .clone()
        .with_overrides(&header.overrides())
        .map_err(|e| broken(0, property, e))?;
    Ok((header, scenario))
}

/// The lines of each state, in order (other lines are the radio's counts).
fn trace_states<'a>(lines: impl Iterator<Item = &'a str>) -> Result<Vec<Vec<&'a str>>, Violation> {
    let mut states: Vec<Vec<&str>> = Vec::new();
    for l in lines {
        let Some(t) = serde_json::from_str::<serde_json::Value>(l)
            .ok()
            .and_then(|v| v["t"].as_u64())
        else {
            continue; // the radio's counts
        };
        let t = u32::try_from(t).unwrap_or(u32::MAX);
        match states.len() as u64 {
            n if u64::from(t) + 1 == n => {}
            n if u64::from(t) == n => states.push(Vec::new()),
            n => {
                return Err(broken(
                    t,
                    "states follow one another",
                    format!("state {t} after state {}", n.saturating_sub(1)),
                ));
            }
        }
        states.last_mut().expect("pushed above").push(l);
    }
    Ok(states)
}

/// The first line where the trace's state differs from the model's frame
/// `f`, if any.
fn frame_differs(f: &WorldTick, lines: &[&str]) -> Option<String> {
    let mut want = String::new();
    fire_world::trace::frame_lines(f, &mut want);
    let mut w = want.lines();
    let mut g = lines.iter();
    loop {
        match (w.next(), g.next()) {
            (None, None) => return None,
            (Some(a), Some(b)) if a == *b => {}
            (a, b) => return Some(format!("model: {:?}, trace: {:?}", a, b.copied())),
        }
    }
}

/// The UAV lines of state `tick + 1`, one per UAV.
fn uav_lines(next: &[&str], n: usize, tick: u32) -> Result<Vec<UavLine>, Violation> {
    let parsed: Vec<UavLine> = next
        .iter()
        .take(n)
        .map(|l| serde_json::from_str(l))
        .collect::<Result<_, _>>()
        .map_err(|e| broken(tick + 1, "a state has a line per UAV", e.to_string()))?;
    if parsed.len() != n {
        return Err(broken(
            tick + 1,
            "a state has a line per UAV",
            format!("{} of {n}", parsed.len()),
        ));
    }
    Ok(parsed)
}

/// Every reading that carries one of `hyps` on to the traced state
/// `tick + 1` (`next`, its UAV lines `parsed`) and keeps every rule, or
/// the first rule broken if none does.
fn next_hypotheses(
    hyps: &[Hypothesis],
    parsed: &[UavLine],
    next: &[&str],
    tick: u32,
) -> Result<Vec<Hypothesis>, Violation> {
    let mut found: Vec<Hypothesis> = Vec::new();
    let mut seen: std::collections::HashSet<String> = std::collections::HashSet::new();
    let mut first_err: Option<Violation> = None;
    for h in hyps {
        let options = match readings(&h.world, &h.frame, parsed, tick) {
            Ok(o) => o,
            Err(e) => {
                first_err.get_or_insert(e);
                continue;
            }
        };
        // Fewest holds first.
        let combos: usize = options.iter().map(Vec::len).product();
        for k in 0..combos.min(1 << 8) {
            let moves = nth_combination(&options, k);
            match try_reading(h, moves, next, tick, &mut seen) {
                Ok(Some(carried)) => found.push(carried),
                Ok(None) => {}
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
    }
    if found.is_empty() {
        return Err(first_err.unwrap_or_else(|| {
            broken(
                tick + 1,
                "each state is the world's step from the one before (DESIGN 2, 3, 8)",
                String::new(),
            )
        }));
    }
    found.truncate(MAX_READINGS);
    Ok(found)
}

/// Combination `k` of the UAVs' options, the first UAV's digit lowest.
fn nth_combination(options: &[Vec<Option<Move>>], k: usize) -> Vec<Option<Move>> {
    let mut rest = k;
    options
        .iter()
        .map(|o| {
            let pick = o[rest % o.len()];
            rest /= o.len();
            pick
        })
        .collect()
}

/// `h` carried on by `moves`: `Ok(None)` if the world refuses a move or
/// the reading gives a world already `seen`, `Err` if it gives another
/// state than `next` or breaks a [`Checker`] property.
fn try_reading(
    h: &Hypothesis,
    moves: Vec<Option<Move>>,
    next: &[&str],
    tick: u32,
    seen: &mut std::collections::HashSet<String>,
) -> Result<Option<Hypothesis>, Violation> {
    let mut w = h.world.clone();
    let report = w.apply(&moves);
    if !report.refused.is_empty() {
        return Ok(None);
    }
    let f = w.begin_tick();
    if let Some(d) = frame_differs(&f, next) {
        return Err(broken(
            tick + 1,
            "each state is the world's step from the one before (DESIGN 2, 3, 8)",
            d,
        ));
    }
    if !seen.insert(format!("{w:?} {}", w.engine_position())) {
        return Ok(None);
    }
    let received: Vec<Received> = moves
        .iter()
        .map(|m| Received {
            goal: m.map(|m| m.next.cell),
            drop_water: m.is_some_and(|m| m.dropped),
        })
        .collect();
    let mut checker = h.checker.clone();
    checker.check(&w, &h.frame, &received, &moves, &f)?;
    let holds = h.holds + moves.iter().filter(|m| m.is_none()).count() as u32;
    Ok(Some(Hypothesis {
        world: w,
        frame: f,
        checker,
        holds,
    }))
}

/// Readings of the trace carried at once (see [`check_trace`]); a few
/// landed UAVs give a handful.
const MAX_READINGS: usize = 64;

/// One reading of the trace so far: the world it gives and its checker.
struct Hypothesis {
    world: World,
    frame: WorldTick,
    checker: Checker,
    holds: u32,
}

/// Each UAV's Move from state t to the traced state t + 1, or the two
/// readings of "did not change" (a Stop, or a hold).
fn readings(
    world: &World,
    frame: &WorldTick,
    parsed: &[UavLine],
    tick: u32,
) -> Result<Vec<Vec<Option<Move>>>, Violation> {
    let bad = |tick: u32, property: &'static str, detail: String| Violation {
        tick,
        property,
        detail,
    };
    let mut options: Vec<Vec<Option<Move>>> = Vec::with_capacity(parsed.len());
    for (i, p) in parsed.iter().enumerate() {
        let s0 = frame.uavs[i];
        let heading = match p.h.as_str() {
            "N" => messages::Heading::N,
            "E" => messages::Heading::E,
            "S" => messages::Heading::S,
            "W" => messages::Heading::W,
            h => return Err(bad(tick + 1, "a heading is N, E, S or W", h.into())),
        };
        let s1 = messages::UavState {
            cell: Cell::new(p.x, p.y),
            heading,
            water: Water(p.w),
        };
        let m = Move {
            wire_version: messages::WIRE_VERSION,
            tick: frame.tick,
            uav: s0.uav,
            next: s1,
            dropped: s1.water < s0.state.water,
        };
        let legal = world.validate(&m);
        let mut o = Vec::new();
        if legal.is_ok() {
            o.push(Some(m));
        }
        if s1 == s0.state {
            o.push(None);
        }
        if o.is_empty() {
            let why = legal.err().map(|r| r.to_string()).unwrap_or_default();
            return Err(bad(
                tick,
                "every move is legal (DESIGN 3, 8)",
                format!("uav {}: {why}", s0.uav),
            ));
        }
        options.push(o);
    }
    Ok(options)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chaos run (S2, 2 UAVs) in which UAV 1 was offline, landed under
    /// StopSignal, for 60 ticks: its holds look like Stops, and only the
    /// holds keep its StopSignal on and the engine draws where they were.
    const HELD_LANDED: &str = include_str!("../tests/data/chaos-held-landed.jsonl");

    fn s2() -> messages::Scenario {
        messages::Scenario::load("S2").expect("built in")
    }

    #[test]
    fn a_held_uav_and_a_landed_one_look_alike_and_both_readings_are_kept() {
        let r = check_trace(HELD_LANDED, &s2()).expect("every rule holds");
        assert_eq!((r.ticks, r.ended), (150, true));
        assert!(r.holds > 0, "the offline UAV's holds are counted");
    }

    #[test]
    fn a_trace_is_checked_on_the_scenario_it_ran_on_built_in_or_not() {
        // A scenario file (here S2's map under its own name) is no
        // built-in: the trace is read on the map it names.
        let mut mine = s2();
        mine.name = "my-map".into();
        let text = HELD_LANDED.replacen(r#""scenario":"S2""#, r#""scenario":"my-map""#, 1);
        assert_ne!(text, HELD_LANDED);
        let r = check_trace(&text, &mine).expect("every rule holds on the file's map");
        assert_eq!((r.ticks, r.ended), (150, true));
        let s1 = messages::Scenario::load("S1").expect("built in");
        let v = check_trace(HELD_LANDED, &s1).expect_err("another scenario");
        assert_eq!(
            (v.tick, v.property, v.detail.as_str()),
            (0, "a trace names the scenario it ran on", "'S2', not 'S1'")
        );
    }

    #[test]
    fn an_engine_failure_that_the_seed_did_not_draw_is_a_violation() {
        let forged = HELD_LANDED.replace(
            r#"{"t":115,"uav":0,"x":1,"y":3,"h":"W","w":3,"stop":true,"#,
            r#"{"t":115,"uav":0,"x":1,"y":3,"h":"W","w":3,"stop":false,"#,
        );
        assert_ne!(forged, HELD_LANDED);
        let v = check_trace(&forged, &s2()).expect_err("a StopSignal left out");
        // Found at 115 or, where a reading still fits, at the next state.
        assert!((115..=116).contains(&v.tick), "{v:?}");
        assert!(
            v.property.starts_with("each state is the world's step"),
            "{v:?}"
        );
    }
}
