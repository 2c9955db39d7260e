//! Tests of the world step: each pins a rule of DESIGN 2, 3 or 8.

use super::*;
use crate::test_util::{SMALL, calm, mv, pilot, s1_failing, scenario, stop};
use messages::wire::world_to_all::{Burning, StopSignal};
use messages::{Heading, UavState, Water};

const L: Intensity = Intensity::Low;
const M: Intensity = Intensity::Medium;
const H: Intensity = Intensity::High;

fn c(x: u8, y: u8) -> Cell {
    Cell::new(x, y)
}

fn st(x: u8, y: u8, heading: Heading, water: u8) -> UavState {
    UavState {
        cell: c(x, y),
        heading,
        water: Water(water),
    }
}

/// A world on the default map with one fire at (5,5) and no UAVs, run
/// with no moves until state `t`.
fn one_fire_at(intensity: Intensity, params: Params, t: u32) -> World {
    let mut w = World::new(&scenario(None, &[(5, 5, intensity)], params), 0, 0);
    idle_to(&mut w, t);
    w
}

/// Runs ticks with no UAV moves until state `t`.
fn idle_to(w: &mut World, t: u32) {
    while w.tick().0 < t && !w.is_done() {
        w.begin_tick();
        w.apply(&[]);
    }
}

fn burn(s: &Scenario) -> World {
    let mut w = World::new(s, 0, 0);
    idle_to(&mut w, u32::MAX);
    w
}

#[test]
fn a_lone_low_fire_with_no_uavs_first_spreads_in_state_429() {
    // Lit at state 0, Low grows after t_f(L) = 1287 s / 3 s = 429 ticks,
    // so tick 428 makes state 429 and spreads at Medium to the forest
    // 4-neighbours of (5,5): (5,6), (6,5), (5,4); (4,5) is the lake.
    let mut w = one_fire_at(L, calm(), 428);
    assert_eq!(
        w.begin_tick().burning,
        vec![Burning {
            cell: c(5, 5),
            intensity: L
        }]
    );
    let r = w.apply(&[]);
    assert_eq!(r.tick, Tick(428));
    assert_eq!(r.ignited, vec![(c(5, 4), M), (c(5, 6), M), (c(6, 5), M)]);
    let f = w.begin_tick();
    assert_eq!(f.tick, Tick(429));
    assert_eq!(f.burning.len(), 4);
    assert_eq!(f.fuel, 300 - 1);
    assert_eq!(w.cell_state(c(4, 5)), CellState::NotForest);
}

#[test]
fn with_no_uavs_every_shipped_scenario_burns_all_fifty_cells_out() {
    // Pinned end states, agreeing cell by cell with the event-driven
    // reference in `fire::tests`: (name, T, max_burning).
    let pins = [
        ("S1", 3039, 26),
        ("S2", 3996, 12),
        ("S3", 5370, 10),
        ("S4", 3468, 19),
        ("S5", 3372, 19),
        ("S6", 2997, 33),
    ];
    for (s, (name, ticks, max_burning)) in Scenario::all_builtin().iter().zip(pins) {
        let o = burn(s).outcome();
        assert_eq!(s.name, name);
        assert_eq!(
            (o.fuel, o.burnt_out, o.extinguished, o.success),
            (0, 50, 0, false),
            "{name}"
        );
        assert_eq!((o.ticks, o.max_burning), (ticks, max_burning), "{name}");
        assert_eq!(o.time_s, 3 * u64::from(ticks));
        assert_eq!((o.drops, o.engine_failures, o.faults), (0, 0, 0));
    }
}

#[test]
fn a_run_with_no_fire_is_done_and_successful_at_state_zero() {
    let w = World::new(&scenario(None, &[], Params::default()), 3, 9);
    assert!(w.is_done());
    let o = w.outcome();
    assert_eq!(
        (o.success, o.ticks, o.fuel, o.max_burning),
        (true, 0, 300, 0)
    );
}

#[test]
fn the_run_ends_at_state_max_ticks_while_still_burning() {
    let p = Params {
        max_ticks: 10,
        ..calm()
    };
    let mut w = one_fire_at(L, p, 100);
    assert_eq!(w.tick(), Tick(10));
    assert!(w.is_done() && w.begin_tick().done);
    let r = w.apply(&[]);
    assert!(r.done);
    assert_eq!(w.tick(), Tick(10), "a done world does not step");
    let o = w.outcome();
    assert!(!o.success && o.fuel == 300 && o.ticks == 10);
}

