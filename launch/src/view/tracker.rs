//! What the fleet's live view has seen of the run ([`Tracker`]): the
//! latest frame, the goals, each link's state and the counts the frame
//! does not carry, rebuilt from the samples the live view reads (its
//! module doc says which samples, and how the counts are inferred).

use crate::view::state::{self, Counters, EventView, Frame, Link, LinkState, MapView};
use base_station::Mode;
use messages::radio::{Direction, DroneRadio, GOAL_INDEX, Radio};
use messages::wire::base_to_uav::Goal;
use messages::wire::view::{BaseView, WorldView};
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick, decode};
use std::collections::VecDeque;
use std::sync::Arc;

/// Events listed on the page, newest last.
pub const EVENTS_SHOWN: usize = 40;

/// The radio's rule, driven for each drone from the goals the base sent.
#[derive(Debug)]
struct RadioTrack {
    radio: Radio,
    seed: u64,
    drones: Vec<DroneRadio>,
}

/// The fleet's state as the view has seen it.
#[derive(Debug)]
pub struct Tracker {
    map: Map,
    mode: Mode,
    uavs: u16,
    last: Option<WorldTick>,
    cells: Vec<char>,
    /// A drop was seen on the cell.
    watered: Vec<bool>,
    counters: Counters,
    /// Per UAV: the tick of the newest goal seen and the goal drawn.
    goals: Vec<Option<(Tick, Option<Cell>)>>,
    links: Vec<Link>,
    radio: Option<RadioTrack>,
    events: VecDeque<EventView>,
}

impl Tracker {
    /// A tracker of a fleet of `uavs` on `map`, in `mode`; with the radio
    /// (its seed resolved) when it is emulated, whose draws take `seed`.
    pub fn new(map: &Map, mode: Mode, uavs: u16, seed: u64, radio: Option<&Radio>) -> Tracker {
        let n = usize::from(uavs);
        Tracker {
            cells: map
                .cells()
                .map(|c| map.terrain(c).map_or('#', |t| t.symbol()))
                .collect(),
            watered: vec![false; map.cell_count()],
            map: map.clone(),
            mode,
            uavs,
            last: None,
            counters: Counters::default(),
            goals: vec![None; n],
            links: vec![Link::default(); n],
            radio: radio.map(|r| RadioTrack {
                radio: r.clone(),
                seed: r.seed_for(seed),
                drones: vec![DroneRadio::default(); n],
            }),
            events: VecDeque::new(),
        }
    }

    /// A sample of the world: a tick frame when `every` frame is read, else
    /// its [`WorldView`]; false if it showed nothing new or did not decode.
    pub fn on_world_sample(&mut self, bytes: &[u8], every: bool) -> bool {
        if every {
            read(bytes, "world").is_some_and(|wt| self.on_frame(wt))
        } else {
            read(bytes, "world").is_some_and(|v| self.on_world_view(v))
        }
    }

    /// A sample of the base: a Goal when `every` goal is read, else its
    /// [`BaseView`].
    pub fn on_base_sample(&mut self, bytes: &[u8], every: bool) -> bool {
        if every {
            read(bytes, "base").is_some_and(|g| self.on_goal(g))
        } else {
            read(bytes, "base").is_some_and(|v| self.on_base_view(v))
        }
    }

    /// The world's own latest state and counts; false if it is not newer
    /// than what is shown, or not this fleet's.
    pub fn on_world_view(&mut self, v: WorldView) -> bool {
        // Forest cells show the fire's letters, the others their terrain.
        let fits = v.cells.chars().count() == self.cells.len()
            && v.cells.chars().zip(self.map.cells()).all(|(new, c)| {
                if self.map.is_forest(c) {
                    matches!(new, '.' | 'L' | 'M' | 'H' | 'x' | '_')
                } else {
                    self.map.terrain(c).map_or('#', |t| t.symbol()) == new
                }
            });
        let old_frame = self.last.as_ref().map(|l| l.tick);
        let fresh = self.accepts(&v.frame);
        if !fits || !fresh || old_frame == Some(v.frame.tick) {
            return false;
        }
        self.cells = v.cells.chars().collect();
        let faults = self.counters.faults;
        self.counters = Counters {
            drops: v.drops,
            faults,
            engine_failures: v.engine_failures,
            put_out: v.put_out,
            burnt_out: v.burnt_out,
        };
        self.last = Some(v.frame);
        true
    }

