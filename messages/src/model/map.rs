//! The grid, its terrain, the move function and the viable set Phi.
//!
//! How Phi is found: a (cell, heading) pair is viable when some legal move
//! leads to another viable pair. Start from every flyable pair and delete the
//! ones with no successor left, until nothing changes: what remains is the
//! greatest set from which a UAV can always move on (DESIGN 3). A corner is
//! never viable with a heading that points out of it, which is why a base
//! may not sit in a corner.

use crate::model::types::{Action, Cell, Heading};
use serde::{Deserialize, Serialize};

/// What a cell is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Terrain {
    /// Flyable, holds no fuel (the map's edge, or a clearing).
    Border,
    /// Flyable and burnable: starts with [`Map::FOREST_FUEL`] fuel.
    Forest,
    /// Neither flyable nor burnable.
    Obstacle,
    /// The base: flyable, no fuel, refills a UAV that enters it.
    Base,
}

impl Terrain {
    pub fn symbol(self) -> char {
        match self {
            Terrain::Border => '#',
            Terrain::Forest => '.',
            Terrain::Obstacle => 'O',
            Terrain::Base => 'B',
        }
    }

    pub fn from_symbol(c: char) -> Option<Terrain> {
        match c {
            '#' => Some(Terrain::Border),
            '.' => Some(Terrain::Forest),
            'O' | 'o' => Some(Terrain::Obstacle),
            'B' | 'b' => Some(Terrain::Base),
            _ => None,
        }
    }

    pub fn is_flyable(self) -> bool {
        !matches!(self, Terrain::Obstacle)
    }
}

/// A rectangular map with exactly one base.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Map {
    width: u8,
    height: u8,
    /// Row-major from the south row: index `y * width + x`.
    terrain: Vec<Terrain>,
    base: Cell,
}

/// The default map of DESIGN 1, top row first (y = 9 down to y = 0).
pub const DEFAULT_PICTURE: &str = "\
##########
#..OO....#
#..OO....#
#..OO....#
#..OO....#
B........#
#.....OO.#
#.....OO.#
#.....OO.#
##########
";

/// Every base cell of a picture, with the picture row it is on.
type BaseCells = Vec<(usize, Cell)>;

/// Largest side a map may have: keeps every index in `u8` and the games small.
pub const MAX_SIDE: u8 = 64;

/// Why a map picture was refused; `row` counts picture rows from 0 (top).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapError {
    pub row: usize,
    pub message: String,
}

impl Map {
    /// Fuel of a forest cell at the start (DESIGN 2).
    pub const FOREST_FUEL: u8 = 6;

    /// The default 10 x 10 map of DESIGN 1.
    pub fn default_map() -> Map {
        Map::from_picture(DEFAULT_PICTURE).expect("the default map picture is valid")
    }

    /// Reads an ASCII picture, top row first. Spaces between symbols are
    /// ignored, as are blank lines and a leading `y=N` label on a row.
    pub fn from_picture(picture: &str) -> Result<Map, MapError> {
        let rows = Map::picture_rows(picture)?;
        let (first_row, width, height) = Map::picture_size(&rows)?;
        let (w, h) = (width as u8, height as u8);
        let (terrain, bases) = Map::lay_out(&rows, width, height)?;
        let base = Map::the_base(&bases, first_row, w, h)?;
        let map = Map {
            width: w,
            height: h,
            terrain,
            base,
        };
        if !Heading::ALL
            .iter()
            .any(|&hd| map.viable().contains(base, hd))
        {
            return Err(MapError {
                row: first_row,
                message: format!("the base {base} cannot be entered and left again"),
            });
        }
        Ok(map)
    }

    /// The picture's non-blank rows, top first, each with its line number.
    fn picture_rows(picture: &str) -> Result<Vec<(usize, Vec<Terrain>)>, MapError> {
        let mut rows: Vec<(usize, Vec<Terrain>)> = Vec::new();
        for (i, line) in picture.lines().enumerate() {
            let mut line = line.trim();
            if let Some(rest) = line.strip_prefix("y=") {
                line = rest.trim_start_matches(|c: char| c.is_ascii_digit());
            }
            let symbols: String = line.chars().filter(|c| !c.is_whitespace()).collect();
            if symbols.is_empty() {
                continue;
            }
            let mut row = Vec::with_capacity(symbols.len());
            for c in symbols.chars() {
                let t = Terrain::from_symbol(c).ok_or_else(|| MapError {
                    row: i,
                    message: format!(
                        "unknown map symbol '{c}' (use # border, . forest, O obstacle, B base)"
                    ),
                })?;
                row.push(t);
            }
            rows.push((i, row));
        }
        Ok(rows)
    }

