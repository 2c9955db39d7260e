//! What the fleet's live view has seen of the run ([`Tracker`]): the
//! world's latest view of itself, the orders each UAV flies on and each
//! link's state, and the fault events.
//!
//! The state shown is the world's own [`WorldView`]: its frame, its cells
//! (which were put out, which burnt out) and its counts. Nothing of it is
//! inferred from frames: a view that skips frames could only guess, and a
//! guess from frames is wrong even with every frame (a cell watered and
//! then burnt out is not put out). The orders shown are the newest ones of
//! the state's tick or before, so the goals and links drawn are of the
//! state drawn, not of a later tick.

use super::state::{self, Counters, EventView, Frame, Link, LinkState, MapView};
use base_station::Mode;
use fleet_runtime::DroneRadio;
use messages::node::Msg;
use messages::radio::{Direction, GOAL_INDEX, Radio};
use messages::wire::base_to_uav::Goal;
use messages::wire::view::{BaseView, WorldView};
use messages::wire::world_to_all::WorldTick;
use messages::{Cell, Map, Tick};
use std::collections::VecDeque;
use std::sync::Arc;

/// Events listed on the page, newest last.
pub(super) const EVENTS_SHOWN: usize = 40;

/// Orders kept per UAV beyond the state shown. With the radio on, goals
/// come every tick and the world's view a few times a second, so this many
/// ticks are more than the view ever lags; it bounds the memory if the
/// world's views stop while goals still come.
pub(super) const ORDERS_KEPT: usize = 256;

/// The radio's rule, driven for each drone from the goals the base sent.
#[derive(Debug)]
struct RadioTrack {
    radio: Radio,
    seed: u64,
    drones: Vec<DroneRadio>,
}

/// What one UAV flies on from `tick` on: its goal and its link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Orders {
    tick: Tick,
    goal: Option<Cell>,
    link: Link,
}

/// One state as the tracker had it: the world's view, and the orders and
/// links of its tick.
#[derive(Debug, Clone)]
pub(super) struct Snapshot {
    world: Arc<WorldView>,
    goals: Vec<Option<Cell>>,
    links: Vec<Link>,
    faults: u32,
    /// The world's refused Moves, when known (a recorder's states).
    pub(super) refused: Option<u32>,
}

impl Snapshot {
    /// The page's frame of the state (the base's clusters computed anew).
    fn frame(&self, map: &Map, mode: Mode) -> Frame {
        let v = &self.world;
        state::frame(
            map,
            mode,
            &v.frame,
            v.cells.clone(),
            &self.goals,
            &self.links,
            Counters {
                refused: self.refused,
                ..Counters::of_world(v, self.faults)
            },
        )
    }
}

/// The fleet's state as the view has seen it.
#[derive(Debug)]
pub(super) struct Tracker {
    map: Map,
    mode: Mode,
    uavs: u16,
    /// The world's latest view of itself: the state shown.
    world: Option<Arc<WorldView>>,
    /// The newest frame read (with the radio): where each drone was when
    /// the base sent the goals of its tick.
    newest: Option<Arc<WorldTick>>,
    /// Fault events seen (kills, restarts, losses).
    faults: u32,
    /// Per UAV, oldest first: the newest orders at or before the state
    /// shown, then the later ones.
    orders: Vec<VecDeque<Orders>>,
    radio: Option<RadioTrack>,
    events: VecDeque<EventView>,
}

impl Tracker {
    /// A tracker of a fleet of `uavs` on `map`, in `mode`; with the radio
    /// (its seed resolved) when it is emulated, whose draws take `seed`.
    pub(super) fn new(
        map: &Map,
        mode: Mode,
        uavs: u16,
        seed: u64,
        radio: Option<&Radio>,
    ) -> Tracker {
        let n = usize::from(uavs);
        Tracker {
            map: map.clone(),
            mode,
            uavs,
            world: None,
            newest: None,
            faults: 0,
            orders: vec![VecDeque::new(); n],
            radio: radio.map(|r| RadioTrack {
                radio: r.clone(),
                seed: r.seed_for(seed),
                drones: vec![DroneRadio::default(); n],
            }),
            events: VecDeque::new(),
        }
    }

