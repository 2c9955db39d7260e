//! The world every process reasons about. Pure but for one read: a
//! scenario file a user names ([`scenario::Scenario::load`]). The bottom of
//! the crate: it imports nothing of the wire, the radio, the net or the
//! node (a test below holds it to that).
//!
//! - [`types`]: newtypes for cells, headings, water, ids, ticks and fire
//!   intensities (DESIGN 1-3).
//! - [`map`]: the grid, its terrain, the move function of Definition 7 and
//!   the viable set Phi (DESIGN 1, 3).
//! - [`scenario`]: scenario files in TOML, the six shipped scenarios S1..S6
//!   (DESIGN 7) and their validation.
//! - [`generate`]: scenarios on maps of any side, drawn from a seed.

pub mod generate;
pub mod map;
pub mod scenario;
pub mod types;

#[cfg(test)]
mod tests {
    /// The modules the model must not use: every one of them is built on it.
    const ABOVE: [&str; 4] = ["node", "net", "radio", "wire"];

    #[test]
    fn the_model_imports_no_module_above_it() {
        let files = [
            ("generate.rs", include_str!("generate.rs")),
            ("map.rs", include_str!("map.rs")),
            ("scenario.rs", include_str!("scenario.rs")),
            ("types.rs", include_str!("types.rs")),
        ];
        for (name, text) in files {
            for above in ABOVE {
                let path = format!("crate::{above}");
                assert!(!text.contains(&path), "model/{name} uses {path}");
            }
        }
    }
}