    /// The first row's line number, the width and the height, once every
    /// row has the same width and the size is allowed.
    fn picture_size(rows: &[(usize, Vec<Terrain>)]) -> Result<(usize, usize, usize), MapError> {
        let Some((first_row, first)) = rows.first() else {
            return Err(MapError {
                row: 0,
                message: "the map picture is empty".into(),
            });
        };
        let width = first.len();
        if let Some((i, r)) = rows.iter().find(|(_, r)| r.len() != width) {
            return Err(MapError {
                row: *i,
                message: format!("row has {} cells, the first row has {width}", r.len()),
            });
        }
        let height = rows.len();
        if width < 3 || height < 3 || width > MAX_SIDE as usize || height > MAX_SIDE as usize {
            return Err(MapError {
                row: *first_row,
                message: format!(
                    "a map is 3x3 to {MAX_SIDE}x{MAX_SIDE} cells, this one is {width}x{height}"
                ),
            });
        }
        Ok((*first_row, width, height))
    }

    /// The terrain in row-major order from the south row, and every base
    /// cell with its line number; refuses forest on the edge.
    fn lay_out(
        rows: &[(usize, Vec<Terrain>)],
        width: usize,
        height: usize,
    ) -> Result<(Vec<Terrain>, BaseCells), MapError> {
        let (w, h) = (width as u8, height as u8);
        let mut terrain = vec![Terrain::Border; width * height];
        let mut bases = Vec::new();
        for (k, (line_no, row)) in rows.iter().enumerate() {
            let y = (height - 1 - k) as u8;
            for (x, t) in row.iter().enumerate() {
                let x = x as u8;
                let on_edge = x == 0 || y == 0 || x == w - 1 || y == h - 1;
                if on_edge && *t == Terrain::Forest {
                    return Err(MapError {
                        row: *line_no,
                        message: format!(
                            "cell ({x},{y}) is on the map's edge and so cannot be forest"
                        ),
                    });
                }
                if *t == Terrain::Base {
                    bases.push((*line_no, Cell::new(x, y)));
                }
                terrain[y as usize * width + x as usize] = *t;
            }
        }
        Ok((terrain, bases))
    }

    /// The one base, on the edge and not in a corner.
    fn the_base(bases: &[(usize, Cell)], first_row: usize, w: u8, h: u8) -> Result<Cell, MapError> {
        match bases {
            [(line_no, b)] => {
                let on_edge = b.x == 0 || b.y == 0 || b.x == w - 1 || b.y == h - 1;
                let corner = (b.x == 0 || b.x == w - 1) && (b.y == 0 || b.y == h - 1);
                if !on_edge {
                    return Err(MapError {
                        row: *line_no,
                        message: format!("the base {b} must be on the map's edge"),
                    });
                }
                if corner {
                    return Err(MapError {
                        row: *line_no,
                        message: format!(
                            "the base {b} is in a corner: every heading that arrives there is a dead end"
                        ),
                    });
                }
                Ok(*b)
            }
            [] => Err(MapError {
                row: first_row,
                message: "the map has no base (B)".into(),
            }),
            [_, (line_no, b), ..] => Err(MapError {
                row: *line_no,
                message: format!("a second base at {b}: a map has exactly one"),
            }),
        }
    }

    /// The picture, top row first, one symbol per cell, newline-terminated.
    pub fn to_picture(&self) -> String {
        let mut s = String::new();
        for y in (0..self.height).rev() {
            for x in 0..self.width {
                s.push(self.terrain(Cell::new(x, y)).map_or('?', Terrain::symbol));
            }
            s.push('\n');
        }
        s
    }

    pub fn width(&self) -> u8 {
        self.width
    }

    pub fn height(&self) -> u8 {
        self.height
    }

    pub fn base(&self) -> Cell {
        self.base
    }

