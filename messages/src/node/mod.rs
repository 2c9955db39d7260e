//! The typed, sans-I/O contract between a fleet process's core and what
//! runs it (STYLE 4, after stateright's `Actor`).
//!
//! A process core (`fire_world::node::WorldNode`, `base_station::node::BaseNode`,
//! `uav_agent::node::UavNode`) is a plain state machine. It names its inputs
//! (one [`Node::Input`] enum, built from typed messages) and its timers (one
//! [`Node::Timer`] enum, each set and cancelled by name), is handed one
//! [`Event`] at a time with the runner's clock reading, and *records*
//! [`Command`]s instead of doing I/O: typed messages to send, timers, lines.
//!
//! Two runners carry the same cores out, through one [`Host`] each core:
//! - the Zenoh shell (`fleet_runtime::shell`): one process, one core; it
//!   decodes each sample once ([`Host::bytes`]), counting bytes that do not
//!   decode per source in one place ([`Malformed`]), and encodes each sent
//!   message once;
//! - the in-process [`bus`]: every core of a fleet in one loop, typed
//!   messages delivered directly (no encoding) in the lockstep order, with
//!   a [`bus::Chooser`] deciding order, loss and duplication (a perfect one
//!   for `launch sim`, a faulty one for the tests).
//!
//! Key strings appear only where keys are built and subscribed
//! (`fleet_runtime::net::keys`): cores speak of [`Topic`]s, [`Sub`]s and [`Peer`]s.

mod batch;
pub mod bus;
mod host;
mod waits;

pub use batch::Batch;
pub use host::{Core, Host, Hosted, Malformed};
pub use waits::*;

use crate::error::DecodeError;
use crate::model::types::UavId;
use crate::wire::base_to_uav::Orders;
use crate::wire::uav_to_base::Telemetry;
use crate::wire::uav_to_world::Move;
use crate::wire::view::{BaseStates, BaseView, WorldStates, WorldView};
use crate::wire::world_to_all::{UavTick, WorldTick};
use crate::wire::{decode, encode};
use std::fmt;
use std::sync::Arc;
use std::time::Duration;

/// Where a message travels: one per kind of message and, for the per-UAV
/// ones, per UAV. The key of a topic is built in `fleet_runtime::net::keys` alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// World -> the bases (and a live view): the whole tick frame.
    Tick,
    /// World -> one UAV: its part of the tick frame.
    UavTick(UavId),
    /// World -> drones: the whole frame, passed on while no base is heard
    /// (the drones then allocate from it).
    RelayedTick,
    /// Base replica `k` -> UAV: its orders, the goal and DropWater (each
    /// replica on its own key, so that a drone knows, by the access
    /// control, who sent them).
    Orders(UavId, u8),
    /// UAV -> world: its move.
    Move(UavId),
    /// UAV -> base: its telemetry.
    Telemetry(UavId),
    /// World -> drones: a drone's telemetry passed on while no base is
    /// heard (the drones link to the world, not to each other).
    Relayed(UavId),
    /// World -> live view.
    WorldView,
    /// Base -> live view.
    BaseView,
    /// World -> recorder: its every state, in batches.
    WorldStates,
    /// Base -> recorder: its every tick's goals, in batches.
    BaseStates,
}

impl Topic {
    /// The topics that name no UAV, in the bus's route order.
    pub const FLEET_WIDE: [Topic; 6] = [
        Topic::Tick,
        Topic::WorldView,
        Topic::BaseView,
        Topic::RelayedTick,
        Topic::WorldStates,
        Topic::BaseStates,
    ];

