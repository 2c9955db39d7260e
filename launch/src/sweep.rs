//! How the minimum fleet size and the fuel left change as the radio links
//! degrade: Table II's experiment repeated for each value of one radio
//! parameter.

use crate::table2::{self, Config, Row};
use anyhow::{Result, bail};
use messages::radio::{Latency, Radio};
use serde::Serialize;
use std::sync::Arc;
use uav_agent::controllers::Controllers;

/// The radio parameter a sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Over {
    /// Loss probability on every link.
    Loss,
    /// Range: no loss within R cells of the base, all lost beyond R + 3.
    Range,
    /// Fixed latency in ticks.
    Latency,
}

/// Width of the range model's ramp in a range sweep, in cells.
pub const RANGE_RAMP: f64 = 3.0;

impl Over {
    /// The x axis of a sweep's plot.
    pub fn axis(self) -> &'static str {
        match self {
            Over::Loss => "loss probability per message",
            Over::Range => "reliable range R (cells; all lost beyond R + 3)",
            Over::Latency => "latency (ticks)",
        }
    }

    /// `base` with this parameter set to `v`.
    pub fn apply(self, base: &Radio, v: f64) -> Result<Radio> {
        let mut r = base.clone();
        match self {
            Over::Loss => r.range.base_loss = v,
            Over::Range => {
                r.range.reliable = Some(v);
                r.range.lost = Some(v + RANGE_RAMP);
            }
            Over::Latency => {
                let max = messages::radio::MAX_DELAY;
                if v < 0.0 || v.fract() != 0.0 || v > f64::from(max) {
                    bail!("a latency sweep takes whole numbers of ticks up to {max}, not {v}");
                }
                r.latency = Latency {
                    fixed: v as u32,
                    jitter: r.latency.jitter,
                };
            }
        }
        r.validate()?;
        Ok(r)
    }
}

/// One point of the sweep: the value and the table at it.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub over: Over,
    pub value: f64,
    pub rows: Vec<Row>,
}

/// Runs the table for each value.
pub fn run(
    cfg: &Config,
    over: Over,
    values: &[f64],
    controllers: &Arc<Controllers>,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<Point>, u64)> {
    let base = cfg.radio.clone().unwrap_or_else(Radio::perfect);
    let mut points = Vec::new();
    let mut uav_ticks = 0;
    for &v in values {
        let c = Config {
            radio: Some(over.apply(&base, v)?),
            ..cfg.clone()
        };
        let (rows, t) = table2::run(&c, controllers, progress)?;
        uav_ticks += t;
        points.push(Point {
            over,
            value: v,
            rows,
        });
    }
    Ok((points, uav_ticks))
}

/// The sweep as Markdown: one line per value, scenario and mode.
pub fn markdown(points: &[Point]) -> String {
    let mut s = String::from(
        "| radio | scenario | mode | min N (sd) | time s | fuel | no success |\n|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        let label = match p.over {
            Over::Loss => format!("loss {:.2}", p.value),
            Over::Range => format!("range {}-{}", p.value, p.value + RANGE_RAMP),
            Over::Latency => format!("latency {}", p.value),
        };
        for r in &p.rows {
            let (n, t, f) = r.means_shown();
            s.push_str(&format!(
                "| {label} | {} | {} | {n} | {t} | {f} | {} |\n",
                r.scenario, r.mode, r.no_success
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_parameter_lands_where_it_should() {
        let base = Radio::perfect();
        assert_eq!(Over::Loss.apply(&base, 0.3).unwrap().range.base_loss, 0.3);
        let r = Over::Range.apply(&base, 4.0).unwrap();
        assert_eq!((r.range.reliable, r.range.lost), (Some(4.0), Some(7.0)));
        assert_eq!(Over::Latency.apply(&base, 2.0).unwrap().latency.fixed, 2);
        assert!(Over::Latency.apply(&base, 1.5).is_err());
        assert!(Over::Loss.apply(&base, 1.5).is_err());
        // A latency past the bound is refused as given, not as a wrapped u32.
        let e = Over::Latency.apply(&base, 1e12).unwrap_err().to_string();
        assert!(e.ends_with("up to 1000, not 1000000000000"), "{e}");
    }
}