    /// The heading every UAV starts with at the base: N (DESIGN 8) when the
    /// base can be left heading N, else the first viable one of E, S, W (a
    /// base on the north edge). The map parser guarantees there is one.
    pub fn start_heading(&self) -> Heading {
        let phi = self.viable();
        Heading::ALL
            .into_iter()
            .find(|&h| phi.contains(self.base, h))
            .unwrap_or(Heading::N)
    }

    /// Number of cells, `width * height`.
    pub fn cell_count(&self) -> usize {
        self.terrain.len()
    }

    pub fn contains(&self, c: Cell) -> bool {
        c.x < self.width && c.y < self.height
    }

    /// Dense index `y * width + x` of an on-map cell.
    pub fn index(&self, c: Cell) -> usize {
        debug_assert!(self.contains(c));
        c.y as usize * self.width as usize + c.x as usize
    }

    /// The cell of a dense index.
    pub fn cell_at(&self, i: usize) -> Cell {
        Cell::new(
            (i % self.width as usize) as u8,
            (i / self.width as usize) as u8,
        )
    }

    /// The terrain of a cell, `None` off the map.
    pub fn terrain(&self, c: Cell) -> Option<Terrain> {
        self.contains(c).then(|| self.terrain[self.index(c)])
    }

    pub fn is_flyable(&self, c: Cell) -> bool {
        self.terrain(c).is_some_and(Terrain::is_flyable)
    }

    pub fn is_forest(&self, c: Cell) -> bool {
        self.terrain(c) == Some(Terrain::Forest)
    }

