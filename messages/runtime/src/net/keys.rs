//! One function per Zenoh key expression (DESIGN 6). Every key starts with
//! `fleet/{run_id}`, so two fleets, or two tests, never hear each other.
//! No key literal appears outside this module.

use messages::model::types::UavId;
use messages::node::{Peer, Sub, Topic, Watch};

/// Prefix of every key.
pub const ROOT: &str = "fleet";

/// Why a run id cannot be used in a key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("run id '{0}' must be 1-64 characters of [A-Za-z0-9_-]")]
pub struct BadRunId(pub String);

/// Checks a run id: one key chunk, no wildcards or separators.
pub fn check_run_id(run: &str) -> Result<(), BadRunId> {
    let ok = !run.is_empty()
        && run.len() <= 64
        && run
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        Err(BadRunId(run.to_string()))
    }
}

/// World -> the bases: the whole tick frame.
pub fn tick(run: &str) -> String {
    format!("{ROOT}/{run}/tick")
}

/// World -> UAV `id`: its part of the tick frame.
pub fn uav_tick(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/uav/{id}/tick")
}

/// Every UAV's part of the frame (what the world may put).
pub fn all_uav_ticks(run: &str) -> String {
    format!("{ROOT}/{run}/uav/*/tick")
}

/// World -> drones: the whole frame, while no base is heard.
pub fn relayed_tick(run: &str) -> String {
    format!("{ROOT}/{run}/drones/tick")
}

/// Base replica `k` -> UAV `id`: its orders (goal and DropWater).
pub fn orders(run: &str, id: UavId, k: u8) -> String {
    format!("{ROOT}/{run}/uav/{id}/orders/{k}")
}

/// Every UAV's orders from every replica (what the live view watches).
pub fn all_orders(run: &str) -> String {
    format!("{ROOT}/{run}/uav/*/orders/*")
}

/// Every UAV's orders from replica `k` (what it may put).
pub fn orders_from(run: &str, k: u8) -> String {
    format!("{ROOT}/{run}/uav/*/orders/{k}")
}

/// UAV `id`'s orders from every replica (what it subscribes to).
pub fn orders_of(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/uav/{id}/orders/*")
}

/// UAV `id` -> world: its move.
pub fn moves(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/uav/{id}/move")
}

/// Every UAV's moves (for the world's one subscriber).
pub fn all_moves(run: &str) -> String {
    format!("{ROOT}/{run}/uav/*/move")
}

/// UAV `id` -> base: its telemetry.
pub fn telemetry(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/uav/{id}/telemetry")
}

/// Every UAV's telemetry (for the base's one subscriber).
pub fn all_telemetry(run: &str) -> String {
    format!("{ROOT}/{run}/uav/*/telemetry")
}

/// A drone's telemetry as the world relays it.
pub fn relayed(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/uav/{id}/relayed")
}

pub fn all_relayed(run: &str) -> String {
    format!("{ROOT}/{run}/uav/*/relayed")
}

/// Liveliness token of UAV `id`.
pub fn alive_uav(run: &str, id: UavId) -> String {
    format!("{ROOT}/{run}/alive/uav/{id}")
}

/// Liveliness token of base replica `k`.
pub fn alive_base(run: &str, k: u8) -> String {
    format!("{ROOT}/{run}/alive/base-{k}")
}

/// Every base replica's liveliness token.
pub fn alive_bases(run: &str) -> String {
    format!("{ROOT}/{run}/alive/base-$*")
}

/// Liveliness token of the fire world.
pub fn alive_world(run: &str) -> String {
    format!("{ROOT}/{run}/alive/world")
}

/// The liveliness tokens of the world and the base (not the UAVs'): what
/// a drone watches.
pub fn alive_world_and_base(run: &str) -> String {
    format!("{ROOT}/{run}/alive/*")
}

/// World -> live view: its latest state, a few times a second.
pub fn view_world(run: &str) -> String {
    format!("{ROOT}/{run}/view/world")
}

/// Base -> live view: its latest orders, a few times a second.
pub fn view_base(run: &str) -> String {
    format!("{ROOT}/{run}/view/base")
}

