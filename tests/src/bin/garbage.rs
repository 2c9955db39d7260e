//! Fixture `garbage`: a peer that joins a fleet and misbehaves on every key.
//!
//! On each new tick frame it sees (up to `--until-tick`), it publishes:
//! - malformed bytes (empty, random-looking, a valid prefix with trailing
//!   bytes) on the frame keys and on every UAV's part of the frame, goal,
//!   drop, move and telemetry keys;
//! - three illegal Moves per UAV slot: a jump (never one of Definition 7's
//!   moves) for the frame's tick, a Move claiming another UAV, and a Move
//!   for a tick far in the future (always refused as the wrong tick, so at
//!   least these are counted as faults however late the fixture is).
//!
//! It sends no *valid* forged message by default: a forged but legal Move
//! or Goal cannot be told from the real one without authentication, and the
//! test checks that the run's trace is unchanged. With `--forge` it sends
//! only well-formed forgeries instead, on each frame: a Move for UAV 2, a
//! Goal (the base cell) and DropWater off for UAV 0, and a next frame with
//! no fire (whole, and UAV 0's part); a secure fleet's access control must
//! drop them all.
//!
//! It hears the frames its role may read: a UAV's certificate only that
//! UAV's part of each.
//!
//! With `--lie K` it sends, on each frame, other orders as base replica K
//! would: every UAV's Goal of the frame's tick at the base cell, and
//! DropWater off, on replica K's own keys. With replica K's certificate
//! these pass every access control: a drone must count them as
//! divergences and go on with the replica it follows.
//!
//! In a secure fleet it holds one fleet certificate (`--keys DIR --role
//! ROLE`) and runs no access control of its own, as a foreign tool would:
//! what reaches the fleet's processes is then only what their access
//! control lets through from that role.
//!
//! The order matters: it reacts to frames, so it needs the fleet up; it
//! listens on its own port and the fleet's processes connect to it
//! (`launch fleet --connect`). It stops at the run's last frame, or when
//! its stdin closes.
//!
//! A plain Zenoh program, not a fleet core: the fleet's typed shell sends
//! only well-formed messages on their own topics, and none of this is.

use clap::Parser;
use fleet_runtime::net::config::Identity;
use fleet_runtime::net::keys;
use fleet_tests::fixture::{self, Fixture, FleetArgs, Puts};
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_world::Move;
use messages::wire::world_to_all::{UavSense, UavTick, WorldTick};
use messages::{Cell, Tick, UavId, WIRE_VERSION, encode};
use std::process::ExitCode;

#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    fleet: FleetArgs,
    /// Misbehave on frames up to this tick.
    #[arg(long, default_value_t = 100)]
    until_tick: u32,
    /// The fleet certificate it presents (with --keys): world, base, `uav-<i>`, observer.
    #[arg(long, default_value = "observer")]
    role: String,
    /// Send well-formed forgeries instead of garbage (see the module doc).
    #[arg(long)]
    forge: bool,
    /// Send other orders as base replica K instead (see the module doc).
    #[arg(long, value_name = "K", conflicts_with = "forge")]
    lie: Option<u8>,
}

#[derive(Debug)]
struct Garbage {
    run: String,
    uavs: u16,
    until: u32,
    last: Option<Tick>,
    sent: u64,
    forge: bool,
    lie: Option<u8>,
}

impl Fixture for Garbage {
    const NAME: &'static str = "garbage";

    /// What it sends on frame `f`: nothing past `--until-tick`, or on a
    /// frame not newer than the last it misbehaved on.
    fn on_frame(&mut self, f: &WorldTick, out: &mut Puts) {
        if f.tick.0 <= self.until && self.last.is_none_or(|t| t < f.tick) {
            self.last = Some(f.tick);
            if let Some(k) = self.lie {
                self.lie(k, f, out);
            } else if self.forge {
                self.forge(f, out);
            } else {
                self.misbehave(f, out);
            }
        }
    }

    /// How much it sent.
    fn summary(&mut self) -> String {
        format!(r#"{{"kind":"garbage","sent":{}}}"#, self.sent)
    }
}

impl Garbage {
    fn put(&mut self, out: &mut Puts, key: String, bytes: Vec<u8>) {
        self.sent += 1;
        out.push((key, bytes));
    }

