//! Tests on the default map of DESIGN 1: pinned counts, the shortest-path
//! rule of DESIGN 8, the verifier on every controller, and broken ones.
//!
//! A count that changes here means the synthesizer, the spec or the map
//! changed: explain the new number before pinning it.

use crate::agent::{Agent, GoalLoop, StrategyLoop, verify_controllers};
use crate::controllers::{ControllerKind, Controllers, Memory, controllers_for};
use crate::rh::Form;
use crate::spec::{Inputs, Poses};
use crate::synth::{
    NoClock, RhFamily, WholeFamily, solve_whole_goal, synthesize_rh, synthesize_whole, workers,
};
use crate::test_util::{FAR, distances, rule_move};
use crate::verify::{Start, Verified, Violation, verify};
use messages::wire::world_to_all::{Fire, StopSignal, UavSense};
use messages::{Action, Cell, Heading, Map, Tick, UavId, UavState, Water};
use std::sync::{Arc, OnceLock};

struct Fixture {
    map: Map,
    poses: Poses,
    whole: WholeFamily,
    strict: RhFamily,
    reach: RhFamily,
    mixed: RhFamily,
}

fn fx() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let map = Map::default_map();
        let poses = Poses::new(&map);
        let n = workers();
        Fixture {
            whole: synthesize_whole(&map, &poses, &NoClock, n).expect("whole"),
            strict: synthesize_rh(&map, &poses, Form::Strict, &NoClock, n).expect("strict"),
            reach: synthesize_rh(&map, &poses, Form::Reach, &NoClock, n).expect("reach"),
            mixed: synthesize_rh(&map, &poses, Form::Mixed, &NoClock, n).expect("mixed"),
            map,
            poses,
        }
    })
}

fn runtime(kind: ControllerKind) -> Arc<Controllers> {
    controllers_for(&Map::default_map(), kind).expect("synthesizes")
}

fn corners() -> Vec<Cell> {
    vec![
        Cell::new(0, 0),
        Cell::new(9, 0),
        Cell::new(0, 9),
        Cell::new(9, 9),
    ]
}

#[test]
fn phi_of_the_default_map_has_294_poses() {
    assert_eq!(fx().poses.len(), 294);
    assert_eq!(fx().poses.len(), Map::default_map().viable().len());
}

#[test]
fn whole_grid_games_win_everywhere_except_the_unreachable_corners() {
    // A corner is entered only heading out of it (S or W at (0,0)), and
    // such a pose is not in Phi: GF(at corner) cannot hold. Every other of
    // the 86 flyable cells wins from all 294 poses x 5 water levels.
    let f = fx();
    assert_eq!(f.whole.reports.len(), 86);
    for r in &f.whole.reports {
        let g = Cell::new(r.goal[0], r.goal[1]);
        assert_eq!(r.states, 294 * 5);
        if corners().contains(&g) {
            assert!(!r.realizable, "{g}");
            assert_eq!(r.winning_states, 0, "{g}");
        } else {
            assert!(r.realizable, "{g}");
            assert_eq!(r.winning_states, 1470, "{g}");
        }
    }
    let sw = &f.whole.reports[0];
    assert_eq!(sw.goal, [0, 0]);
    assert_eq!(
        sw.witness.as_deref(),
        Some(
            "initial state (0,0) N w=4 with inputs Inputs { stop: false, fire: false, drop: false } loses GF(at goal)"
        )
    );
}

/// Regions per forest goal (map order), then the base chain, as digits.
fn regions_per_chain(f: &RhFamily) -> String {
    f.chains
        .iter()
        .map(|c| char::from(b'0' + c.regions.len() as u8))
        .collect()
}

