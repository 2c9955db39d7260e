//! Generated scenarios: maps of any side up to [`MAX_SIDE`], drawn from a seed.
//!
//! A generated map follows DESIGN 1's vocabulary at a larger scale: a border
//! ring with no fuel, the base on that ring (never in or next to a corner),
//! forest inside, one lake (a block of obstacle cells, as the default map's
//! lake is) and ridges of 2x3 or 3x2 obstacle cells. Obstacles keep two
//! cells from the border and from each other, so no narrow pocket is made
//! that a UAV could enter but not turn in. The draw is repeated (from the
//! same stream) until every forest cell is reachable in Phi from the base's
//! start pose and the base can be reached back from it.
//!
//! Fires are drawn on distinct forest cells, each of a uniformly drawn
//! intensity. `min_fuel` keeps DESIGN's ratio (84 of the default map's 300).
//! The stream is ChaCha8 seeded with the seed, fixed across versions: the
//! same (side, fires, seed) always gives the same scenario, byte for byte.

use crate::model::map::{MAX_SIDE, Map, Terrain};
use crate::model::scenario::{InitialFire, Params, Scenario};
use crate::model::types::{Cell, Heading, Intensity};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Smallest side a generated map may have: room for a lake and a ridge.
pub const MIN_SIDE: u8 = 8;

/// How many maps are drawn before giving up (none was ever needed past a few).
const ATTEMPTS: u32 = 200;

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spec {
    /// Width and height of the square map.
    pub side: u8,
    /// Fires burning at state 0.
    pub fires: u16,
    pub seed: u64,
}

/// Why a scenario could not be generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GenerateError {
    #[error("--size {0} is out of range: a generated map is {MIN_SIDE} to {MAX_SIDE} cells wide")]
    Side(u8),
    #[error("--fires {fires} is out of range: this map has room for 1 to {forest} fires")]
    Fires { fires: u16, forest: usize },
    #[error("no valid map found for --size {side} --seed {seed} after {ATTEMPTS} draws")]
    NoMap { side: u8, seed: u64 },
}