#[test]
fn success_becomes_impossible_below_min_fuel_but_the_run_goes_on() {
    // min_fuel 298: a High fire burns 3 at state 333 (fuel 297 < 298).
    let p = Params {
        min_fuel: 298,
        ..calm()
    };
    let mut w = one_fire_at(H, p, 332);
    assert!(!w.success_impossible());
    idle_to(&mut w, 333);
    assert!(w.success_impossible());
    assert!(!w.is_done());
}

#[test]
fn uavs_start_at_the_base_heading_north_with_a_full_tank() {
    let s = scenario(None, &[(5, 5, L)], Params::default());
    let mut w = World::new(&s, 3, 0);
    let f = w.begin_tick();
    assert_eq!(f.tick, Tick(0));
    assert_eq!(f.uavs.len(), 3);
    for (i, u) in f.uavs.iter().enumerate() {
        assert_eq!(u.uav, UavId(i as u16));
        assert_eq!(u.state, st(0, 4, Heading::N, 4));
        assert!(!u.stop_signal.0 && !u.fire.0 && !u.landed);
    }
    assert_eq!((f.fuel, f.done), (300, false));
}

#[test]
fn the_frame_lists_fires_in_cell_order_and_fire_under_each_uav() {
    // Fires at (6,6) and (1,5): cell order is x first. The UAV flies
    // (0,4)N -> (1,5)E, onto a burning cell.
    let s = scenario(None, &[(6, 6, M), (1, 5, H)], calm());
    let mut w = World::new(&s, 1, 0);
    let f = w.begin_tick();
    let cells: Vec<Cell> = f.burning.iter().map(|b| b.cell).collect();
    assert_eq!(cells, vec![c(1, 5), c(6, 6)]);
    let r = w.apply(&[Some(mv(&w, 0, st(1, 5, Heading::E, 4), false))]);
    assert!(r.refused.is_empty());
    assert!(w.begin_tick().uavs[0].fire.0);
}

#[test]
fn a_drop_lands_on_the_next_cell_and_a_drop_on_no_fire_is_spent_for_nothing() {
    // Fire at (1,5). Tick 0: base (0,4)N -> (1,5)E dropping: hits the fire.
    // Tick 1: (1,5)E -> (2,5)E dropping: (2,5) does not burn, water spent.
    let s = scenario(None, &[(1, 5, L)], calm());
    let mut w = World::new(&s, 1, 0);
    w.begin_tick();
    let r = w.apply(&[Some(mv(&w, 0, st(1, 5, Heading::E, 3), true))]);
    assert_eq!((r.drops_on_fire, r.drops_wasted), (1, 0));
    assert!(matches!(
        w.cell_state(c(1, 5)),
        CellState::Burning { drops: 1, .. }
    ));
    w.begin_tick();
    let r = w.apply(&[Some(mv(&w, 0, st(2, 5, Heading::E, 2), true))]);
    assert_eq!((r.drops_on_fire, r.drops_wasted), (0, 1));
    assert_eq!(w.cell_state(c(2, 5)), CellState::Unburnt);
    assert_eq!(w.uav(UavId(0)).unwrap().state.water, Water(2));
    assert_eq!(w.outcome().drops, 2);
}

#[test]
fn water_dropped_by_several_uavs_in_one_tick_puts_a_fire_out_before_it_grows() {
    // 26 UAVs all enter (1,5) at tick 0 with a drop: V_d = 26 = the Low
    // threshold, so step 4 puts it out in the tick; it keeps its 6 fuel.
    let s = scenario(None, &[(1, 5, L)], calm());
    let mut w = World::new(&s, 26, 0);
    w.begin_tick();
    let moves: Vec<Option<Move>> = (0..26)
        .map(|i| Some(mv(&w, i, st(1, 5, Heading::E, 3), true)))
        .collect();
    let r = w.apply(&moves);
    assert_eq!(r.extinguished, vec![c(1, 5)]);
    assert!(r.done && w.is_done());
    let o = w.outcome();
    assert_eq!(
        (o.success, o.ticks, o.fuel, o.extinguished, o.drops),
        (true, 1, 300, 1, 26)
    );
}

