//! Scenario files: a map, fires and the run parameters, in TOML.
//!
//! ```toml
//! name = "S3"
//! description = "two fires in the north-east corner"
//! # map = """ ... """   # optional: an ASCII picture, top row first; default map if absent
//! fires = [
//!   { cell = [8, 8], intensity = "H" },
//!   { cell = [8, 7], intensity = "M" },
//! ]
//! [params]              # optional, every key has DESIGN's default
//! p_fail = 0.01
//! stop_ticks = 20
//! max_ticks = 10000
//! min_fuel = 84
//! ```
//!
//! The six scenarios of DESIGN 7 ship in `scenarios/` and are built in, so
//! `S3` resolves from any folder; anything else is read as a path. Every
//! error names the file, the line and what is wrong.

use crate::error::{ScenarioError, line_of, toml_line};
use crate::model::map::Map;
use crate::model::types::{Cell, Intensity};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Run parameters with DESIGN's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Probability that a flying UAV's engine fails in a tick (DESIGN 3).
    pub p_fail: f64,
    /// Ticks a failed UAV spends landed before StopSignal goes off.
    pub stop_ticks: u32,
    /// The run ends at this state at the latest.
    pub max_ticks: u32,
    /// Success needs at least this much fuel left.
    pub min_fuel: u32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            p_fail: 0.01,
            stop_ticks: 20,
            max_ticks: 10_000,
            min_fuel: 84,
        }
    }
}

/// A fire burning at state 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct InitialFire {
    pub cell: Cell,
    pub intensity: Intensity,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub map: Map,
    pub fires: Vec<InitialFire>,
    pub params: Params,
}

/// The shipped scenarios: (name, file text).
pub const BUILTIN: [(&str, &str); 6] = [
    ("S1", include_str!("../../scenarios/S1.toml")),
    ("S2", include_str!("../../scenarios/S2.toml")),
    ("S3", include_str!("../../scenarios/S3.toml")),
    ("S4", include_str!("../../scenarios/S4.toml")),
    ("S5", include_str!("../../scenarios/S5.toml")),
    ("S6", include_str!("../../scenarios/S6.toml")),
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    #[serde(default)]
    description: String,
    map: Option<toml::Spanned<String>>,
    #[serde(default)]
    fires: Vec<toml::Spanned<RawFire>>,
    params: Option<toml::Spanned<Params>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFire {
    cell: [i64; 2],
    intensity: String,
}

/// The overrides of a scenario's parameters a command line may give
/// (`--p-fail`, `--stop-ticks`, `--max-ticks`; with feature `cli`, the
/// flags themselves, written back by `fleet_runtime::process`). `launch` and
/// `fire-world run` both take them, so that the same flags give the same
/// mission everywhere.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct Overrides {
    /// Engine failure probability per flying UAV per tick (default: the scenario's).
    #[cfg_attr(feature = "cli", arg(long))]
    pub p_fail: Option<f64>,
    /// Ticks a failed UAV stays landed (default: the scenario's).
    #[cfg_attr(feature = "cli", arg(long))]
    pub stop_ticks: Option<u32>,
    /// The run ends at this state at the latest (default: the scenario's).
    #[cfg_attr(feature = "cli", arg(long))]
    pub max_ticks: Option<u32>,
}

