//! Fixture `replay`: records a fleet's valid messages, and sends them again
//! into a later run.
//!
//! - `--record FILE`: joins as a reader (the `observer` certificate of a
//!   secure fleet) and writes every Move and Telemetry of UAV `--uav` it
//!   hears, one `KEY HEX` line each, until the run's last frame.
//! - `--replay FILE`: joins with UAV `--uav`'s own certificate (a replay
//!   by anyone else is denied by the access control anyway) and, on each
//!   new frame of tick t, sends again every recorded message of ticks
//!   t - WINDOW .. t - 1: valid, signed by the right identity, and stale.
//!
//! The protocol is idempotent by tick: the world takes one Move per UAV
//! for the tick it is at, the base the newest telemetry, so the test
//! asserts that the run with the replay is `launch sim`'s run.
//!
//! A plain Zenoh program, not a fleet core: it sends recorded bytes again
//! on their recorded keys, which the fleet's typed shell never would.

use clap::Parser;
use fleet_runtime::net::config::Identity;
use fleet_runtime::net::keys;
use fleet_tests::fixture::{self, Fixture, FleetArgs, Puts};
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::WorldTick;
use messages::{Tick, UavId, decode};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// How many ticks back a frame's replay reaches.
const WINDOW: u32 = 20;

#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    fleet: FleetArgs,
    /// The UAV whose messages are recorded or replayed.
    #[arg(long, default_value_t = 1)]
    uav: u16,
    #[arg(long, conflicts_with = "replay")]
    record: Option<PathBuf>,
    #[arg(long)]
    replay: Option<PathBuf>,
}

#[derive(Debug)]
struct Replay {
    run: String,
    uav: UavId,
    /// Recording: the file written. Replaying: `None`.
    out: Option<std::io::BufWriter<std::fs::File>>,
    /// Replaying: (tick, key, bytes), in recorded order.
    recorded: Vec<(u32, String, Vec<u8>)>,
    last: Option<Tick>,
    count: u64,
}

fn tick_of(key: &str, bytes: &[u8]) -> Option<u32> {
    if key.ends_with("/move") {
        decode::<Move>(bytes).ok().map(|m| m.tick.0)
    } else {
        decode::<Telemetry>(bytes).ok().map(|t| t.tick.0)
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    (0..s.len())
        .step_by(2)
        .map(|i| s.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok()))
        .collect()
}

impl Fixture for Replay {
    const NAME: &'static str = "replay";

    /// The keys it listens to besides frames: UAV `--uav`'s stream when
    /// recording.
    fn subscriptions(&self) -> Vec<String> {
        let mut v = Vec::new();
        if self.out.is_some() {
            v.push(keys::moves(&self.run, self.uav));
            v.push(keys::telemetry(&self.run, self.uav));
        }
        v
    }

    /// Flushes the recording; how many it recorded or sent.
    fn summary(&mut self) -> String {
        if let Some(w) = self.out.as_mut() {
            let _ = w.flush();
        }
        format!(r#"{{"kind":"replay","count":{}}}"#, self.count)
    }

    /// Replaying: what it sends again on frame `f`, once per new tick.
    fn on_frame(&mut self, f: &WorldTick, out: &mut Puts) {
        if self.out.is_some() || self.last.is_some_and(|t| t >= f.tick) {
            return;
        }
        self.last = Some(f.tick);
        let t = f.tick.0;
        for (at, k, b) in &self.recorded {
            if *at < t && at + WINDOW >= t {
                out.push((k.clone(), b.clone()));
                self.count += 1;
            }
        }
    }

    /// Recording: writes a sample of UAV `--uav`'s stream that decodes.
    fn on_sample(&mut self, key: &str, bytes: &[u8]) {
        if let (Some(w), Some(_)) = (self.out.as_mut(), tick_of(key, bytes)) {
            let _ = writeln!(w, "{key} {}", hex(bytes));
            self.count += 1;
        }
    }
}

fn main() -> ExitCode {
    fleet_runtime::shell::init_logging();
    let a = Args::parse();
    let uav = UavId(a.uav);
    let (role, out, recorded) = match (&a.record, &a.replay) {
        (Some(p), None) => match std::fs::File::create(p) {
            Ok(f) => (
                fleet_runtime::net::acl::Role::Observer,
                Some(std::io::BufWriter::new(f)),
                Vec::new(),
            ),
            Err(e) => {
                eprintln!("replay: {}: {e}", p.display());
                return ExitCode::from(2);
            }
        },
        (None, Some(p)) => {
            let text = match std::fs::read_to_string(p) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("replay: {}: {e}", p.display());
                    return ExitCode::from(2);
                }
            };
            let mut v = Vec::new();
            for line in text.lines() {
                let Some((k, h)) = line.split_once(' ') else {
                    continue;
                };
                let Some(b) = unhex(h) else { continue };
                if let Some(t) = tick_of(k, &b) {
                    v.push((t, k.to_string(), b));
                }
            }
            (fleet_runtime::net::acl::Role::Uav(uav), None, v)
        }
        _ => {
            eprintln!("replay: give --record FILE or --replay FILE");
            return ExitCode::from(2);
        }
    };
    let f = &a.fleet;
    let node = Replay {
        run: f.run.clone(),
        uav,
        out,
        recorded,
        last: None,
        count: 0,
    };
    let identity = Identity::new(role, &f.run, f.uavs);
    fixture::run(Replay::NAME, fixture::drive(node, f, identity))
}
