//! Which mission to run, as flags: the part of the command line that
//! `launch sim`, `launch fleet`, `launch table2` and `launch sweep` share,
//! so that the same flags give the same run everywhere.

use crate::sim::Mission;
use anyhow::{Context, Result};
use base_station::Mode;
use messages::Scenario;
use messages::radio::{Latency, Outage, Radio, RadioReport, Ways};
use std::path::PathBuf;
use std::sync::Arc;
use uav_agent::controllers::{ControllerKind, Controllers};

/// The flags of one mission (`launch sim`, `launch fleet`).
#[derive(Debug, Clone, clap::Args)]
pub struct MissionArgs {
    /// S1..S6, or a path to a scenario .toml file.
    #[arg(long, default_value = "S1")]
    pub scenario: String,
    /// Number of UAVs (0..=1024; the fleet needs at least 1).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(0..=i64::from(messages::UavId::MAX_FLEET)))]
    pub uavs: u16,
    #[arg(long, value_enum, default_value_t = Mode::Sync)]
    pub mode: Mode,
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub overrides: messages::Overrides,
    #[arg(long, value_enum, default_value_t = ControllerKind::Whole)]
    pub controller: ControllerKind,
    /// Base replicas (base-0..base-K-1): each hears the same frames and
    /// telemetry and sends the same orders; a drone acts on the first to
    /// arrive, so any K-1 may die (docs/fleet.md).
    #[arg(long, value_name = "K", default_value_t = 1,
          value_parser = clap::value_parser!(u8).range(1..=i64::from(fleet_runtime::net::acl::MAX_BASES)))]
    pub bases: u8,
    #[command(flatten)]
    pub radio: RadioArgs,
    #[command(flatten)]
    pub cache: uav_agent::cache::CacheArgs,
}

impl MissionArgs {
    /// The mission these flags describe: the scenario loaded, its
    /// parameters overridden and checked, the radio read.
    pub fn mission(&self) -> Result<Mission> {
        let s = load_scenario(&self.scenario)?
            .with_overrides(&self.overrides)
            .map_err(anyhow::Error::msg)?;
        let mut m = Mission::new(s, self.uavs, self.mode, self.seed);
        m.radio = self.radio.radio()?;
        // An outage of a drone the fleet does not have would change nothing.
        let outage_of = |r: &Radio| {
            r.outages
                .iter()
                .find_map(|o| o.uav.filter(|&u| u >= self.uavs))
        };
        if let Some(u) = m.radio.as_ref().and_then(outage_of) {
            anyhow::bail!("radio: an outage of UAV {u}, in a fleet of {}", self.uavs);
        }
        m.bases = self.bases;
        Ok(m)
    }
}

/// Emulated radio links between the base and each drone.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RadioArgs {
    /// Radio settings from a TOML file (see docs/radio.md); the flags below
    /// override its values.
    #[arg(long, value_name = "FILE.toml")]
    pub radio: Option<PathBuf>,
    /// Range model: no loss within R0 cells of the base, all lost beyond R1.
    #[arg(long, value_name = "R0,R1", value_parser = pair::<f64>)]
    pub radio_range: Option<(f64, f64)>,
    /// Loss probability on every link, in range or not.
    #[arg(long, value_name = "P")]
    pub radio_loss: Option<f64>,
    /// Latency in ticks: fixed plus a uniform jitter.
    #[arg(long, value_name = "FIXED,JITTER", value_parser = pair::<u32>)]
    pub radio_latency: Option<(u32, u32)>,
    /// An outage from tick A to tick B (inclusive), of every link or of one
    /// drone's (A-B:UAV); repeatable.
    #[arg(long, value_name = "A-B[:UAV]", value_parser = outage)]
    pub radio_outage: Vec<Outage>,
    /// At most N messages per link, direction and tick.
    #[arg(long, value_name = "N")]
    pub radio_per_tick: Option<u32>,
    /// Seed of the radio's draws (default: the run's seed).
    #[arg(long)]
    pub radio_seed: Option<u64>,
}

/// `A,B`: two numbers (`--radio-range`, `--radio-latency`).
pub fn pair<T: std::str::FromStr>(s: &str) -> Result<(T, T), String>
where
    T::Err: std::fmt::Display,
{
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        // Which number is wrong, and why (not a number, or too large).
        [a, b] => match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            (Err(e), _) => Err(format!("'{a}': {e}")),
            (_, Err(e)) => Err(format!("'{b}': {e}")),
        },
        _ => Err("expected two numbers separated by a comma".into()),
    }
}

/// `A-B` or `A-B:UAV` (`--radio-outage`): both ways of every link, or of
/// one drone's.
pub fn outage(s: &str) -> Result<Outage, String> {
    let (span, uav) = match s.split_once(':') {
        Some((a, u)) => (
            a,
            Some(
                u.trim()
                    .parse::<u16>()
                    .map_err(|_| format!("'{u}' is not a UAV id"))?,
            ),
        ),
        None => (s, None),
    };
    let Some((a, b)) = span.split_once('-') else {
        return Err("expected A-B or A-B:UAV, e.g. 200-260".into());
    };
    match (a.trim().parse(), b.trim().parse()) {
        (Ok(from), Ok(to)) => Ok(Outage {
            from,
            to,
            uav,
            ways: Ways::Both,
        }),
        _ => Err("ticks must be whole numbers".into()),
    }
}

