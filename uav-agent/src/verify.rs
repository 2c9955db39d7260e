//! An independent verifier of closed loops: controller x every environment.
//!
//! # How it works
//!
//! It shares only the spec's state types ([`Inputs`], [`UavState`]) and the
//! map with the synthesizer, and re-reads every rule from DESIGN 3-4 itself.
//! A node of the closed loop is (inputs, state, controller memory). From
//! every initial state and memory, with every input, it asks the controller
//! for its next state and checks the transition against every safety rule:
//! Stop when StopSignal and not over fire, else a legal move of Definition 7
//! into Phi, the water rule and the `dropped` flag. Then the environment
//! may answer with any of the 8 inputs, so a node's successors are the 8
//! nodes of the controller's next (state, memory).
//!
//! Liveness: for each guarantee (GF at goal, GF w > 0), it drops the nodes
//! that satisfy it and splits the rest into strongly connected components.
//! A component with an inner edge taken under `!StopSignal`, one under
//! `!Fire` and one under `DropWater` holds a cycle on which the environment
//! keeps all its promises while the guarantee never holds: the controller
//! is rejected with that cycle.
//!
//! ```
//! use uav_agent::verify::{verify, ClosedLoop, Start};
//! use uav_agent::spec::Inputs;
//! use messages::{Action, Cell, Map, UavState, Water};
//! // The 3x3 map: every pose has one move, so "always the first legal
//! // move" is a controller. Goal: the east midpoint, on both loops.
//! struct First<'a> { map: &'a Map, goal: Cell }
//! impl ClosedLoop for First<'_> {
//!     type Memory = ();
//!     fn initial_memory(&self) {}
//!     fn step(&self, _: (), i: Inputs, s: UavState) -> Option<(UavState, bool, ())> {
//!         if i.stop && !i.fire {
//!             return Some((s, false, ()));
//!         }
//!         let phi = self.map.viable();
//!         let (_, cell, heading) =
//!             self.map.moves(s.cell, s.heading).find(|&(_, c, h)| phi.contains(c, h))?;
//!         let (water, dropped) = if cell == self.map.base() {
//!             (Water::FULL, false)
//!         } else if cell == self.goal && i.drop && s.water.0 > 0 {
//!             (Water(s.water.0 - 1), true)
//!         } else {
//!             (s.water, false)
//!         };
//!         Some((UavState { cell, heading, water }, dropped, ()))
//!     }
//! }
//! let map = Map::from_picture("#B#\n#.#\n###\n").unwrap();
//! let east = Cell::new(2, 1);
//! let ok = verify(&map, east, &First { map: &map, goal: east }, Start::Everywhere).unwrap();
//! assert_eq!(ok.nodes, 16 * 5 * 8);
//! // The centre can never be reached: the same controller fails GF(at goal).
//! let centre = Cell::new(1, 1);
//! let err = verify(&map, centre, &First { map: &map, goal: centre }, Start::Everywhere).unwrap_err();
//! assert!(err.to_string().contains("GF(at goal)"), "{err}");
//! ```

use crate::spec::Inputs;
use messages::{Cell, Map, UavState, Viable, Water};
use std::collections::HashMap;
use std::fmt;
use std::hash::Hash;

/// A controller under test.
pub trait ClosedLoop {
    type Memory: Copy + Eq + Hash + fmt::Debug;
    fn initial_memory(&self) -> Self::Memory;
    /// The next state, whether it dropped water, and the next memory;
    /// `None` if the controller has no answer.
    fn step(
        &self,
        memory: Self::Memory,
        inputs: Inputs,
        state: UavState,
    ) -> Option<(UavState, bool, Self::Memory)>;
}

/// Where the exploration starts (every input is tried at each start).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// DESIGN 4's sys init: every pose of Phi with a full tank.
    Spec,
    /// Every pose of Phi with every water level.
    Everywhere,
}

/// The size of a closed loop that passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified {
    pub nodes: usize,
    pub transitions: usize,
}

/// Why a controller was rejected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Violation {
    NoAnswer {
        inputs: Inputs,
        state: UavState,
    },
    Unsafe {
        inputs: Inputs,
        from: UavState,
        to: UavState,
        dropped: bool,
        rule: &'static str,
    },
    FairCycle {
        guarantee: &'static str,
        /// The cycle, as (inputs read, state) per tick; it closes on itself.
        cycle: Vec<(Inputs, UavState)>,
    },
}

fn show(s: &UavState) -> String {
    format!("{} {:?} w={}", s.cell, s.heading, s.water.0)
}