/// World -> recorder: its every state, in batches.
pub fn record_world(run: &str) -> String {
    format!("{ROOT}/{run}/record/world")
}

/// Base -> recorder: its every tick's goals, in batches (every replica
/// on the one key: their goals are the same).
pub fn record_base(run: &str) -> String {
    format!("{ROOT}/{run}/record/base")
}

/// The liveliness token of a run's recorder (launch's observer with
/// `--mcap` or `--foxglove`), which the world waits for before tick 0.
/// Outside `alive/`: it is no fleet process.
pub fn recorder(run: &str) -> String {
    format!("{ROOT}/{run}/recorder")
}

/// Every liveliness token of a run.
pub fn alive_all(run: &str) -> String {
    format!("{ROOT}/{run}/alive/**")
}

/// Every key of a run (for tools that watch, and for the garbage fixture).
pub fn everything(run: &str) -> String {
    format!("{ROOT}/{run}/**")
}

/// The key of a topic.
pub fn of_topic(run: &str, t: Topic) -> String {
    match t {
        Topic::Tick => tick(run),
        Topic::UavTick(i) => uav_tick(run, i),
        Topic::RelayedTick => relayed_tick(run),
        Topic::Orders(i, k) => orders(run, i, k),
        Topic::Move(i) => moves(run, i),
        Topic::Telemetry(i) => telemetry(run, i),
        Topic::Relayed(i) => relayed(run, i),
        Topic::WorldView => view_world(run),
        Topic::BaseView => view_base(run),
        Topic::WorldStates => record_world(run),
        Topic::BaseStates => record_base(run),
    }
}

/// The key expression of a subscription.
pub fn of_sub(run: &str, s: Sub) -> String {
    match s {
        Sub::One(t) => of_topic(run, t),
        Sub::Moves => all_moves(run),
        Sub::Telemetry => all_telemetry(run),
        Sub::Relayed => all_relayed(run),
        Sub::Orders => all_orders(run),
        Sub::OrdersOf(i) => orders_of(run, i),
        Sub::Views => format!("{ROOT}/{run}/view/*"),
        Sub::Recorded => format!("{ROOT}/{run}/record/*"),
    }
}

/// The topic of a key of run `run`, if it is one.
pub fn topic_of(run: &str, key: &str) -> Option<Topic> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let rest = rest.strip_prefix(run)?.strip_prefix('/')?;
    let mut parts = rest.split('/');
    let t = match (parts.next()?, parts.next(), parts.next()) {
        ("tick", None, None) => Topic::Tick,
        ("drones", Some("tick"), None) => Topic::RelayedTick,
        ("view", Some("world"), None) => Topic::WorldView,
        ("view", Some("base"), None) => Topic::BaseView,
        ("record", Some("world"), None) => Topic::WorldStates,
        ("record", Some("base"), None) => Topic::BaseStates,
        ("uav", Some(id), Some("orders")) => {
            let i = UavId(id.parse().ok()?);
            let k: u8 = parts.next()?.parse().ok()?;
            if k >= messages::node::MAX_BASES {
                return None;
            }
            Topic::Orders(i, k)
        }
        ("uav", Some(id), Some(kind)) => {
            let i = UavId(id.parse().ok()?);
            match kind {
                "move" => Topic::Move(i),
                "telemetry" => Topic::Telemetry(i),
                "relayed" => Topic::Relayed(i),
                "tick" => Topic::UavTick(i),
                _ => return None,
            }
        }
        _ => return None,
    };
    parts.next().is_none().then_some(t)
}

/// The liveliness token of a peer.
pub fn of_peer(run: &str, p: Peer) -> String {
    match p {
        Peer::World => alive_world(run),
        Peer::Base(k) => alive_base(run, k),
        Peer::Uav(i) => alive_uav(run, i),
    }
}

/// The peer a liveliness key of run `run` names, if it is one.
pub fn peer_of(run: &str, key: &str) -> Option<Peer> {
    if key == alive_world(run) {
        Some(Peer::World)
    } else if let Some(k) = key
        .strip_prefix(&format!("{ROOT}/{run}/alive/base-"))
        .and_then(|k| k.parse().ok())
        .filter(|&k| key == alive_base(run, k))
    {
        Some(Peer::Base(k))
    } else {
        let i = uav_of(key)?;
        (key == alive_uav(run, i)).then_some(Peer::Uav(i))
    }
}

