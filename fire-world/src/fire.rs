//! The fire model of DESIGN 2: fuel, burning cells, growth, spread and water.
//!
//! How it works: every forest cell holds its fuel (0..=6) and one
//! [`CellState`]. A burning cell remembers the state at which it was lit or
//! last grew (`since`), so it grows when `now - since` reaches
//! `t_f(I)`; the list of burning cells is kept sorted by cell, so a tick costs
//! one pass over the fires and nothing is allocated unless a cell changes.
//!
//! A tick of the fire has two halves, called by the world in DESIGN 8 order:
//! [`Forest::drop_water`] for each drop and then [`Forest::extinguish`]
//! (steps 3 and 4), and [`Forest::grow_and_spread`] (step 5). Growth uses
//! snapshot semantics: every growth of the tick is decided and applied first,
//! the spreads they cause are applied after, so a cell lit in this tick never
//! grows in it, and a cell that two neighbours light at once takes the higher
//! intensity.
//!
//! ```
//! use fire_world::fire::{CellState, Forest};
//! use messages::{Cell, Intensity, Map, Tick};
//!
//! // One Low fire in the middle of a 5 x 5 map: 9 forest cells.
//! let map = Map::from_picture("#####\n#...#\nB...#\n#...#\n#####\n").unwrap();
//! let mut forest = Forest::new(&map, &[(Cell::new(2, 2), Intensity::Low)]);
//! let mut ignited = Vec::new();
//! let mut burnt_out = Vec::new();
//! // Lit at state 0, it first grows in state 429 (t_f(Low) = 429 ticks).
//! for _ in 1..429 {
//!     forest.grow_and_spread(&mut ignited, &mut burnt_out);
//! }
//! assert_eq!(forest.now(), Tick(428));
//! assert_eq!(forest.burning_count(), 1);
//! forest.grow_and_spread(&mut ignited, &mut burnt_out);
//! // It grew to Medium, burned f_c(Low) = 1 fuel and lit its 4 neighbours at Medium.
//! assert_eq!(forest.fuel_at(Cell::new(2, 2)), 5);
//! assert_eq!(ignited.len(), 4);
//! assert!(matches!(
//!     forest.state(Cell::new(2, 3)),
//!     CellState::Burning { intensity: Intensity::Medium, age: 0, drops: 0 }
//! ));
//! // Diagonals are not neighbours.
//! assert_eq!(forest.state(Cell::new(1, 1)), CellState::Unburnt);
//! ```

use messages::{Cell, Intensity, Map, Tick, wire::world_to_all::Burning};

/// What a cell of the map is, as far as fire goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CellState {
    /// Border, base, obstacle or off the map: nothing to burn.
    NotForest,
    /// Forest that has never burned.
    Unburnt,
    /// On fire.
    Burning {
        intensity: Intensity,
        /// Ticks since ignition or the last growth: it grows when this
        /// reaches `intensity.growth_ticks()`.
        age: u32,
        /// Drops of 12.5 L counted since ignition or the last growth (V_d).
        drops: u16,
    },
    /// Put out by water; keeps its fuel and never burns again.
    Extinguished,
    /// Burned until its fuel reached 0.
    BurntOut,
}

/// Inner state of one cell; `since` is the state of ignition or last growth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    NotForest,
    Unburnt,
    Burning {
        intensity: Intensity,
        since: u32,
        drops: u16,
    },
    Extinguished,
    BurntOut,
}

/// Fuel and fire over a whole map (DESIGN 2).
#[derive(Debug, Clone)]
pub struct Forest {
    width: u8,
    height: u8,
    /// Per map index (`y * width + x`).
    slots: Vec<Slot>,
    fuel: Vec<u8>,
    /// The burning cells, sorted by [`Cell`] order (x, then y): the order of
    /// the fire map in the tick frame.
    burning: Vec<Cell>,
    fuel_total: u32,
    forest_cells: u32,
    extinguished: u32,
    burnt_out: u32,
    /// Scratch for the spreads of one tick, kept to avoid an allocation per tick.
    spreads: Vec<(Cell, Intensity)>,
    /// The state this forest is at: the number of [`Forest::grow_and_spread`] calls.
    now: Tick,
}

