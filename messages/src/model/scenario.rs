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
//!
//! A scenario needs at least one fire, and its map at least one forest cell.
//! Its name (the file's stem when there is no `name` key) may not be a
//! shipped scenario's unless it is that scenario, and may hold no control
//! character or path separator: traces carry it, and replays resolve it.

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

/// The largest input file read (a scenario, radio settings, a plan, a
/// fault schedule): far above any real one, so that a wrong path
/// (`/dev/zero`, a disk image) is refused instead of filling memory.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads a text file a user names (a scenario, radio settings, a plan, a
/// fault schedule), refusing one larger than [`MAX_INPUT_BYTES`]. The error
/// does not name the file: callers prefix its path.
pub fn read_input(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::new(
            ErrorKind::FileTooLarge,
            format!(
                "larger than {} MiB: not an input file",
                MAX_INPUT_BYTES >> 20
            ),
        ));
    }
    String::from_utf8(bytes)
        .map_err(|_| Error::new(ErrorKind::InvalidData, "not a text file (invalid UTF-8)"))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<toml::Spanned<String>>,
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
    // Not `[i64; 2]`: serde reads the first two numbers of a longer array
    // and ignores the rest.
    cell: Vec<i64>,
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
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub p_fail: Option<f64>,
    /// Ticks a failed UAV stays landed (default: the scenario's).
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub stop_ticks: Option<u32>,
    /// The run ends at this state at the latest (default: the scenario's).
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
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
            // No tick to play: a run that ends before it starts.
            if k == 0 {
                return Err("--max-ticks must be at least 1".into());
            }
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
        // What looks like a path is read as one, so that a missing file is
        // said to be missing, not taken for a name.
        let a_path = name_or_path.contains(['/', '\\']) || name_or_path.ends_with(".toml");
        if !path.exists() && !a_path {
            return Err(ScenarioError::Unknown(name_or_path.to_string()));
        }
        Self::from_file(path)
    }

    /// A shipped scenario by name, `None` if there is none of that name.
    pub fn builtin(name: &str) -> Option<Result<Scenario, ScenarioError>> {
        BUILTIN
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(n, text)| Self::parse_text(text, &format!("<builtin {n}>")))
    }

    /// Every shipped scenario, in order.
    pub fn all_builtin() -> Vec<Scenario> {
        BUILTIN
            .iter()
            .map(|(n, t)| Self::parse_text(t, n).expect("shipped scenarios are valid (tested)"))
            .collect()
    }

    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = read_input(path).map_err(|error| ScenarioError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates scenario text; `origin` names it in errors.
    /// Text that is not a shipped scenario may not take a shipped one's name:
    /// traces name their scenario, and `launch replay` re-runs the shipped
    /// one of that name.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let (s, name_line) = Self::parse_any(text, origin)?;
        if let Some((n, builtin)) = BUILTIN
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(&s.name))
        {
            let b = Self::parse_text(builtin, n).expect("shipped scenarios are valid (tested)");
            if (&b.map, &b.fires, &b.params) != (&s.map, &s.fires, &s.params) {
                return Err(ScenarioError::Invalid {
                    origin: origin.to_string(),
                    line: name_line,
                    message: format!(
                        "name '{}' is the shipped scenario {n}'s, but this is another scenario: give it a name of its own",
                        s.name
                    ),
                });
            }
        }
        Ok(s)
    }

    /// [`Scenario::parse`] for the shipped scenarios themselves.
    fn parse_text(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Self::parse_any(text, origin).map(|(s, _)| s)
    }

    /// The scenario in `text`, and the line of its name (1 when it has no
    /// `name` key), with every check but the one of shipped names.
    fn parse_any(text: &str, origin: &str) -> Result<(Scenario, usize), ScenarioError> {
        if text.trim().is_empty() {
            return Err(ScenarioError::Invalid {
                origin: origin.to_string(),
                line: 1,
                message: "the file is empty: a scenario needs at least `fires = [...]`".into(),
            });
        }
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
        let map_at = raw.map.as_ref().map_or(0, |m| m.span().start);
        if map.forest_cells().next().is_none() {
            return Err(invalid(
                map_at,
                "the map has no forest cells ('.'): nothing can burn".into(),
            ));
        }
        let fires = Self::parse_fires(&raw.fires, &map, invalid)?;
        let (params, p_at) = raw
            .params
            .as_ref()
            .map_or((Params::default(), 0), |p| (*p.get_ref(), p.span().start));
        Self::check_params(&params, &map).map_err(|message| invalid(p_at, message))?;
        if fires.is_empty() {
            return Err(invalid(
                0,
                "no fires: a scenario needs at least one, e.g. fires = [{ cell = [2, 2], intensity = \"M\" }]"
                    .into(),
            ));
        }
        let (name, name_at) = match raw.name {
            Some(n) => {
                let at = n.span().start;
                (n.into_inner(), at)
            }
            None => (
                Path::new(origin)
                    .file_stem()
                    .map_or_else(|| origin.to_string(), |s| s.to_string_lossy().into_owned()),
                0,
            ),
        };
        Self::check_name(&name).map_err(|message| invalid(name_at, message))?;
        let scenario = Scenario {
            name,
            description: raw.description,
            map,
            fires,
            params,
        };
        Ok((scenario, line_of(text, name_at)))
    }

    /// Why `name` cannot name a scenario, if it cannot: it goes into trace
    /// headers and one-line outputs, and is resolved again as a shipped
    /// name or a path.
    fn check_name(name: &str) -> Result<(), String> {
        if name.trim().is_empty() {
            return Err("name is empty".into());
        }
        if name
            .chars()
            .any(|c| c.is_control() || c == '/' || c == '\\')
        {
            return Err(format!(
                "name \"{}\" contains a control character or a path separator",
                name.escape_debug()
            ));
        }
        Ok(())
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
            let [x, y] = f.get_ref().cell[..] else {
                return Err(invalid(
                    at,
                    format!("fire cell {:?} is not two numbers [x, y]", f.get_ref().cell),
                ));
            };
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
        // A path that is not there is a missing file, not a name.
        for missing in ["/no/such/map.toml", "no-such-map.toml"] {
            let e = Scenario::load(missing).unwrap_err().to_string();
            assert!(e.starts_with(&format!("{missing}: ")), "{e}");
            assert!(e.contains("No such file"), "{e}");
        }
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
    fn a_file_larger_than_the_input_cap_is_refused_in_one_line() {
        let e = Scenario::from_file(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "/dev/zero: larger than 16 MiB: not an input file");
        // Said once by a printer of error chains too.
        let e = Scenario::from_file(Path::new("/dev/zero")).unwrap_err();
        assert!(std::error::Error::source(&e).is_none());
        let e = read_input(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
        // Up to the cap a file is read whole.
        let path = std::env::temp_dir().join(format!("cap-{}.toml", std::process::id()));
        std::fs::write(&path, "x".repeat(MAX_INPUT_BYTES as usize)).unwrap();
        let read = read_input(&path).map(|t| t.len());
        std::fs::write(&path, [0xff, 0xfe]).unwrap();
        let binary = read_input(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(read.unwrap(), MAX_INPUT_BYTES as usize);
        assert!(binary.contains("not a text file"), "{binary}");
    }

    #[test]
    fn a_scenario_needs_a_fire_and_a_forest() {
        let cases = [
            ("", "my.toml:1: the file is empty"),
            ("\n  \n", "my.toml:1: the file is empty"),
            ("# only a comment\n", "my.toml:1: no fires"),
            ("name = \"x\"\nfires = []\n", "my.toml:1: no fires"),
            (
                "name = \"x\"\nmap = \"\"\"\n####\n#OO#\nB#O#\n####\n\"\"\"\n[params]\nmin_fuel = 0\n",
                "my.toml:2: the map has no forest cells",
            ),
        ];
        for (text, says) in cases {
            let e = err(text);
            assert!(e.starts_with(says), "{text:?}: {e}");
        }
    }

    #[test]
    fn a_fire_cell_is_exactly_two_numbers() {
        for cell in ["[5, 6, 1]", "[5]", "[]"] {
            let e = err(&format!(
                "fires = [{{ cell = {cell}, intensity = \"M\" }}]\n"
            ));
            assert!(e.contains("is not two numbers [x, y]"), "{cell}: {e}");
            assert!(e.starts_with("my.toml:1:"), "{e}");
        }
    }

    #[test]
    fn a_file_may_take_a_shipped_name_only_for_that_scenario() {
        let (_, s2) = BUILTIN[1];
        // The shipped file itself, read as a file, is fine.
        assert_eq!(Scenario::parse(s2, "scenarios/S2.toml").unwrap().name, "S2");
        // Another scenario under a shipped name, given or from the stem, is not.
        let other = s2.replacen("cell = [2, 4]", "cell = [2, 2]", 1);
        let e = err(&other);
        assert!(
            e.starts_with("my.toml:1: name 'S2' is the shipped scenario S2's"),
            "{e}"
        );
        let e = err(&other.replacen("name = \"S2\"", "name = \"s1\"", 1));
        assert!(e.contains("name 's1' is the shipped scenario S1's"), "{e}");
        let unnamed = other.replacen("name = \"S2\"", "", 1);
        let e = Scenario::parse(&unnamed, "dir/S4.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("name 'S4' is the shipped scenario S4's"), "{e}");
        // Under a name of its own it is.
        let mine = other.replacen("name = \"S2\"", "name = \"mine\"", 1);
        assert_eq!(Scenario::parse(&mine, "my.toml").unwrap().name, "mine");
    }

    #[test]
    fn names_that_break_a_line_or_a_path_are_refused() {
        let fire = "fires = [{ cell = [2, 2], intensity = \"M\" }]\n";
        for name in ["", "  ", "a/b", "a\\\\b", "a\\nb", "a\\u0007b"] {
            let e = err(&format!("name = \"{name}\"\n{fire}"));
            assert!(e.starts_with("my.toml:1: name "), "{name:?}: {e}");
            assert!(!e.contains('\n'), "{name:?}: {e}");
        }
        let e = Scenario::parse(fire, "dir/a\u{1b}b.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("control character"), "{e}");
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