impl RadioArgs {
    /// The radio these flags describe, or none when no flag was given.
    pub fn radio(&self) -> Result<Option<Radio>> {
        let any = self.radio.is_some()
            || self.radio_range.is_some()
            || self.radio_loss.is_some()
            || self.radio_latency.is_some()
            || !self.radio_outage.is_empty()
            || self.radio_per_tick.is_some()
            || self.radio_seed.is_some();
        if !any {
            return Ok(None);
        }
        let mut r = match &self.radio {
            Some(p) => Radio::load(p)?,
            None => Radio::perfect(),
        };
        if let Some((r0, r1)) = self.radio_range {
            r.range.reliable = Some(r0);
            r.range.lost = Some(r1);
        }
        if let Some(p) = self.radio_loss {
            r.range.base_loss = p;
        }
        if let Some((fixed, jitter)) = self.radio_latency {
            r.latency = Latency { fixed, jitter };
        }
        r.outages.extend(&self.radio_outage);
        if let Some(n) = self.radio_per_tick {
            r.per_tick = Some(n);
        }
        if let Some(seed) = self.radio_seed {
            r.seed = Some(seed);
        }
        r.validate()?;
        Ok(Some(r))
    }
}

/// A shipped scenario by name, or a scenario file.
pub fn load_scenario(name: &str) -> Result<Scenario> {
    Ok(Scenario::load(name)?)
}

/// The controllers of a family for a map, from the cache or synthesized.
pub fn controllers(
    map: &messages::Map,
    kind: ControllerKind,
    cache: &uav_agent::cache::CacheArgs,
) -> Result<Arc<Controllers>> {
    crate::synthesis::controllers(map, kind, cache)
        .with_context(|| format!("synthesizing the {} controllers", kind.flag()))
}

/// One line of a run's radio counts, for people.
pub fn radio_summary(r: &RadioReport) -> String {
    let (sent, lost, late, stale) = r.links.iter().fold((0, 0, 0, 0), |acc, l| {
        (
            acc.0 + l.down.sent + l.up.sent,
            acc.1 + l.down.lost + l.up.lost,
            acc.2 + l.down.late + l.up.late,
            acc.3 + l.stale_ticks,
        )
    });
    format!(
        "radio: {sent} messages sent, {lost} lost, {late} late; {stale} UAV-ticks on a goal older than {} ticks",
        r.stale_after
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        radio: RadioArgs,
    }

    fn parse(extra: &[&str]) -> Result<RadioArgs, clap::Error> {
        let argv = std::iter::once("radio").chain(extra.iter().copied());
        <Wrap as clap::Parser>::try_parse_from(argv).map(|w| w.radio)
    }

    #[test]
    fn radio_flags_parse_into_the_radio_they_name() {
        let a = parse(&[
            "--radio-range",
            "3, 7",
            "--radio-latency",
            "1,2",
            "--radio-outage",
            "200-260",
            "--radio-outage",
            "5-6:1",
        ])
        .unwrap();
        let r = a.radio().unwrap().expect("a radio");
        assert_eq!((r.range.reliable, r.range.lost), (Some(3.0), Some(7.0)));
        assert_eq!(
            r.latency,
            Latency {
                fixed: 1,
                jitter: 2
            }
        );
        assert_eq!(
            r.outages,
            vec![
                Outage {
                    from: 200,
                    to: 260,
                    uav: None,
                    ways: Ways::Both
                },
                Outage {
                    from: 5,
                    to: 6,
                    uav: Some(1),
                    ways: Ways::Both
                },
            ]
        );
        assert!(parse(&[]).unwrap().radio().unwrap().is_none());
    }

    #[test]
    fn bad_radio_values_are_refused_by_the_parser_with_the_reason() {
        let e = |v: &[&str]| parse(v).expect_err("refused").to_string();
        assert!(e(&["--radio-range", "3"]).contains("separated by a comma"));
        assert!(e(&["--radio-range", "3,x"]).contains("'x': invalid float literal"));
        assert!(e(&["--radio-latency", "1.5,2"]).contains("'1.5': invalid digit"));
        // Too large says so, not that it is no number.
        assert!(
            e(&["--radio-latency", "4294967296,0"])
                .contains("'4294967296': number too large to fit in target type"),
            "{}",
            e(&["--radio-latency", "4294967296,0"])
        );
        assert!(e(&["--radio-outage", "200"]).contains("expected A-B or A-B:UAV"));
        assert!(e(&["--radio-outage", "a-b"]).contains("ticks must be whole numbers"));
        assert!(e(&["--radio-outage", "1-2:x"]).contains("'x' is not a UAV id"));
        assert_eq!(
            parse(&["--radio-range", "3"]).unwrap_err().exit_code(),
            2,
            "a usage error"
        );
    }
}
