//! Zenoh flags and configuration shared by every process (feature `net`).
//!
//! Defaults are the safe ones for a local fleet and for CI: peer mode,
//! multicast scouting off (gossip would otherwise advertise every interface),
//! and explicit endpoints that `launch` hands to each child. This function is
//! the only place in the workspace where Zenoh's JSON5 keys are written.

use zenoh::Config;

/// Lease every process announces, in ms. A frozen or cut-off process is
/// declared gone after about one lease of *its own* (ZENOH.md measured
/// ~0.8 s for 1000 ms); 200 ms worked idle but is risky on 2 cores.
pub const LEASE_MS: u64 = 1000;

/// How often a connect to a peer that is not up yet is retried, in ms.
pub const RETRY_MS: u64 = 200;

/// The Zenoh flags of a process.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct ZenohArgs {
    /// Endpoints to connect to (Zenoh syntax, e.g. tcp/127.0.0.1:7447); repeatable.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on (Zenoh syntax); repeatable. Default: none.
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Connect as a client of a router instead of as a peer.
    #[arg(long)]
    pub client: bool,
    /// Turn multicast scouting on (off by default: it reaches beyond loopback).
    #[arg(long)]
    pub multicast: bool,
}

impl ZenohArgs {
    /// The flags as command-line arguments, for spawning a child.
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
        if self.multicast {
            v.push("--multicast".into());
        }
        v
    }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items
        .iter()
        .map(|s| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\"")))
        .collect();
    format!("[{}]", quoted.join(","))
}

/// The Zenoh configuration for these flags.
pub fn zenoh_config(args: &ZenohArgs) -> zenoh::Result<Config> {
    let mut c = Config::default();
    let mode = if args.client { "client" } else { "peer" };
    c.insert_json5("mode", &format!("\"{mode}\""))?;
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
    c.insert_json5("transport/link/tx/lease", &LEASE_MS.to_string())?;
    // Do not fail at start-up if a peer is not listening yet: connect in
    // the background and keep retrying, also after a link is lost (a peer
    // reconnects to the endpoints it was given). This is Zenoh's default
    // for peers (-1, no exit on failure); 0 would try once and give up.
    c.insert_json5("connect/timeout_ms", "{ router: -1, peer: -1, client: 0 }")?;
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
    fn configs_are_built_from_flags() {
        let a = ZenohArgs {
            connect: vec!["tcp/127.0.0.1:7001".into()],
            listen: vec!["tcp/127.0.0.1:7002".into()],
            client: false,
            multicast: false,
        };
        assert!(zenoh_config(&a).is_ok());
        assert_eq!(
            a.to_args(),
            vec![
                "--connect",
                "tcp/127.0.0.1:7001",
                "--listen",
                "tcp/127.0.0.1:7002"
            ]
        );
    }

    #[test]
    fn a_bad_endpoint_is_an_error_not_a_panic() {
        let a = ZenohArgs {
            listen: vec!["nonsense".into()],
            ..ZenohArgs::default()
        };
        assert!(zenoh_config(&a).is_err());
    }
}