#[test]
fn receding_horizon_region_counts_are_pinned() {
    let f = fx();
    // DESIGN's bands: 252 regions over the 50 forest goals, 5 for the base.
    let design: usize = f.reach.chains[..50].iter().map(|c| c.regions.len()).sum();
    assert_eq!(design, 252);
    assert_eq!(f.reach.chains[50].goal, Cell::new(0, 4));
    assert_eq!(f.reach.chains[50].regions.len(), 5);
    // Reach form: every region realizable, no band opened by Algorithm 2.
    assert_eq!(f.reach.reports.len(), 257);
    assert!(f.reach.reports.iter().all(|r| r.realizable && !r.created));
    assert_eq!(
        f.reach.reports.iter().map(|r| r.moved_out).sum::<usize>(),
        964
    );
    // Strict form: the narrow outer bands cannot hold a loop; Algorithm 2
    // pushes their poses out until a band of nothing but lost poses.
    assert_eq!(f.strict.reports.len(), 301);
    assert_eq!(f.strict.reports.iter().filter(|r| r.created).count(), 44);
    assert_eq!(
        f.strict.reports.iter().filter(|r| !r.realizable).count(),
        54
    );
    let strict_w1: Vec<[u8; 2]> = f
        .strict
        .reports
        .iter()
        .filter(|r| !r.realizable && r.region == Some(1))
        .map(|r| r.goal)
        .collect();
    // W1 itself fails where the ridge and the border leave no loop: (8,1),
    // (8,2) east of the ridge, (5,4) just north of it.
    assert_eq!(strict_w1, vec![[8, 1], [8, 2], [5, 4]]);
    assert_eq!(
        regions_per_chain(&f.strict),
        "776667766667666556665555666555665556666566676666776"
    );
    assert_eq!(
        regions_per_chain(&f.reach),
        "665556655556555445554444555544555545556555566655665"
    );
    // The runtime's chains: strict where it wins the band, else reach.
    assert_eq!(f.mixed.reports.len(), 257);
    assert!(f.mixed.reports.iter().all(|r| r.realizable));
    assert_eq!(
        f.mixed
            .reports
            .iter()
            .filter(|r| r.form == "strict")
            .count(),
        111
    );
}

#[test]
fn whole_grid_moves_are_the_shortest_path_rule_for_every_goal_and_state() {
    // DESIGN 8: target = goal while w > 0, else the base; the successor
    // nearest to entering the target; ties forward, right, left. Checked on
    // the packed table, which holds the GR(1) strategy's move for every
    // input that does not force a Stop (the packer rejects a strategy whose
    // move depends on those inputs).
    let f = fx();
    let base = f.map.base();
    let d_base = distances(&f.poses, base);
    for g in f
        .map
        .cells()
        .filter(|&c| f.map.is_flyable(c) && !corners().contains(&c))
    {
        let table = f.whole.tables[f.map.index(g)].as_ref().expect("realizable");
        let d_goal = distances(&f.poses, g);
        for p in 0..f.poses.len() {
            for w in 0..=4u8 {
                let (target, d) = if w > 0 { (g, &d_goal) } else { (base, &d_base) };
                let want = rule_move(&f.poses, d, target, p);
                assert!(want.is_some());
                assert_eq!(
                    table.get(p * 5 + usize::from(w)),
                    want,
                    "goal {g} pose {:?} w={w}",
                    f.poses.get(p)
                );
            }
        }
    }
}

/// Every start toward goal `g`: each pose (its index) with its distance to
/// `g`, and its state with a full tank.
fn starts(f: &Fixture, g: Cell) -> impl Iterator<Item = (usize, u32, UavState)> + '_ {
    distances(&f.poses, g)
        .into_iter()
        .enumerate()
        .map(|(p, dp)| {
            let (cell, heading) = f.poses.get(p);
            let s = UavState {
                cell,
                heading,
                water: Water::FULL,
            };
            (p, dp, s)
        })
}

/// Steps a controller (`step`: one tick's next state) from `s` until it
/// enters `g`, for at most `max` ticks: where it ended, and the ticks taken.
fn fly_to(
    g: Cell,
    max: u32,
    mut s: UavState,
    mut step: impl FnMut(UavState) -> UavState,
) -> (UavState, u32) {
    let mut steps = 0;
    while steps < max {
        s = step(s);
        steps += 1;
        if s.cell == g {
            break;
        }
    }
    (s, steps)
}

#[test]
fn strategy_paths_are_as_short_as_the_move_graph_allows() {
    let f = fx();
    let ctrl = runtime(ControllerKind::Whole);
    let calm = Inputs::default();
    let mut longest = 0;
    for g in f
        .map
        .cells()
        .filter(|&c| f.map.is_flyable(c) && !corners().contains(&c))
    {
        for (p, dp, s) in starts(f, g) {
            let (_, steps) = fly_to(g, 201, s, |s| {
                ctrl.step(Memory::default(), calm, s, Some(g)).next
            });
            assert_ne!(dp, FAR);
            assert_eq!(steps, dp, "goal {g} from {:?}", f.poses.get(p));
            longest = longest.max(steps);
        }
    }
    assert_eq!(longest, 16);
}

