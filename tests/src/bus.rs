//! The fleet's cores on the product's in-process bus
//! (`messages::node::bus`, driven by `launch::sim::Fleet`) under a network
//! worse than loopback: deliveries in a shuffled order, duplicated, or
//! dropped at random (Zenoh drops puts silently while a link is down).
//! The bus and the cores are exactly those `launch sim` runs; only the
//! [`Chooser`] differs. Every choice is drawn from a seeded ChaCha8
//! stream, so a failing case replays.
//!
//! What it is for: proving, fast and deterministically, what the fleet
//! promises (a lockstep run equals `launch sim`, with or without the
//! emulated radio) under faults; [`explore`] enumerates every choice
//! within a bound.

pub mod explore;

use fire_world::node::FleetResult;
use fleet_runtime::net::acl::{Rights, Role, rights};
use fleet_runtime::net::keys;
use launch::sim::{Fleet, Mission, RUN};
pub use messages::node::bus::{BusError, Chooser, Delivery, Item};
use messages::radio::RadioReport;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::Arc;
use uav_agent::controllers::Controllers;

/// How bad the bus is. The default is a perfect one (in order, once each).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Network {
    /// Seed of the shuffling, duplicating and dropping.
    pub seed: u64,
    /// Deliver the queued messages in a random order, not in sending order.
    pub shuffle: bool,
    /// Probability that a message is delivered twice.
    pub duplicate: f64,
    /// Probability that a message is never delivered.
    pub drop: f64,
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
    /// What the fleet's access control (`fleet_runtime::net::acl::rights`, applied
    /// here as Zenoh applies it) would refuse: puts, subscriptions, tokens
    /// and liveliness watches outside a core's role. 0 for the fleet's
    /// own cores: they keep to the table.
    pub denied: u64,
    /// The bytes each core heard (world, bases, UAV 0..N), as encoded.
    pub heard: Vec<u64>,
    /// Topics a core's wiring says it sends every tick (its publishers
    /// declared ahead) that it never sent in the run, by core.
    pub unsent: Vec<(usize, messages::node::Topic)>,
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

/// The role of the core at index `i` of a [`Fleet`]'s bus of `uavs`
/// drones: by its place, not by the token it declares (which is checked).
fn role(i: usize, uavs: u16) -> Role {
    Role::from(launch::sim::peer_at(i, uavs))
}

/// Runs mission `m` on the bus with `choose` making the network's choices,
/// to the world's end (its last frame re-sent until the drones are gone).
pub fn run_with(
    m: &Mission,
    controllers: &Arc<Controllers>,
    choose: &mut dyn Chooser,
    max_events: u64,
) -> Result<BusReport, BusError> {
    run_with_fixtures(m, controllers, choose, max_events, Vec::new())
}

/// [`run_with`], with fixture cores on the bus after the fleet's own (a
/// replica after the drones is judged by its index as one more replica).
pub fn run_with_fixtures(
    m: &Mission,
    controllers: &Arc<Controllers>,
    choose: &mut dyn Chooser,
    max_events: u64,
    fixtures: Vec<Box<dyn messages::node::Core>>,
) -> Result<BusReport, BusError> {
    let mut m = m.clone();
    m.trace = true;
    let mut fleet = Fleet::with(&m, controllers, fixtures);
    fleet.bus.sent = Some(Default::default());
    fleet.bus.heard = Some(vec![0; fleet.bus.len()]);
    let report = match fleet.run(choose, None, max_events) {
        Ok(r) => r,
        Err(launch::sim::SimError::Bus(e)) => return Err(e),
        // The invariants are judged against the simulator's run instead.
        Err(launch::sim::SimError::Violation(v)) => panic!("an invariant broke on the bus: {v}"),
    };
    while !fleet.bus.is_done(launch::sim::WORLD) {
        if fleet.bus.events >= max_events {
            return Err(BusError::TooLong(fleet.bus.events));
        }
        fleet.bus.step(choose)?;
    }
    let result = fleet
        .world()
        .result()
        .cloned()
        .ok_or(BusError::Stalled { at_ms: 0 })?;
    let bus = &fleet.bus;
    // What the fleet's access control (`fleet_runtime::net::acl::rights`, applied
    // here as Zenoh applies it) would refuse.
    let all: Vec<Rights> = (0..bus.len())
        .map(|i| rights(role(i, m.uavs), RUN))
        .collect();
    let within = |exprs: &[String], key: &str| {
        exprs
            .iter()
            .any(|e| e == key || fleet_runtime::net::acl::covers(e, key))
    };
    let mut denied = 0u64;
    for (i, r) in all.iter().enumerate() {
        let w = bus.host(i).wiring();
        denied += w
            .subs
            .iter()
            .filter(|&&s| !within(&r.subscribe, &keys::of_sub(RUN, s)))
            .count() as u64;
        denied += u64::from(!within(&r.token, &keys::of_peer(RUN, w.token)));
        denied += u64::from(!within(&r.liveliness, &keys::of_watch(RUN, w.watches)));
        denied += w
            .publishes
            .iter()
            .filter(|&&t| !within(&r.put, &keys::of_topic(RUN, t)))
            .count() as u64;
    }
    let sent = bus.sent.clone().unwrap_or_default();
    let unsent = (0..bus.len())
        .flat_map(|i| {
            let sent = &sent;
            bus.host(i)
                .wiring()
                .publishes
                .into_iter()
                .filter(move |&t| !sent.contains(&(i, t)))
                .map(move |t| (i, t))
        })
        .collect();
    for &(i, s) in &bus.subscribed {
        denied += u64::from(!within(&all[i].subscribe, &keys::of_sub(RUN, s)));
    }
    for &(i, topic) in bus.sent.iter().flatten() {
        denied += u64::from(!within(&all[i].put, &keys::of_topic(RUN, topic)));
    }
    Ok(BusReport {
        result,
        trace: report.trace.unwrap_or_default(),
        radio: report.radio,
        lines: bus.stdout.clone(),
        events: bus.events,
        dropped: bus.dropped,
        duplicated: bus.duplicated,
        denied,
        heard: bus.heard.clone().unwrap_or_default(),
        unsent,
    })
}

/// Fixture: a base replica with a valid identity that publishes other
/// orders. It is a real base core (so it hears what a replica hears and
/// holds a replica's token), whose every goal is moved: to `to`, or, where
/// that is the honest goal, to `or`. A drone must count each as a
/// divergence and go on with the replica it follows.
#[derive(Debug)]
pub struct Liar {
    pub base: base_station::node::BaseNode,
    pub to: messages::Cell,
    pub or: messages::Cell,
}

impl messages::node::Node for Liar {
    type Input = base_station::node::BaseInput;
    type Timer = base_station::node::BaseTimer;

    fn wiring(&self) -> messages::node::Wiring {
        self.base.wiring()
    }

    fn on_event(
        &mut self,
        now: std::time::Duration,
        ev: messages::node::Event<Self::Input, Self::Timer>,
        out: &mut Vec<messages::node::Command<Self::Timer>>,
    ) {
        use messages::node::{Command, Effect, Msg};
        let from = out.len();
        self.base.on_event(now, ev, out);
        for c in &mut out[from..] {
            if let Command::Do(Effect::Send(Msg::Orders(_, o))) = c {
                o.goal = if o.goal == self.to { self.or } else { self.to };
            }
        }
    }
}

#[cfg(test)]
mod tests;
