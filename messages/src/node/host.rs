//! One core as a runner holds it: its named timers, its inputs built from
//! typed messages, and the one count of bytes that did not decode.

use super::{Command, Effect, Event, Input, Msg, Node, Peer, Topic, Wiring};
use crate::error::DecodeError;
use std::collections::BTreeMap;
use std::fmt;
use std::time::Duration;

/// Samples that did not decode, by the topic they came on (for a per-UAV
/// topic that names the sender). The one place such bytes are counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Malformed {
    by_topic: BTreeMap<Topic, u32>,
}

impl Malformed {
    pub fn count(&mut self, topic: Topic) {
        *self.by_topic.entry(topic).or_default() += 1;
    }

    pub fn total(&self) -> u32 {
        self.by_topic.values().sum()
    }

    /// Per source, in topic order.
    pub fn by_topic(&self) -> impl Iterator<Item = (Topic, u32)> + '_ {
        self.by_topic.iter().map(|(t, n)| (*t, *n))
    }
}

/// A core and its timers. The Zenoh shell holds one; the in-process bus
/// one per process of the fleet. Timer commands are carried out here, so
/// runners see only [`Effect`]s.
#[derive(Debug)]
pub struct Host<N: Node> {
    pub node: N,
    /// Set timers, by name, with when each is due (a core has a handful:
    /// a plain list beats a map).
    timers: Vec<(N::Timer, Duration)>,
    malformed: Malformed,
    out: Vec<Command<N::Timer>>,
}

impl<N: Node> Host<N> {
    pub fn new(node: N) -> Host<N> {
        Host {
            node,
            timers: Vec::new(),
            malformed: Malformed::default(),
            out: Vec::with_capacity(64),
        }
    }

    fn handle(&mut self, now: Duration, ev: Event<N::Input, N::Timer>, fx: &mut Vec<Effect>) {
        self.node.on_event(now, ev, &mut self.out);
        for c in self.out.drain(..) {
            match c {
                Command::Do(e) => fx.push(e),
                Command::SetTimer(name, at) => match self.timers.iter_mut().find(|t| t.0 == name) {
                    Some(t) => t.1 = at,
                    None => self.timers.push((name, at)),
                },
                Command::CancelTimer(name) => self.timers.retain(|t| t.0 != name),
            }
        }
    }

    /// The earliest timer set, and its name.
    pub fn next_timer(&self) -> Option<(Duration, N::Timer)> {
        self.timers.iter().map(|&(n, at)| (at, n)).min()
    }
}

/// A [`Host`] seen without its core's types: what the runners drive.
pub trait Hosted: fmt::Debug {
    fn wiring(&self) -> Wiring;
    fn start(&mut self, now: Duration, fx: &mut Vec<Effect>);
    fn stop(&mut self, now: Duration, fx: &mut Vec<Effect>);
    fn peer(&mut self, now: Duration, peer: Peer, present: bool, fx: &mut Vec<Effect>);
    /// A typed message on `topic`; one the core takes no such input of is
    /// ignored (it never subscribed to it).
    fn message(&mut self, now: Duration, topic: Topic, msg: Msg, fx: &mut Vec<Effect>);
    /// A sample's bytes: decoded once here; bytes that do not decode are
    /// counted against their topic and dropped.
    fn bytes(
        &mut self,
        now: Duration,
        topic: Topic,
        bytes: &[u8],
        fx: &mut Vec<Effect>,
    ) -> Result<(), DecodeError> {
        match Msg::decode(topic, bytes) {
            Ok(msg) => {
                self.message(now, topic, msg, fx);
                Ok(())
            }
            Err(e) => {
                self.malformed_mut().count(topic);
                Err(e)
            }
        }
    }
    /// When the earliest timer is due.
    fn due(&self) -> Option<Duration>;
    /// Fires the earliest timer (if one is set), at `now`.
    fn fire(&mut self, now: Duration, fx: &mut Vec<Effect>);
    fn view(&self) -> Option<Msg>;
    fn malformed(&self) -> &Malformed;
    fn malformed_mut(&mut self) -> &mut Malformed;
}

/// A hosted core that a runner which knows its type can look at (the
/// simulator reads the world's frame and the drones' orders).
pub trait Core: Hosted {
    fn as_any(&self) -> &dyn std::any::Any;
}

impl<N: Node + fmt::Debug> Hosted for Host<N> {
    fn wiring(&self) -> Wiring {
        self.node.wiring()
    }
    fn start(&mut self, now: Duration, fx: &mut Vec<Effect>) {
        self.handle(now, Event::Start, fx);
    }
    fn stop(&mut self, now: Duration, fx: &mut Vec<Effect>) {
        self.handle(now, Event::StopRequested, fx);
    }
    fn peer(&mut self, now: Duration, peer: Peer, present: bool, fx: &mut Vec<Effect>) {
        self.handle(now, Event::Peer { peer, present }, fx);
    }
    fn message(&mut self, now: Duration, topic: Topic, msg: Msg, fx: &mut Vec<Effect>) {
        if let Some(i) = N::Input::accept(topic, msg) {
            self.handle(now, Event::Input(i), fx);
        }
    }
    fn due(&self) -> Option<Duration> {
        self.next_timer().map(|(at, _)| at)
    }
    fn fire(&mut self, now: Duration, fx: &mut Vec<Effect>) {
        if let Some((_, name)) = self.next_timer() {
            self.timers.retain(|t| t.0 != name);
            self.handle(now, Event::Timer(name), fx);
        }
    }
    fn view(&self) -> Option<Msg> {
        self.node.view()
    }
    fn malformed(&self) -> &Malformed {
        &self.malformed
    }
    fn malformed_mut(&mut self) -> &mut Malformed {
        &mut self.malformed
    }
}

impl<N: Node + fmt::Debug + 'static> Core for Host<N> {
    fn as_any(&self) -> &dyn std::any::Any {
        &self.node
    }
}

/// A core lent to a runner (the shell runs a core its caller keeps).
impl<N: Node> Node for &mut N {
    type Input = N::Input;
    type Timer = N::Timer;
    fn wiring(&self) -> Wiring {
        (**self).wiring()
    }
    fn on_event(
        &mut self,
        now: Duration,
        ev: Event<Self::Input, Self::Timer>,
        out: &mut Vec<Command<Self::Timer>>,
    ) {
        (**self).on_event(now, ev, out);
    }
    fn view(&self) -> Option<Msg> {
        (**self).view()
    }
}
