//! The fire model against DESIGN 2's rules one by one, and against an
//! event-driven reference burn of every built-in scenario.

use super::*;
use messages::Scenario;
use std::collections::BTreeMap;

const L: Intensity = Intensity::Low;
const M: Intensity = Intensity::Medium;
const H: Intensity = Intensity::High;

fn c(x: u8, y: u8) -> Cell {
    Cell::new(x, y)
}

/// Runs the forest until state `t` (no water).
fn to_state(f: &mut Forest, t: u32) {
    let (mut ig, mut bo) = (Vec::new(), Vec::new());
    while f.now().0 < t {
        f.grow_and_spread(&mut ig, &mut bo);
    }
}

/// The default map's forest with one fire, at (5,5), of `i`.
fn centre_fire(i: Intensity) -> Forest {
    Forest::new(&Map::default_map(), &[(c(5, 5), i)])
}

fn intensity(f: &Forest, cell: Cell) -> Option<Intensity> {
    match f.state(cell) {
        CellState::Burning { intensity, .. } => Some(intensity),
        _ => None,
    }
}

#[test]
fn a_fire_first_grows_exactly_after_t_f_ticks_of_its_intensity() {
    // Lit at state 0: Low grows in state 429, Medium in 375, High in 333.
    for (i, t_f, grown) in [(L, 429, M), (M, 375, H), (H, 333, H)] {
        let mut f = centre_fire(i);
        to_state(&mut f, t_f - 1);
        assert_eq!(intensity(&f, c(5, 5)), Some(i), "{i:?} before {t_f}");
        assert_eq!(f.fuel_at(c(5, 5)), 6);
        assert_eq!(f.burning_count(), 1);
        to_state(&mut f, t_f);
        assert_eq!(intensity(&f, c(5, 5)), Some(grown), "{i:?} at {t_f}");
    }
}

#[test]
fn each_growth_consumes_f_c_of_the_intensity_it_grows_from() {
    // f_c = 1 / 2 / 3 for Low / Medium / High, from 6 fuel.
    for (i, t_f, left) in [(L, 429, 5), (M, 375, 4), (H, 333, 3)] {
        let mut f = centre_fire(i);
        to_state(&mut f, t_f);
        assert_eq!(f.fuel_at(c(5, 5)), left, "{i:?}");
        // The fire on (5,5) consumed 6 - left; its neighbours only just lit.
        assert_eq!(f.fuel(), 300 - (6 - left) as u32);
    }
}

#[test]
fn a_low_fire_burns_out_after_three_growths_and_its_last_growth_spreads() {
    // L at 0 -> M at 429 (fuel 5) -> H at 429+375 = 804 (fuel 3) ->
    // at 804+333 = 1137 fuel 0: burnt out.
    let map = Map::from_picture("#####\n#.O.#\nB...#\n#...#\n#####\n").unwrap();
    let mut f = Forest::new(&map, &[(c(1, 3), L)]);
    to_state(&mut f, 804);
    assert_eq!((f.fuel_at(c(1, 3)), intensity(&f, c(1, 3))), (3, Some(H)));
    to_state(&mut f, 1136);
    assert!(f.is_burning(c(1, 3)));
    to_state(&mut f, 1137);
    assert_eq!(f.state(c(1, 3)), CellState::BurntOut);
    assert_eq!(f.fuel_at(c(1, 3)), 0);
    assert_eq!(f.burnt_out_count(), 1);
}

#[test]
fn a_medium_fire_never_goes_below_zero_fuel() {
    // M at 0 -> H at 375 (6-2 = 4) -> 708 (4-3 = 1) -> 1041 (1-3 -> 0).
    let mut f = centre_fire(M);
    to_state(&mut f, 1040);
    assert_eq!(f.fuel_at(c(5, 5)), 1);
    to_state(&mut f, 1041);
    assert_eq!(f.fuel_at(c(5, 5)), 0);
    assert_eq!(f.state(c(5, 5)), CellState::BurntOut);
}

#[test]
fn fire_spreads_to_the_four_neighbours_only_and_never_off_the_forest() {
    // (1,5) on the default map: N (1,6) and E (2,5) forest, S (1,4)
    // forest, W (0,5) border. Diagonals (2,6), (2,4) stay unburnt.
    let mut f = Forest::new(&Map::default_map(), &[(c(1, 5), H)]);
    to_state(&mut f, 333);
    let lit: Vec<Cell> = f.burning().map(|b| b.cell).collect();
    assert_eq!(lit, vec![c(1, 4), c(1, 5), c(1, 6), c(2, 5)]);
    assert!(f.burning().all(|b| b.intensity == H));
    assert_eq!(f.state(c(0, 5)), CellState::NotForest);
    assert_eq!(f.state(c(2, 6)), CellState::Unburnt);
    // (2,5): its east neighbour (3,5) is the lake; at 333+333 = 666 it
    // grows and lights (2,6) and (2,4), never the obstacle.
    to_state(&mut f, 666);
    assert_eq!(f.state(c(3, 5)), CellState::NotForest);
    assert_eq!(f.fuel_at(c(3, 5)), 0);
    assert!(f.is_burning(c(2, 6)) && f.is_burning(c(2, 4)));
}