    /// The goals the base last sent; false if none is newer than shown.
    pub fn on_base_view(&mut self, v: BaseView) -> bool {
        if v.goals.len() != self.goals.len() {
            return false;
        }
        let mut news = false;
        for (slot, g) in self.goals.iter_mut().zip(v.goals) {
            if slot.is_none_or(|(t, _)| t < v.tick) {
                news |= slot.map(|s| s.1) != Some(g);
                *slot = Some((v.tick, g));
            }
        }
        news
    }

    /// A frame of this fleet, newer than the one shown.
    fn accepts(&self, wt: &WorldTick) -> bool {
        wt.uavs.len() == usize::from(self.uavs)
            && self.last.as_ref().is_none_or(|l| wt.tick >= l.tick)
            && wt.burning.iter().all(|b| self.map.is_forest(b.cell))
    }

    /// A tick frame; false if it showed nothing new (a re-sent frame, or
    /// one that is not this fleet's).
    pub fn on_frame(&mut self, wt: WorldTick) -> bool {
        if wt.uavs.len() != usize::from(self.uavs)
            || self.last.as_ref().is_some_and(|l| wt.tick <= l.tick)
            || wt.burning.iter().any(|b| !self.map.is_forest(b.cell))
        {
            return false;
        }
        if let Some(prev) = &self.last {
            for (p, u) in prev.uavs.iter().zip(&wt.uavs) {
                if u.state.water.0 < p.state.water.0 {
                    self.counters.drops += 1;
                    if self.map.contains(u.state.cell) {
                        self.watered[self.map.index(u.state.cell)] = true;
                    }
                }
                if u.stop_signal.0 && !p.stop_signal.0 {
                    self.counters.engine_failures += 1;
                }
            }
        }
        let mut now = vec![false; self.cells.len()];
        for b in &wt.burning {
            now[self.map.index(b.cell)] = true;
        }
        for (i, c) in self.cells.iter_mut().enumerate() {
            if matches!(*c, 'L' | 'M' | 'H') && !now[i] {
                if self.watered[i] {
                    *c = 'x';
                    self.counters.put_out += 1;
                } else {
                    *c = '_';
                    self.counters.burnt_out += 1;
                }
            }
        }
        for b in &wt.burning {
            self.cells[self.map.index(b.cell)] = b.intensity.letter();
        }
        self.last = Some(wt);
        true
    }

    /// A goal the base sent; false if it was seen before.
    pub fn on_goal(&mut self, g: Goal) -> bool {
        let i = usize::from(g.uav.0);
        if i >= self.goals.len() || self.goals[i].is_some_and(|(t, _)| t >= g.tick) {
            return false;
        }
        let mut drawn = Some(g.cell);
        if let Some(r) = self.radio.as_mut() {
            // The drone's cell when the goal was sent: the frame of its tick.
            let cell = self
                .last
                .as_ref()
                .filter(|f| f.tick == g.tick)
                .and_then(|f| f.uavs.get(i))
                .map(|u| u.state.cell);
            if let Some(cell) = cell {
                let fate = r.radio.deliver(
                    r.seed,
                    g.uav,
                    Direction::Down,
                    g.tick,
                    GOAL_INDEX,
                    cell,
                    self.map.base(),
                );
                let d = &mut r.drones[i];
                d.receive_goal(g.tick, fate, g.cell);
                let stale_before = d.stale_ticks;
                drawn = d.orders(g.tick, r.radio.stale_after()).0;
                self.links[i] = Link {
                    state: Some(LinkState::of(g.tick.0, fate)),
                    stale: d.stale_ticks > stale_before,
                };
            } else {
                drawn = r.drones[i].goal().0;
            }
        }
        self.goals[i] = Some((g.tick, drawn));
        true
    }