fn certain_failure(stop_ticks: u32) -> Params {
    Params {
        p_fail: 1.0,
        stop_ticks,
        ..Params::default()
    }
}

/// One UAV on the default map with `fires`, whose engine fails on every
/// draw (`stop_ticks` on the ground each time), after tick 0, which never
/// fails: in it the UAV has flown to `to`.
fn failing_after_first_move(
    fires: &[(u8, u8, Intensity)],
    stop_ticks: u32,
    seed: u64,
    to: UavState,
) -> World {
    let s = scenario(None, fires, certain_failure(stop_ticks));
    let mut w = World::new(&s, 1, seed);
    let f0 = w.begin_tick();
    assert!(!f0.uavs[0].stop_signal.0, "tick 0 never fails");
    w.apply(&[Some(mv(&w, 0, to, false))]);
    w
}

#[test]
fn with_certain_failure_a_uav_spends_exactly_stop_ticks_on_the_ground_between_failures() {
    // p_fail = 1, stop_ticks = 3. Tick 0 never fails: the UAV flies to
    // (0,5). Tick 1 fails, Stops at ticks 1, 2, 3; StopSignal goes off
    // during tick 3, so frame 4 shows it off and landed; tick 4 fails
    // again. Failures at ticks 1, 4, 7: 3 by state 10.
    let mut w = failing_after_first_move(&[(8, 8, L)], 3, 42, st(0, 5, Heading::N, 4));
    let mut signals = Vec::new();
    for _ in 1..10 {
        let f = w.begin_tick();
        let u = f.uavs[0];
        signals.push((
            u.stop_signal.0,
            u.landed,
            w.uav(UavId(0)).unwrap().landed_ticks,
        ));
        let r = w.apply(&[Some(stop(&w, 0))]);
        assert!(r.refused.is_empty(), "{:?}", r.refused);
    }
    // (StopSignal, landed, landed ticks) as seen in frames 1..=9.
    assert_eq!(
        signals,
        vec![
            (true, false, 0),
            (true, true, 1),
            (true, true, 2),
            (true, true, 0),
            (true, true, 1),
            (true, true, 2),
            (true, true, 0),
            (true, true, 1),
            (true, true, 2),
        ]
    );
    assert_eq!(w.uav(UavId(0)).unwrap().engine_failures, 3);
    assert_eq!(w.outcome().engine_failures, 3);
    // After the 3rd Stop of the last cycle (tick 9) the signal is off.
    let u = *w.uav(UavId(0)).unwrap();
    assert_eq!(
        (u.stop_signal, u.landed, u.landed_ticks),
        (StopSignal(false), true, 3)
    );
    assert!(u.is_available());
}

#[test]
fn engine_failures_follow_id_order_and_skip_uavs_whose_signal_is_on() {
    // One draw per UAV with StopSignal off, in id order, from stream 1
    // of the seed: the failures match a generator replayed by hand.
    let p = Params {
        p_fail: 0.3,
        stop_ticks: 2,
        ..Params::default()
    };
    let s = scenario(None, &[(8, 8, L)], p);
    let mut w = World::new(&s, 3, 5);
    let mut e = EngineFailures::new(5, 0.3);
    let mut on = [false; 3];
    let mut count = [0u32; 3];
    w.begin_tick();
    w.apply(&[]);
    for _ in 1..300 {
        for (i, u) in on.iter_mut().enumerate() {
            if !*u && e.draw() {
                *u = true;
                count[i] += 1;
            }
        }
        let f = w.begin_tick();
        let seen: Vec<bool> = f.uavs.iter().map(|u| u.stop_signal.0).collect();
        assert_eq!(seen, on.to_vec(), "tick {}", f.tick);
        // Everyone holds at the base (a hold is not a Stop), so the
        // signal never goes off again.
        w.apply(&[]);
    }
    let failures: Vec<u32> = w.uavs().iter().map(|u| u.engine_failures).collect();
    assert_eq!(failures, count.to_vec());
    assert_eq!(failures, vec![1, 1, 1]);
}

