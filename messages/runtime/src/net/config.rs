//! Zenoh flags and configuration shared by every process (feature `net`).
//!
//! Defaults are the safe ones for a local fleet and for CI: peer mode,
//! multicast scouting off (gossip would otherwise advertise every interface),
//! and explicit endpoints that `launch` hands to each child. This function is
//! the only place in the workspace where Zenoh's JSON5 keys are written.
//!
//! Security is on by default: a process needs `--keys DIR` (its identity,
//! [`crate::net::security`]) and then links only over mutually authenticated
//! TLS (`tls/` endpoints) with the fleet's access control
//! ([`crate::net::acl::access_control`]); `--insecure` gives plain TCP, no
//! certificates and no access control. Neither is an error.
//!
//! An outside process joining a fleet (a monitor, the live view) builds its
//! configuration the same way, as the read-only `observer`:
//!
//! ```no_run
//! use fleet_runtime::net::acl::Role;
//! use fleet_runtime::net::config::{Identity, ZenohArgs, zenoh_config};
//! let args = ZenohArgs {
//!     connect: vec!["tls/127.0.0.1:7447".into()],
//!     keys: Some(fleet_runtime::net::security::run_keys_dir("my-run")),
//!     ..ZenohArgs::default()
//! };
//! let config = zenoh_config(&args, &Identity::new(Role::Observer, "my-run", 3))?;
//! # Ok::<(), fleet_runtime::net::config::ConfigError>(())
//! ```

use crate::net::acl::{self, Role};
use crate::net::security::{self, CredError, Credentials};
use std::path::{Path, PathBuf};
use zenoh::Config;

/// Lease every process of a fleet of up to 266 UAVs announces, in ms (a
/// larger fleet's is longer: `messages::node::slowdown`). A frozen or
/// cut-off process is declared gone after about one lease of *its own*
/// (ZENOH.md measured ~0.8 s for 1000 ms); 200 ms worked idle but is
/// risky on 2 cores.
pub const LEASE_MS: u64 = 1000;

/// How often a connect to a peer that is not up yet is retried, in ms.
pub const RETRY_MS: u64 = 200;

/// `<process> run`: a fleet process's own flags `A` (which `launch` builds
/// without Zenoh) and its Zenoh flags.
#[derive(Debug, clap::Args)]
pub struct RunCmd<A: clap::Args> {
    #[command(flatten)]
    pub args: A,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// The Zenoh flags of a process.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct ZenohArgs {
    /// Endpoints to connect to (Zenoh syntax, e.g. tcp/127.0.0.1:7447); repeatable.
    #[arg(long = "connect", value_name = "ENDPOINT", value_parser = endpoint)]
    pub connect: Vec<String>,
    /// Endpoints to listen on (Zenoh syntax); repeatable. Default: none.
    #[arg(long = "listen", value_name = "ENDPOINT", value_parser = endpoint)]
    pub listen: Vec<String>,
    /// Connect as a client of a router instead of as a peer.
    #[arg(long, conflicts_with = "router")]
    pub client: bool,
    /// Run as a router (`launch router`, a host's router): it forwards
    /// between its clients and the routers it links to.
    #[arg(long)]
    pub router: bool,
    /// Turn multicast scouting on (off by default: it reaches beyond loopback).
    #[arg(long)]
    pub multicast: bool,
    /// The fleet's key folder (`launch keys`): `ca.pem` and this process's
    /// `ROLE.pem` / `ROLE.key`. Every link is then mutual TLS with the
    /// fleet's access control; endpoints are `tls/...`.
    #[arg(long, value_name = "DIR", conflicts_with = "insecure")]
    pub keys: Option<PathBuf>,
    /// Plain TCP, no certificates, no access control (for plain Zenoh tools).
    #[arg(long)]
    pub insecure: bool,
}

/// An endpoint as a fleet's links are written, `PROTO/HOST:PORT`
/// (`tls/127.0.0.1:7447`), checked when the flag is read: Zenoh would take
/// `tls/garbage` and fail only when linking, or refuse a bad port with its
/// own internals in the message.
pub fn endpoint(s: &str) -> Result<String, String> {
    let shape = "give PROTO/HOST:PORT, e.g. tls/127.0.0.1:7447";
    let (proto, addr) = s
        .split_once('/')
        .filter(|(p, a)| !p.is_empty() && !a.is_empty())
        .ok_or_else(|| format!("not an endpoint: {shape}"))?;
    if !proto.chars().all(|c| c.is_ascii_alphanumeric()) {
        return Err(format!("'{proto}' is no protocol: {shape}"));
    }
    // Zenoh's own options (`#iface=...`, `?...`) follow the address.
    let addr = addr.split(['#', '?']).next().unwrap_or_default();
    let (host, port) = addr
        .rsplit_once(':')
        .filter(|(h, _)| !h.is_empty())
        .ok_or_else(|| format!("no HOST:PORT in '{addr}': {shape}"))?;
    match port.parse::<u16>() {
        Ok(p) if p > 0 => {}
        _ => return Err(format!("'{port}' is no port (1 to 65535)")),
    }
    if host.contains('/') {
        return Err(format!("'{host}' is no host: {shape}"));
    }
    Ok(s.to_string())
}

