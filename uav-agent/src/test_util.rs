//! Tiny worlds shared by the tests.

use messages::Map;

/// 3 x 3: base at the top middle, one forest cell in the centre. Phi is the
/// two 4-cycles through the edge midpoints plus the corners heading into
/// them; the centre is never viable, and a corner is never entered.
pub fn tiny_map() -> Map {
    Map::from_picture("#B#\n#.#\n###\n").expect("valid picture")
}

/// 5 x 5: a 3 x 3 forest inside the border, base on the west edge.
pub fn ring_map() -> Map {
    Map::from_picture("#####\n#...#\nB...#\n#...#\n#####\n").expect("valid picture")
}

use crate::solver::{Solution, solve};
use crate::spec::{Poses, UavGame, UavSpec};
use messages::{Action, Cell};

/// The whole-grid game of `goal` on [`tiny_map`], built and solved.
pub struct TinyGame {
    pub map: Map,
    pub poses: Poses,
    pub spec: UavSpec,
    pub game: UavGame,
    pub sol: Solution,
}

pub fn tiny_whole_grid(goal: Cell) -> TinyGame {
    let map = tiny_map();
    let poses = Poses::new(&map);
    let spec = UavSpec::whole_grid(&map, &poses, goal);
    let game = spec.build(&poses).expect("the tiny game builds");
    let sol = solve(&game.game);
    TinyGame {
        map,
        poses,
        spec,
        game,
        sol,
    }
}

/// Unreachable in [`distances`].
pub const FAR: u32 = u32::MAX;

/// The reference rule of DESIGN 8, written apart from the synthesizer:
/// `d[p]` = fewest moves from pose `p` (over Phi) until a move enters
/// `target` (so at the target itself: its shortest loop).
pub fn distances(poses: &Poses, target: Cell) -> Vec<u32> {
    let mut d = vec![FAR; poses.len()];
    loop {
        let mut changed = false;
        for p in 0..poses.len() {
            let best = poses
                .moves(p)
                .map(|(_, q)| if poses.cell(q) == target { 0 } else { d[q] })
                .min()
                .unwrap_or(FAR);
            let v = best.saturating_add(1);
            if v < d[p] {
                d[p] = v;
                changed = true;
            }
        }
        if !changed {
            return d;
        }
    }
}

/// The move of the reference rule: the successor nearest to entering the
/// target, ties to forward, then right, then left.
pub fn rule_move(poses: &Poses, d: &[u32], target: Cell, p: usize) -> Option<Action> {
    let mut best: Option<(u32, Action)> = None;
    for (a, q) in poses.moves(p) {
        let v = if poses.cell(q) == target { 0 } else { d[q] };
        if v != FAR && best.is_none_or(|(b, _)| v < b) {
            best = Some((v, a));
        }
    }
    best.map(|(_, a)| a)
}
