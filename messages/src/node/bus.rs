//! Every core of a fleet in one loop on a virtual clock: the lockstep
//! protocol of DESIGN 6 exactly as the processes run it, with no Zenoh, no
//! threads, no encoding and no wall clock. `launch sim` (and so Table II,
//! the sweeps and the chaos runs) runs the fleet on it with a perfect
//! network; the tests run the same bus with a network that shuffles,
//! duplicates and drops.
//!
//! How it works: every core gets its `Start`, then every token is announced
//! to the cores that watch it (Zenoh's history). A sent message becomes one
//! delivery per subscriber, queued; delivery takes no virtual time. When
//! the queue is empty the clock jumps to the earliest timer (ties: the
//! lower core index). A finished core's token goes away, which its
//! watchers are told.
//!
//! Who decides: every choice the network makes (which queued delivery goes
//! next, and whether a message reaches a subscriber once, twice or never)
//! is asked of a [`Chooser`]. [`Perfect`] delivers in sending order, once.

use super::{Core, Effect, Msg, Peer, Sub, Topic, Watch};
use std::collections::VecDeque;
use std::time::Duration;

/// What a queued delivery hands a core.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Item {
    Start,
    /// A message, on its own topic ([`Msg::topic`]).
    Message(Msg),
    Peer {
        peer: Peer,
        present: bool,
    },
}

/// One queued delivery: the index of the core it is for, and what.
pub type Delivery = (usize, Item);

/// What the network does with the messages: the bus asks it at every choice.
pub trait Chooser {
    /// The index in `queue` (more than one long) of the delivery to make
    /// next. A core gets its `Start` before anything else: an index for a
    /// core not `started` yet stands for that core's `Start`.
    fn next(&mut self, queue: &VecDeque<Delivery>, started: &[bool]) -> usize;
    /// How many copies of one sent message reach one subscriber: 0 (it is
    /// dropped), 1, or 2 (it is duplicated).
    fn copies(&mut self) -> u8;
    /// Whether every delivery is the queue's first, each message once (then
    /// neither question is asked: the simulator's bus is a plain queue).
    fn in_order(&self) -> bool {
        false
    }
}

/// The perfect network: in sending order, each message once.
#[derive(Debug, Clone, Copy, Default)]
pub struct Perfect;

impl Chooser for Perfect {
    fn next(&mut self, _: &VecDeque<Delivery>, _: &[bool]) -> usize {
        0
    }
    fn copies(&mut self) -> u8 {
        1
    }
    fn in_order(&self) -> bool {
        true
    }
}

/// Why the bus could not go on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    #[error("stalled at {at_ms} ms (virtual): no message and no timer left before the run's end")]
    Stalled { at_ms: u128 },
    #[error("no end after {0} events")]
    TooLong(u64),
}

/// The cores of one fleet and the network between them.
#[derive(Debug)]
pub struct Bus {
    hosts: Vec<Box<dyn Core>>,
    subs: Vec<Vec<Sub>>,
    watches: Vec<Watch>,
    tokens: Vec<Peer>,
    /// Who subscribes to a topic, found once per topic, by [`slot`].
    routes: Vec<Option<Box<[usize]>>>,
    queue: VecDeque<Delivery>,
    started: Vec<bool>,
    done: Vec<bool>,
    now: Duration,
    fx: Vec<Effect>,
    /// Every line each core wrote for the supervisor, by core.
    pub stdout: Vec<Vec<String>>,
    /// The trace text the cores wrote.
    pub trace: String,
    /// Events delivered, and messages dropped and duplicated.
    pub events: u64,
    pub dropped: u64,
    pub duplicated: u64,
    /// Every (core, topic) a core sent on, if asked for (access-control
    /// checks in the tests).
    pub sent: Option<std::collections::BTreeSet<(usize, Topic)>>,
    /// Every (core, subscription) a core added while running
    /// ([`Effect::Subscribe`]), recorded with `sent`.
    pub subscribed: Vec<(usize, Sub)>,
    /// The bytes each core heard, as their encodings would be, if asked
    /// for (what a fleet's traffic counts; the bus itself encodes nothing).
    pub heard: Option<Vec<u64>>,
}

