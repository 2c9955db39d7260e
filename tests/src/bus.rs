//! The fleet's three node cores wired by an in-memory bus on a virtual
//! clock: the lockstep protocol of DESIGN 6 exactly as the processes run
//! it, with no Zenoh, no threads and no wall clock.
//!
//! What it is for: proving, fast and deterministically, what the fleet
//! promises (a lockstep run equals `launch sim`, with or without the
//! emulated radio) under a network worse than loopback: samples delivered
//! in a shuffled order, duplicated, or dropped at random (Zenoh drops puts
//! silently while a link is down). Every such choice is drawn from a
//! seeded ChaCha8 stream, so a failing case replays.
//!
//! How it works: every process's core gets `Event::Start`, then every
//! token is announced to the watchers whose key expression matches. Each
//! `Command::Publish` becomes one `Event::Sample` per subscriber whose key
//! expression matches, queued; delivery takes no virtual time. When the
//! queue is empty the clock jumps to the earliest timer. A finished core's
//! token goes away, which its watchers are told. The run ends when the world
//! finishes; it fails if nothing is left to happen before that (a stall) or
//! after `max_events`.
//!
//! Who decides: every choice the network makes (which queued sample goes
//! next, and whether a sample reaches a subscriber once, twice or never)
//! is asked of a [`Chooser`]. [`Network`] draws them at random;
//! [`explore`] enumerates them all, depth first, within a bound.

pub mod explore;

use base_station::node::{BaseConfig, BaseLine, BaseNode, RESUME_WAIT, TELEMETRY_WAIT};
use fire_world::node::{FleetResult, WorldConfig, WorldNode};
use launch::sim::Mission;
use messages::node::{Command, Event, Node};
use messages::radio::{DroneLinkReport, LinkModel, RadioReport};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;
use uav_agent::agent::Agent;
use uav_agent::controllers::Controllers;
use uav_agent::node::{UavConfig, UavLine, UavNode};

/// How bad the bus is. The default is a perfect one (in order, once each).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Network {
    /// Seed of the shuffling, duplicating and dropping.
    pub seed: u64,
    /// Deliver the queued samples in a random order, not in sending order.
    pub shuffle: bool,
    /// Probability that a sample is delivered twice.
    pub duplicate: f64,
    /// Probability that a sample is never delivered.
    pub drop: f64,
}

/// One queued delivery: the core it is for, and the event.
pub type Delivery = (usize, Event);

/// What the network does with the samples: the bus asks it at every choice.
pub trait Chooser {
    /// The index in `queue` (more than one long) of the delivery to make
    /// next. The bus hands a core its `Start` before anything else: an index
    /// for a core not `started` yet stands for that core's `Start`.
    fn next(&mut self, queue: &VecDeque<Delivery>, started: &[bool]) -> usize;
    /// How many copies of one published sample reach one subscriber: 0 (it
    /// is dropped), 1 or 2 (it is duplicated).
    fn copies(&mut self) -> u8;
}

impl Network {
    /// The network as a chooser: its draws from the seeded stream.
    pub fn chooser(self) -> RandomNetwork {
        RandomNetwork {
            net: self,
            rng: ChaCha8Rng::seed_from_u64(self.seed),
        }
    }
}

/// [`Network`]'s choices, drawn from one ChaCha8 stream.
#[derive(Debug, Clone)]
pub struct RandomNetwork {
    net: Network,
    rng: ChaCha8Rng,
}

impl Chooser for RandomNetwork {
    fn next(&mut self, queue: &VecDeque<Delivery>, _: &[bool]) -> usize {
        if self.net.shuffle {
            self.rng.random_range(0..queue.len())
        } else {
            0
        }
    }

    fn copies(&mut self) -> u8 {
        if self.net.drop > 0.0 && self.rng.random_bool(self.net.drop) {
            return 0;
        }
        if self.net.duplicate > 0.0 && self.rng.random_bool(self.net.duplicate) {
            2
        } else {
            1
        }
    }
}

/// What a run on the bus gave.
#[derive(Debug, Clone)]
pub struct BusReport {
    pub result: FleetResult,
    /// The world's trace (header line included).
    pub trace: String,
    /// The radio counts, merged from the base and the drones as `launch
    /// fleet` merges them.
    pub radio: Option<RadioReport>,
    /// Every JSON line each core wrote for the supervisor (world, base,
    /// UAV 0..N).
    pub lines: Vec<Vec<String>>,
    /// Events delivered, and samples dropped and duplicated by the network.
    pub events: u64,
    pub dropped: u64,
    pub duplicated: u64,
    /// What the fleet's access control (`messages::net::acl::rights`, applied
    /// here as Zenoh applies it) would refuse: puts, subscriptions, tokens
    /// and liveliness watches outside a core's role. 0 for the fleet's
    /// own cores: they keep to the table.
    pub denied: u64,
}

