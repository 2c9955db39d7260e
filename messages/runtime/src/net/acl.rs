//! Who may do what on a fleet's keys: the one table of rights, and the
//! Zenoh access-control value built from it.
//!
//! Every process of a secure fleet holds a certificate whose common name is
//! its [`Role`] (`world`, `base-<k>`, `uav-<i>`, `observer`: [`Role::name`], the
//! one spelling of a role). [`rights`] says, per role, which keys it may
//! put, subscribe to, hold a liveliness token on and watch the liveliness
//! of. [`access_control`] turns the table into the
//! `access_control` section of every process's Zenoh configuration, default
//! deny, so that each receiver drops what a sender has no right to send
//! (ingress), and each sender gives a peer only what it may read (egress).
//! The tests of the fleet check the processes against the same table.
//!
//! Zenoh matches a message's key against a rule by inclusion: a rule
//! `fleet/R/uav/*/move` covers a subscriber on that same expression, and a
//! put on `fleet/R/uav/3/move`. So the subscribe rights are written with
//! the expressions the processes subscribe with.

use crate::net::keys;
use messages::model::types::UavId;
use serde_json::{Value, json};

/// A fleet identity: the common name of its certificate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    World,
    /// Base replica `k`, below [`MAX_BASES`].
    Base(u8),
    Uav(UavId),
    /// Reads every key and liveliness, puts nothing (monitors, the live view).
    Observer,
    /// The Zenoh router of host `h`, below [`MAX_HOSTS`]: it forwards
    /// every key between its host's processes and the other hosts'
    /// routers, and enforces the access control on what each of them sends.
    Router(u8),
}

/// How many hosts (each with its router) a fleet may spread over. Every
/// process's access control lists each router, as it does each replica.
pub const MAX_HOSTS: u8 = 16;

/// How many base replicas a fleet may run. Every process's access control
/// lists the rights of each (a replica never started holds nothing), so no
/// process needs to be told how many there are.
pub use messages::node::MAX_BASES;

impl Role {
    /// The role's one spelling: the certificate's common name, the key and
    /// log files' stem, and how launch prints a process (`uav-3`).
    pub fn name(self) -> String {
        match self {
            Role::World => "world".into(),
            Role::Base(k) => format!("base-{k}"),
            Role::Uav(i) => format!("uav-{}", i.0),
            Role::Observer => "observer".into(),
            Role::Router(h) => format!("router-{h}"),
        }
    }

    /// The role named `s`: `world`, `observer`, a base replica as
    /// [`Role::name`] spells it (`base-1`; `base` is replica 0, the one
    /// base of a fleet without replicas), or a UAV as [`Role::name`] spells
    /// it (`uav-3`) or as launch's fault flags have always been documented
    /// (`--kill uav:3@300`). Every place that reads a role reads it here.
    pub fn parse(s: &str) -> Option<Role> {
        match s {
            "world" => Some(Role::World),
            "base" => Some(Role::Base(0)),
            "observer" => Some(Role::Observer),
            _ => {
                if let Some(k) = s.strip_prefix("base-") {
                    return number(k).filter(|&k| k < MAX_BASES).map(Role::Base);
                }
                if let Some(h) = s.strip_prefix("router-") {
                    return number(h).filter(|&h| h < MAX_HOSTS).map(Role::Router);
                }
                Role::uav_id(s)
                    .and_then(number)
                    .filter(|&i| i < UavId::MAX_FLEET)
                    .map(|i| Role::Uav(UavId(i)))
            }
        }
    }

    /// What follows `uav-` or `uav:` in `s` (whether or not it is a number).
    pub fn uav_id(s: &str) -> Option<&str> {
        s.strip_prefix("uav-").or_else(|| s.strip_prefix("uav:"))
    }

    /// Every role of a fleet of `uavs` UAVs, `bases` base replicas and
    /// `hosts` routers: world, base-0.., uav-0.., observer, router-0...
    pub fn all(uavs: u16, bases: u8, hosts: u8) -> Vec<Role> {
        let mut v = vec![Role::World];
        v.extend((0..bases).map(Role::Base));
        v.extend(UavId::fleet(uavs).map(Role::Uav));
        v.push(Role::Observer);
        v.extend((0..hosts).map(Role::Router));
        v
    }
}

/// Decimal digits as a number, in its one spelling (no sign, no leading
/// zero).
fn number<T: std::str::FromStr + ToString>(s: &str) -> Option<T> {
    let n: T = s.parse().ok()?;
    (n.to_string() == s).then_some(n)
}