    /// The UAV a per-UAV topic is about.
    pub fn uav(self) -> Option<UavId> {
        match self {
            Topic::Orders(i, _)
            | Topic::Move(i)
            | Topic::Telemetry(i)
            | Topic::Relayed(i)
            | Topic::UavTick(i) => Some(i),
            Topic::Tick
            | Topic::RelayedTick
            | Topic::WorldView
            | Topic::BaseView
            | Topic::WorldStates
            | Topic::BaseStates => None,
        }
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Topic::Tick => write!(f, "tick"),
            Topic::UavTick(i) => write!(f, "uav/{i}/tick"),
            Topic::RelayedTick => write!(f, "drones/tick"),
            Topic::Orders(i, k) => write!(f, "uav/{i}/orders/{k}"),
            Topic::Move(i) => write!(f, "uav/{i}/move"),
            Topic::Telemetry(i) => write!(f, "uav/{i}/telemetry"),
            Topic::Relayed(i) => write!(f, "uav/{i}/relayed"),
            Topic::WorldView => write!(f, "view/world"),
            Topic::BaseView => write!(f, "view/base"),
            Topic::WorldStates => write!(f, "record/world"),
            Topic::BaseStates => write!(f, "record/base"),
        }
    }
}

/// A subscription: one topic, or one kind of per-UAV topic for every UAV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sub {
    One(Topic),
    /// Every UAV's moves (the world).
    Moves,
    /// Every UAV's telemetry (the base).
    Telemetry,
    /// Every UAV's relayed telemetry (a drone allocating for itself).
    Relayed,
    /// Every UAV's orders, from every replica (a live view).
    Orders,
    /// One UAV's orders, from every replica (the drone).
    OrdersOf(UavId),
    /// Both view samples (a live view).
    Views,
    /// Both batches of states (a recorder).
    Recorded,
}

impl Sub {
    pub fn matches(self, t: Topic) -> bool {
        match self {
            Sub::One(o) => o == t,
            Sub::Moves => matches!(t, Topic::Move(_)),
            Sub::Telemetry => matches!(t, Topic::Telemetry(_)),
            Sub::Relayed => matches!(t, Topic::Relayed(_)),
            Sub::Orders => matches!(t, Topic::Orders(..)),
            Sub::OrdersOf(i) => matches!(t, Topic::Orders(j, _) if j == i),
            Sub::Views => matches!(t, Topic::WorldView | Topic::BaseView),
            Sub::Recorded => matches!(t, Topic::WorldStates | Topic::BaseStates),
        }
    }
}

/// How many base replicas a fleet may run (`base-0` .. `base-7`).
pub const MAX_BASES: u8 = 8;

/// A process of the fleet, as its liveliness token names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Peer {
    World,
    /// Base replica `k` (`base-k`): every replica hears the same frames
    /// and telemetry and sends the same orders.
    Base(u8),
    Uav(UavId),
}

impl Peer {
    pub fn is_base(self) -> bool {
        matches!(self, Peer::Base(_))
    }
}

/// Whose liveliness tokens a core watches (with history).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Watch {
    /// The world's (the base).
    World,
    /// The world's and the bases' (a drone).
    WorldAndBase,
    /// Any base replica's (what a drone announces after).
    Base,
    /// Everyone's (the world).
    All,
}

impl Watch {
    pub fn sees(self, p: Peer) -> bool {
        match self {
            Watch::World => p == Peer::World,
            Watch::WorldAndBase => matches!(p, Peer::World | Peer::Base(_)),
            Watch::Base => p.is_base(),
            Watch::All => true,
        }
    }
}

/// Every message of the fleet, typed. A frame is shared, not copied: the
/// in-process bus hands the same one to every subscriber.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Msg {
    Frame(Arc<WorldTick>),
    /// One UAV's part of the frame.
    UavTick(UavTick),
    /// The whole frame as the world passes it on to the drones.
    RelayedFrame(Arc<WorldTick>),
    /// A UAV's orders and the replica that sent them (its key says so,
    /// not its bytes).
    Orders(u8, Orders),
    Move(Move),
    Telemetry(Telemetry),
    /// A drone's telemetry as the world passes it on.
    Relayed(Telemetry),
    WorldView(Arc<WorldView>),
    BaseView(Arc<BaseView>),
    WorldStates(Arc<WorldStates>),
    BaseStates(Arc<BaseStates>),
}