impl Forest {
    /// The map's forest at full fuel, with `fires` burning at state 0.
    ///
    /// A fire on a cell that is not forest is ignored (a validated
    /// [`messages::Scenario`] never has one); of two fires on one cell the
    /// higher intensity is kept.
    pub fn new(map: &Map, fires: &[(Cell, Intensity)]) -> Forest {
        let mut slots = Vec::with_capacity(map.cell_count());
        let mut fuel = Vec::with_capacity(map.cell_count());
        for c in map.cells() {
            if map.is_forest(c) {
                slots.push(Slot::Unburnt);
                fuel.push(Map::FOREST_FUEL);
            } else {
                slots.push(Slot::NotForest);
                fuel.push(0);
            }
        }
        let forest_cells = map.forest_cells().count() as u32;
        let mut forest = Forest {
            width: map.width(),
            height: map.height(),
            slots,
            fuel,
            burning: Vec::new(),
            fuel_total: map.total_fuel(),
            forest_cells,
            extinguished: 0,
            burnt_out: 0,
            spreads: Vec::new(),
            now: Tick(0),
        };
        for &(cell, intensity) in fires {
            forest.ignite(cell, intensity);
        }
        forest
    }

    fn index(&self, c: Cell) -> Option<usize> {
        (c.x < self.width && c.y < self.height)
            .then(|| usize::from(c.y) * usize::from(self.width) + usize::from(c.x))
    }

    /// The state this forest is at (0, then +1 per [`Forest::grow_and_spread`]).
    pub fn now(&self) -> Tick {
        self.now
    }

    /// Sets `cell` on fire, lit at the current state, if it is unburnt forest
    /// with fuel. A cell already lit at this very state (by another
    /// neighbour in the same tick) keeps the higher of the two intensities.
    /// Returns whether the cell was newly lit.
    pub fn ignite(&mut self, cell: Cell, intensity: Intensity) -> bool {
        let at = self.now;
        let Some(i) = self.index(cell) else {
            return false;
        };
        match self.slots[i] {
            Slot::Unburnt if self.fuel[i] > 0 => {
                self.slots[i] = Slot::Burning {
                    intensity,
                    since: at.0,
                    drops: 0,
                };
                let pos = self
                    .burning
                    .binary_search(&cell)
                    .expect_err("an unburnt cell is not in the burning list");
                self.burning.insert(pos, cell);
                true
            }
            Slot::Burning {
                intensity: ref mut old,
                since,
                ..
            } if since == at.0 => {
                *old = (*old).max(intensity);
                false
            }
            _ => false,
        }
    }

    /// The state of a cell at the current state; [`CellState::NotForest`]
    /// off the map.
    pub fn state(&self, cell: Cell) -> CellState {
        let now = self.now;
        match self.index(cell).map(|i| self.slots[i]) {
            None | Some(Slot::NotForest) => CellState::NotForest,
            Some(Slot::Unburnt) => CellState::Unburnt,
            Some(Slot::Burning {
                intensity,
                since,
                drops,
            }) => CellState::Burning {
                intensity,
                age: now.0.saturating_sub(since),
                drops,
            },
            Some(Slot::Extinguished) => CellState::Extinguished,
            Some(Slot::BurntOut) => CellState::BurntOut,
        }
    }

    /// Fuel left in a cell (0 off the map and outside the forest).
    pub fn fuel_at(&self, cell: Cell) -> u8 {
        self.index(cell).map_or(0, |i| self.fuel[i])
    }

    /// Fuel left in all forest cells.
    pub fn fuel(&self) -> u32 {
        self.fuel_total
    }

    pub fn is_burning(&self, cell: Cell) -> bool {
        matches!(
            self.index(cell).map(|i| self.slots[i]),
            Some(Slot::Burning { .. })
        )
    }