#[test]
fn a_cell_lit_by_two_neighbours_in_one_tick_takes_the_highest_intensity() {
    // (2,2) sits between (1,2) and (3,2). A Low fire lit at 0 grows at 429
    // into Medium; a Medium fire lit at 429 - 375 = 54 grows at 429 into
    // High. Both spread onto (2,2) in tick 428 -> 429: it takes High,
    // whichever side is which.
    for (low, medium) in [(c(1, 2), c(3, 2)), (c(3, 2), c(1, 2))] {
        let map = Map::from_picture(crate::test_util::SMALL).unwrap();
        let mut f = Forest::new(&map, &[(low, L)]);
        to_state(&mut f, 54);
        // Nothing has grown by 54, so the Medium cell is still unburnt.
        assert!(f.ignite(medium, M));
        to_state(&mut f, 428);
        assert_eq!(f.state(c(2, 2)), CellState::Unburnt);
        let (mut ig, mut bo) = (Vec::new(), Vec::new());
        f.grow_and_spread(&mut ig, &mut bo);
        assert_eq!(f.now(), Tick(429));
        assert_eq!(intensity(&f, c(2, 2)), Some(H), "Low at {low}");
        assert!(ig.contains(&(c(2, 2), H)));
        // Reported once each, in cell order.
        let cells: Vec<Cell> = ig.iter().map(|e| e.0).collect();
        let mut sorted = cells.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(cells, sorted);
    }
}

#[test]
fn a_cell_lit_this_tick_does_not_grow_or_spread_in_it() {
    // Snapshot: at 333 the High fire at (1,2) lights (2,2); (2,2) is lit
    // at 333 and first grows at 666, so (3,2) stays unburnt until then.
    let map = Map::from_picture(crate::test_util::SMALL).unwrap();
    let mut f = Forest::new(&map, &[(c(1, 2), H)]);
    to_state(&mut f, 333);
    assert!(f.is_burning(c(2, 2)));
    assert!(matches!(
        f.state(c(2, 2)),
        CellState::Burning { age: 0, .. }
    ));
    to_state(&mut f, 665);
    assert_eq!(f.state(c(3, 2)), CellState::Unburnt);
    to_state(&mut f, 666);
    assert!(f.is_burning(c(3, 2)));
}

fn drops(f: &mut Forest, cell: Cell, n: u16) -> Vec<Cell> {
    for _ in 0..n {
        f.drop_water(cell);
    }
    let mut out = Vec::new();
    f.extinguish(&mut out);
    out
}

#[test]
fn twenty_six_thirty_five_and_forty_four_drops_put_out_low_medium_and_high() {
    // ceil(v_r * 2025 / 12.5): 26 (L), 35 (M), 44 (H); one fewer leaves it burning.
    for (i, n) in [(L, 26), (M, 35), (H, 44)] {
        let mut f = centre_fire(i);
        assert!(drops(&mut f, c(5, 5), n - 1).is_empty(), "{i:?}");
        assert!(matches!(
            f.state(c(5, 5)),
            CellState::Burning { drops, .. } if drops == n - 1
        ));
        assert_eq!(drops(&mut f, c(5, 5), 1), vec![c(5, 5)], "{i:?}");
        assert_eq!(f.state(c(5, 5)), CellState::Extinguished);
        // Put out before any growth: it keeps all 6 fuel.
        assert_eq!(f.fuel_at(c(5, 5)), 6);
        assert_eq!(f.burning_count(), 0);
    }
}

#[test]
fn growth_resets_the_water_dropped() {
    // 25 drops on Low (26 needed) before 429; the growth to Medium resets
    // V_d, so 34 more (35 needed now) still do not put it out; the 35th does.
    let mut f = centre_fire(L);
    assert!(drops(&mut f, c(5, 5), 25).is_empty());
    to_state(&mut f, 429);
    assert!(matches!(
        f.state(c(5, 5)),
        CellState::Burning {
            intensity: M,
            drops: 0,
            age: 0
        }
    ));
    assert!(drops(&mut f, c(5, 5), 34).is_empty());
    assert_eq!(drops(&mut f, c(5, 5), 1), vec![c(5, 5)]);
    assert_eq!(f.fuel_at(c(5, 5)), 5);
}