/// Who a process is in its fleet: its role (the certificate it presents)
/// and the run and fleet size its access control is written for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    pub role: Role,
    pub run: String,
    pub uavs: u16,
    /// Whether this process enforces the access control itself (always,
    /// but in the fleet's fixtures: see [`Identity::foreign`]).
    pub enforce: bool,
}

impl Identity {
    pub fn new(role: Role, run: &str, uavs: u16) -> Identity {
        Identity {
            role,
            run: run.to_string(),
            uavs,
            enforce: true,
        }
    }

    /// A foreign Zenoh tool that holds a fleet certificate: mutual TLS but
    /// no access control of its own. Only for the fleet's tests and
    /// fixtures, to prove that the *receivers* enforce the rights (a
    /// sender's own access control would stop its forgeries first).
    pub fn foreign(role: Role, run: &str, uavs: u16) -> Identity {
        Identity {
            enforce: false,
            ..Identity::new(role, run, uavs)
        }
    }
}

/// How a process links to its fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// Plain TCP, no access control.
    Insecure,
    /// Mutual TLS with these checked files, and the fleet's access control.
    Mtls(Credentials),
}

impl Security {
    /// `"mtls+acl"` or `"none"`, as reports and progress lines say it.
    pub fn name(&self) -> &'static str {
        match self {
            Security::Insecure => "none",
            Security::Mtls(_) => "mtls+acl",
        }
    }
}

/// Why a process's Zenoh configuration could not be made: one line each.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error(
        "no credentials: give --keys DIR (make one with `launch keys --out DIR`) or --insecure"
    )]
    NoCredentials,
    #[error(transparent)]
    Credentials(#[from] CredError),
    #[error("{flag} {endpoint}: a secure fleet links over tls/ only (or run with --insecure)")]
    PlainEndpoint {
        flag: &'static str,
        endpoint: String,
    },
    #[error("zenoh configuration: {0}")]
    Zenoh(zenoh::Error),
}

impl ZenohArgs {
    /// Checks the credentials these flags name for `role`, before anything
    /// starts: [`Security::Mtls`] with `--keys`, [`Security::Insecure`]
    /// with `--insecure`.
    pub fn security(&self, role: Role) -> Result<Security, ConfigError> {
        match (&self.keys, self.insecure) {
            (_, true) => Ok(Security::Insecure),
            (Some(dir), false) => Ok(Security::Mtls(security::check(dir, role)?)),
            (None, false) => Err(ConfigError::NoCredentials),
        }
    }
}

impl ZenohArgs {
    /// The flags as command-line arguments, for spawning a child: the one
    /// writer of a child's Zenoh flags (launch's endpoints and its key
    /// flags are written here too), so they read back as they were meant.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        for c in &self.connect {
            v.push("--connect".into());
            v.push(c.clone());
        }
        for l in &self.listen {
            v.push("--listen".into());
            v.push(l.clone());
        }
        if self.client {
            v.push("--client".into());
        }
        if self.router {
            v.push("--router".into());
        }
        if self.multicast {
            v.push("--multicast".into());
        }
        if let Some(k) = &self.keys {
            v.push("--keys".into());
            v.push(k.display().to_string());
        }
        if self.insecure {
            v.push("--insecure".into());
        }
        v
    }
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).expect("a list of strings serializes")
}

fn json_str(p: &Path) -> String {
    serde_json::Value::String(p.display().to_string()).to_string()
}