/// The key expression of the tokens a core watches.
pub fn of_watch(run: &str, w: Watch) -> String {
    match w {
        Watch::World => alive_world(run),
        Watch::WorldAndBase => alive_world_and_base(run),
        Watch::Base => alive_bases(run),
        Watch::All => alive_all(run),
    }
}

/// The UAV id in a key built by this module, if any (`fleet/R/uav/3/move` -> 3).
pub fn uav_of(key: &str) -> Option<UavId> {
    let mut parts = key.split('/');
    let (root, _run, kind, id) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if root != ROOT || kind != "uav" && kind != "alive" {
        return None;
    }
    let id = if kind == "alive" {
        if id != "uav" {
            return None;
        }
        parts.next()?
    } else {
        id
    };
    id.parse().ok().map(UavId)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_lives_under_the_run_id() {
        let id = UavId(3);
        for k in [
            tick("r1"),
            orders("r1", id, 0),
            orders("r1", id, 1),
            moves("r1", id),
            telemetry("r1", id),
            alive_uav("r1", id),
            alive_base("r1", 0),
            alive_world("r1"),
        ] {
            assert!(k.starts_with("fleet/r1/"), "{k}");
        }
        assert_eq!(moves("r1", id), "fleet/r1/uav/3/move");
    }

    #[test]
    fn uav_id_is_read_back_from_keys() {
        assert_eq!(uav_of(&moves("r", UavId(7))), Some(UavId(7)));
        assert_eq!(uav_of(&alive_uav("r", UavId(2))), Some(UavId(2)));
        assert_eq!(uav_of(&alive_base("r", 1)), None);
        assert_eq!(uav_of("other/r/uav/1/move"), None);
    }

    #[test]
    fn every_topic_and_peer_is_read_back_from_its_key() {
        let orders = |k| move |i| Topic::Orders(i, k);
        let per_uav: [&dyn Fn(UavId) -> Topic; 7] = [
            &orders(0),
            &orders(7),
            &orders(3),
            &Topic::Move,
            &Topic::Telemetry,
            &Topic::Relayed,
            &Topic::UavTick,
        ];
        let uavs = [UavId(0), UavId(255), UavId(1023)];
        let all = uavs.iter().flat_map(|&i| per_uav.map(|kind| kind(i)));
        for t in all.chain(Topic::FLEET_WIDE) {
            assert_eq!(topic_of("r", &of_topic("r", t)), Some(t));
            assert_eq!(topic_of("other", &of_topic("r", t)), None);
        }
        for p in [
            Peer::World,
            Peer::Base(0),
            Peer::Base(7),
            Peer::Uav(UavId(1023)),
        ] {
            assert_eq!(peer_of("r", &of_peer("r", p)), Some(p));
        }
        for bad in [
            "fleet/r/alive/base-",
            "fleet/r/alive/base-01",
            "fleet/r/alive/base-+1",
            "fleet/r/alive/base",
        ] {
            assert_eq!(peer_of("r", bad), None, "{bad}");
        }
        for bad in [
            "fleet/r/uav/x/move",
            "fleet/r/uav/3/move/x",
            "fleet/r/uav/3/orders",
            "fleet/r/uav/3/orders/8",
            "fleet/r/uav/3/orders/x",
            "fleet/r/uav/3/orders/1/x",
            "fleet/r/uav/3/goal/0",
            "fleet/r/uav/3/drop/0",
            "fleet/r/tick/1",
            "fleet/r",
        ] {
            assert_eq!(topic_of("r", bad), None, "{bad}");
        }
    }

    #[test]
    fn run_ids_with_wildcards_or_slashes_are_refused() {
        assert!(check_run_id("run-7_a").is_ok());
        for bad in ["", "a/b", "a*", "$x", "a?b", "a#"] {
            assert!(check_run_id(bad).is_err(), "{bad}");
        }
    }
}