impl Msg {
    /// The topic the message is sent on: the per-UAV ones by the UAV they
    /// name, so a core never names a key.
    pub fn topic(&self) -> Topic {
        match self {
            Msg::Frame(_) => Topic::Tick,
            Msg::UavTick(t) => Topic::UavTick(t.sense.uav),
            Msg::RelayedFrame(_) => Topic::RelayedTick,
            Msg::Orders(k, o) => Topic::Orders(o.uav, *k),
            Msg::Move(m) => Topic::Move(m.uav),
            Msg::Telemetry(t) => Topic::Telemetry(t.uav),
            Msg::Relayed(t) => Topic::Relayed(t.uav),
            Msg::WorldView(_) => Topic::WorldView,
            Msg::BaseView(_) => Topic::BaseView,
            Msg::WorldStates(_) => Topic::WorldStates,
            Msg::BaseStates(_) => Topic::BaseStates,
        }
    }

    /// The bytes of the message (postcard, [`crate::wire`]).
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Msg::Frame(f) | Msg::RelayedFrame(f) => encode(&**f),
            Msg::UavTick(t) => encode(t),
            Msg::Orders(_, o) => encode(o),
            Msg::Move(m) => encode(m),
            Msg::Telemetry(t) | Msg::Relayed(t) => encode(t),
            Msg::WorldView(v) => encode(&**v),
            Msg::BaseView(v) => encode(&**v),
            Msg::WorldStates(v) => encode(&**v),
            Msg::BaseStates(v) => encode(&**v),
        }
    }

    /// Reads the message a sample on `topic` carries.
    pub fn decode(topic: Topic, bytes: &[u8]) -> Result<Msg, DecodeError> {
        Ok(match topic {
            Topic::Tick => Msg::Frame(Arc::new(decode(bytes)?)),
            Topic::UavTick(_) => Msg::UavTick(decode(bytes)?),
            Topic::RelayedTick => Msg::RelayedFrame(Arc::new(decode(bytes)?)),
            Topic::Orders(_, k) => Msg::Orders(k, decode(bytes)?),
            Topic::Move(_) => Msg::Move(decode(bytes)?),
            Topic::Telemetry(_) => Msg::Telemetry(decode(bytes)?),
            Topic::Relayed(_) => Msg::Relayed(decode(bytes)?),
            Topic::WorldView => Msg::WorldView(Arc::new(decode(bytes)?)),
            Topic::BaseView => Msg::BaseView(Arc::new(decode(bytes)?)),
            Topic::WorldStates => Msg::WorldStates(Arc::new(decode(bytes)?)),
            Topic::BaseStates => Msg::BaseStates(Arc::new(decode(bytes)?)),
        })
    }
}

/// A core's input enum, built from a typed message and the topic it came
/// on (a per-UAV topic names its sender's slot, which the message itself
/// may contradict: the core decides what that means).
pub trait Input: Sized {
    /// The input a message on `topic` is, or `None` if this core takes no
    /// such message (a subscription it did not ask for).
    fn accept(topic: Topic, msg: Msg) -> Option<Self>;
}

/// Something that happened to a core. `now` (the argument of
/// [`Node::on_event`]) is the runner's monotonic clock since start-up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event<I, T> {
    /// The runner is up: subscribers and token declared.
    Start,
    /// A message arrived on one of the core's subscriptions.
    Input(I),
    /// A watched liveliness token appeared (`present`) or went away.
    Peer { peer: Peer, present: bool },
    /// The timer of this name is due.
    Timer(T),
    /// The process was asked to stop (stdin closed, SIGINT or SIGTERM).
    StopRequested,
}