/// Why a run on the bus did not end.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    #[error("stalled at {at_ms} ms (virtual): no message and no timer left before the run's end")]
    Stalled { at_ms: u128 },
    #[error("no end after {0} events")]
    TooLong(u64),
}

/// Does key expression `expr` (`*` one segment, `**` the rest) match `key`?
pub fn matches(expr: &str, key: &str) -> bool {
    let mut e = expr.split('/');
    let mut k = key.split('/');
    loop {
        match (e.next(), k.next()) {
            (Some("**"), _) => return true,
            (Some(a), Some(b)) if a == "*" || a == b => {}
            (None, None) => return true,
            _ => return false,
        }
    }
}

/// The cores of one fleet, in the order world, base, UAV 0..N.
fn cores(m: &Mission, run: &str, controllers: &Arc<Controllers>) -> Vec<Box<dyn Node>> {
    let radio = m.radio.as_ref().map(|r| r.resolved(m.seed));
    let link = radio.as_ref().map(|r| LinkModel {
        radio: r.clone(),
        seed: r.seed_for(m.seed),
        base: m.scenario.map.base(),
    });
    let mut w = WorldConfig::new(run, m.scenario.clone(), m.uavs, m.seed);
    w.mode = m.mode.name().to_string();
    w.controller = controllers.kind().flag();
    w.trace = true;
    w.progress_every = 0;
    w.radio = radio;
    let b = BaseConfig {
        run: run.to_string(),
        map: m.scenario.map.clone(),
        mode: m.mode,
        uavs: m.uavs,
        resume_wait: RESUME_WAIT,
        radio: link.clone(),
        telemetry_wait: TELEMETRY_WAIT,
        world_wait: base_station::node::WORLD_WAIT,
    };
    let mut v: Vec<Box<dyn Node>> = vec![Box::new(WorldNode::new(w)), Box::new(BaseNode::new(b))];
    for i in messages::UavId::fleet(m.uavs) {
        let mut c = UavConfig::new(run, i);
        c.radio = link.clone();
        v.push(Box::new(UavNode::new(
            c,
            Agent::new(Arc::clone(controllers)),
        )));
    }
    v
}

/// Runs mission `m` (its scenario, size, mode, seed and radio) on the bus.
pub fn run(
    m: &Mission,
    controllers: &Arc<Controllers>,
    net: Network,
    max_events: u64,
) -> Result<BusReport, BusError> {
    run_with(m, controllers, &mut net.chooser(), max_events)
}

