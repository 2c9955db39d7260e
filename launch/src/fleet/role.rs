//! Who a fleet's processes are ([`Role`]) and the loopback ports they
//! listen on ([`Ports`]): what the supervisor and the endpoint plan share.

use anyhow::{Context, Result};
use fleet_runtime::net::acl;
use messages::UavId;
use std::net::TcpListener;
use std::str::FromStr;

/// A process launch starts and supervises. Not a second vocabulary of
/// roles: each is the fleet identity [`acl::Role`] it runs as (which also
/// has the observer, an identity that is no process of launch's), and it
/// is spelt and read as that identity is (`world`, `base`, `uav-3`; the
/// fault flags' documented `uav:3` is read too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    World,
    Base,
    Uav(u8),
}

impl Role {
    /// The identity the process runs as (its certificate).
    pub fn identity(self) -> acl::Role {
        match self {
            Role::World => acl::Role::World,
            Role::Base => acl::Role::Base,
            Role::Uav(i) => acl::Role::Uav(UavId(i)),
        }
    }

    /// The process of an identity; `None` for the observer.
    pub fn of(identity: acl::Role) -> Option<Role> {
        match identity {
            acl::Role::World => Some(Role::World),
            acl::Role::Base => Some(Role::Base),
            acl::Role::Uav(id) => Some(Role::Uav(id.0)),
            acl::Role::Observer => None,
        }
    }

    /// `world`, `base`, `uav-3`: [`acl::Role::name`].
    pub fn name(self) -> String {
        self.identity().name()
    }

    /// The binary the process runs.
    pub fn binary(self) -> &'static str {
        match self {
            Role::World => "fire-world",
            Role::Base => "base-station",
            Role::Uav(_) => "uav-agent",
        }
    }

    /// Parses `world`, `base`, `uav:ID` or `uav-ID` (ID below `uavs`).
    pub fn parse(who: &str, uavs: u16) -> Result<Role> {
        who.parse::<Role>()
            .map_err(anyhow::Error::msg)?
            .within(uavs)
    }

    /// The role, if it is a process of a fleet of `uavs` UAVs.
    pub fn within(self, uavs: u16) -> Result<Role> {
        match self {
            Role::Uav(id) if u16::from(id) >= uavs => {
                anyhow::bail!("'{self}': no UAV {id} in a fleet of {uavs} (ids 0..{uavs})")
            }
            r => Ok(r),
        }
    }

    /// Its log's file name in `--log-dir`: `world.log`, `uav-3.log`.
    pub fn log_name(self) -> String {
        format!("{}.log", self.name())
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// `world`, `base`, `uav-ID` or `uav:ID`, whatever the fleet's size, read
/// by [`acl::Role::parse`]; the error names what was wrong.
impl FromStr for Role {
    type Err = String;

    fn from_str(who: &str) -> Result<Role, String> {
        match acl::Role::parse(who).and_then(Role::of) {
            Some(role) => Ok(role),
            None => match acl::Role::uav_id(who) {
                Some(id) => Err(format!("'{who}': '{id}' is not a UAV id")),
                None => Err(format!("'{who}': expected world, base or uav:ID")),
            },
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_spelt_as_its_identity_and_read_in_both_spellings() {
        for role in [
            Role::World,
            Role::Base,
            Role::Uav(0),
            Role::Uav(3),
            Role::Uav(255),
        ] {
            assert_eq!(role.name(), role.identity().name());
            assert_eq!(role.to_string(), role.name());
            assert_eq!(role.name().parse::<Role>(), Ok(role));
            assert_eq!(Role::of(role.identity()), Some(role));
        }
        assert_eq!(Role::Uav(3).name(), "uav-3");
        assert_eq!("uav:3".parse::<Role>(), Ok(Role::Uav(3)));
        assert_eq!("uav-3".parse::<Role>(), Ok(Role::Uav(3)));
        assert_eq!(Role::of(acl::Role::Observer), None);
    }

    #[test]
    fn a_wrong_process_says_what_is_wrong() {
        let err = |s: &str| s.parse::<Role>().unwrap_err();
        assert_eq!(err("moon"), "'moon': expected world, base or uav:ID");
        assert_eq!(
            err("observer"),
            "'observer': expected world, base or uav:ID"
        );
        assert_eq!(err("uav:x"), "'uav:x': 'x' is not a UAV id");
        assert_eq!(err("uav-300"), "'uav-300': '300' is not a UAV id");
    }

    #[test]
    fn log_names_are_unchanged() {
        assert_eq!(Role::World.log_name(), "world.log");
        assert_eq!(Role::Base.log_name(), "base.log");
        assert_eq!(Role::Uav(2).log_name(), "uav-2.log");
    }
}