/// What a core wants done, besides its timers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Effect {
    /// Send a message on its topic (best effort: Zenoh may drop it silently
    /// while a link is down, so every protocol message is re-sent until
    /// answered).
    Send(Msg),
    /// One line for the supervisor on stdout (no newline).
    Stdout(String),
    /// Text appended to the trace, if the runner keeps one.
    Trace(String),
    /// Bytes appended to the file at `path` (created if need be), written
    /// with one `write` before the next command runs: a durable log's
    /// record, which must be on file before the message it vouches for
    /// goes out.
    Append {
        path: std::path::PathBuf,
        bytes: Vec<u8>,
    },
    /// The core is done: the runner undeclares and stops it.
    Finish,
    /// Subscribe to this too, from now on (a drone hears the others'
    /// telemetry only while it allocates for itself). Samples sent before
    /// the subscription is in place are not delivered: the protocol
    /// re-sends what a subscriber waits for.
    Subscribe(Sub),
    /// Stop the subscription [`Effect::Subscribe`] made.
    Unsubscribe(Sub),
}

/// What a core records in answer to an event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command<T> {
    Do(Effect),
    /// Wake the core with `Event::Timer(name)` at `at` on the runner's
    /// clock; replaces that timer if it was set.
    SetTimer(T, Duration),
    /// Forget the timer of this name, if it is set.
    CancelTimer(T),
}

impl<T> Command<T> {
    pub fn send(msg: Msg) -> Command<T> {
        Command::Do(Effect::Send(msg))
    }
    pub fn stdout(line: String) -> Command<T> {
        Command::Do(Effect::Stdout(line))
    }
    pub fn trace(text: String) -> Command<T> {
        Command::Do(Effect::Trace(text))
    }
    pub fn finish() -> Command<T> {
        Command::Do(Effect::Finish)
    }
    /// The message this command sends, if it sends one.
    pub fn sent(&self) -> Option<&Msg> {
        match self {
            Command::Do(Effect::Send(m)) => Some(m),
            _ => None,
        }
    }
}

/// How a core joins the fleet: what a runner declares for it before its
/// `Start`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Wiring {
    /// The liveliness token this process holds for its life.
    pub token: Peer,
    /// What it subscribes to from the start ([`Effect::Subscribe`] adds
    /// more later).
    pub subs: Vec<Sub>,
    /// Whose tokens it watches.
    pub watches: Watch,
    /// Tokens (among those it watches) one of which it sees before
    /// declaring its own, unless a sample comes first (the run is on: it
    /// joins as a restarted process does). A drone names the bases': the
    /// world starts on every drone's token, so it then starts on drones
    /// whose link to a base is up, and none of them hears the first frame
    /// before its base (which would be a Move decided without orders, and
    /// the lockstep lost), at any fleet size.
    pub announce_after: Option<Watch>,
    /// What it sends every tick. The Zenoh shell declares these topics'
    /// publishers before the core starts, so that a tick's
    /// first puts cost what later ones do (with 256 UAVs, tick 0 took
    /// 318 ms with publishers declared on first use, 93 ms with them
    /// declared ahead); the rest are declared on first use.
    pub publishes: Vec<Topic>,
}

/// A process core.
pub trait Node {
    /// What the core takes from its subscriptions.
    type Input: Input + fmt::Debug;
    /// The core's timers, by name.
    type Timer: Copy + Ord + fmt::Debug;
    /// How the process is wired to the fleet: fixed for its life.
    fn wiring(&self) -> Wiring;
    /// Handles one event at runner time `now`, appending commands to `out`.
    fn on_event(
        &mut self,
        now: Duration,
        ev: Event<Self::Input, Self::Timer>,
        out: &mut Vec<Command<Self::Timer>>,
    );
    /// What a live view may show of this process now (none by default).
    /// The shell asks at most every [`VIEW_EVERY`] of its clock, and once
    /// more when the core finishes; nothing of the protocol depends on it.
    fn view(&self) -> Option<Msg> {
        None
    }
}