#[test]
fn a_uav_forced_up_by_fire_keeps_its_landing_count_and_resumes_it() {
    // p_fail = 1, stop_ticks = 1000. Tick 0: (0,4)N -> (1,5)E. Tick 1
    // fails; it Stops on (1,5) in ticks 1..=332 (332 ticks). The High
    // fire at (1,6) grows at 333 and lights (1,5): in frame 333 the UAV
    // must move (count stays 332), then lands on (2,5) and counts on.
    let mut w = failing_after_first_move(&[(1, 6, H)], 1000, 0, st(1, 5, Heading::E, 4));
    while w.tick().0 < 333 {
        w.begin_tick();
        assert!(w.apply(&[Some(stop(&w, 0))]).refused.is_empty());
    }
    let f = w.begin_tick();
    assert!(f.uavs[0].fire.0 && f.uavs[0].stop_signal.0 && f.uavs[0].landed);
    assert_eq!(w.uav(UavId(0)).unwrap().landed_ticks, 332);
    assert_eq!(
        w.validate(&stop(&w, 0)),
        Err(MoveRefused::MustMove { burning: true })
    );
    assert!(
        w.apply(&[Some(mv(&w, 0, st(2, 5, Heading::E, 4), false))])
            .refused
            .is_empty()
    );
    let u = *w.uav(UavId(0)).unwrap();
    assert_eq!(
        (u.landed, u.landed_ticks, u.stop_signal.0),
        (false, 332, true)
    );
    assert!(u.is_available(), "flying with StopSignal on is available");
    let f = w.begin_tick();
    assert!(!f.uavs[0].fire.0);
    assert_eq!(
        w.validate(&mv(&w, 0, st(3, 5, Heading::E, 4), false)),
        Err(MoveRefused::IllegalMove {
            from: c(2, 5),
            from_h: Heading::E,
            to: c(3, 5),
            to_h: Heading::E
        }),
        "the lake is no move"
    );
    // (2,5)E has one legal move, right to (3,4)S; StopSignal on forbids it.
    assert_eq!(
        w.validate(&mv(&w, 0, st(3, 4, Heading::S, 4), false)),
        Err(MoveRefused::MustStop)
    );
    w.apply(&[Some(stop(&w, 0))]);
    assert_eq!(w.uav(UavId(0)).unwrap().landed_ticks, 333);
    assert_eq!(w.uav(UavId(0)).unwrap().engine_failures, 1);
}

#[test]
fn world_level_refusals_cover_tick_id_sender_and_viability() {
    // SMALL map, base (0,2)N. (0,3)N is viable (it can turn right to
    // (1,4)E), but its forward move (0,4)N faces off the map: not in Phi.
    let s = scenario(Some(SMALL), &[(2, 2, L)], calm());
    let mut w = World::new(&s, 2, 0);
    assert!(w.viable().contains(c(0, 3), Heading::N));
    assert!(!w.viable().contains(c(0, 4), Heading::N));
    w.begin_tick();
    let good = mv(&w, 0, st(0, 3, Heading::N, 4), false);
    let late = Move {
        tick: Tick(1),
        ..good
    };
    assert_eq!(
        w.validate(&late),
        Err(MoveRefused::WrongTick {
            expected: Tick(0),
            got: Tick(1)
        })
    );
    let stranger = Move {
        uav: UavId(9),
        ..good
    };
    assert_eq!(
        w.validate(&stranger),
        Err(MoveRefused::UnknownUav {
            uav: UavId(9),
            fleet: 2
        })
    );
    // UAV 0's move sent in UAV 1's slot; UAV 0 itself moves fine.
    let r = w.apply(&[Some(good), Some(good), Some(stranger)]);
    assert_eq!(
        r.refused,
        vec![
            Refusal {
                uav: UavId(1),
                reason: MoveRefused::WrongSender {
                    sender: UavId(1),
                    claimed: UavId(0)
                }
            },
            Refusal {
                uav: UavId(2),
                reason: MoveRefused::UnknownUav {
                    uav: UavId(9),
                    fleet: 2
                }
            }
        ]
    );
    w.begin_tick();
    let into_dead_end = mv(&w, 0, st(0, 4, Heading::N, 4), false);
    assert_eq!(
        w.validate(&into_dead_end),
        Err(MoveRefused::NotViable {
            cell: c(0, 4),
            heading: Heading::N
        })
    );
    let r = w.apply(&[Some(into_dead_end), None]);
    assert_eq!(r.refused.len(), 1);
    assert_eq!(r.missed, vec![UavId(1)]);
    // Refused and missing both hold; only the refusal is a fault.
    let (u0, u1) = (w.uav(UavId(0)).unwrap(), w.uav(UavId(1)).unwrap());
    assert_eq!(
        (u0.state, u0.faults, u0.missed),
        (st(0, 3, Heading::N, 4), 1, 0)
    );
    assert_eq!(
        (u1.state, u1.faults, u1.missed),
        (st(0, 2, Heading::N, 4), 1, 1)
    );
    assert_eq!(w.outcome().faults, 2);
}