#[test]
fn shortest_loops_at_goals_match_design_four() {
    // DESIGN 4: 4 ticks in the open, 10 to 11 at (8,1), 12 to 14 at (1,5)..(1,8)
    // (heading N up the strip between the border and the lake; heading E or
    // W a UAV there loops through x = 0 or x = 2 in 4).
    let f = fx();
    let lp = |x: u8, y: u8, h: Heading| -> u32 {
        let p = f.poses.find(Cell::new(x, y), h).expect("in Phi");
        distances(&f.poses, Cell::new(x, y))[p]
    };
    for h in Heading::ALL {
        assert_eq!(lp(5, 5, h), 4);
    }
    assert_eq!(
        [
            lp(8, 1, Heading::N),
            lp(8, 1, Heading::E),
            lp(8, 1, Heading::S)
        ],
        [10, 11, 10]
    );
    assert_eq!([5, 6, 7, 8].map(|y| lp(1, y, Heading::N)), [14, 13, 13, 12]);
    assert_eq!([5, 6, 7, 8].map(|y| lp(1, y, Heading::E)), [4, 4, 4, 4]);
}

#[test]
fn the_raw_strategy_with_its_counter_passes_the_verifier() {
    let f = fx();
    for g in [
        Cell::new(5, 4),
        Cell::new(2, 7),
        Cell::new(8, 1),
        f.map.base(),
    ] {
        let (ug, sol, strat) = solve_whole_goal(&f.map, &f.poses, g).expect("solves");
        assert!(sol.realizable());
        let lp = StrategyLoop {
            poses: &f.poses,
            game: &ug,
            strategy: &strat,
        };
        let v = verify(&f.map, g, &lp, Start::Spec).expect("verified");
        assert!(v.nodes >= 294 * 8, "{g}: {v:?}");
    }
}

#[test]
fn every_whole_grid_controller_is_verified() {
    let c = runtime(ControllerKind::Whole);
    let v = verify_controllers(&c, workers()).expect("verified");
    assert_eq!(v.goals, 82);
    // No memory: every (state, inputs) node, nothing else.
    assert_eq!(v.nodes, 82 * 1470 * 8);
}

#[test]
fn every_receding_horizon_controller_is_verified() {
    let c = runtime(ControllerKind::Rh);
    let v = verify_controllers(&c, workers()).expect("verified");
    assert_eq!(v.goals, 51);
}

/// The verifier on `ctrl`'s closed loop for goal `g`, from every start.
fn verify_goal(ctrl: &Controllers, g: Cell) -> Result<Verified, Violation> {
    verify(
        ctrl.map(),
        g,
        &GoalLoop { ctrl, goal: g },
        Start::Everywhere,
    )
}

fn mutated(c: &Controllers, goal: Cell, pose: usize, w: u8, a: Option<Action>) -> Controllers {
    let mut t = c.tables().clone();
    let whole = t.whole.as_mut().expect("whole tables");
    let i = c.map().index(goal);
    whole[i]
        .as_mut()
        .expect("goal table")
        .set(pose * 5 + usize::from(w), a);
    Controllers::new(c.map().clone(), c.kind(), t).expect("valid tables")
}

/// The verifier's verdict on `kind`'s controller for goal `g` with one move
/// mutated: at (1,8) heading N (with a full tank, where the table has water
/// levels), forward, to (1,9) heading N, a legal move but a dead end.
fn dead_end_forward(kind: ControllerKind, g: Cell) -> Violation {
    let c = runtime(kind);
    let f = fx();
    let p = f.poses.find(Cell::new(1, 8), Heading::N).expect("in Phi");
    let bad = match kind {
        ControllerKind::Whole => mutated(&c, g, p, 4, Some(Action::Forward)),
        ControllerKind::Rh => {
            let mut t = c.tables().clone();
            let chain = t.rh.as_mut().expect("rh")[f.map.index(g)]
                .as_mut()
                .expect("chain");
            let j = chain.bands[p].max(1);
            chain.set(j, p, Some(Action::Forward));
            Controllers::new(f.map.clone(), ControllerKind::Rh, t).expect("valid")
        }
    };
    verify_goal(&bad, g).unwrap_err()
}

#[test]
fn the_verifier_names_a_mutated_move_that_leaves_phi() {
    let err = dead_end_forward(ControllerKind::Whole, Cell::new(5, 4));
    match &err {
        Violation::Unsafe { from, to, rule, .. } => {
            assert_eq!(
                (from.cell, from.heading, from.water),
                (Cell::new(1, 8), Heading::N, Water(4))
            );
            assert_eq!((to.cell, to.heading), (Cell::new(1, 9), Heading::N));
            assert_eq!(*rule, "every move stays in Phi");
        }
        other => panic!("expected an unsafe transition, got {other}"),
    }
    assert!(err.to_string().contains("(1,8) N w=4"), "{err}");
}

