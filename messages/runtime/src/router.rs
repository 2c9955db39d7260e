//! A host's Zenoh router (feature `net`): `launch router`.
//!
//! A fleet spread over hosts runs one router per host. The host's
//! processes join it as clients on its loopback, and the routers link to
//! the hub's (rmw_zenoh's recommended deployment). So a world or a base
//! keeps one link whatever the fleet's size, and the TLS handshakes of a
//! fleet starting up all land on the routers, which are configured for the
//! burst ([`crate::net::config`]).
//!
//! The router presents the certificate `router-<host>` and enforces the
//! fleet's access control on every client and router it hears from: a
//! drone's forgery stops at its own host's router. The clients take what
//! a router forwards ([`crate::net::acl::rights`] of `Router`): the router
//! is the fleet's, as the CA is.

use crate::net::acl::{MAX_HOSTS, Role};
use crate::net::config::{ConfigError, Identity, ZenohArgs, zenoh_config};
use crate::shell::{ExitLine, Traffic, stop_requests};
use messages::node::Malformed;
use std::io::Write;
use std::time::Duration;

/// `launch router`'s own flags (beside its Zenoh flags).
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct RouterArgs {
    /// The run id: the access control covers `fleet/<run>/` only.
    #[arg(long)]
    pub run: String,
    /// Number of UAVs of the fleet (its access control names each).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=i64::from(messages::UavId::MAX_FLEET)))]
    pub uavs: u16,
    /// This host's number: the router presents certificate `router-<H>`.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..i64::from(MAX_HOSTS)))]
    pub host: u8,
    /// Treat end of file on stdin as a stop request (set by `launch`).
    #[arg(long)]
    pub watch_stdin: bool,
}

impl RouterArgs {
    /// The flags as command-line arguments (`launch` spawns a router with them).
    pub fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        crate::process::push_pairs(
            &mut v,
            [
                ("--run", self.run.clone()),
                ("--uavs", self.uavs.to_string()),
                ("--host", self.host.to_string()),
            ],
        );
        if self.watch_stdin {
            v.push("--watch-stdin".into());
        }
        v
    }
}

/// Why a router did not run: one line each.
#[derive(Debug, thiserror::Error)]
pub enum RouterError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{0}")]
    RunId(String),
    #[error("the router's runtime: {0}")]
    Runtime(std::io::Error),
    #[error("zenoh: {0}")]
    Zenoh(zenoh::Error),
}

/// The router's Zenoh configuration: `zenoh` in router mode, as
/// `router-<host>` of the fleet.
pub fn router_config(a: &RouterArgs, zenoh: &ZenohArgs) -> Result<zenoh::Config, RouterError> {
    crate::net::keys::check_run_id(&a.run).map_err(|e| RouterError::RunId(e.to_string()))?;
    let z = ZenohArgs {
        router: true,
        client: false,
        ..zenoh.clone()
    };
    Ok(zenoh_config(
        &z,
        &Identity::new(Role::Router(a.host), &a.run, a.uavs),
    )?)
}

/// Runs the router until a stop request, then writes its exit line (the
/// access-control denials it counted: in a routed fleet, a forgery is
/// refused here).
pub fn run_router(a: &RouterArgs, zenoh: &ZenohArgs) -> Result<(), RouterError> {
    let config = router_config(a, zenoh)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(RouterError::Runtime)?;
    let r = rt.block_on(async {
        let stop = stop_requests(a.watch_stdin);
        let session = zenoh::open(config).await.map_err(RouterError::Zenoh)?;
        tracing::info!(host = a.host, zid = %session.zid(), "router up");
        stop.await;
        let _ = tokio::time::timeout(crate::shell::CLOSE_WAIT, session.close()).await;
        Ok(())
    });
    rt.shutdown_timeout(Duration::from_millis(500));
    let role = Role::Router(a.host).name();
    let line = ExitLine::new(&role, &Malformed::default(), Traffic::default());
    let mut o = std::io::stdout().lock();
    let _ = serde_json::to_string(&line)
        .map_err(std::io::Error::other)
        .and_then(|l| writeln!(o, "{l}"))
        .and_then(|()| o.flush());
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flags_read_back_and_a_router_is_a_router_whatever_it_is_told() {
        let a = RouterArgs {
            run: "r-1".into(),
            uavs: 12,
            host: 3,
            watch_stdin: true,
        };
        assert_eq!(
            crate::process::parse_flags::<RouterArgs>(a.to_args()).unwrap(),
            a
        );
        let z = ZenohArgs {
            client: true,
            insecure: true,
            listen: vec!["tcp/127.0.0.1:7447".into()],
            ..ZenohArgs::default()
        };
        let c = format!("{:?}", router_config(&a, &z).unwrap());
        assert!(c.contains("Router"), "{c}");
        let bad = RouterArgs {
            run: "a b".into(),
            ..a
        };
        assert!(router_config(&bad, &z).is_err());
        assert!(
            crate::process::parse_flags::<RouterArgs>(
                ["--run", "r", "--host", "16"].map(String::from)
            )
            .is_err()
        );
    }
}