fn show_inputs(i: Inputs) -> String {
    let b = |on: bool, n: &str| if on { n.to_string() } else { format!("!{n}") };
    format!(
        "{} {} {}",
        b(i.stop, "Stop"),
        b(i.fire, "Fire"),
        b(i.drop, "Drop")
    )
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Violation::NoAnswer { inputs, state } => {
                write!(
                    f,
                    "no move from {} with {}",
                    show(state),
                    show_inputs(*inputs)
                )
            }
            Violation::Unsafe {
                inputs,
                from,
                to,
                dropped,
                rule,
            } => write!(
                f,
                "transition {} --[{}]--> {} (dropped={dropped}) breaks \"{rule}\"",
                show(from),
                show_inputs(*inputs),
                show(to)
            ),
            Violation::FairCycle { guarantee, cycle } => {
                write!(
                    f,
                    "fair cycle of {} ticks never meets {guarantee}:",
                    cycle.len()
                )?;
                for (i, s) in cycle.iter().take(24) {
                    write!(f, " [{}] {} ->", show_inputs(*i), show(s))?;
                }
                if cycle.len() > 24 {
                    write!(f, " ...")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for Violation {}

/// The rule a transition breaks, if any (DESIGN 3-4, read afresh here).
fn broken_rule(
    map: &Map,
    phi: &Viable,
    goal: Cell,
    i: Inputs,
    from: UavState,
    to: UavState,
    dropped: bool,
) -> Option<&'static str> {
    if i.stop && !i.fire {
        return (to != from || dropped).then_some("StopSignal and not over fire: Stop");
    }
    if !map
        .moves(from.cell, from.heading)
        .any(|(_, c, h)| c == to.cell && h == to.heading)
    {
        return Some("otherwise a legal move of Definition 7");
    }
    if !phi.contains(to.cell, to.heading) {
        return Some("every move stays in Phi");
    }
    let drop = to.cell == goal && goal != map.base() && i.drop && from.water.0 > 0;
    let water = if to.cell == map.base() {
        Water::FULL
    } else if drop {
        Water(from.water.0 - 1)
    } else {
        from.water
    };
    if to.water != water {
        return Some("water: drop on the goal, refill at the base, else keep");
    }
    if dropped != drop {
        return Some("dropped is set exactly on a drop");
    }
    None
}

/// A guarantee's name and whether a state meets it (for goal `g`).
type Guarantee = (&'static str, fn(&UavState, Cell) -> bool);

/// Explores the closed loop of `ctl` for `goal` (module doc).
pub fn verify<C: ClosedLoop>(
    map: &Map,
    goal: Cell,
    ctl: &C,
    start: Start,
) -> Result<Verified, Violation> {
    let phi = map.viable();
    let levels: Vec<u8> = match start {
        Start::Spec => vec![Water::FULL.0],
        Start::Everywhere => (0..=Water::FULL.0).collect(),
    };
    // Groups: (state, memory); node = group * 8 + input index. The map is
    // for lookups only; group order is discovery order.
    let mut groups: Vec<(UavState, C::Memory)> = Vec::new();
    let mut index: HashMap<(UavState, C::Memory), u32> = HashMap::new();
    let m0 = ctl.initial_memory();
    for (cell, heading) in phi.iter() {
        for &w in &levels {
            let s = UavState {
                cell,
                heading,
                water: Water(w),
            };
            if index.insert((s, m0), groups.len() as u32).is_none() {
                groups.push((s, m0));
            }
        }
    }
    // post[group * 8 + x]: the group the controller moves to under input x.
    let mut post: Vec<u32> = Vec::new();
    let mut g = 0;
    while g < groups.len() {
        let (s, m) = groups[g];
        for x in 0..Inputs::COUNT {
            let i = Inputs::from_index(x);
            let Some((s2, dropped, m2)) = ctl.step(m, i, s) else {
                return Err(Violation::NoAnswer {
                    inputs: i,
                    state: s,
                });
            };
            if let Some(rule) = broken_rule(map, &phi, goal, i, s, s2, dropped) {
                return Err(Violation::Unsafe {
                    inputs: i,
                    from: s,
                    to: s2,
                    dropped,
                    rule,
                });
            }
            let next = groups.len() as u32;
            let id = *index.entry((s2, m2)).or_insert(next);
            if id == next {
                groups.push((s2, m2));
            }
            post.push(id);
        }
        g += 1;
    }
    let guarantees: [Guarantee; 2] = [
        ("GF(at goal)", |s, g| s.cell == g),
        ("GF(w > 0)", |s, _| s.water.0 > 0),
    ];
    for (name, holds) in guarantees {
        let bad: Vec<bool> = groups.iter().map(|(s, _)| !holds(s, goal)).collect();
        if let Some(cycle) = fair_cycle(&post, &bad) {
            return Err(Violation::FairCycle {
                guarantee: name,
                cycle: cycle
                    .into_iter()
                    .map(|(g, x)| (Inputs::from_index(x), groups[g].0))
                    .collect(),
            });
        }
    }
    Ok(Verified {
        nodes: groups.len() * Inputs::COUNT,
        transitions: groups.len() * Inputs::COUNT * Inputs::COUNT,
    })
}

/// Whether input `x` keeps promise `k` (GF !Stop, GF !Fire, GF Drop).
fn keeps(k: usize, x: usize) -> bool {
    let i = Inputs::from_index(x);
    [!i.stop, !i.fire, i.drop][k]
}

/// Strongly connected components of the `bad` groups (iterative Tarjan);
/// returns `comp[g]` (`u32::MAX` for good groups) in a fixed order.
fn components(post: &[u32], bad: &[bool]) -> Vec<u32> {
    let n = bad.len();
    let mut comp = vec![u32::MAX; n];
    let mut low = vec![0u32; n];
    let mut num = vec![u32::MAX; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut next_num = 0u32;
    let mut next_comp = 0u32;
    for root in 0..n {
        if !bad[root] || num[root] != u32::MAX {
            continue;
        }
        // Frames: (group, next input to look at).
        let mut frames: Vec<(usize, usize)> = vec![(root, 0)];
        num[root] = next_num;
        low[root] = next_num;
        next_num += 1;
        stack.push(root as u32);
        on_stack[root] = true;
        while let Some(top) = frames.last_mut() {
            let v = top.0;
            if top.1 < Inputs::COUNT {
                let w = post[v * Inputs::COUNT + top.1] as usize;
                top.1 += 1;
                if !bad[w] {
                    continue;
                }
                if num[w] == u32::MAX {
                    num[w] = next_num;
                    low[w] = next_num;
                    next_num += 1;
                    stack.push(w as u32);
                    on_stack[w] = true;
                    frames.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(num[w]);
                }
                continue;
            }
            frames.pop();
            if let Some(&(u, _)) = frames.last() {
                low[u] = low[u].min(low[v]);
            }
            if low[v] == num[v] {
                while let Some(w) = stack.pop() {
                    on_stack[w as usize] = false;
                    comp[w as usize] = next_comp;
                    if w as usize == v {
                        break;
                    }
                }
                next_comp += 1;
            }
        }
    }
    comp
}

/// A cycle inside the bad groups whose edges keep every promise, as
/// (group, input) steps; `None` if there is none.
fn fair_cycle(post: &[u32], bad: &[bool]) -> Option<Vec<(usize, usize)>> {
    let comp = components(post, bad);
    let n = bad.len();
    let n_comp = comp
        .iter()
        .filter(|&&c| c != u32::MAX)
        .map(|&c| c + 1)
        .max()
        .unwrap_or(0) as usize;
    // For each component and promise: an inner edge (group, input) keeping it.
    let mut edge: Vec<[Option<(usize, usize)>; 3]> = vec![[None; 3]; n_comp];
    for g in 0..n {
        let c = comp[g];
        if c == u32::MAX {
            continue;
        }
        for x in 0..Inputs::COUNT {
            let w = post[g * Inputs::COUNT + x] as usize;
            if comp[w] != c {
                continue;
            }
            for (k, slot) in edge[c as usize].iter_mut().enumerate() {
                if slot.is_none() && keeps(k, x) {
                    *slot = Some((g, x));
                }
            }
        }
    }
    let c = (0..n_comp).find(|&c| edge[c].iter().all(Option::is_some))?;
    let edges: Vec<(usize, usize)> = edge[c].iter().flatten().copied().collect();
    // Walk: take each promise edge in turn, joined by shortest paths inside
    // the component, and close the loop back at the first edge's source.
    let start = edges[0].0;
    let mut cycle = Vec::new();
    let mut at = start;
    for &(g, x) in &edges {
        cycle.extend(path(post, &comp, at, g)?);
        cycle.push((g, x));
        at = post[g * Inputs::COUNT + x] as usize;
    }
    cycle.extend(path(post, &comp, at, start)?);
    Some(cycle)
}

/// Shortest path from `a` to `b` inside `a`'s component, as steps.
fn path(post: &[u32], comp: &[u32], a: usize, b: usize) -> Option<Vec<(usize, usize)>> {
    if a == b {
        return Some(Vec::new());
    }
    let c = comp[a];
    let mut prev: HashMap<usize, (usize, usize)> = HashMap::new();
    let mut queue = std::collections::VecDeque::from([a]);
    while let Some(v) = queue.pop_front() {
        for x in 0..Inputs::COUNT {
            let w = post[v * Inputs::COUNT + x] as usize;
            if comp[w] != c || w == a || prev.contains_key(&w) {
                continue;
            }
            prev.insert(w, (v, x));
            if w == b {
                let mut steps = Vec::new();
                let mut at = b;
                while at != a {
                    let (v, x) = prev[&at];
                    steps.push((v, x));
                    at = v;
                }
                steps.reverse();
                return Some(steps);
            }
            queue.push_back(w);
        }
    }
    None
}