#[test]
fn the_verifier_finds_the_fair_cycle_of_a_mutated_move() {
    // Next to the goal, send the UAV the other way: the first such mutation
    // (in pose order) whose detour leads back to the same spot is a cycle
    // that the environment can keep fair while the goal is never entered.
    let c = runtime(ControllerKind::Whole);
    let f = fx();
    let g = Cell::new(5, 5);
    let d = distances(&f.poses, g);
    let tables = c.tables();
    let table = tables.whole.as_ref().expect("whole")[f.map.index(g)]
        .as_ref()
        .expect("goal");
    let mut found = None;
    'search: for p in (0..f.poses.len()).filter(|&p| d[p] == 1) {
        for (a, q) in f.poses.moves(p) {
            if Some(a) == table.get(p * 5 + 4) || f.poses.cell(q) == g {
                continue;
            }
            let bad = mutated(&c, g, p, 4, Some(a));
            if let Err(v) = verify_goal(&bad, g) {
                found = Some((p, v));
                break 'search;
            }
        }
    }
    let (p, v) = found.expect("some mutation breaks GF(at goal)");
    match &v {
        Violation::FairCycle { guarantee, cycle } => {
            assert_eq!(*guarantee, "GF(at goal)");
            let (cell, heading) = f.poses.get(p);
            assert!(
                cycle
                    .iter()
                    .any(|(_, s)| s.cell == cell && s.heading == heading && s.water == Water(4))
            );
            assert!(cycle.iter().all(|(_, s)| s.cell != g));
            assert!(cycle.iter().any(|(i, _)| !i.stop) && cycle.iter().any(|(i, _)| i.drop));
        }
        other => panic!("expected a fair cycle, got {other}"),
    }
    assert!(v.to_string().starts_with("fair cycle of"), "{v}");
}