    /// Every cell, south row first, west to east.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        (0..self.terrain.len()).map(|i| self.cell_at(i))
    }

    /// The forest cells, in [`Map::cells`] order.
    pub fn forest_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        self.cells().filter(|&c| self.is_forest(c))
    }

    /// Fuel of the untouched map: forest cells x 6.
    pub fn total_fuel(&self) -> u32 {
        self.forest_cells().count() as u32 * u32::from(Self::FOREST_FUEL)
    }

    /// Where `action` takes `(cell, heading)` on this map, `None` if that
    /// leaves the map or enters an obstacle. `Stop` always stays.
    pub fn step(&self, cell: Cell, heading: Heading, action: Action) -> Option<(Cell, Heading)> {
        action
            .apply(cell, heading)
            .filter(|(c, _)| self.is_flyable(*c))
    }

    /// The legal moves from `(cell, heading)` in tie-break order (forward,
    /// right, left), ignoring viability.
    pub fn moves(
        &self,
        cell: Cell,
        heading: Heading,
    ) -> impl Iterator<Item = (Action, Cell, Heading)> + '_ {
        Action::MOVES
            .into_iter()
            .filter_map(move |a| self.step(cell, heading, a).map(|(c, h)| (a, c, h)))
    }

    /// The viable set Phi (see the module doc).
    pub fn viable(&self) -> Viable {
        let n = self.cell_count() * 4;
        let mut ok = vec![false; n];
        for c in self.cells().filter(|&c| self.is_flyable(c)) {
            for h in Heading::ALL {
                ok[Viable::slot(self, c, h)] = true;
            }
        }
        loop {
            let mut changed = false;
            for c in self.cells().filter(|&c| self.is_flyable(c)) {
                for h in Heading::ALL {
                    let i = Viable::slot(self, c, h);
                    if ok[i]
                        && !self
                            .moves(c, h)
                            .any(|(_, c2, h2)| ok[Viable::slot(self, c2, h2)])
                    {
                        ok[i] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        Viable {
            width: self.width,
            ok,
        }
    }
}

/// The viable set Phi of a map: (cell, heading) pairs that can always move on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Viable {
    width: u8,
    ok: Vec<bool>,
}

impl Viable {
    fn slot(map: &Map, c: Cell, h: Heading) -> usize {
        map.index(c) * 4 + h.index()
    }

    pub fn contains(&self, c: Cell, h: Heading) -> bool {
        let w = self.width as usize;
        if c.x as usize >= w {
            return false;
        }
        self.ok
            .get((c.y as usize * w + c.x as usize) * 4 + h.index())
            .copied()
            .unwrap_or(false)
    }

    /// Number of viable (cell, heading) pairs.
    pub fn len(&self) -> usize {
        self.ok.iter().filter(|&&b| b).count()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The viable pairs, by cell index then heading.
    pub fn iter(&self) -> impl Iterator<Item = (Cell, Heading)> + '_ {
        let w = self.width as usize;
        self.ok
            .iter()
            .enumerate()
            .filter(|(_, b)| **b)
            .map(move |(i, _)| {
                let ci = i / 4;
                (
                    Cell::new((ci % w) as u8, (ci / w) as u8),
                    Heading::from_index(i % 4).expect("i % 4 < 4"),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_map_has_fifty_forest_cells_and_three_hundred_fuel() {
        // 8 x 8 interior = 64 cells, minus the lake (2 x 4 = 8) and the ridge
        // (2 x 3 = 6): 50 forest cells of 6 fuel each.
        let m = Map::default_map();
        assert_eq!(m.forest_cells().count(), 50);
        assert_eq!(m.total_fuel(), 300);
        assert_eq!(m.base(), Cell::new(0, 4));
        assert_eq!(m.terrain(Cell::new(3, 5)), Some(Terrain::Obstacle));
        assert_eq!(m.terrain(Cell::new(7, 1)), Some(Terrain::Obstacle));
        assert_eq!(m.terrain(Cell::new(5, 4)), Some(Terrain::Forest));
        assert_eq!(m.to_picture(), DEFAULT_PICTURE);
    }

    #[test]
    fn corners_are_not_viable_heading_out() {
        let m = Map::default_map();
        let phi = m.viable();
        // At (0,0) heading S or W every move leaves the grid.
        assert!(!phi.contains(Cell::new(0, 0), Heading::S));
        assert!(!phi.contains(Cell::new(0, 0), Heading::W));
        // Heading N at (0,0): forward to (0,1) or right to (1,1): fine.
        assert!(phi.contains(Cell::new(0, 0), Heading::N));
    }

    #[test]
    fn phi_count_of_the_default_map_is_pinned() {
        // Derived by hand from the rules. 86 flyable cells x 4 headings = 344
        // pairs. First, pairs with no legal move at all:
        // - corners, the 2 headings pointing out of each: 8;
        // - the 32 other edge cells (the base among them), heading straight
        //   off the map (all three targets off the grid): 32;
        // - heading into a 2-wide obstacle face where all three targets are
        //   obstacles: (2,6) E, (2,7) E, (5,6) W, (5,7) W at the lake,
        //   (5,2) E, (8,2) W at the ridge: 6.
        // Then pairs whose only legal move leads into one of those: next to an
        // obstacle that touches the edge row, the one free target is an edge
        // cell heading off the map: (2,8) E -> (3,9) N, (5,8) W -> (4,9) N,
        // (5,1) E -> (6,0) S, (8,1) W -> (7,0) S: 4. Nothing else empties.
        // 344 - (8 + 32 + 6 + 4) = 294.
        let m = Map::default_map();
        assert_eq!(m.viable().len(), 294);
    }

    #[test]
    fn uavs_start_heading_north_unless_the_base_is_on_the_north_edge() {
        assert_eq!(Map::default_map().start_heading(), Heading::N);
        // Base on the north edge: heading N leaves the map; E runs along the
        // edge and can turn south, so E is the first viable heading.
        let north = Map::from_picture("##B##\n#...#\n#...#\n#####\n").unwrap();
        assert_eq!(north.start_heading(), Heading::E);
    }

    #[test]
    fn base_in_a_corner_is_refused() {
        let pic = "B###\n#..#\n#..#\n####\n";
        let e = Map::from_picture(pic).unwrap_err();
        assert!(e.message.contains("corner"), "{e:?}");
    }

    #[test]
    fn forest_on_the_edge_is_refused() {
        let pic = "####\nB..#\n#...\n####\n";
        let e = Map::from_picture(pic).unwrap_err();
        assert_eq!(e.row, 2);
        assert!(e.message.contains("edge"), "{e:?}");
    }

    #[test]
    fn pictures_with_labels_and_spaces_parse_like_design_one() {
        let pic = "y=2 # B #\ny=1 # . #\ny=0 # # #\n";
        let m = Map::from_picture(pic).unwrap();
        assert_eq!(m.base(), Cell::new(1, 2));
        assert!(m.is_forest(Cell::new(1, 1)));
    }
}