#[test]
fn a_drop_on_a_cell_that_does_not_burn_does_nothing() {
    let mut f = centre_fire(L);
    for cell in [c(2, 2), c(0, 0), c(3, 6), c(40, 40)] {
        let before = f.state(cell);
        assert!(!f.drop_water(cell));
        assert_eq!(f.state(cell), before);
    }
}

#[test]
fn an_extinguished_or_burnt_out_cell_never_burns_again() {
    // (2,2) is put out at state 0; (1,2) and (3,2) burn High and grow at
    // 333 and 666: (2,2) stays out with its 6 fuel. (1,2) burns out at
    // 666 (6 - 3 - 3); the fires around it never relight it.
    let map = Map::from_picture(crate::test_util::SMALL).unwrap();
    let mut f = Forest::new(&map, &[(c(2, 2), L), (c(1, 2), H), (c(3, 2), H)]);
    drops(&mut f, c(2, 2), 26);
    to_state(&mut f, 5000);
    assert_eq!(f.state(c(2, 2)), CellState::Extinguished);
    assert_eq!(f.fuel_at(c(2, 2)), 6);
    assert_eq!(f.burning_count(), 0);
    assert_eq!(f.burnt_out_count(), 8);
    assert_eq!(f.extinguished_count(), 1);
    // Every other forest cell burned exactly its 6.
    assert_eq!(f.fuel(), 6);
    assert!(!f.ignite(c(2, 2), H));
    assert!(!f.ignite(c(1, 2), H));
}

/// An independent, event-driven reading of DESIGN 2 with no water: each
/// cell's ignition state and intensity, by Dijkstra over growth events.
/// Returns (state each forest cell was lit, state it burnt out).
fn reference_burn(s: &Scenario) -> BTreeMap<Cell, (u32, u32)> {
    let mut lit: BTreeMap<Cell, (u32, Intensity)> = BTreeMap::new();
    // spread events: time -> list of (target, intensity)
    let mut events: BTreeMap<u32, Vec<(Cell, Intensity)>> = BTreeMap::new();
    for f in &s.fires {
        events.entry(0).or_default().push((f.cell, f.intensity));
    }
    let mut out = BTreeMap::new();
    while let Some((t, batch)) = events.pop_first() {
        let mut fresh: BTreeMap<Cell, Intensity> = BTreeMap::new();
        for (cell, i) in batch {
            if !lit.contains_key(&cell) && s.map.is_forest(cell) {
                let e = fresh.entry(cell).or_insert(i);
                *e = (*e).max(i);
            }
        }
        for (cell, i0) in fresh {
            lit.insert(cell, (t, i0));
            // Its whole life: growth times, fuel, spread intensities.
            let (mut at, mut i, mut fuel) = (t, i0, 6u8);
            loop {
                at += i.growth_ticks();
                fuel = fuel.saturating_sub(i.fuel_per_growth());
                i = i.grown();
                for n in cell.neighbours4() {
                    events.entry(at).or_default().push((n, i));
                }
                if fuel == 0 {
                    out.insert(cell, (t, at));
                    break;
                }
            }
        }
    }
    out
}

#[test]
fn an_event_driven_reference_agrees_cell_by_cell_on_s1_to_s6() {
    for s in Scenario::all_builtin() {
        let reference = reference_burn(&s);
        let fires: Vec<(Cell, Intensity)> = s.fires.iter().map(|f| (f.cell, f.intensity)).collect();
        let mut f = Forest::new(&s.map, &fires);
        let mut lit_at: BTreeMap<Cell, u32> = fires.iter().map(|&(c, _)| (c, 0)).collect();
        let mut out_at: BTreeMap<Cell, u32> = BTreeMap::new();
        let (mut ig, mut bo) = (Vec::new(), Vec::new());
        while f.burning_count() > 0 {
            ig.clear();
            bo.clear();
            f.grow_and_spread(&mut ig, &mut bo);
            for &(c, _) in &ig {
                assert!(lit_at.insert(c, f.now().0).is_none(), "{c} lit twice");
            }
            for &c in &bo {
                out_at.insert(c, f.now().0);
            }
        }
        let ours: BTreeMap<Cell, (u32, u32)> =
            lit_at.iter().map(|(&c, &l)| (c, (l, out_at[&c]))).collect();
        assert_eq!(ours, reference, "{}", s.name);
        assert_eq!(ours.len(), 50, "{}: the whole forest burns", s.name);
    }
}