    /// The burning cells with their intensities, sorted by cell.
    pub fn burning(&self) -> impl ExactSizeIterator<Item = Burning> + '_ {
        self.burning.iter().map(move |&cell| {
            let intensity = match self.index(cell).map(|i| self.slots[i]) {
                Some(Slot::Burning { intensity, .. }) => intensity,
                _ => unreachable!("the burning list holds only burning cells"),
            };
            Burning { cell, intensity }
        })
    }

    pub fn burning_count(&self) -> usize {
        self.burning.len()
    }

    /// Forest cells on the map.
    pub fn forest_cells(&self) -> u32 {
        self.forest_cells
    }

    /// Cells put out so far.
    pub fn extinguished_count(&self) -> u32 {
        self.extinguished
    }

    /// Cells burnt out so far.
    pub fn burnt_out_count(&self) -> u32 {
        self.burnt_out
    }

    /// One drop of 12.5 L lands on `cell` (step 3). Counts towards V_d if the
    /// cell is burning, and is otherwise spent for nothing. Returns whether
    /// it hit a fire.
    pub fn drop_water(&mut self, cell: Cell) -> bool {
        let Some(i) = self.index(cell) else {
            return false;
        };
        if let Slot::Burning { ref mut drops, .. } = self.slots[i] {
            *drops = drops.saturating_add(1);
            true
        } else {
            false
        }
    }

    /// Step 4: every burning cell whose drops reach
    /// `Intensity::drops_to_extinguish` is put out for good. The cells put
    /// out are appended to `out`, in cell order.
    pub fn extinguish(&mut self, out: &mut Vec<Cell>) {
        let (width, slots) = (usize::from(self.width), &mut self.slots);
        let mut put_out = 0;
        self.burning.retain(|&cell| {
            let i = usize::from(cell.y) * width + usize::from(cell.x);
            match slots[i] {
                Slot::Burning {
                    intensity, drops, ..
                } if drops >= intensity.drops_to_extinguish() => {
                    slots[i] = Slot::Extinguished;
                    out.push(cell);
                    put_out += 1;
                    false
                }
                _ => true,
            }
        });
        self.extinguished += put_out;
    }

    /// Step 5, making the next state: every burning cell that has burned
    /// `t_f(I)` ticks grows (fuel -f_c(I), not below 0; intensity +1 up to
    /// High; V_d back to 0; timer restarts), burns out if its fuel is gone,
    /// and lights its unburnt 4-neighbours with fuel at the grown intensity.
    /// Newly lit cells are appended to `ignited` and burnt-out ones to
    /// `burnt_out`, each in cell order.
    pub fn grow_and_spread(
        &mut self,
        ignited: &mut Vec<(Cell, Intensity)>,
        burnt_out: &mut Vec<Cell>,
    ) {
        let next = self.now.next();
        self.now = next;
        let width = usize::from(self.width);
        let mut spreads = std::mem::take(&mut self.spreads);
        spreads.clear();
        let mut any_burnt_out = false;
        // Decide and apply every growth first, gathering the spreads: a
        // growing cell's neighbours are read before any spread of this tick
        // lands, so only cells unburnt at state `next - 1` can be lit.
        for &cell in &self.burning {
            let i = usize::from(cell.y) * width + usize::from(cell.x);
            let Slot::Burning {
                intensity, since, ..
            } = self.slots[i]
            else {
                unreachable!("the burning list holds only burning cells");
            };
            if next.0.saturating_sub(since) < intensity.growth_ticks() {
                continue;
            }
            let grown = intensity.grown();
            let left = self.fuel[i].saturating_sub(intensity.fuel_per_growth());
            self.fuel_total -= u32::from(self.fuel[i] - left);
            self.fuel[i] = left;
            self.slots[i] = if left == 0 {
                any_burnt_out = true;
                Slot::BurntOut
            } else {
                Slot::Burning {
                    intensity: grown,
                    since: next.0,
                    drops: 0,
                }
            };
            for n in cell.neighbours4() {
                if let Some(j) = self.index(n)
                    && self.slots[j] == Slot::Unburnt
                    && self.fuel[j] > 0
                {
                    spreads.push((n, grown));
                }
            }
        }
        if any_burnt_out {
            let slots = &self.slots;
            let mut gone = 0;
            self.burning.retain(|&cell| {
                let i = usize::from(cell.y) * width + usize::from(cell.x);
                if slots[i] == Slot::BurntOut {
                    burnt_out.push(cell);
                    gone += 1;
                    false
                } else {
                    true
                }
            });
            self.burnt_out += gone;
        }
        if !spreads.is_empty() {
            let first = ignited.len();
            for &(cell, intensity) in &spreads {
                if self.ignite(cell, intensity) {
                    ignited.push((cell, intensity));
                }
            }
            // Report each cell once, with the intensity it finally took.
            for entry in &mut ignited[first..] {
                if let CellState::Burning { intensity, .. } = self.state(entry.0) {
                    entry.1 = intensity;
                }
            }
            ignited[first..].sort_by_key(|&(c, _)| c);
        }
        self.spreads = spreads;
    }
}

#[cfg(test)]
mod tests {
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
            let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), i)]);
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
            let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), i)]);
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
        let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), M)]);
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
            let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), i)]);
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
        let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), L)]);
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
        let mut f = Forest::new(&Map::default_map(), &[(c(5, 5), L)]);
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
            let fires: Vec<(Cell, Intensity)> =
                s.fires.iter().map(|f| (f.cell, f.intensity)).collect();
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
}