impl Scenario {
    /// The scenario with `o` applied and checked; the error names the flag.
    pub fn with_overrides(mut self, o: &Overrides) -> Result<Scenario, String> {
        if let Some(p) = o.p_fail {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("--p-fail {p} is not a probability in [0, 1]"));
            }
            self.params.p_fail = p;
        }
        if let Some(k) = o.stop_ticks {
            if k == 0 {
                return Err("--stop-ticks must be at least 1".into());
            }
            self.params.stop_ticks = k;
        }
        if let Some(k) = o.max_ticks {
            self.params.max_ticks = k;
        }
        Ok(self)
    }

    /// A shipped scenario by name (`S1`..`S6`, any case), or else a file path.
    pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
        if let Some(s) = Self::builtin(name_or_path) {
            return s;
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(ScenarioError::Unknown(name_or_path.to_string()));
        }
        Self::from_file(path)
    }

    /// A shipped scenario by name, `None` if there is none of that name.
    pub fn builtin(name: &str) -> Option<Result<Scenario, ScenarioError>> {
        BUILTIN
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(n, text)| Self::parse(text, &format!("<builtin {n}>")))
    }

    /// Every shipped scenario, in order.
    pub fn all_builtin() -> Vec<Scenario> {
        BUILTIN
            .iter()
            .map(|(n, t)| Self::parse(t, n).expect("shipped scenarios are valid (tested)"))
            .collect()
    }

    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates scenario text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
            origin: origin.to_string(),
            line: toml_line(text, &e),
            message: e.message().to_string(),
        })?;
        let invalid = |offset: usize, message: String| ScenarioError::Invalid {
            origin: origin.to_string(),
            line: line_of(text, offset),
            message,
        };
        let map = Self::parse_map(text, origin, raw.map.as_ref())?;
        let fires = Self::parse_fires(&raw.fires, &map, invalid)?;
        let (params, p_at) = raw
            .params
            .as_ref()
            .map_or((Params::default(), 0), |p| (*p.get_ref(), p.span().start));
        Self::check_params(&params, &map).map_err(|message| invalid(p_at, message))?;
        Ok(Scenario {
            name: raw.name.unwrap_or_else(|| {
                Path::new(origin)
                    .file_stem()
                    .map_or_else(|| origin.to_string(), |s| s.to_string_lossy().into_owned())
            }),
            description: raw.description,
            map,
            fires,
            params,
        })
    }

    /// The scenario's map (the default one if it has none); errors name the
    /// picture's line in `text`.
    fn parse_map(
        text: &str,
        origin: &str,
        pic: Option<&toml::Spanned<String>>,
    ) -> Result<Map, ScenarioError> {
        let Some(pic) = pic else {
            return Ok(Map::default_map());
        };
        let start = pic.span().start;
        // The first picture row sits on the line after `"""` (TOML
        // trims that newline), or on the same line for a one-line string.
        let body = &text[start..pic.span().end.min(text.len())];
        let skip = usize::from(
            body.starts_with("\"\"\"\n")
                || body.starts_with("'''\n")
                || body.starts_with("\"\"\"\r\n"),
        );
        Map::from_picture(pic.get_ref()).map_err(|e| ScenarioError::Invalid {
            origin: origin.to_string(),
            line: line_of(text, start) + skip + e.row,
            message: e.message,
        })
    }

    /// The initial fires: each on a forest cell of `map`, with a known
    /// intensity, at most one per cell. `invalid` makes the error for a
    /// byte offset in the text.
    fn parse_fires(
        raw: &[toml::Spanned<RawFire>],
        map: &Map,
        invalid: impl Fn(usize, String) -> ScenarioError,
    ) -> Result<Vec<InitialFire>, ScenarioError> {
        let mut fires: Vec<InitialFire> = Vec::new();
        for f in raw {
            let at = f.span().start;
            let [x, y] = f.get_ref().cell;
            let cell = match (u8::try_from(x), u8::try_from(y)) {
                (Ok(x), Ok(y)) if map.contains(Cell::new(x, y)) => Cell::new(x, y),
                _ => {
                    return Err(invalid(
                        at,
                        format!(
                            "fire at ({x},{y}) is off the {}x{} map",
                            map.width(),
                            map.height()
                        ),
                    ));
                }
            };
            if !map.is_forest(cell) {
                let what = match map.terrain(cell) {
                    Some(crate::model::map::Terrain::Obstacle) => "an obstacle",
                    Some(crate::model::map::Terrain::Base) => "the base",
                    _ => "a border cell with no fuel",
                };
                return Err(invalid(at, format!("fire at {cell} is on {what}")));
            }
            let intensity = Intensity::parse(&f.get_ref().intensity).ok_or_else(|| {
                invalid(
                    at,
                    format!(
                        "unknown intensity '{}' (use L, M or H)",
                        f.get_ref().intensity
                    ),
                )
            })?;
            if fires.iter().any(|g| g.cell == cell) {
                return Err(invalid(at, format!("two fires at {cell}")));
            }
            fires.push(InitialFire { cell, intensity });
        }
        Ok(fires)
    }

    /// Why `params` make no sense on `map`, if they do not.
    fn check_params(params: &Params, map: &Map) -> Result<(), String> {
        if !(0.0..=1.0).contains(&params.p_fail) {
            return Err(format!(
                "p_fail = {} is not a probability in [0, 1]",
                params.p_fail
            ));
        }
        if params.stop_ticks == 0 {
            return Err("stop_ticks must be at least 1".into());
        }
        if params.max_ticks == 0 {
            return Err("max_ticks must be at least 1".into());
        }
        if params.min_fuel > map.total_fuel() {
            return Err(format!(
                "min_fuel = {} exceeds the map's total fuel {}: no run could succeed",
                params.min_fuel,
                map.total_fuel()
            ));
        }
        Ok(())
    }

    /// The scenario with other parameters.
    pub fn with_params(mut self, params: Params) -> Scenario {
        self.params = params;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_six_scenarios_load_and_match_design_seven() {
        let all = Scenario::all_builtin();
        assert_eq!(all.len(), 6);
        let s1 = &all[0];
        assert_eq!(s1.name, "S1");
        assert_eq!(
            s1.fires,
            vec![
                InitialFire {
                    cell: Cell::new(2, 7),
                    intensity: Intensity::High
                },
                InitialFire {
                    cell: Cell::new(6, 6),
                    intensity: Intensity::Medium
                },
                InitialFire {
                    cell: Cell::new(5, 2),
                    intensity: Intensity::Medium
                },
            ]
        );
        assert_eq!(s1.params, Params::default());
        assert_eq!(s1.map, Map::default_map());
        let counts: Vec<usize> = all.iter().map(|s| s.fires.len()).collect();
        assert_eq!(counts, vec![3, 3, 2, 4, 4, 5]);
    }

    #[test]
    fn names_resolve_in_any_case() {
        assert_eq!(Scenario::load("s3").unwrap().name, "S3");
        assert!(matches!(
            Scenario::load("S9"),
            Err(ScenarioError::Unknown(_))
        ));
    }

    fn err(text: &str) -> String {
        Scenario::parse(text, "my.toml").unwrap_err().to_string()
    }

    #[test]
    fn a_fire_on_an_obstacle_names_file_line_and_cell() {
        let e = err(
            "name = \"x\"\nfires = [\n  { cell = [2, 2], intensity = \"L\" },\n  { cell = [3, 6], intensity = \"H\" },\n]\n",
        );
        assert_eq!(e, "my.toml:4: fire at (3,6) is on an obstacle");
    }

    #[test]
    fn an_unknown_key_is_refused_with_its_line() {
        let e = err("name = \"x\"\n\n[params]\np_fail = 0.0\nstop_tick = 3\n");
        assert!(e.starts_with("my.toml:5:"), "{e}");
        assert!(e.contains("unknown field `stop_tick`"), "{e}");
    }

    #[test]
    fn a_base_in_a_corner_is_refused_with_its_line() {
        let e = err("map = \"\"\"\nB###\n#..#\n#..#\n####\n\"\"\"\n");
        assert!(e.starts_with("my.toml:2:"), "{e}");
        assert!(e.contains("corner"), "{e}");
    }

    #[test]
    fn bad_values_are_refused() {
        // A scenario file, and what the error says.
        let cases = [
            (
                "fires = [{ cell = [20, 2], intensity = \"L\" }]",
                "off the 10x10 map",
            ),
            (
                "fires = [{ cell = [2, 2], intensity = \"X\" }]",
                "unknown intensity",
            ),
            ("fires = [{ cell = [0, 2], intensity = \"L\" }]", "border"),
            ("fires = [{ cell = [0, 4], intensity = \"L\" }]", "the base"),
            (
                "fires = [{ cell = [2, 2], intensity = \"L\" }, { cell = [2, 2], intensity = \"M\" }]",
                "two fires",
            ),
            ("[params]\np_fail = 1.5\n", "p_fail"),
            ("[params]\nmin_fuel = 301\n", "min_fuel"),
            ("fires = [{ cell = [2, 2] }]", "intensity"),
        ];
        for (text, says) in cases {
            let e = err(text);
            assert!(e.contains(says), "{text:?}: {e}");
        }
        assert!(err("name = 3\n").starts_with("my.toml:1:"));
    }

    #[test]
    fn a_user_map_is_read_top_row_first() {
        let s = Scenario::parse(
            "map = \"\"\"\n#####\n#...B\n#.O.#\n#####\n\"\"\"\nfires = [{ cell = [1, 1], intensity = \"M\" }]\n[params]\nmin_fuel = 0\n",
            "u.toml",
        )
        .unwrap();
        assert_eq!(s.name, "u");
        assert_eq!(s.map.base(), Cell::new(4, 2));
        assert!(!s.map.is_flyable(Cell::new(2, 1)));
        // Forest: (1,2), (2,2), (3,2) and (1,1), (3,1); (2,1) is an obstacle.
        assert_eq!(s.map.total_fuel(), 5 * 6);
    }
}