/// The Zenoh configuration for these flags and this identity: with
/// `--keys`, the credentials checked ([`security::check`]), mutual TLS
/// and the fleet's access control; with `--insecure`, plain TCP.
pub fn zenoh_config(args: &ZenohArgs, me: &Identity) -> Result<Config, ConfigError> {
    // A foreign tool presents whatever it holds (an expired or another
    // CA's certificate too): the fleet, not the tool, must refuse it.
    let sec = match (&args.keys, me.enforce) {
        (Some(dir), false) if !args.insecure => Security::Mtls(Credentials {
            ca: dir.join(security::CA_CERT),
            cert: security::cert_file(dir, me.role),
            key: security::key_file(dir, me.role),
        }),
        _ => args.security(me.role)?,
    };
    let mut c = plain_config(args).map_err(ConfigError::Zenoh)?;
    // A large fleet's processes may wait for the two cores longer than a
    // small fleet's lease (messages::node::slowdown).
    let lease = LEASE_MS * u64::from(messages::node::slowdown(me.uavs));
    c.insert_json5("transport/link/tx/lease", &lease.to_string())
        .map_err(ConfigError::Zenoh)?;
    if let Security::Mtls(cred) = &sec {
        for (flag, list) in [("--listen", &args.listen), ("--connect", &args.connect)] {
            if let Some(e) = list.iter().find(|e| !e.starts_with("tls/")) {
                return Err(ConfigError::PlainEndpoint {
                    flag,
                    endpoint: e.clone(),
                });
            }
        }
        tls(&mut c, cred).map_err(ConfigError::Zenoh)?;
        if !me.enforce {
            return Ok(c);
        }
        let acl = if args.client {
            acl::router_client_access_control(&me.run)
        } else {
            acl::access_control(&me.run, me.uavs)
        }
        .to_string();
        c.insert_json5("access_control", &acl)
            .map_err(ConfigError::Zenoh)?;
    }
    Ok(c)
}

fn tls(c: &mut Config, cred: &Credentials) -> zenoh::Result<()> {
    let (ca, cert, key) = (
        json_str(&cred.ca),
        json_str(&cred.cert),
        json_str(&cred.key),
    );
    c.insert_json5("transport/link/tls/root_ca_certificate", &ca)?;
    c.insert_json5("transport/link/tls/enable_mtls", "true")?;
    // The peer's identity is its certificate's common name, which the
    // access control checks on every message; its address proves nothing
    // more (a drone's changes with its link), so names are not matched.
    c.insert_json5("transport/link/tls/verify_name_on_connect", "false")?;
    c.insert_json5("transport/link/tls/listen_private_key", &key)?;
    c.insert_json5("transport/link/tls/listen_certificate", &cert)?;
    c.insert_json5("transport/link/tls/connect_private_key", &key)?;
    c.insert_json5("transport/link/tls/connect_certificate", &cert)?;
    Ok(())
}