#[test]
fn a_hold_is_not_a_stop_for_the_landing_count() {
    // p_fail = 1, stop_ticks = 2: failure at tick 1; tick 1 a Stop
    // (count 1), tick 2 missed (count stays 1, still landed), tick 3 a
    // Stop (count 2: signal off).
    let mut w = failing_after_first_move(&[(8, 8, L)], 2, 0, st(0, 5, Heading::N, 4));
    w.begin_tick();
    w.apply(&[Some(stop(&w, 0))]);
    w.begin_tick();
    w.apply(&[None]);
    let u = *w.uav(UavId(0)).unwrap();
    assert_eq!(
        (u.landed, u.landed_ticks, u.stop_signal.0, u.missed),
        (true, 1, true, 1)
    );
    w.begin_tick();
    w.apply(&[Some(stop(&w, 0))]);
    assert!(!w.uav(UavId(0)).unwrap().stop_signal.0);
}

/// Runs S1 with a pilot that drops whenever it can, recording frames.
fn piloted(seed: u64, p_fail: f64, ticks: u32) -> (Vec<WorldTick>, Outcome) {
    let s = s1_failing(p_fail);
    let mut w = World::new(&s, 3, seed);
    let mut frames = Vec::new();
    while !w.is_done() && w.tick().0 < ticks {
        frames.push(w.begin_tick());
        let t = w.tick().0 as usize;
        let moves: Vec<Option<Move>> = (0..3)
            .map(|i| Some(pilot(&w, i, t / 7 + usize::from(i), true)))
            .collect();
        let r = w.apply(&moves);
        assert!(r.refused.is_empty(), "{:?}", r.refused);
    }
    (frames, w.outcome())
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_another() {
    let (a, oa) = piloted(11, 0.05, 1500);
    let (b, ob) = piloted(11, 0.05, 1500);
    assert_eq!(a, b);
    assert_eq!(oa, ob);
    assert!(oa.engine_failures > 0 && oa.drops > 0);
    let (c, _) = piloted(12, 0.05, 1500);
    assert_ne!(a, c);
}

#[test]
fn with_p_fail_zero_the_seed_does_not_matter() {
    let (a, oa) = piloted(1, 0.0, 1500);
    let (b, ob) = piloted(2, 0.0, 1500);
    assert_eq!((a, oa), (b, ob));
    assert_eq!(oa.engine_failures, 0);
}

#[test]
fn a_uav_entering_the_base_refills() {
    // The pilot flies loops; whenever its next cell is the base it claims
    // w = 4 and the world accepts it.
    let s = scenario(None, &[(8, 8, L)], calm());
    let mut w = World::new(&s, 1, 0);
    let mut refills = 0;
    for t in 0..400 {
        w.begin_tick();
        let m = pilot(&w, 0, t / 5, true);
        let before = w.uav(UavId(0)).unwrap().state.water;
        assert!(w.apply(&[Some(m)]).refused.is_empty());
        let u = w.uav(UavId(0)).unwrap();
        if u.state.cell == w.map().base() {
            assert_eq!(u.state.water, Water::FULL);
            refills += usize::from(before < Water::FULL);
        }
    }
    assert!(refills > 0);
}

#[test]
fn outcome_serializes_with_the_report_key_names() {
    let o = burn(&Scenario::load("S1").unwrap()).outcome();
    let json = serde_json::to_string(&o).unwrap();
    assert_eq!(
        json,
        "{\"success\":false,\"ticks\":3039,\"time_s\":9117,\"fuel\":0,\"drops\":0,\
         \"extinguished\":0,\"burnt_out\":50,\"max_burning\":26,\"engine_failures\":0,\
         \"faults\":0}"
    );
    assert_eq!(serde_json::from_str::<Outcome>(&json).unwrap(), o);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    /// Monotone rank of a cell's life: unburnt < burning < put out / burnt out.
    fn rank(s: CellState) -> u8 {
        match s {
            CellState::NotForest => 0,
            CellState::Unburnt => 1,
            CellState::Burning { .. } => 2,
            CellState::Extinguished => 3,
            CellState::BurntOut => 4,
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn fuel_never_rises_and_no_cell_burns_twice(
            fires in proptest::collection::vec((0usize..50, 0usize..3), 1..6),
            n in 0u16..5,
            seed in any::<u64>(),
            p_fail in prop_oneof![Just(0.0), 0.0..0.2f64],
            choices in proptest::collection::vec(0usize..3, 64),
        ) {
            let forest: Vec<Cell> = Map::default_map().forest_cells().collect();
            let mut picked: Vec<(u8, u8, Intensity)> = Vec::new();
            for (i, k) in fires {
                let cell = forest[i];
                if picked.iter().all(|f| (f.0, f.1) != (cell.x, cell.y)) {
                    picked.push((cell.x, cell.y, Intensity::ALL[k]));
                }
            }
            let p = Params { p_fail, stop_ticks: 5, ..Params::default() };
            let mut w = World::new(&scenario(None, &picked, p), n, seed);
            let cells: Vec<Cell> = w.map().cells().collect();
            let mut ranks: Vec<u8> = cells.iter().map(|&c| rank(w.cell_state(c))).collect();
            let mut fuel = w.fuel();
            while !w.is_done() && w.tick().0 < 1500 {
                w.begin_tick();
                let t = w.tick().0 as usize;
                let moves: Vec<Option<Move>> = (0..n)
                    .map(|i| {
                        let k = choices[(t / 3 + usize::from(i)) % choices.len()];
                        Some(pilot(&w, i, k, true))
                    })
                    .collect();
                let r = w.apply(&moves);
                prop_assert!(r.refused.is_empty(), "{:?}", r.refused);
                prop_assert!(w.fuel() <= fuel);
                fuel = w.fuel();
                for (j, &c) in cells.iter().enumerate() {
                    let now = rank(w.cell_state(c));
                    prop_assert!(now >= ranks[j], "{c} went back");
                    prop_assert!(ranks[j] < 3 || now == ranks[j], "{c} left its end");
                    ranks[j] = now;
                }
                let per_cell: u32 = cells.iter().map(|&c| u32::from(w.forest().fuel_at(c))).sum();
                prop_assert_eq!(per_cell, fuel);
            }
        }
    }
}

#[test]
fn moves_validated_on_arrival_step_the_world_as_apply_does() {
    let s = s1_failing(0.05);
    let (mut a, mut b) = (World::new(&s, 3, 5), World::new(&s, 3, 5));
    while !a.is_done() && a.tick().0 < 800 {
        assert_eq!(a.begin_tick(), b.begin_tick());
        let t = a.tick().0 as usize;
        let moves: Vec<Option<Move>> = (0..3)
            .map(|i| Some(pilot(&a, i, t / 5 + usize::from(i), true)))
            .collect();
        assert!(moves.iter().flatten().all(|m| b.validate(m).is_ok()));
        assert_eq!(a.apply(&moves), b.apply_validated(&moves));
    }
    assert!(a.outcome().engine_failures > 0 && a.outcome().drops > 0);
    assert_eq!(a.outcome(), b.outcome());
}

#[test]
fn before_step_one_validated_moves_are_checked_again() {
    // The engine fails at step (1) of tick 1: a flight chosen before it is
    // refused, as `apply` refuses it.
    let mut w = failing_after_first_move(&[(8, 8, L)], 3, 42, st(0, 5, Heading::N, 4));
    let fly = pilot(&w, 0, 0, false);
    assert_ne!(fly.next.cell, w.uav(UavId(0)).unwrap().state.cell);
    let r = w.apply_validated(&[Some(fly)]);
    assert_eq!(r.refused.len(), 1, "{r:?}");
    assert_eq!(r.refused[0].reason, MoveRefused::MustStop);
}
