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

/// The witness of an unrealizable game: input 0, state 0, guarantee 0.
fn assert_lost_first_at_state_0(sol: &Solution) {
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
fn an_environment_that_can_stall_forever_wins_without_its_assumption() {
    let mut g = line(4, true);
    g.set_init(|x, _| x == 0);
    g.add_sys_liveness(|_, s| s == 3);
    let sol = solve(&g);
    assert!(!sol.realizable());
    // Every position but the goal is lost; the witness is the first one.
    assert_lost_first_at_state_0(&sol);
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
    assert_lost_first_at_state_0(&sol);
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

/// The fixpoint of the module doc, written out plainly: every `Cpre` over
/// every position, every `X` iterated from the top. The engine must give the
/// same winning region and the same ranks.
fn reference(g: &Game) -> (Vec<bool>, Vec<Vec<u32>>) {
    let n = g.n_positions();
    let cpre = |t: &[bool]| -> Vec<bool> {
        (0..n)
            .map(|p| {
                g.choices(p)
                    .iter()
                    .any(|&y| g.answers(y as usize).iter().all(|&q| t[q as usize]))
            })
            .collect()
    };
    let goals: Vec<Vec<bool>> = if g.sys_liveness().is_empty() {
        vec![vec![true; n]]
    } else {
        g.sys_liveness()
            .iter()
            .map(|s| s.iter().by_vals().collect())
            .collect()
    };
    let not_env: Vec<Vec<bool>> = g
        .env_liveness()
        .iter()
        .map(|s| s.iter().by_vals().map(|b| !b).collect())
        .collect();
    let mut z = vec![true; n];
    let mut ranks = vec![vec![NO_RANK; n]; goals.len()];
    loop {
        let mut changed = false;
        for (j, goal) in goals.iter().enumerate() {
            let rank = &mut ranks[j];
            rank.fill(NO_RANK);
            let cz: Vec<bool> = cpre(&z).iter().zip(&z).map(|(a, b)| *a && *b).collect();
            let mut y: Vec<bool> = (0..n).map(|p| goal[p] && cz[p]).collect();
            for p in 0..n {
                if y[p] {
                    rank[p] = 0;
                }
            }
            let mut next = 1;
            loop {
                let cy = cpre(&y);
                let a: Vec<bool> = (0..n).map(|p| y[p] || (z[p] && cy[p])).collect();
                for p in 0..n {
                    if a[p] && !y[p] {
                        rank[p] = next;
                    }
                }
                next += 1;
                let mut ynew = a.clone();
                for b in &not_env {
                    let mut x: Vec<bool> = (0..n).map(|p| a[p] || (b[p] && cz[p])).collect();
                    loop {
                        let cx = cpre(&x);
                        let x2: Vec<bool> = (0..n).map(|p| a[p] || (x[p] && cx[p])).collect();
                        if x2 == x {
                            break;
                        }
                        x = x2;
                    }
                    for p in 0..n {
                        if x[p] && !ynew[p] {
                            rank[p] = next;
                            ynew[p] = true;
                        }
                    }
                    next += 1;
                }
                if ynew == y {
                    break;
                }
                y = ynew;
            }
            if y != z {
                z = y;
                changed = true;
            }
        }
        if !changed {
            return (z, ranks);
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]
    #[test]
    fn the_engine_agrees_with_the_plain_fixpoint(
        n_inputs in 1usize..4,
        n_states in 1usize..14,
        seed in proptest::prelude::any::<u64>(),
        n_env in 0usize..4,
        n_sys in 0usize..3,
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = n_inputs * n_states;
        let moves: Vec<Vec<usize>> = (0..n)
            .map(|_| {
                let k = rng.random_range(0..4usize);
                (0..k).map(|_| rng.random_range(0..n_states)).collect()
            })
            .collect();
        let env: Vec<bool> = (0..n).map(|_| rng.random_bool(0.8)).collect();
        let mut g = Game::new(
            n_inputs,
            n_states,
            |x, y, out| out.extend(&moves[y * n_inputs + x]),
            |y, x| env[y * n_inputs + x],
        )
        .unwrap();
        let mut draw = |p: f64| -> Vec<bool> { (0..n).map(|_| rng.random_bool(p)).collect() };
        let init = draw(0.3);
        g.set_init(|x, y| init[y * n_inputs + x]);
        for _ in 0..n_env {
            let s = draw(0.5);
            g.add_env_liveness(|x, y| s[y * n_inputs + x]);
        }
        for _ in 0..n_sys {
            let s = draw(0.3);
            g.add_sys_liveness(|x, y| s[y * n_inputs + x]);
        }
        let sol = solve(&g);
        let (z, ranks) = reference(&g);
        let won: Vec<bool> = sol.winning().iter().by_vals().collect();
        proptest::prop_assert_eq!(won, z.clone());
        for (j, r) in ranks.iter().enumerate() {
            for (p, &want) in r.iter().enumerate() {
                proptest::prop_assert_eq!(sol.rank(j, p), want, "guarantee {} position {}", j, p);
            }
        }
    }
}