    pub fn on_event(&mut self, e: EventView, fault: bool) {
        if fault {
            self.counters.faults += 1;
        }
        self.events.push_back(e);
        while self.events.len() > EVENTS_SHOWN {
            self.events.pop_front();
        }
    }

    /// The state the page gets.
    pub fn frame(&self) -> Frame {
        let cells: String = self.cells.iter().collect();
        let goals: Vec<Option<Cell>> = self.goals.iter().map(|g| g.and_then(|g| g.1)).collect();
        match &self.last {
            Some(wt) => state::frame(
                &self.map,
                self.mode,
                wt,
                cells,
                &goals,
                &self.links,
                self.counters,
            ),
            // Before the first frame: the map alone.
            None => Frame {
                tick: 0,
                time_s: 0,
                fuel: self.map.total_fuel(),
                burning: 0,
                counters: Counters {
                    faults: self.counters.faults,
                    ..Counters::default()
                },
                done: false,
                cells,
                fires: Vec::new(),
                uavs: Vec::new(),
                clusters: Vec::new(),
            },
        }
    }

    pub fn json(&self, map: &MapView) -> Arc<str> {
        let events: Vec<EventView> = self.events.iter().cloned().collect();
        state::Envelope {
            map,
            frame: &self.frame(),
            player: None,
            events: &events,
        }
        .to_json()
        .into()
    }
}