/// The identity a fleet process's token names.
impl From<messages::node::Peer> for Role {
    fn from(p: messages::node::Peer) -> Role {
        use messages::node::Peer;
        match p {
            Peer::World => Role::World,
            Peer::Base(k) => Role::Base(k),
            Peer::Uav(i) => Role::Uav(i),
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// What one role may do, as key expressions of one run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Rights {
    /// Keys it may put (each receiver drops its puts elsewhere).
    pub put: Vec<String>,
    /// Key expressions it may subscribe to (and be sent samples of).
    pub subscribe: Vec<String>,
    /// Liveliness tokens it may hold.
    pub token: Vec<String>,
    /// Liveliness it may watch (subscribe to and query).
    pub liveliness: Vec<String>,
}

/// The rights of `role` in run `run` (DESIGN 6: who sends what to whom).
pub fn rights(role: Role, run: &str) -> Rights {
    match role {
        Role::World => {
            let mut r = Rights {
                put: vec![
                    keys::tick(run),
                    keys::all_uav_ticks(run),
                    keys::view_world(run),
                    keys::record_world(run),
                ],
                subscribe: vec![keys::all_moves(run)],
                token: vec![keys::alive_world(run)],
                liveliness: vec![keys::alive_all(run), keys::recorder(run)],
            };
            // While no base is heard the world passes the drones'
            // telemetry on to the drones (they link to it, not to each
            // other).
            r.subscribe.push(keys::all_telemetry(run));
            r.put.push(keys::all_relayed(run));
            r.put.push(keys::relayed_tick(run));
            r
        }
        // Each replica orders every drone on keys of its own, so a drone
        // knows who sent what (and counts orders that differ).
        Role::Base(k) => Rights {
            put: vec![
                keys::orders_from(run, k),
                keys::view_base(run),
                keys::record_base(run),
            ],
            subscribe: vec![keys::tick(run), keys::all_telemetry(run)],
            token: vec![keys::alive_base(run, k)],
            liveliness: vec![keys::alive_world(run)],
        },
        Role::Uav(id) => Rights {
            put: vec![keys::moves(run, id), keys::telemetry(run, id)],
            // Its own part of the frame; the whole frame and every drone's
            // telemetry only as the world relays them, read only: a drone
            // that hears no base allocates from them.
            subscribe: vec![
                keys::uav_tick(run, id),
                keys::orders_of(run, id),
                keys::relayed_tick(run),
                keys::all_relayed(run),
            ],
            token: vec![keys::alive_uav(run, id)],
            // The base's token (orders may stop) and the world's (its
            // frames may stop: a restarting world is waited for).
            liveliness: vec![keys::alive_world_and_base(run)],
        },
        Role::Observer => Rights {
            put: Vec::new(),
            subscribe: vec![keys::everything(run)],
            // As a recorder, the world waits for it.
            token: vec![keys::recorder(run)],
            liveliness: vec![keys::alive_all(run)],
        },
        // A router passes on what its clients and the other routers may
        // send, each checked by the router it enters at: whoever trusts
        // the fleet's routers takes from them what they forward.
        Role::Router(_) => Rights {
            put: vec![keys::everything(run)],
            subscribe: vec![keys::everything(run)],
            token: vec![keys::everything(run)],
            liveliness: vec![keys::everything(run)],
        },
    }
}

/// Zenoh's `access_control` section for a fleet of `uavs` UAVs in run
/// `run`: default deny, one subject per role (matched by certificate
/// common name), one policy per role built from [`rights`], for each of
/// the [`MAX_BASES`] replicas a fleet may have.
///
/// Ingress (what a peer of that role may send to this process): its puts,
/// its subscriber and token declarations, its liveliness interest.
/// Egress (what this process sends to a peer of that role): samples of the
/// keys it may read; declarations of every key of the run, since a peer
/// must hear this process's subscribers and tokens to route to it, and a
/// declaration carries no data.
pub fn access_control(run: &str, uavs: u16) -> Value {
    let everything = keys::everything(run);
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let rule = |id: String, flow: &str, messages: &[&str], key_exprs: &[String]| {
        json!({
            "id": id,
            "permission": "allow",
            "flows": [flow],
            "messages": messages,
            "key_exprs": key_exprs,
        })
    };
    for role in Role::all(uavs, MAX_BASES, MAX_HOSTS) {
        let name = role.name();
        let r = rights(role, run);
        let mut ids = Vec::new();
        let mut add = |suffix: &str, flow: &str, messages: &[&str], key_exprs: &[String]| {
            if key_exprs.is_empty() {
                return;
            }
            let id = format!("{name}-{suffix}");
            rules.push(rule(id.clone(), flow, messages, key_exprs));
            ids.push(id);
        };
        add("put", "ingress", &["put"], &r.put);
        add("sub", "ingress", &["declare_subscriber"], &r.subscribe);
        add("token", "ingress", &["liveliness_token"], &r.token);
        add(
            "live",
            "ingress",
            &["declare_liveliness_subscriber", "liveliness_query"],
            &r.liveliness,
        );
        add("read", "egress", &["put"], &r.subscribe);
        add(
            "decl",
            "egress",
            &[
                "declare_subscriber",
                "liveliness_token",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            std::slice::from_ref(&everything),
        );
        subjects.push(json!({ "id": name, "cert_common_names": [name] }));
        policies.push(json!({ "id": name, "rules": ids, "subjects": [name] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Zenoh's `access_control` section for a client of a host's router: it
/// links to its router alone, which enforces [`access_control`] on what
/// each process sends, so the client takes every key of run `run` from a
/// `router-<h>` certificate and nothing from any other. The table of
/// [`access_control`] grows with the fleet (8 rules a UAV), and Zenoh
/// builds it in every process that holds it: in 256 peers it cost ~20 s of
/// the two cores at start-up; a client's is one rule.
pub fn router_client_access_control(run: &str) -> Value {
    let routers: Vec<String> = (0..MAX_HOSTS).map(|h| Role::Router(h).name()).collect();
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": [{
            "id": "from-routers",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": [
                "put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query",
            ],
            "key_exprs": [keys::everything(run)],
        }],
        "subjects": [{ "id": "routers", "cert_common_names": routers }],
        "policies": [{ "id": "routers", "rules": ["from-routers"], "subjects": ["routers"] }],
    })
}

/// Does key expression `key` (no wildcards) fall under `expr`, a key
/// expression whose chunks may be `*` (one chunk) or a final `**`? What the
/// tests use to check a process's keys against [`rights`] without Zenoh.
pub fn covers(expr: &str, key: &str) -> bool {
    let (mut e, mut k) = (expr.split('/'), key.split('/'));
    loop {
        match (e.next(), k.next()) {
            (Some("**"), _) => return true,
            (None, None) => return true,
            (Some(a), Some(b)) if a == "*" || a == b => {}
            _ => return false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn role_names_round_trip() {
        for r in Role::all(12, MAX_BASES, MAX_HOSTS) {
            assert_eq!(Role::parse(&r.name()), Some(r));
        }
        assert_eq!(Role::parse("base"), Some(Role::Base(0)));
        let bad = [
            "", "uav-", "uav-x", "uav--1", "uav-1024", "Base", "uav-1 ", "uav-01",
        ];
        let bad_base = ["base-", "base-8", "base-01", "base-+1", "base-x", "base1"];
        let bad_router = ["router-", "router-16", "router-01", "router", "router-x"];
        let bad_cli = [
            "uav:", "uav:x", "uav:-1", "uav:+1", "uav:1024", "uav::1", "uav1",
        ];
        for bad in bad
            .into_iter()
            .chain(bad_cli)
            .chain(bad_base)
            .chain(bad_router)
        {
            assert_eq!(Role::parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn both_spellings_of_a_uav_read_as_one_role_printed_one_way() {
        for (cli, name, id) in [
            ("uav:0", "uav-0", 0),
            ("uav:3", "uav-3", 3),
            ("uav:255", "uav-255", 255),
        ] {
            let role = Role::Uav(UavId(id));
            assert_eq!(Role::parse(cli), Some(role), "{cli}");
            assert_eq!(Role::parse(name), Some(role), "{name}");
            assert_eq!(role.name(), name);
            assert_eq!(role.to_string(), name);
            assert_eq!(Role::parse(&role.name()), Some(role));
        }
        assert_eq!(Role::uav_id("uav:x"), Some("x"));
        assert_eq!(Role::uav_id("world"), None);
    }

    #[test]
    fn each_key_has_exactly_one_owner_and_the_observer_puts_nothing() {
        let run = "r";
        let owners = |key: &str| -> Vec<Role> {
            Role::all(4, 2, 0)
                .into_iter()
                .filter(|&r| rights(r, run).put.iter().any(|e| covers(e, key)))
                .collect()
        };
        assert_eq!(owners(&keys::tick(run)), vec![Role::World]);
        assert_eq!(owners(&keys::relayed_tick(run)), vec![Role::World]);
        assert_eq!(owners(&keys::view_world(run)), vec![Role::World]);
        let bases = vec![Role::Base(0), Role::Base(1)];
        assert_eq!(owners(&keys::view_base(run)), bases);
        for i in 0..4 {
            let id = UavId(i);
            for k in [0, 1] {
                assert_eq!(owners(&keys::orders(run, id, k)), vec![Role::Base(k)]);
            }
            assert_eq!(owners(&keys::moves(run, id)), vec![Role::Uav(id)]);
            assert_eq!(owners(&keys::telemetry(run, id)), vec![Role::Uav(id)]);
            assert_eq!(owners(&keys::uav_tick(run, id)), vec![Role::World]);
        }
        assert!(rights(Role::Observer, run).put.is_empty());
        // Its one token is the recorder's, outside every process's.
        assert_eq!(rights(Role::Observer, run).token, [keys::recorder(run)]);
        let world = rights(Role::World, run);
        assert!(
            world
                .liveliness
                .iter()
                .any(|e| covers(e, &keys::recorder(run)))
        );
    }

    #[test]
    fn a_uav_may_not_move_another_nor_order_nor_forge_or_read_anothers_frame() {
        let r = rights(Role::Uav(UavId(1)), "r");
        let may_put = |k: &str| r.put.iter().any(|e| covers(e, k));
        assert!(may_put(&keys::moves("r", UavId(1))));
        assert!(!may_put(&keys::moves("r", UavId(2))));
        assert!(!may_put(&keys::orders("r", UavId(0), 0)));
        assert!(!may_put(&keys::tick("r")));
        assert!(!may_put(&keys::moves("other-run", UavId(1))));
        // It reads its own part of the frame, no other drone's, and the
        // whole frame only as relayed while no base is heard.
        let may_read = |k: &str| r.subscribe.iter().any(|e| covers(e, k));
        assert!(may_read(&keys::uav_tick("r", UavId(1))));
        assert!(!may_read(&keys::uav_tick("r", UavId(2))));
        assert!(!may_read(&keys::tick("r")));
        assert!(may_read(&keys::relayed_tick("r")));
    }

    #[test]
    fn the_acl_is_default_deny_with_one_subject_and_policy_per_role() {
        let v = access_control("r", 3);
        assert_eq!(v["enabled"], true);
        assert_eq!(v["default_permission"], "deny");
        let names: Vec<&str> = v["subjects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["cert_common_names"][0].as_str().unwrap())
            .collect();
        let bases = (0..MAX_BASES).map(|k| format!("base-{k}"));
        let expected: Vec<String> = std::iter::once("world".to_string())
            .chain(bases)
            .chain((0..3).map(|i| format!("uav-{i}")))
            .chain(["observer".to_string()])
            .chain((0..MAX_HOSTS).map(|h| format!("router-{h}")))
            .collect();
        assert_eq!(names, expected);
        let rules = v["rules"].as_array().unwrap();
        let rule = |id: &str| rules.iter().find(|r| r["id"] == id).cloned();
        // Each replica holds its own token only.
        assert_eq!(
            rule("base-1-token").unwrap()["key_exprs"],
            json!(["fleet/r/alive/base-1"])
        );
        assert_eq!(
            rule("uav-1-put").unwrap()["key_exprs"],
            json!(["fleet/r/uav/1/move", "fleet/r/uav/1/telemetry"])
        );
        assert_eq!(
            rule("observer-read").unwrap()["key_exprs"],
            json!(["fleet/r/**"])
        );
        assert!(rule("observer-put").is_none(), "the observer puts nothing");
        // Every policy names rules that exist.
        for p in v["policies"].as_array().unwrap() {
            for id in p["rules"].as_array().unwrap() {
                assert!(rule(id.as_str().unwrap()).is_some(), "{id}");
            }
        }
    }

    #[test]
    fn a_routers_client_takes_the_runs_keys_from_routers_and_nothing_from_anyone_else() {
        let v = router_client_access_control("r");
        assert_eq!(v["default_permission"], "deny");
        let names = v["subjects"][0]["cert_common_names"].as_array().unwrap();
        assert_eq!(names.len(), usize::from(MAX_HOSTS));
        assert_eq!(names[0], "router-0");
        assert_eq!(v["subjects"].as_array().unwrap().len(), 1);
        assert_eq!(v["rules"][0]["key_exprs"], json!(["fleet/r/**"]));
        // A router may forward every key, as it is trusted to.
        let r = rights(Role::Router(3), "r");
        assert!(r.put.iter().any(|e| covers(e, &keys::tick("r"))));
    }

    #[test]
    fn a_uav_watches_the_world_and_the_base_but_no_other_uav() {
        let r = rights(Role::Uav(UavId(1)), "r");
        let may_watch = |k: &str| r.liveliness.iter().any(|e| covers(e, k));
        assert!(may_watch(&keys::alive_world("r")));
        assert!(may_watch(&keys::alive_base("r", 0)));
        assert!(may_watch(&keys::alive_base("r", 7)));
        assert!(!may_watch(&keys::alive_uav("r", UavId(2))));
    }

    #[test]
    fn covers_follows_zenoh_wildcards() {
        assert!(covers("fleet/r/uav/*/move", "fleet/r/uav/3/move"));
        assert!(covers("fleet/r/**", "fleet/r/uav/3/move"));
        assert!(covers("fleet/r/tick", "fleet/r/tick"));
        assert!(!covers("fleet/r/uav/*/move", "fleet/r/uav/3/orders"));
        assert!(!covers("fleet/r/tick", "fleet/r/tick/x"));
        assert!(!covers("fleet/r/uav/*/move", "fleet/r/uav/move"));
    }
}