impl Bus {
    /// The bus over `hosts`, every `Start` and every token's announcement
    /// queued.
    pub fn new(hosts: Vec<Box<dyn Core>>) -> Bus {
        let n = hosts.len();
        let wiring: Vec<_> = hosts.iter().map(|h| h.wiring()).collect();
        let tokens: Vec<Peer> = wiring.iter().map(|w| w.token).collect();
        let watches: Vec<Watch> = wiring.iter().map(|w| w.watches).collect();
        let subs: Vec<Vec<Sub>> = wiring.into_iter().map(|w| w.subs).collect();
        let mut queue: VecDeque<Delivery> = (0..n).map(|i| (i, Item::Start)).collect();
        for (i, &t) in tokens.iter().enumerate() {
            for (j, w) in watches.iter().enumerate() {
                if i != j && w.sees(t) {
                    queue.push_back((
                        j,
                        Item::Peer {
                            peer: t,
                            present: true,
                        },
                    ));
                }
            }
        }
        Bus {
            hosts,
            subs,
            watches,
            tokens,
            routes: Vec::new(),
            queue,
            started: vec![false; n],
            done: vec![false; n],
            now: Duration::ZERO,
            fx: Vec::with_capacity(64),
            stdout: vec![Vec::new(); n],
            trace: String::new(),
            events: 0,
            dropped: 0,
            duplicated: 0,
            sent: None,
            subscribed: Vec::new(),
            heard: None,
        }
    }

    pub fn host(&self, i: usize) -> &dyn Core {
        &*self.hosts[i]
    }

    pub fn len(&self) -> usize {
        self.hosts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.hosts.is_empty()
    }

    pub fn is_done(&self, i: usize) -> bool {
        self.done[i]
    }

    pub fn now(&self) -> Duration {
        self.now
    }

    /// Makes one delivery, or fires the earliest timer when nothing is
    /// queued. Returns the index of the core that handled it.
    pub fn step<C: Chooser + ?Sized>(&mut self, choose: &mut C) -> Result<usize, BusError> {
        // In order, a core's Start is never behind other deliveries to it:
        // every Start is queued first, and what a core sends is queued
        // after them.
        let next = if self.queue.len() > 1 && !choose.in_order() {
            let mut k = choose.next(&self.queue, &self.started);
            let target = self.queue[k].0;
            if !self.started[target] {
                k = self
                    .queue
                    .iter()
                    .position(|(j, e)| *j == target && *e == Item::Start)
                    .expect("a core not started has its Start queued");
            }
            if k == 0 {
                self.queue.pop_front()
            } else {
                self.queue.remove(k)
            }
        } else {
            self.queue.pop_front()
        };
        let now = self.now;
        let i = match next {
            Some((i, item)) => {
                if self.done[i] {
                    return Ok(i);
                }
                self.events += 1;
                let h = &mut self.hosts[i];
                match item {
                    Item::Start => {
                        self.started[i] = true;
                        h.start(now, &mut self.fx);
                    }
                    Item::Message(msg) => {
                        if let Some(heard) = self.heard.as_mut() {
                            heard[i] += msg.encode().len() as u64;
                        }
                        h.message(now, msg.topic(), msg, &mut self.fx)
                    }
                    Item::Peer { peer, present } => h.peer(now, peer, present, &mut self.fx),
                }
                i
            }
            None => {
                let due = (0..self.hosts.len())
                    .filter(|&i| !self.done[i])
                    .filter_map(|i| self.hosts[i].due().map(|t| (t, i)))
                    .min();
                let Some((at, i)) = due else {
                    return Err(BusError::Stalled {
                        at_ms: self.now.as_millis(),
                    });
                };
                self.now = self.now.max(at);
                self.events += 1;
                self.hosts[i].fire(self.now, &mut self.fx);
                i
            }
        };
        self.carry_out(i, choose);
        Ok(i)
    }