/// The configuration of the flags without security.
fn plain_config(args: &ZenohArgs) -> zenoh::Result<Config> {
    let mut c = Config::default();
    let mode = match (args.client, args.router) {
        (true, _) => "client",
        (false, true) => "router",
        (false, false) => "peer",
    };
    c.insert_json5("mode", &format!("\"{mode}\""))?;
    if args.router {
        // A router is what a host's processes all connect to at once:
        // Zenoh's default of 100 links being opened at a time refused most
        // of 256 clients started together (ZENOH.md), and a fleet of 1024
        // passes the default of 1000 sessions. Only the router takes the
        // burst: on 2 cores, every peer of a peer-to-peer fleet raised so
        // lost established links' leases to the handshakes.
        let links = 2 * usize::from(messages::UavId::MAX_FLEET) + 64;
        c.insert_json5("transport/unicast/accept_pending", &links.to_string())?;
        c.insert_json5("transport/unicast/max_sessions", &links.to_string())?;
    }
    c.insert_json5(
        "scouting/multicast/enabled",
        if args.multicast { "true" } else { "false" },
    )?;
    // Gossip stays on (Zenoh's peers need it), but peers do not connect
    // by themselves to the peers it tells of: a process links only to the
    // endpoints it is given (the fleet's UAVs need no links to each other;
    // autoconnect would mesh them all).
    if !args.multicast {
        c.insert_json5(
            "scouting/gossip/autoconnect",
            r#"{ router: [], peer: [], client: [] }"#,
        )?;
    }
    c.insert_json5("listen/endpoints", &json_list(&args.listen))?;
    c.insert_json5("connect/endpoints", &json_list(&args.connect))?;
    // Do not fail at start-up if a peer is not listening yet: connect in
    // the background and keep retrying, also after a link is lost (a peer
    // reconnects to the endpoints it was given). This is Zenoh's default
    // for peers (-1, no exit on failure); 0 would try once and give up,
    // Zenoh's default for a client: a client of a host's router started
    // before the router is up waits for it instead.
    c.insert_json5("connect/timeout_ms", "{ router: -1, peer: -1, client: -1 }")?;
    c.insert_json5(
        "connect/retry",
        &format!(
            "{{ period_init_ms: {RETRY_MS}, period_max_ms: {RETRY_MS}, period_increase_factor: 1.0 }}"
        ),
    )?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endpoint_is_proto_host_and_port_or_one_line_saying_what_is_missing() {
        for ok in [
            "tls/127.0.0.1:7447",
            "tcp/localhost:1",
            "tcp/[::1]:7447",
            "tcp/10.0.0.1:7447#iface=veth0",
        ] {
            assert_eq!(endpoint(ok).as_deref(), Ok(ok));
        }
        for (bad, why) in [
            ("garbage", "not an endpoint: give PROTO/HOST:PORT"),
            ("tls/garbage", "no HOST:PORT in 'garbage'"),
            ("tls/127.0.0.1:99999", "'99999' is no port (1 to 65535)"),
            ("tls/127.0.0.1:0", "'0' is no port"),
            ("t l s/127.0.0.1:7447", "'t l s' is no protocol"),
            ("tcp/:7447", "no HOST:PORT in ':7447'"),
        ] {
            let e = endpoint(bad).unwrap_err();
            assert!(e.starts_with(why), "{bad}: {e}");
        }
        // As a flag: clap's one line with it.
        use clap::Parser;
        #[derive(Parser)]
        struct Flags {
            #[command(flatten)]
            z: ZenohArgs,
        }
        let e = Flags::try_parse_from(["x", "--connect", "tls/garbage"]).err();
        let e = e.map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.contains("invalid value 'tls/garbage' for '--connect"),
            "{e}"
        );
    }

    #[test]
    fn configs_are_built_from_flags() {
        let a = ZenohArgs {
            connect: vec!["tcp/127.0.0.1:7001".into()],
            listen: vec!["tcp/127.0.0.1:7002".into()],
            client: false,
            router: false,
            multicast: false,
            keys: None,
            insecure: true,
        };
        assert!(zenoh_config(&a, &me()).is_ok());
        assert_eq!(
            a.to_args(),
            vec![
                "--connect",
                "tcp/127.0.0.1:7001",
                "--listen",
                "tcp/127.0.0.1:7002",
                "--insecure"
            ]
        );
    }

    #[test]
    fn the_flags_read_back_as_written() {
        let all = ZenohArgs {
            connect: vec!["tls/127.0.0.1:7001".into(), "tls/127.0.0.1:7003".into()],
            listen: vec!["tls/127.0.0.1:7002".into()],
            client: true,
            router: false,
            multicast: true,
            keys: Some(PathBuf::from("/tmp/some keys")),
            insecure: false,
        };
        let insecure = ZenohArgs {
            insecure: true,
            ..ZenohArgs::default()
        };
        for a in [all, insecure, ZenohArgs::default()] {
            let back = crate::process::parse_flags::<ZenohArgs>(a.to_args());
            assert_eq!(back.unwrap(), a);
        }
    }

    fn me() -> Identity {
        Identity::new(Role::Uav(messages::UavId(1)), "r", 3)
    }

    #[test]
    fn a_large_fleet_announces_a_longer_lease() {
        let a = ZenohArgs {
            insecure: true,
            ..ZenohArgs::default()
        };
        let lease = |uavs: u16| {
            let me = Identity::new(Role::Uav(messages::UavId(0)), "r", uavs);
            let c = zenoh_config(&a, &me).unwrap();
            c.get_json("transport/link/tx/lease").unwrap()
        };
        assert_eq!(lease(3), "1000");
        assert_eq!(lease(256), "1000");
        assert_eq!(lease(1024), "7000");
    }

    #[test]
    fn without_keys_or_insecure_there_is_no_config() {
        let e = zenoh_config(&ZenohArgs::default(), &me()).unwrap_err();
        assert!(e.to_string().contains("give --keys DIR"), "{e}");
    }

    #[test]
    fn a_secure_config_takes_tls_endpoints_only_and_names_bad_files() {
        let d = std::env::temp_dir().join(format!("net-keys-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        security::make_keys(&d, 3, 1, 1, false).unwrap();
        let a = ZenohArgs {
            listen: vec!["tls/127.0.0.1:7002".into()],
            connect: vec!["tls/127.0.0.1:7001".into()],
            keys: Some(d.clone()),
            ..ZenohArgs::default()
        };
        let c = zenoh_config(&a, &me()).unwrap();
        let text = format!("{c:?}");
        assert!(text.contains("uav-1.pem"), "{text}");
        assert_eq!(a.security(me().role).unwrap().name(), "mtls+acl");
        let plain = ZenohArgs {
            connect: vec!["tcp/127.0.0.1:7001".into()],
            ..a.clone()
        };
        let e = zenoh_config(&plain, &me()).unwrap_err().to_string();
        assert!(
            e.contains("--connect tcp/127.0.0.1:7001: a secure fleet"),
            "{e}"
        );
        let stranger = Identity::new(Role::Uav(messages::UavId(9)), "r", 3);
        let e = zenoh_config(&a, &stranger).unwrap_err().to_string();
        assert!(e.contains("uav-9.pem: missing"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_bad_endpoint_is_an_error_not_a_panic() {
        let a = ZenohArgs {
            listen: vec!["nonsense".into()],
            insecure: true,
            ..ZenohArgs::default()
        };
        assert!(zenoh_config(&a, &me()).is_err());
    }
}