    /// A message read off the fleet; false if what is shown did not
    /// change (a frame never changes it: it only feeds the radio's rule).
    pub(super) fn on_msg(&mut self, msg: Msg) -> bool {
        match msg {
            Msg::WorldView(v) => self.on_world_view(v),
            Msg::BaseView(v) => self.on_base_view(&v),
            Msg::Frame(f) => {
                self.on_frame(f);
                false
            }
            Msg::Orders(_, o) => self.on_goal(o.split().0),
            Msg::Move(_)
            | Msg::Telemetry(_)
            | Msg::Relayed(_)
            | Msg::UavTick(_)
            | Msg::RelayedFrame(_)
            // The observer unpacks a recorder's batches (`live::Seen`).
            | Msg::WorldStates(_)
            | Msg::BaseStates(_) => false,
        }
    }

    /// The world's own latest state and counts; false if it is not newer
    /// than what is shown, or not this fleet's.
    fn on_world_view(&mut self, v: Arc<WorldView>) -> bool {
        // Forest cells show the fire's letters, the others their terrain.
        let fits = v.cells.chars().count() == self.map.cell_count()
            && v.cells.chars().zip(self.map.cells()).all(|(new, c)| {
                if self.map.is_forest(c) {
                    matches!(new, '.' | 'L' | 'M' | 'H' | 'x' | '_')
                } else {
                    self.map.terrain(c).map_or('#', |t| t.symbol()) == new
                }
            });
        let newer = self
            .world
            .as_ref()
            .is_none_or(|w| v.frame.tick > w.frame.tick);
        if !fits || !newer || !self.is_ours(&v.frame) {
            return false;
        }
        let shown = v.frame.tick;
        self.world = Some(v);
        for o in &mut self.orders {
            while o.get(1).is_some_and(|next| next.tick <= shown) {
                o.pop_front();
            }
        }
        true
    }

    /// The goals the base last sent; false if the orders shown did not
    /// change. With the radio on the goals shown are those the drones
    /// received, drawn from every goal sent, so the base's view is unused.
    fn on_base_view(&mut self, v: &BaseView) -> bool {
        if self.radio.is_some() || v.goals.len() != self.orders.len() {
            return false;
        }
        let mut news = false;
        for (i, &goal) in v.goals.iter().enumerate() {
            news |= self.record(
                i,
                Orders {
                    tick: v.tick,
                    goal,
                    link: Link::default(),
                },
            );
        }
        news
    }

    /// A frame of this fleet: its UAVs and its fires on forest.
    fn is_ours(&self, wt: &WorldTick) -> bool {
        wt.uavs.len() == usize::from(self.uavs)
            && wt.burning.iter().all(|b| self.map.is_forest(b.cell))
    }

    /// A tick frame, kept for the radio's rule if it is this fleet's and
    /// newer than the newest read.
    fn on_frame(&mut self, wt: Arc<WorldTick>) {
        let newer = self.newest.as_ref().is_none_or(|l| wt.tick > l.tick);
        if self.radio.is_some() && newer && self.is_ours(&wt) {
            self.newest = Some(wt);
        }
    }