/// Draws a scenario.
pub fn generate(spec: Spec) -> Result<Scenario, GenerateError> {
    if !(MIN_SIDE..=MAX_SIDE).contains(&spec.side) {
        return Err(GenerateError::Side(spec.side));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let map = (0..ATTEMPTS)
        .find_map(|_| draw_map(spec.side, &mut rng).filter(all_reachable))
        .ok_or(GenerateError::NoMap {
            side: spec.side,
            seed: spec.seed,
        })?;
    let mut forest: Vec<Cell> = map.forest_cells().collect();
    if spec.fires == 0 || usize::from(spec.fires) > forest.len() {
        return Err(GenerateError::Fires {
            fires: spec.fires,
            forest: forest.len(),
        });
    }
    // A partial Fisher-Yates shuffle: the first `fires` cells are the draw.
    let mut fires = Vec::with_capacity(usize::from(spec.fires));
    for i in 0..usize::from(spec.fires) {
        let j = rng.random_range(i..forest.len());
        forest.swap(i, j);
        let intensity = Intensity::ALL[rng.random_range(0..Intensity::ALL.len())];
        fires.push(InitialFire {
            cell: forest[i],
            intensity,
        });
    }
    let params = Params {
        min_fuel: map.total_fuel() * 84 / 300,
        ..Params::default()
    };
    Ok(Scenario {
        name: format!("gen-{}-{}-{}", spec.side, spec.fires, spec.seed),
        description: format!(
            "generated: {0}x{0} map, {1} fires, seed {2}",
            spec.side, spec.fires, spec.seed
        ),
        map,
        fires,
        params,
    })
}

/// One map drawn from the stream, or `None` if the picture is refused.
fn draw_map(side: u8, rng: &mut ChaCha8Rng) -> Option<Map> {
    let n = usize::from(side);
    let mut t = vec![Terrain::Forest; n * n];
    let at = |x: usize, y: usize| y * n + x;
    for i in 0..n {
        for (x, y) in [(i, 0), (i, n - 1), (0, i), (n - 1, i)] {
            t[at(x, y)] = Terrain::Border;
        }
    }
    // The base: a side of the ring, at least two cells from each corner.
    let along = rng.random_range(2..n - 2);
    let (bx, by) = match rng.random_range(0..4u8) {
        0 => (0, along),
        1 => (n - 1, along),
        2 => (along, 0),
        _ => (along, n - 1),
    };
    t[at(bx, by)] = Terrain::Base;
    // Obstacles live in [2, n-3] on both axes, and every block keeps a gap
    // of two cells to the next one (checked on the blocks grown by 2).
    let mut blocks: Vec<(usize, usize, usize, usize)> = Vec::new();
    let inner = n - 4;
    let fits = |blocks: &[(usize, usize, usize, usize)], b: (usize, usize, usize, usize)| {
        let (x, y, w, h) = b;
        x >= 2
            && y >= 2
            && x + w <= n - 2
            && y + h <= n - 2
            && blocks.iter().all(|&(x2, y2, w2, h2)| {
                x + w + 2 <= x2 || x2 + w2 + 2 <= x || y + h + 2 <= y2 || y2 + h2 + 2 <= y
            })
    };
    // The lake: about a sixth of the inner side each way, at least 2x2.
    let lw = (inner / 6).max(2) + rng.random_range(0..2);
    let lh = (inner / 5).max(2) + rng.random_range(0..2);
    if lw + 4 <= n && lh + 4 <= n {
        let lake = (
            rng.random_range(2..=n - 2 - lw),
            rng.random_range(2..=n - 2 - lh),
            lw,
            lh,
        );
        if fits(&blocks, lake) {
            blocks.push(lake);
        }
    }
    // Ridges: about one per 60 cells of the inner square.
    let ridges = (inner * inner / 60).max(1);
    for _ in 0..ridges * 4 {
        if blocks.len() > ridges {
            break;
        }
        let (w, h) = if rng.random_bool(0.5) { (2, 3) } else { (3, 2) };
        if w + 4 > n || h + 4 > n {
            continue;
        }
        let b = (
            rng.random_range(2..=n - 2 - w),
            rng.random_range(2..=n - 2 - h),
            w,
            h,
        );
        if fits(&blocks, b) {
            blocks.push(b);
        }
    }
    for (x, y, w, h) in blocks {
        for yy in y..y + h {
            for xx in x..x + w {
                t[at(xx, yy)] = Terrain::Obstacle;
            }
        }
    }
    let picture: String = (0..n)
        .rev()
        .map(|y| {
            let mut row: String = (0..n).map(|x| t[at(x, y)].symbol()).collect();
            row.push('\n');
            row
        })
        .collect();
    Map::from_picture(&picture).ok()
}

/// Every forest cell is reachable in Phi from the base's start pose, and
/// the base is reachable from every pose so reached.
fn all_reachable(map: &Map) -> bool {
    let phi = map.viable();
    let start = (map.base(), map.start_heading());
    if !phi.contains(start.0, start.1) {
        return false;
    }
    let slot = |c: Cell, h: Heading| map.index(c) * 4 + h.index();
    let n = map.cell_count() * 4;
    let mut seen = vec![false; n];
    let mut stack = vec![start];
    seen[slot(start.0, start.1)] = true;
    // Reverse edges, for "the base is reachable back".
    let mut back: Vec<Vec<(Cell, Heading)>> = vec![Vec::new(); n];
    while let Some((c, h)) = stack.pop() {
        for (_, c2, h2) in map.moves(c, h) {
            if !phi.contains(c2, h2) {
                continue;
            }
            back[slot(c2, h2)].push((c, h));
            if !seen[slot(c2, h2)] {
                seen[slot(c2, h2)] = true;
                stack.push((c2, h2));
            }
        }
    }
    let reached_cell = |c: Cell| Heading::ALL.iter().any(|&h| seen[slot(c, h)]);
    if !map.forest_cells().all(reached_cell) {
        return false;
    }
    // Backwards from every pose at the base, over the edges seen above.
    let mut home = vec![false; n];
    let mut stack: Vec<(Cell, Heading)> = Heading::ALL
        .iter()
        .map(|&h| (map.base(), h))
        .filter(|&(c, h)| seen[slot(c, h)])
        .collect();
    for &(c, h) in &stack {
        home[slot(c, h)] = true;
    }
    while let Some((c, h)) = stack.pop() {
        for &(c0, h0) in &back[slot(c, h)] {
            if !home[slot(c0, h0)] {
                home[slot(c0, h0)] = true;
                stack.push((c0, h0));
            }
        }
    }
    (0..n).all(|i| !seen[i] || home[i])
}

/// The scenario as a TOML file that [`Scenario::parse`] reads back equal.
pub fn to_toml(s: &Scenario) -> String {
    #[derive(Serialize)]
    struct Fire {
        cell: [u8; 2],
        intensity: String,
    }
    #[derive(Serialize)]
    struct File<'a> {
        name: &'a str,
        description: &'a str,
        map: String,
        fires: Vec<Fire>,
        params: Params,
    }
    let file = File {
        name: &s.name,
        description: &s.description,
        map: s.map.to_picture(),
        fires: s
            .fires
            .iter()
            .map(|f| Fire {
                cell: [f.cell.x, f.cell.y],
                intensity: f.intensity.letter().to_string(),
            })
            .collect(),
        params: s.params,
    };
    toml::to_string(&file).expect("a scenario always serialises to TOML")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(side: u8, fires: u16, seed: u64) -> Spec {
        Spec { side, fires, seed }
    }

    #[test]
    fn generated_scenarios_are_valid_and_read_back_equal() {
        for (side, fires, seed) in [(8, 1, 0), (10, 3, 1), (24, 8, 2), (32, 8, 7), (64, 40, 3)] {
            let s = generate(spec(side, fires, seed)).unwrap();
            assert_eq!(s.map.width(), side);
            assert_eq!(s.map.height(), side);
            assert_eq!(s.fires.len(), usize::from(fires));
            assert!(s.fires.iter().all(|f| s.map.is_forest(f.cell)));
            let text = to_toml(&s);
            let back = Scenario::parse(&text, "gen.toml").unwrap();
            assert_eq!(back, s, "{text}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_scenario_and_another_seed_another() {
        let a = generate(spec(32, 8, 7)).unwrap();
        assert_eq!(to_toml(&a), to_toml(&generate(spec(32, 8, 7)).unwrap()));
        assert_ne!(a.map, generate(spec(32, 8, 8)).unwrap().map);
    }

    #[test]
    fn a_generated_map_has_a_lake_ridges_and_the_base_off_the_corners() {
        let s = generate(spec(32, 8, 7)).unwrap();
        let obstacles = s
            .map
            .cells()
            .filter(|&c| s.map.terrain(c) == Some(Terrain::Obstacle))
            .count();
        // The lake of 32x32 is at least 4x5 cells, and there are ridges of 6.
        assert!(obstacles >= 20 + 6, "{obstacles}");
        let b = s.map.base();
        let edge = |v: u8| v == 0 || v == 31;
        assert!(edge(b.x) || edge(b.y));
        let near_corner = |v: u8| !(2..=29).contains(&v);
        assert!(!(near_corner(b.x) && near_corner(b.y)), "{b}");
        assert!(all_reachable(&s.map));
        assert_eq!(s.params.min_fuel, s.map.total_fuel() * 84 / 300);
    }

    #[test]
    fn a_pinned_draw_stays_the_same() {
        // The stream is ChaCha8: a change here changes every generated file.
        let s = generate(spec(12, 3, 42)).unwrap();
        let fires: Vec<String> = s
            .fires
            .iter()
            .map(|f| format!("{}{}", f.cell, f.intensity.letter()))
            .collect();
        assert_eq!(fires, PINNED_FIRES);
        assert_eq!(s.map.to_picture(), PINNED_MAP);
    }

    const PINNED_FIRES: [&str; 3] = ["(6,4)H", "(2,7)H", "(10,8)M"];
    const PINNED_MAP: &str = "\
############\n\
#..........#\n\
#..........#\n\
#..........#\n\
#..........#\n\
#......OO..#\n\
#......OO..#\n\
#......OO..#\n\
#..........#\n\
#..........#\n\
#..........#\n\
###B########\n";

    #[test]
    fn bad_sizes_and_fire_counts_are_refused_with_the_flag() {
        assert_eq!(
            generate(spec(7, 1, 0)).unwrap_err().to_string(),
            "--size 7 is out of range: a generated map is 8 to 64 cells wide"
        );
        assert!(generate(spec(65, 1, 0)).is_err());
        let e = generate(spec(8, 0, 0)).unwrap_err().to_string();
        assert!(e.starts_with("--fires 0 is out of range"), "{e}");
        let e = generate(spec(8, 500, 0)).unwrap_err().to_string();
        assert!(e.starts_with("--fires 500 is out of range"), "{e}");
    }

    #[test]
    fn a_map_with_an_unreachable_cell_is_not_accepted() {
        // The forest cell (5,5) is walled in by obstacles on all eight
        // sides: no pose there is viable, so it cannot be reached.
        let m = Map::from_picture(
            "\
##########
#........#
#........#
#...OOO..#
B...O.O..#
#...OOO..#
#........#
#........#
#........#
##########
",
        )
        .unwrap();
        assert!(!all_reachable(&m));
        assert!(all_reachable(&Map::default_map()));
    }
}
