//! Tiny hand-made games with known answers.
use super::*;

/// A line of `n` cells; the system steps left or right (or stays when
/// input 1 holds it); inputs are free.
fn line(n: usize, hold_blocks: bool) -> Game {
    Game::new(
        2,
        n,
        |x, s, out| {
            if x == 1 && hold_blocks {
                out.push(s);
                return;
            }
            if s + 1 < n {
                out.push(s + 1);
            }
            if s > 0 {
                out.push(s - 1);
            }
        },
        |_, _| true,
    )
    .unwrap()
}

#[test]
fn reachability_ranks_count_steps_on_a_line() {
    let mut g = line(5, false);
    g.set_init(|_, _| true);
    g.add_sys_liveness(|_, s| s == 4);
    let sol = solve(&g);
    assert!(sol.realizable());
    // No env assumption: one sub-step per layer, rank = distance.
    for s in 0..5 {
        assert_eq!(sol.rank(0, g.position(0, s)), (4 - s) as u32);
    }
}

#[test]
fn an_environment_that_can_stall_forever_wins_without_its_assumption() {
    let mut g = line(4, true);
    g.set_init(|x, _| x == 0);
    g.add_sys_liveness(|_, s| s == 3);
    let sol = solve(&g);
    assert!(!sol.realizable());
    // Every position but the goal is lost; the witness is the first one.
    assert_eq!(
        sol.witness(),
        Some(Witness {
            input: 0,
            state: 0,
            failure: Failure::Guarantee(0)
        })
    );
    // The goal itself: the hold keeps it there, but leaving it and coming
    // back is needed too, so it is lost as well.
    assert_eq!(sol.winning().count_ones(), 0);
    g.add_env_liveness(|x, _| x == 0);
    let sol = solve(&g);
    assert!(sol.realizable());
    assert_eq!(sol.winning().count_ones(), 8);
}

#[test]
fn a_goal_the_system_cannot_reach_is_unrealizable_with_its_witness() {
    // States 0..3 on a line, state 3 has no way in.
    let mut g = Game::new(
        1,
        4,
        |_, s, out| match s {
            0 => out.push(1),
            1 => out.push(0),
            2 => out.push(1),
            _ => out.push(2),
        },
        |_, _| true,
    )
    .unwrap();
    g.set_init(|_, s| s != 3);
    g.add_sys_liveness(|_, s| s == 3);
    let sol = solve(&g);
    assert_eq!(
        sol.witness(),
        Some(Witness {
            input: 0,
            state: 0,
            failure: Failure::Guarantee(0)
        })
    );
}

#[test]
fn a_dead_end_is_a_safety_failure() {
    let mut g = Game::new(
        1,
        2,
        |_, s, out| {
            if s == 0 {
                out.push(1)
            }
        },
        |_, _| true,
    )
    .unwrap();
    g.set_init(|_, s| s == 0);
    let sol = solve(&g);
    assert_eq!(sol.witness().map(|w| w.failure), Some(Failure::Safety));
}

#[test]
fn env_choice_is_universal_in_cpre() {
    // From 0 the system goes to 1 or 2. At 1 the environment may answer
    // 0 or 1; input 1 at state 1 leads to a dead end. At 2 it may only
    // answer 0. So the system must prefer 2 even though 1 is listed first.
    let mut g = Game::new(
        2,
        4,
        |x, s, out| match (x, s) {
            (_, 0) => out.extend([1, 2]),
            (0, 1) | (_, 2) => out.push(3),
            (_, 3) => out.push(0),
            _ => {}
        },
        |s, x| s != 2 || x == 0,
    )
    .unwrap();
    g.set_init(|x, s| x == 0 && s == 0);
    g.add_sys_liveness(|_, s| s == 3);
    let sol = solve(&g);
    assert!(sol.realizable());
    let st = Strategy::extract(&g, &sol);
    assert_eq!(st.next(g.position(0, 0), 0), Some((2, 0)));
    assert!(!sol.winning()[g.position(1, 1)]);
}

#[test]
fn the_counter_skips_guarantees_already_met() {
    let mut g = line(3, false);
    g.set_init(|_, _| true);
    g.add_sys_liveness(|_, s| s == 2);
    g.add_sys_liveness(|_, s| s >= 1);
    let sol = solve(&g);
    let st = Strategy::extract(&g, &sol);
    // At 2 both hold: the counter stays and the move re-enters 2 soonest.
    assert_eq!(st.counter_at(g.position(0, 2), 0), 0);
    assert_eq!(st.next(g.position(0, 2), 0), Some((1, 0)));
    // At 1 with counter 1: satisfied, skip to 0.
    assert_eq!(st.next(g.position(0, 1), 1), Some((2, 0)));
}