    /// A goal the base sent; false if the orders shown did not change.
    fn on_goal(&mut self, g: Goal) -> bool {
        let i = usize::from(g.uav.0);
        let Some(seen) = self.orders.get(i) else {
            return false;
        };
        let last = seen.back().copied();
        if last.is_some_and(|o| o.tick >= g.tick) {
            return false;
        }
        let mut orders = Orders {
            tick: g.tick,
            goal: Some(g.cell),
            link: Link::default(),
        };
        if let Some(r) = self.radio.as_mut() {
            // The drone's cell when the goal was sent: the frame of its tick.
            let cell = self
                .newest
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
                orders.goal = d.orders(g.tick, r.radio.stale_after()).0;
                orders.link = Link {
                    state: Some(LinkState::of(g.tick.0, fate)),
                    stale: d.stale_ticks > stale_before,
                };
            } else {
                orders.goal = r.drones[i].goal().0;
                orders.link = last.map_or_else(Link::default, |o| o.link);
            }
        }
        self.record(i, orders)
    }

    /// Records UAV `i`'s orders if they are newer than its last; true if
    /// that changed the orders shown.
    fn record(&mut self, i: usize, o: Orders) -> bool {
        let shown = self.world.as_ref().map(|w| w.frame.tick);
        let seen = &mut self.orders[i];
        if seen.back().is_some_and(|last| last.tick >= o.tick) {
            return false;
        }
        seen.push_back(o);
        while seen.len() > ORDERS_KEPT {
            seen.pop_front();
        }
        shown.is_some_and(|t| o.tick <= t)
    }

    /// UAV `i`'s orders at the state of `tick`.
    fn orders_at(&self, i: usize, tick: Tick) -> Option<&Orders> {
        self.orders[i].iter().rev().find(|o| o.tick <= tick)
    }

    pub(super) fn on_event(&mut self, e: EventView, fault: bool) {
        if fault {
            self.faults += 1;
        }
        self.events.push_back(e);
        while self.events.len() > EVENTS_SHOWN {
            self.events.pop_front();
        }
    }

    /// The state the page gets.
    pub(super) fn frame(&self) -> Frame {
        let Some(v) = &self.world else {
            // Before the world's first view: the map alone.
            return Frame {
                tick: 0,
                time_s: 0,
                fuel: self.map.total_fuel(),
                burning: 0,
                counters: Counters {
                    faults: self.faults,
                    ..Counters::default()
                },
                done: false,
                cells: state::terrain(&self.map),
                fires: Vec::new(),
                uavs: Vec::new(),
                clusters: Vec::new(),
            };
        };
        self.frame_of(&self.snapshot_of(v))
    }

    /// The page's frame of a state kept earlier.
    pub(super) fn frame_of(&self, s: &Snapshot) -> Frame {
        s.frame(&self.map, self.mode)
    }

    /// What the state shown is made of (cheap: the frame is built later,
    /// [`Snapshot::frame`]), once the world's first view is in.
    pub(super) fn snapshot(&self) -> Option<Snapshot> {
        self.world.as_ref().map(|v| self.snapshot_of(v))
    }

    fn snapshot_of(&self, v: &Arc<WorldView>) -> Snapshot {
        let tick = v.frame.tick;
        let (goals, links) = (0..self.orders.len())
            .map(|i| {
                self.orders_at(i, tick)
                    .map_or((None, Link::default()), |o| (o.goal, o.link))
            })
            .unzip();
        Snapshot {
            world: Arc::clone(v),
            goals,
            links,
            faults: self.faults,
            refused: None,
        }
    }

    pub(super) fn json(&self, map: &MapView) -> Arc<str> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Mission, Step};
    use messages::wire::world_to_all::{Burning, Fire, StopSignal, UavSense};
    use messages::{Heading, Intensity, Scenario, UavId, UavState, WIRE_VERSION, Water};

    fn s1() -> Scenario {
        Scenario::builtin("S1").unwrap().unwrap()
    }

    /// A tracker of `uavs` UAVs on S1, seed 7.
    fn tracker(uavs: u16, radio: Option<&Radio>) -> Tracker {
        Tracker::new(&s1().map, Mode::Sync, uavs, 7, radio)
    }

    /// The world's view of a simulated state, as the world's core makes it.
    fn world_view(st: &Step<'_>) -> Msg {
        let world = st.world;
        let o = world.outcome();
        Msg::WorldView(Arc::new(WorldView {
            wire_version: WIRE_VERSION,
            frame: st.frame.clone(),
            cells: world.map().cells().map(|c| world.cell_letter(c)).collect(),
            drops: o.drops,
            engine_failures: o.engine_failures,
            put_out: o.extinguished,
            burnt_out: o.burnt_out,
        }))
    }

    fn mission(radio: Option<Radio>) -> Mission {
        let mut m = Mission::new(s1(), 3, Mode::Sync, 7);
        m.radio = radio;
        m
    }

    fn controllers(m: &Mission) -> Arc<uav_agent::controllers::Controllers> {
        uav_agent::controllers::controllers_for(
            &m.scenario.map,
            uav_agent::controllers::ControllerKind::Whole,
        )
        .unwrap()
    }

    /// Every frame and goal of a simulated mission, and the world's view
    /// of one state in seven, fed as the fleet publishes them (re-sent
    /// ones included): the page shows each of those states as the
    /// simulator's timeline does, counts and cells included.
    fn feed(radio: Option<Radio>) {
        let m = mission(radio.clone());
        let mut t = tracker(3, radio.as_ref());
        let mut shown = 0;
        crate::sim::run_observed(&m, &controllers(&m), &mut |st| {
            let frame = Msg::Frame(Arc::new(st.frame.clone()));
            assert!(!t.on_msg(frame.clone()), "a frame is not a state shown");
            assert!(!t.on_msg(frame));
            // Goals the base sent this tick (the sim's received ones are
            // what the drones act on; without a radio they are the same).
            for (i, r) in st.received.iter().enumerate() {
                if let (Some(cell), false, None) = (r.goal, st.frame.done, st.links) {
                    let o = messages::wire::base_to_uav::Orders {
                        wire_version: WIRE_VERSION,
                        tick: st.frame.tick,
                        uav: UavId(i as u16),
                        goal: cell,
                        drop_water: r.drop_water,
                    };
                    t.on_msg(Msg::Orders(0, o));
                    assert!(!t.on_msg(Msg::Orders(0, o)), "a re-sent goal is no news");
                }
            }
            if st.frame.tick.0 % 7 != 0 && !st.frame.done {
                return;
            }
            assert!(t.on_msg(world_view(&st)));
            assert!(!t.on_msg(world_view(&st)), "a re-sent view is no news");
            let (got, want) = (
                t.frame(),
                crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st),
            );
            assert_eq!(
                (got.tick, &got.cells, &got.fires),
                (want.tick, &want.cells, &want.fires)
            );
            assert_eq!(
                got.counters,
                Counters {
                    faults: 0,
                    // A fleet's refusals reach a recorder only.
                    refused: None,
                    ..want.counters
                }
            );
            if st.links.is_none() && !st.frame.done {
                assert_eq!(got.uavs, want.uavs, "tick {}", got.tick);
                assert_eq!(got.clusters, want.clusters);
            }
            shown += 1;
        })
        .unwrap();
        assert!(shown > 10, "{shown}");
    }

    #[test]
    fn the_tracker_shows_what_the_world_counts() {
        feed(None);
    }

    #[test]
    fn with_the_radio_the_tracker_still_shows_what_the_world_counts() {
        let mut lossy = Radio::default();
        lossy.range.base_loss = 0.3;
        feed(Some(lossy));
    }

    /// The defect a guess from frames had: a drop on a burning cell that
    /// then burns out is not a cell put out. The frames alone show a drop
    /// and then the fire gone; only the world knows how it went.
    #[test]
    fn a_cell_watered_then_burnt_out_is_burnt_out() {
        let map = s1().map;
        let cell = map.cells().find(|&c| map.is_forest(c)).unwrap();
        let at = |tick: u32, water: u8, burning: bool| {
            Arc::new(WorldTick {
                wire_version: WIRE_VERSION,
                tick: Tick(tick),
                uavs: vec![UavSense {
                    uav: UavId(0),
                    state: UavState {
                        cell,
                        heading: Heading::N,
                        water: Water(water),
                    },
                    stop_signal: StopSignal(false),
                    fire: Fire(burning),
                    landed: false,
                    online: true,
                }],
                burning: if burning {
                    vec![Burning {
                        cell,
                        intensity: Intensity::High,
                    }]
                } else {
                    Vec::new()
                },
                fuel: map.total_fuel(),
                done: false,
            })
        };
        let mut t = tracker(1, Some(&Radio::default()));
        // Watered at tick 2 (the water goes down on the burning cell),
        // gone at tick 3.
        for f in [at(1, 2, true), at(2, 1, true), at(3, 1, false)] {
            t.on_msg(Msg::Frame(f));
        }
        let cells: String = map
            .cells()
            .map(|c| match map.terrain(c) {
                _ if c == cell => '_',
                Some(t) => t.symbol(),
                None => '#',
            })
            .collect();
        let world = WorldView {
            wire_version: WIRE_VERSION,
            frame: (*at(3, 1, false)).clone(),
            cells,
            drops: 1,
            engine_failures: 0,
            put_out: 0,
            burnt_out: 1,
        };
        let news = t.on_msg(Msg::WorldView(Arc::new(world)));
        let f = t.frame();
        assert_eq!(f.cells.chars().nth(map.index(cell)), Some('_'));
        assert_eq!(
            (f.counters.put_out, f.counters.burnt_out, f.counters.drops),
            (0, 1, 1)
        );
        assert!(news);
    }

    /// Goals and links are drawn at the state shown, not ahead of it.
    #[test]
    fn the_orders_shown_are_those_of_the_state_shown() {
        let m = mission(None);
        let mut t = tracker(3, None);
        let mut views = Vec::new();
        crate::sim::run_observed(&m, &controllers(&m), &mut |st| {
            if (5..=9).contains(&st.frame.tick.0) {
                views.push((
                    world_view(&st),
                    crate::view::timeline::frame_of(&m.scenario.map, m.mode, &st),
                    BaseView {
                        wire_version: WIRE_VERSION,
                        tick: st.frame.tick,
                        goals: st.received.iter().map(|r| r.goal).collect(),
                    },
                ));
            }
        })
        .unwrap();
        // The base is ahead of the world's view: its later orders wait.
        for (_, _, b) in &views {
            assert!(!t.on_msg(Msg::BaseView(Arc::new(b.clone()))));
        }
        let (v, want, _) = &views[0];
        assert!(t.on_msg(v.clone()));
        assert_eq!(t.frame().uavs, want.uavs);
        let (v, want, _) = views.last().unwrap();
        assert!(t.on_msg(v.clone()));
        assert_eq!(t.frame().uavs, want.uavs);
    }

    #[test]
    fn events_are_kept_and_faults_counted() {
        let mut t = tracker(3, None);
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
    fn foreign_states_are_ignored() {
        let mut t = tracker(3, None);
        let wt = WorldTick {
            wire_version: WIRE_VERSION,
            tick: Tick(3),
            uavs: Vec::new(),
            burning: Vec::new(),
            fuel: 0,
            done: false,
        };
        let v = WorldView {
            wire_version: WIRE_VERSION,
            frame: wt,
            cells: state::terrain(&t.map),
            drops: 0,
            engine_failures: 0,
            put_out: 0,
            burnt_out: 0,
        };
        assert!(!t.on_msg(Msg::WorldView(Arc::new(v))), "another fleet size");
        let other = BaseView {
            wire_version: WIRE_VERSION,
            tick: Tick(3),
            goals: vec![None],
        };
        assert!(!t.on_msg(Msg::BaseView(Arc::new(other))));
        assert_eq!(t.frame().tick, 0);
    }
}