/// Runs mission `m` on the bus with `choose` making the network's choices.
pub fn run_with(
    m: &Mission,
    controllers: &Arc<Controllers>,
    choose: &mut dyn Chooser,
    max_events: u64,
) -> Result<BusReport, BusError> {
    let run = "bus";
    let mut nodes = cores(m, run, controllers);
    let n = nodes.len();
    let subs: Vec<Vec<String>> = nodes.iter().map(|c| c.subscriptions()).collect();
    let watch: Vec<String> = nodes.iter().map(|c| c.liveliness()).collect();
    let tokens: Vec<String> = nodes.iter().map(|c| c.token()).collect();
    // The cores' roles, in `cores`' order, and what each may do.
    let rights: Vec<messages::net::acl::Rights> = (0..n)
        .map(|i| {
            let role = match i {
                0 => messages::net::acl::Role::World,
                1 => messages::net::acl::Role::Base,
                _ => messages::net::acl::Role::Uav(messages::UavId((i - 2) as u8)),
            };
            messages::net::acl::rights(role, run)
        })
        .collect();
    let within = |exprs: &[String], key: &str| exprs.iter().any(|e| e == key || matches(e, key));
    let mut denied = 0u64;
    for (i, r) in rights.iter().enumerate() {
        denied += subs[i].iter().filter(|s| !within(&r.subscribe, s)).count() as u64;
        denied += u64::from(!within(&r.token, &tokens[i]));
        denied += u64::from(!within(&r.liveliness, &watch[i]));
    }
    let mut queue: VecDeque<Delivery> = VecDeque::new();
    let mut timers: Vec<Option<Duration>> = vec![None; n];
    let mut done = vec![false; n];
    let mut started = vec![false; n];
    let mut stdout: Vec<Vec<String>> = vec![Vec::new(); n];
    let mut trace = String::new();
    let mut now = Duration::ZERO;
    let (mut events, mut dropped, mut duplicated) = (0u64, 0u64, 0u64);
    let mut out = Vec::new();
    let mut pending: Vec<(usize, Event)> = (0..n).map(|i| (i, Event::Start)).collect();
    // After every Start, each token reaches every watcher (Zenoh's history).
    for (i, t) in tokens.iter().enumerate() {
        for (j, w) in watch.iter().enumerate() {
            if i != j && matches(w, t) {
                pending.push((
                    j,
                    Event::Liveliness {
                        key: t.clone(),
                        present: true,
                    },
                ));
            }
        }
    }
    queue.extend(pending);
    loop {
        if done[0] {
            break;
        }
        if events >= max_events {
            return Err(BusError::TooLong(events));
        }
        let next = if queue.len() > 1 {
            let mut k = choose.next(&queue, &started);
            // A shell hands its core Start before anything else: a core
            // not started yet gets its Start first, whatever was drawn.
            let target = queue[k].0;
            if !started[target] {
                k = queue
                    .iter()
                    .position(|(j, e)| *j == target && matches!(e, Event::Start))
                    .expect("a core not started has its Start queued");
            }
            queue.remove(k)
        } else {
            queue.pop_front()
        };
        let (i, ev) = match next {
            Some(x) => x,
            None => {
                let Some((i, at)) = timers
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !done[*i])
                    .filter_map(|(i, t)| t.map(|t| (i, t)))
                    .min_by_key(|&(i, t)| (t, i))
                else {
                    return Err(BusError::Stalled {
                        at_ms: now.as_millis(),
                    });
                };
                now = now.max(at);
                timers[i] = None;
                (i, Event::Timer)
            }
        };
        if done[i] {
            continue;
        }
        if matches!(ev, Event::Start) {
            started[i] = true;
        }
        events += 1;
        nodes[i].on_event(now, ev, &mut out);
        for c in out.drain(..) {
            match c {
                Command::Publish { key, bytes } => {
                    if !within(&rights[i].put, &key) {
                        denied += 1;
                        continue;
                    }
                    for (j, s) in subs.iter().enumerate() {
                        if j == i || done[j] || !s.iter().any(|e| matches(e, &key)) {
                            continue;
                        }
                        let copies = choose.copies();
                        dropped += u64::from(copies == 0);
                        duplicated += u64::from(copies > 1);
                        for _ in 0..copies {
                            queue.push_back((
                                j,
                                Event::Sample {
                                    key: key.clone(),
                                    bytes: bytes.clone(),
                                },
                            ));
                        }
                    }
                }
                Command::SetTimer { at } => timers[i] = Some(at),
                Command::Stdout(line) => stdout[i].push(line),
                Command::Trace(text) => trace.push_str(&text),
                // The bus's world keeps no log.
                Command::Append { .. } => {}
                Command::Finish => {
                    done[i] = true;
                    for (j, w) in watch.iter().enumerate() {
                        if j != i && !done[j] && matches(w, &tokens[i]) {
                            queue.push_back((
                                j,
                                Event::Liveliness {
                                    key: tokens[i].clone(),
                                    present: false,
                                },
                            ));
                        }
                    }
                }
            }
        }
    }
    let result = stdout[0]
        .iter()
        .find_map(|l| match serde_json::from_str(l) {
            Ok(fire_world::node::WorldLine::Result(r)) => Some(*r),
            _ => None,
        })
        .ok_or(BusError::Stalled {
            at_ms: now.as_millis(),
        })?;
    let radio = m.radio.as_ref().map(|r| {
        let up = stdout[1]
            .iter()
            .find_map(|l| match serde_json::from_str(l) {
                Ok(BaseLine::Done { radio_up, .. }) => radio_up,
                _ => None,
            });
        let downs: Vec<(u8, DroneLinkReport)> = stdout[2..]
            .iter()
            .flatten()
            .filter_map(|l| serde_json::from_str::<UavLine>(l).ok())
            .filter_map(|u| u.radio.map(|r| (u.uav, r)))
            .collect();
        launch::fleet::radio_merge::merge_radio(m.uavs, r.stale_after(), up.as_deref(), &downs)
    });
    if let Some(r) = &radio {
        fire_world::trace::radio_line(r, &mut trace);
    }
    Ok(BusReport {
        result,
        trace,
        radio,
        lines: stdout,
        events,
        dropped,
        duplicated,
        denied,
    })
}

#[cfg(test)]
mod tests;