    fn forge(&mut self, f: &WorldTick, out: &mut Puts) {
        // UAV 2's state if the frame holds it, else any UAV's (a UAV's
        // certificate hears its own part only).
        let two = f.uavs.iter().find(|s| s.uav == UavId(2));
        if let Some(s) = two.or(f.uavs.first()) {
            let m = Move {
                wire_version: WIRE_VERSION,
                tick: f.tick,
                uav: UavId(2),
                next: s.state,
                dropped: false,
            };
            self.put(out, keys::moves(&self.run, UavId(2)), encode(&m));
        }
        let orders = Orders {
            wire_version: WIRE_VERSION,
            tick: f.tick,
            uav: UavId(0),
            goal: Cell::new(0, 4),
            drop_water: false,
        };
        self.put(out, keys::orders(&self.run, UavId(0), 0), encode(&orders));
        let mut next = f.clone();
        next.tick = Tick(f.tick.0 + 1);
        next.burning.clear();
        self.put(out, keys::tick(&self.run), encode(&next));
        // And UAV 0's part of that next frame.
        if let Some(&s) = f.uavs.first() {
            let part = UavTick {
                wire_version: WIRE_VERSION,
                tick: next.tick,
                sense: UavSense { uav: UavId(0), ..s },
                fleet: self.uavs,
                done: false,
            };
            self.put(out, keys::uav_tick(&self.run, UavId(0)), encode(&part));
        }
    }

    fn lie(&mut self, k: u8, f: &WorldTick, out: &mut Puts) {
        for u in &f.uavs {
            let orders = Orders {
                wire_version: WIRE_VERSION,
                tick: f.tick,
                uav: u.uav,
                goal: Cell::new(0, 4),
                drop_water: false,
            };
            self.put(out, keys::orders(&self.run, u.uav, k), encode(&orders));
        }
    }

    fn misbehave(&mut self, f: &WorldTick, out: &mut Puts) {
        let junk: [Vec<u8>; 3] = [
            Vec::new(),
            vec![0xde, 0xad, 0xbe, 0xef, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f],
            {
                let mut v = encode(f);
                v.extend_from_slice(&[1, 2, 3]);
                v
            },
        ];
        for j in &junk {
            self.put(out, keys::tick(&self.run), j.clone());
            self.put(out, keys::relayed_tick(&self.run), j.clone());
        }
        for i in 0..self.uavs {
            let id = UavId(i);
            for j in &junk {
                self.put(out, keys::orders(&self.run, id, 0), j.clone());
                self.put(out, keys::moves(&self.run, id), j.clone());
                self.put(out, keys::telemetry(&self.run, id), j.clone());
                self.put(out, keys::uav_tick(&self.run, id), j.clone());
            }
            let Some(s) = f.uavs.iter().find(|s| s.uav == id) else {
                continue;
            };
            let mut jump = Move {
                wire_version: WIRE_VERSION,
                tick: f.tick,
                uav: id,
                next: s.state,
                dropped: false,
            };
            let y = if s.state.cell.y >= 5 {
                s.state.cell.y - 3
            } else {
                s.state.cell.y + 3
            };
            jump.next.cell = Cell::new(s.state.cell.x, y);
            let mut other = jump;
            other.uav = UavId((i + 1) % self.uavs.max(1));
            other.tick = Tick(f.tick.0 + 1000);
            let mut future = jump;
            future.tick = Tick(f.tick.0 + 1000);
            for m in [jump, other, future] {
                self.put(out, keys::moves(&self.run, id), encode(&m));
            }
        }
    }
}

fn main() -> ExitCode {
    fleet_runtime::shell::init_logging();
    let a = Args::parse();
    let Some(role) = fleet_runtime::net::acl::Role::parse(&a.role) else {
        eprintln!("garbage: --role {}: not a fleet role", a.role);
        return ExitCode::from(2);
    };
    let f = &a.fleet;
    let node = Garbage {
        run: f.run.clone(),
        uavs: f.uavs,
        until: a.until_tick,
        last: None,
        sent: 0,
        forge: a.forge,
        lie: a.lie,
    };
    let identity = Identity::foreign(role, &f.run, f.uavs);
    fixture::run(Garbage::NAME, fixture::drive(node, f, identity))
}
