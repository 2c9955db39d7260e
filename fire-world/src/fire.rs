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
//! use fire_world::{CellState, Forest};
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
mod tests;
