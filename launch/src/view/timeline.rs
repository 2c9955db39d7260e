//! The frames of a whole in-process mission (`launch sim --view`,
//! `launch replay --view`): the run is a pure function of its inputs, so it
//! is run once to its end and the page steps through its states. Each
//! frame is read off the simulator's [`Step`]: the world's frame, cells
//! and counts, and the orders and links of the state.

use super::state::{self, Counters, Frame, Link, LinkState};
use crate::sim::{self, Mission, Report, Step};

use messages::{Cell, Map};
use std::sync::Arc;
use uav_agent::controllers::Controllers;

/// The view's frame of one simulated state: its cells and counts are the
/// in-process world's own.
pub(super) fn frame_of(map: &Map, mode: base_station::Mode, s: &Step<'_>) -> Frame {
    let cells = map.cells().map(|c| s.world.cell_letter(c)).collect();
    let goals: Vec<Option<Cell>> = s.received.iter().map(|r| r.goal).collect();
    let links: Vec<Link> = match s.links {
        Some(l) => l
            .iter()
            .map(|&(fate, stale)| Link {
                state: Some(LinkState::of(s.frame.tick.0, fate)),
                stale,
            })
            .collect(),
        None => vec![Link::default(); goals.len()],
    };
    let counters = Counters::of_outcome(&s.world.outcome());
    state::frame(map, mode, s.frame, cells, &goals, &links, counters)
}

/// Runs the mission; with `record`, also returns one frame per state
/// (frame `i` is state `i`).
pub fn run(
    m: &Mission,
    ctrl: &Arc<Controllers>,
    record: bool,
) -> Result<(Report, Vec<Frame>), crate::invariants::Violation> {
    if !record {
        return Ok((sim::run(m, ctrl)?, Vec::new()));
    }
    let map = m.scenario.map.clone();
    let mut frames = Vec::new();
    let rep = sim::run_observed(m, ctrl, &mut |s| frames.push(frame_of(&map, m.mode, &s)))?;
    Ok((rep, frames))
}

/// What the live view lists of a run, in tick order: each process
/// stopped, and each hand-over of the allocation (as the fleet's view
/// lists them).
pub fn events(m: &Mission, rep: &Report) -> Vec<super::EventView> {
    let stops = m.stops.iter().map(|s| {
        let who = fleet_runtime::Role::from(s.who);
        (s.at, format!("{who} stopped"))
    });
    let handed = rep.allocation.failovers.iter().map(|f| {
        let text = format!("orders from {} (was {})", f.to.name(), f.from.name());
        (f.tick, text)
    });
    let mut v: Vec<(u32, String)> = stops.chain(handed).collect();
    v.sort_by_key(|(tick, _)| *tick);
    v.into_iter()
        .map(|(tick, text)| super::EventView { tick, text })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::Scenario;

    /// A replica stopped: the view lists the stop and the hand-over, each
    /// from its state on.
    #[test]
    fn the_player_lists_the_stops_and_hand_overs_up_to_the_state_shown() {
        use messages::node::Peer;
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let mut m = Mission::new(s, 3, base_station::Mode::Sync, 7);
        m.bases = 2;
        m.stops = vec![sim::Stop {
            who: Peer::Base(0),
            at: 5,
        }];
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let (rep, frames) = run(&m, &ctrl, true).unwrap();
        let ev = events(&m, &rep);
        let texts: Vec<(u32, &str)> = ev.iter().map(|e| (e.tick, e.text.as_str())).collect();
        assert_eq!(
            texts,
            [
                (5, "base-0 stopped"),
                (5, "orders from base-1 (was base-0)")
            ]
        );
        let map = super::super::MapView::of_mission(&m, "sim");
        let mut p = super::super::player::Player::new(frames.len());
        p.apply(super::super::server::Control::Seek(4));
        let before = super::super::player::json(&map, &frames, &ev, &p);
        assert!(!before.contains("stopped"), "{before}");
        p.apply(super::super::server::Control::Seek(5));
        let at = super::super::player::json(&map, &frames, &ev, &p);
        assert!(
            at.contains("base-0 stopped") && at.contains("orders from base-1"),
            "{at}"
        );
    }

    #[test]
    fn the_frames_are_the_traced_states() {
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let mut m = Mission::new(s, 3, base_station::Mode::Sync, 7);
        m.trace = true;
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let (rep, frames) = run(&m, &ctrl, true).unwrap();
        let plain = sim::run(&m, &ctrl).unwrap();
        // Observing changes nothing.
        assert_eq!(rep.trace, plain.trace);
        assert_eq!(frames.len() as u32, rep.outcome.ticks + 1);
        let trace = rep.trace.unwrap();
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.tick as usize, i);
            for u in &f.uavs {
                let line = format!(
                    r#"{{"t":{},"uav":{},"x":{},"y":{},"h":"{}","w":{},"#,
                    f.tick, u.id, u.x, u.y, u.heading, u.water
                );
                assert!(trace.contains(&line), "{line}");
            }
            assert_eq!(f.burning as usize, f.fires.len());
            let burning_cells = f.cells.chars().filter(|c| "LMH".contains(*c)).count();
            assert_eq!(burning_cells, f.fires.len());
            let shares: u32 = f.clusters.iter().map(|c| c.share).sum();
            assert!(f.clusters.is_empty() || shares > 0);
        }
        let last = frames.last().unwrap();
        assert!(last.done);
        assert_eq!(last.counters.put_out, rep.outcome.extinguished);
        assert_eq!(last.counters.drops, rep.outcome.drops);
        assert!(frames[1].uavs.iter().all(|u| u.goal.is_some()));
    }
}