    /// Asks core `i` to stop, as a signal would.
    pub fn stop<C: Chooser + ?Sized>(&mut self, i: usize, choose: &mut C) {
        if !self.done[i] {
            self.hosts[i].stop(self.now, &mut self.fx);
            self.carry_out(i, choose);
        }
    }

    fn carry_out<C: Chooser + ?Sized>(&mut self, i: usize, choose: &mut C) {
        let mut fx = std::mem::take(&mut self.fx);
        for e in fx.drain(..) {
            match e {
                Effect::Send(msg) => self.send(i, msg, choose),
                Effect::Stdout(line) => self.stdout[i].push(line),
                Effect::Trace(text) => self.trace.push_str(&text),
                // The bus keeps no files.
                Effect::Append { .. } => {}
                Effect::Subscribe(s) => {
                    if self.sent.is_some() && !self.subscribed.contains(&(i, s)) {
                        self.subscribed.push((i, s));
                    }
                    if !self.subs[i].contains(&s) {
                        self.subs[i].push(s);
                        self.routes.clear();
                    }
                }
                Effect::Unsubscribe(s) => {
                    self.subs[i].retain(|&t| t != s);
                    self.routes.clear();
                }
                Effect::Finish => {
                    self.done[i] = true;
                    let t = self.tokens[i];
                    for (j, w) in self.watches.iter().enumerate() {
                        if j != i && !self.done[j] && w.sees(t) {
                            self.queue.push_back((
                                j,
                                Item::Peer {
                                    peer: t,
                                    present: false,
                                },
                            ));
                        }
                    }
                }
            }
        }
        self.fx = fx;
    }

    fn send<C: Chooser + ?Sized>(&mut self, from: usize, msg: Msg, choose: &mut C) {
        let topic = msg.topic();
        if let Some(s) = self.sent.as_mut() {
            s.insert((from, topic));
        }
        let k = slot(topic);
        if self.routes.len() <= k {
            self.routes.resize(k + 1, None);
        }
        let subs = &self.subs;
        let to = self.routes[k].get_or_insert_with(|| {
            (0..subs.len())
                .filter(|&j| subs[j].iter().any(|s| s.matches(topic)))
                .collect()
        });
        // Each copy but the last is a clone; the last takes the message
        // (a frame's count is touched once less per subscriber).
        let mut last = None;
        for &j in to.iter() {
            if j == from || self.done[j] {
                continue;
            }
            let copies = if choose.in_order() {
                1
            } else {
                choose.copies()
            };
            self.dropped += u64::from(copies == 0);
            self.duplicated += u64::from(copies > 1);
            for _ in 0..copies {
                if let Some(k) = last.replace(j) {
                    self.queue.push_back((k, Item::Message(msg.clone())));
                }
            }
        }
        if let Some(k) = last {
            self.queue.push_back((k, Item::Message(msg)));
        }
    }
}

/// A dense index of a topic (the bus's route table is a plain vector).
fn slot(t: Topic) -> usize {
    // Per UAV: its frame, move, telemetry and relayed telemetry, then its
    // orders from each possible replica.
    const PER_UAV: usize = 4 + super::MAX_BASES as usize;
    const FLEET_WIDE: usize = Topic::FLEET_WIDE.len();
    let per_uav =
        |i: crate::model::types::UavId, kind: usize| FLEET_WIDE + PER_UAV * usize::from(i.0) + kind;
    let replica = |k: u8| 4 + usize::from(k.min(super::MAX_BASES - 1));
    match t {
        Topic::Tick => 0,
        Topic::WorldView => 1,
        Topic::BaseView => 2,
        Topic::RelayedTick => 3,
        Topic::WorldStates => 4,
        Topic::BaseStates => 5,
        Topic::UavTick(i) => per_uav(i, 0),
        Topic::Move(i) => per_uav(i, 1),
        Topic::Telemetry(i) => per_uav(i, 2),
        Topic::Relayed(i) => per_uav(i, 3),
        Topic::Orders(i, k) => per_uav(i, replica(k)),
    }
}