/// A sample decoded, or `None` (logged) if it does not decode as `T`.
fn read<T: serde::de::DeserializeOwned + messages::wire::Versioned>(
    bytes: &[u8],
    from: &str,
) -> Option<T> {
    decode::<T>(bytes)
        .inspect_err(|e| tracing::debug!(error = %e, from, "live view: a malformed sample"))
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Mission;
    use messages::Scenario;

    /// A tracker of 3 UAVs on S1, seed 7.
    fn tracker(radio: Option<&Radio>) -> Tracker {
        let s = Scenario::builtin("S1").unwrap().unwrap();
        Tracker::new(&s.map, Mode::Sync, 3, 7, radio)
    }

    /// The simulator's frames and goals, fed to the tracker as the fleet
    /// would publish them (re-sent frames and goals included), give the
    /// simulator's counts and cells.
    fn feed(radio: Option<Radio>) {
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let mut m = Mission::new(s, 3, Mode::Sync, 7);
        m.radio = radio.clone();
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let mut t = tracker(radio.as_ref());
        let mut last_sim = None;
        crate::sim::run_observed(&m, &ctrl, &mut |st| {
            assert!(t.on_frame(st.frame.clone()));
            assert!(!t.on_frame(st.frame.clone()), "a re-sent frame is no news");
            let sim_frame = crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st);
            // Goals the base sent this tick (the sim's received ones are
            // what the drones act on; without a radio they are the same).
            for (i, r) in st.received.iter().enumerate() {
                if let (Some(cell), false) = (r.goal, st.frame.done) {
                    let g = Goal {
                        wire_version: messages::WIRE_VERSION,
                        tick: st.frame.tick,
                        uav: messages::UavId(i as u8),
                        cell,
                    };
                    if st.links.is_none() {
                        assert!(t.on_goal(g));
                        assert!(!t.on_goal(g));
                    }
                }
            }
            let f = t.frame();
            assert_eq!(f.tick, sim_frame.tick);
            assert_eq!(f.uavs.len(), sim_frame.uavs.len());
            assert_eq!(f.fires, sim_frame.fires);
            assert_eq!(
                f.counters.drops, sim_frame.counters.drops,
                "tick {}",
                f.tick
            );
            assert_eq!(
                f.counters.engine_failures,
                sim_frame.counters.engine_failures
            );
            if st.links.is_none() && !st.frame.done {
                assert_eq!(f.uavs, sim_frame.uavs);
                assert_eq!(f.clusters, sim_frame.clusters);
            }
            last_sim = Some(sim_frame);
        })
        .unwrap();
        let (f, s) = (t.frame(), last_sim.unwrap());
        assert_eq!(f.counters, s.counters);
        assert_eq!(f.cells.len(), s.cells.len());
    }

    #[test]
    fn the_tracker_counts_what_the_world_counts() {
        feed(None);
    }

    /// Fed one state in seven as the world's and the base's view samples,
    /// the tracker shows each of those states exactly.
    #[test]
    fn the_view_samples_show_the_states_they_carry() {
        let s = Scenario::builtin("S1").unwrap().unwrap();
        let m = Mission::new(s, 3, Mode::Sync, 7);
        let ctrl = uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap();
        let mut t = tracker(None);
        let mut shown = 0;
        crate::sim::run_observed(&m, &ctrl, &mut |st| {
            if st.frame.tick.0 % 7 != 0 && !st.frame.done {
                return;
            }
            let f = crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st);
            let w = WorldView {
                wire_version: messages::WIRE_VERSION,
                frame: st.frame.clone(),
                cells: f.cells.clone(),
                drops: f.counters.drops,
                engine_failures: f.counters.engine_failures,
                put_out: f.counters.put_out,
                burnt_out: f.counters.burnt_out,
            };
            let b = BaseView {
                wire_version: messages::WIRE_VERSION,
                tick: st.frame.tick,
                goals: st.received.iter().map(|r| r.goal).collect(),
            };
            assert!(t.on_world_sample(&messages::encode(&w), false));
            assert!(!t.on_world_sample(&messages::encode(&w), false), "no news");
            t.on_base_sample(&messages::encode(&b), false);
            let got = t.frame();
            assert_eq!(
                (got.tick, &got.cells, &got.fires),
                (f.tick, &f.cells, &f.fires)
            );
            let (c, want) = (got.counters, f.counters);
            assert_eq!(
                (c.drops, c.put_out, c.burnt_out, c.engine_failures),
                (
                    want.drops,
                    want.put_out,
                    want.burnt_out,
                    want.engine_failures
                )
            );
            if !st.frame.done {
                assert_eq!(got.uavs, f.uavs, "tick {}", f.tick);
            }
            shown += 1;
        })
        .unwrap();
        assert!(shown > 10, "{shown}");
        // A sample of another map, or garbage, changes nothing.
        let before = t.frame();
        assert!(!t.on_world_sample(b"junk", false));
        assert!(!t.on_base_sample(b"junk", false));
        assert_eq!(t.frame(), before);
    }

    #[test]
    fn events_are_kept_and_faults_counted() {
        let mut t = tracker(None);
        for i in 0..(EVENTS_SHOWN + 5) {
            t.on_event(
                EventView {
                    tick: i as u32,
                    text: "x".into(),
                },
                i % 2 == 0,
            );
        }
        assert_eq!(t.events.len(), EVENTS_SHOWN);
        assert_eq!(t.events.back().unwrap().tick as usize, EVENTS_SHOWN + 4);
        assert_eq!(t.frame().counters.faults, 23);
    }

    #[test]
    fn foreign_frames_are_ignored() {
        let mut t = tracker(None);
        let wt = WorldTick {
            wire_version: messages::WIRE_VERSION,
            tick: Tick(3),
            uavs: Vec::new(),
            burning: Vec::new(),
            fuel: 0,
            done: false,
        };
        assert!(!t.on_frame(wt));
        assert_eq!(t.frame().tick, 0);
    }
}
