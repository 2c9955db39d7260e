//! Who a fleet's processes are ([`Role`]) and the loopback ports they
//! listen on ([`Ports`]): what the supervisor and the endpoint plan share.

use anyhow::{Context, Result};
use std::net::TcpListener;

/// Which process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    World,
    Base,
    Uav(u8),
}

impl Role {
    pub fn name(self) -> String {
        match self {
            Role::World => "world".into(),
            Role::Base => "base".into(),
            Role::Uav(i) => format!("uav:{i}"),
        }
    }

    /// The binary the process runs.
    pub fn binary(self) -> &'static str {
        match self {
            Role::World => "fire-world",
            Role::Base => "base-station",
            Role::Uav(_) => "uav-agent",
        }
    }

    /// Its log's file name in `--log-dir`.
    pub fn log_name(self) -> String {
        match self {
            Role::World => "world.log".into(),
            Role::Base => "base.log".into(),
            Role::Uav(i) => format!("uav-{i}.log"),
        }
    }
}

/// The ports of a fleet, one per process, reserved by binding 127.0.0.1:0
/// and reading the port back. All different, so that the world and the
/// base can also share the hub namespace of `--netns` (whose fresh
/// namespaces have every port free).
#[derive(Debug, Clone)]
pub struct Ports {
    pub world: u16,
    pub base: u16,
    pub uavs: Vec<u16>,
}

impl Ports {
    pub fn reserve(uavs: u16) -> Result<Ports> {
        // All held at once so that no two are the same, then released for
        // the children to bind.
        let held: Vec<TcpListener> = (0..usize::from(uavs) + 2)
            .map(|_| TcpListener::bind("127.0.0.1:0"))
            .collect::<std::io::Result<_>>()
            .context("reserving loopback ports")?;
        let mut ports = held
            .iter()
            .map(|l| l.local_addr().map(|a| a.port()))
            .collect::<std::io::Result<Vec<u16>>>()?;
        let world = ports.remove(0);
        let base = ports.remove(0);
        Ok(Ports {
            world,
            base,
            uavs: ports,
        })
    }
}