#[test]
fn the_verifier_rejects_a_mutated_region_move() {
    let err = dead_end_forward(ControllerKind::Rh, Cell::new(2, 7));
    assert!(
        matches!(
            err,
            Violation::Unsafe {
                rule: "every move stays in Phi",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn receding_horizon_paths_are_never_shorter_and_still_reach_the_goal() {
    // Bands confine the path: from some poses the UAV takes a detour that
    // the whole-grid strategy does not. Both reach the goal from every pose.
    let f = fx();
    let rh = runtime(ControllerKind::Rh);
    let calm = Inputs::default();
    let (mut longer, mut extra, mut total) = (0usize, 0u32, 0usize);
    for g in f.map.forest_cells() {
        for (p, dp, s) in starts(f, g) {
            let mut m = Memory::default();
            let (s, steps) = fly_to(g, 100, s, |s| {
                let st = rh.step(m, calm, s, Some(g));
                m = st.memory;
                st.next
            });
            assert_eq!(s.cell, g, "rh from {:?} to {g}", f.poses.get(p));
            assert!(steps >= dp);
            total += 1;
            if steps > dp {
                longer += 1;
                extra += steps - dp;
            }
        }
    }
    assert_eq!(total, 50 * 294);
    // 6260 of the 14700 starts take a detour, 16231 ticks in all (1.1 per
    // start on average): mostly a UAV heading away from its goal, which may
    // not turn round through an outer band.
    assert_eq!((longer, extra), (6260, 16231));
}

fn sense(state: UavState, stop: bool, fire: bool) -> UavSense {
    UavSense {
        uav: UavId(3),
        state,
        stop_signal: StopSignal(stop),
        fire: Fire(fire),
        landed: false,
        online: true,
    }
}

#[test]
fn the_agent_stops_on_stop_signal_unless_over_fire() {
    for kind in [ControllerKind::Whole, ControllerKind::Rh] {
        let mut a = Agent::new(runtime(kind));
        let s = UavState {
            cell: Cell::new(4, 4),
            heading: Heading::E,
            water: Water(2),
        };
        let m = a.decide(Tick(7), &sense(s, true, false), Some(Cell::new(6, 6)), true);
        assert_eq!(
            (m.next, m.dropped, m.tick, m.uav),
            (s, false, Tick(7), UavId(3))
        );
        assert_eq!(m.wire_version, messages::WIRE_VERSION);
        let m = a.decide(Tick(8), &sense(s, true, true), Some(Cell::new(6, 6)), true);
        assert_ne!(m.next.cell, s.cell, "{kind:?}: over fire it must fly on");
    }
}

#[test]
fn the_agent_drops_on_its_goal_and_refills_at_the_base() {
    let mut a = Agent::new(runtime(ControllerKind::Whole));
    // (5,4) heading E, forward enters (6,4).
    let g = Cell::new(6, 4);
    let s = UavState {
        cell: Cell::new(5, 4),
        heading: Heading::E,
        water: Water(1),
    };
    let m = a.decide(Tick(1), &sense(s, false, false), Some(g), true);
    assert_eq!((m.next.cell, m.next.water, m.dropped), (g, Water(0), true));
    // Same move without DropWater: no drop.
    let m = a.decide(Tick(1), &sense(s, false, false), Some(g), false);
    assert_eq!((m.next.cell, m.next.water, m.dropped), (g, Water(1), false));
    // (1,3) heading W turns right into the base (0,4) heading N: full tank.
    let s = UavState {
        cell: Cell::new(1, 3),
        heading: Heading::W,
        water: Water(0),
    };
    let m = a.decide(Tick(2), &sense(s, false, false), Some(g), true);
    assert_eq!(
        (m.next.cell, m.next.heading, m.next.water, m.dropped),
        (Cell::new(0, 4), Heading::N, Water::FULL, false)
    );
}

#[test]
fn an_empty_tank_keeps_heading_home_when_the_goal_changes() {
    let f = fx();
    let d_base = distances(&f.poses, f.map.base());
    for kind in [ControllerKind::Whole, ControllerKind::Rh] {
        let ctrl = runtime(kind);
        let mut a = Agent::new(ctrl);
        let s = UavState {
            cell: Cell::new(8, 8),
            heading: Heading::S,
            water: Water(0),
        };
        let p = f.poses.find(s.cell, s.heading).expect("in Phi");
        let mut goals = [Cell::new(6, 6), Cell::new(2, 2), Cell::new(7, 1)]
            .into_iter()
            .cycle()
            .enumerate();
        let (s, steps) = fly_to(f.map.base(), 61, s, |s| {
            let (t, goal) = goals.next().expect("a cycle never ends");
            a.decide(Tick(t as u32), &sense(s, false, false), Some(goal), true)
                .next
        });
        assert_eq!(s.cell, f.map.base(), "{kind:?}");
        if kind == ControllerKind::Whole {
            assert_eq!(steps, d_base[p]);
        }
    }
}

#[test]
fn controllers_are_made_once_per_process_and_shared() {
    fn shared<T: Send + Sync>(_: &T) {}
    let a = runtime(ControllerKind::Whole);
    let b = runtime(ControllerKind::Whole);
    assert!(Arc::ptr_eq(&a, &b));
    shared(&a);
    std::thread::scope(|s| {
        s.spawn(|| {
            let mut ag = Agent::new(a.clone());
            let st = UavState {
                cell: Cell::new(0, 4),
                heading: Heading::N,
                water: Water::FULL,
            };
            ag.decide(Tick(0), &sense(st, false, false), None, false)
        });
    });
}

#[test]
fn the_pure_forms_run_as_runtimes_and_the_verifier_tells_them_apart() {
    let f = fx();
    // Reach form: every region realizable, so every chain is verified.
    let reach = Controllers::from_families(&f.map, None, Some(&f.reach), ControllerKind::Rh)
        .expect("tables");
    assert_eq!(
        verify_controllers(&reach, workers())
            .expect("verified")
            .goals,
        51
    );
    // Strict form: its unrealizable regions leave poses with no controller;
    // the runtime's fallback (the first move in Phi) happens to recover for
    // most goals, and the verifier finds the goals where it does not.
    let strict = Controllers::from_families(&f.map, None, Some(&f.strict), ControllerKind::Rh)
        .expect("tables");
    let failing: Vec<Cell> = crate::agent::checked_goals(&strict)
        .into_iter()
        .filter(|&g| verify_goal(&strict, g).is_err())
        .collect();
    // Exactly the goals whose strict W1 is unrealizable.
    assert_eq!(
        failing,
        vec![Cell::new(8, 1), Cell::new(8, 2), Cell::new(5, 4)]
    );
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let f = fx();
    let one = synthesize_whole(&f.map, &f.poses, &NoClock, 1).expect("whole");
    assert_eq!(one.tables, f.whole.tables);
    assert_eq!(one.reports, f.whole.reports);
    let one = synthesize_rh(&f.map, &f.poses, Form::Mixed, &NoClock, 1).expect("mixed");
    assert_eq!(one.chains, f.mixed.chains);
}
