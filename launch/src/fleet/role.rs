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
/// fault flags' documented `uav:3` is read too; `base` is `base-0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    World,
    /// Base replica `k`.
    Base(u8),
    Uav(u16),
    /// The Zenoh router of host `h` (`launch router`).
    Router(u8),
}

/// How many processes of each kind a fleet has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    pub uavs: u16,
    /// Base replicas, 1..=[`acl::MAX_BASES`].
    pub bases: u8,
    /// Hosts, each with a router its processes are clients of,
    /// 1..=[`acl::MAX_HOSTS`]; 0: no routers, the processes are peers.
    pub hosts: u8,
}

impl Size {
    /// A peer-to-peer fleet.
    pub const fn new(uavs: u16, bases: u8) -> Size {
        Size {
            uavs,
            bases,
            hosts: 0,
        }
    }

    /// Every process: the routers, the world, the bases, then the UAVs in
    /// id order.
    pub fn roles(self) -> impl Iterator<Item = Role> {
        (0..self.hosts)
            .map(Role::Router)
            .chain(std::iter::once(Role::World))
            .chain((0..self.bases).map(Role::Base))
            .chain((0..self.uavs).map(Role::Uav))
    }
}

/// What `launch fleet`'s run needs to start one host's share of a plan
/// (`launch host`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Share {
    /// The processes of this host, its router first.
    pub roles: Vec<Role>,
    pub placement: Placement,
    /// Each host's router's port, in router order.
    pub router_ports: Vec<u16>,
    /// The world's host's router.
    pub hub: std::net::SocketAddrV4,
}

/// Checks a fleet's size as the flags' ranges do (for a plan file).
pub fn check_sizes(uavs: u16, bases: u8) -> Result<()> {
    if uavs == 0 || uavs > UavId::MAX_FLEET {
        anyhow::bail!(
            "uavs = {uavs}: a fleet has at least one UAV and at most {}",
            UavId::MAX_FLEET
        );
    }
    if bases == 0 || bases > acl::MAX_BASES {
        anyhow::bail!(
            "bases = {bases}: a fleet has 1 to {} base replicas",
            acl::MAX_BASES
        );
    }
    Ok(())
}

/// Which host each process of a fleet runs on (none, peer to peer): each
/// router on its own, the world on host 0, the bases and the UAVs where
/// [`Placement::blocks`] or a plan file puts them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    hosts: u8,
    /// Per UAV, per base replica: its host.
    uavs: Vec<u8>,
    bases: Vec<u8>,
}

impl Placement {
    pub fn new(hosts: u8, uavs: Vec<u8>, bases: Vec<u8>) -> Placement {
        Placement { hosts, uavs, bases }
    }

    /// `launch fleet --hosts`: the bases on host 0 with the world, the
    /// UAVs in blocks of consecutive ids, as even as they divide.
    pub fn blocks(size: Size) -> Placement {
        let h = u32::from(size.hosts);
        let n = u32::from(size.uavs.max(1));
        let uavs = (0..size.uavs)
            .map(|i| u8::try_from(u32::from(i) * h / n).unwrap_or(u8::MAX))
            .collect();
        Placement::new(size.hosts, uavs, vec![0; usize::from(size.bases)])
    }

    /// The fleet's size, with these hosts.
    pub fn size(&self, uavs: u16, bases: u8) -> Size {
        Size {
            uavs,
            bases,
            hosts: self.hosts,
        }
    }

    /// The host `role` runs on; `None` peer to peer.
    pub fn host_of(&self, role: Role) -> Option<u8> {
        if self.hosts == 0 {
            return None;
        }
        match role {
            Role::Router(h) => Some(h),
            Role::World => Some(0),
            Role::Base(k) => self.bases.get(usize::from(k)).copied(),
            Role::Uav(i) => self.uavs.get(usize::from(i)).copied(),
        }
    }
}

impl Role {
    /// The identity the process runs as (its certificate).
    pub fn identity(self) -> acl::Role {
        match self {
            Role::World => acl::Role::World,
            Role::Base(k) => acl::Role::Base(k),
            Role::Uav(i) => acl::Role::Uav(UavId(i)),
            Role::Router(h) => acl::Role::Router(h),
        }
    }

    /// The process of an identity; `None` for the observer.
    pub fn of(identity: acl::Role) -> Option<Role> {
        match identity {
            acl::Role::World => Some(Role::World),
            acl::Role::Base(k) => Some(Role::Base(k)),
            acl::Role::Uav(id) => Some(Role::Uav(id.0)),
            acl::Role::Router(h) => Some(Role::Router(h)),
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
            Role::Base(_) => "base-station",
            Role::Uav(_) => "uav-agent",
            Role::Router(_) => "launch",
        }
    }

    /// Parses `world`, `base`, `base-K`, `uav:ID` or `uav-ID` (a process
    /// of a fleet of `size`).
    pub fn parse(who: &str, size: Size) -> Result<Role> {
        who.parse::<Role>()
            .map_err(anyhow::Error::msg)?
            .within(size)
    }

    /// The role, if it is a process of a fleet of `size`.
    pub fn within(self, size: Size) -> Result<Role> {
        let Size { uavs, bases, hosts } = size;
        match self {
            Role::Router(h) if h >= hosts => {
                anyhow::bail!("'{self}': no router {h} in a fleet of {hosts} hosts (--hosts)")
            }
            Role::Uav(id) if id >= uavs => {
                anyhow::bail!("'{self}': no UAV {id} in a fleet of {uavs} (ids 0..{uavs})")
            }
            Role::Base(k) if k >= bases => {
                anyhow::bail!("'{self}': no base replica {k} in a fleet of {bases} (--bases)")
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
                None => Err(format!(
                    "'{who}': expected world, base, base-K, uav:ID or router-H"
                )),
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
    /// One per base replica.
    pub bases: Vec<u16>,
    pub uavs: Vec<u16>,
    /// One per host's router.
    pub routers: Vec<u16>,
}

impl Ports {
    pub fn reserve(size: Size) -> Result<Ports> {
        // All held at once so that no two are the same, then released for
        // the children to bind.
        let n = usize::from(size.uavs) + 1 + usize::from(size.bases) + usize::from(size.hosts);
        let held: Vec<TcpListener> = (0..n)
            .map(|_| TcpListener::bind("127.0.0.1:0"))
            .collect::<std::io::Result<_>>()
            .context("reserving loopback ports")?;
        let mut ports = held
            .iter()
            .map(|l| l.local_addr().map(|a| a.port()))
            .collect::<std::io::Result<Vec<u16>>>()?;
        let world = ports.remove(0);
        let bases = ports.drain(..usize::from(size.bases)).collect();
        let routers = ports.drain(..usize::from(size.hosts)).collect();
        Ok(Ports {
            world,
            bases,
            uavs: ports,
            routers,
        })
    }

    /// The port a process listens on.
    pub fn of(&self, role: Role) -> u16 {
        match role {
            Role::World => self.world,
            Role::Base(k) => self.bases[usize::from(k)],
            Role::Uav(i) => self.uavs[usize::from(i)],
            Role::Router(h) => self.routers[usize::from(h)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_spelt_as_its_identity_and_read_in_both_spellings() {
        for role in [
            Role::World,
            Role::Base(0),
            Role::Base(3),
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
        assert_eq!(Role::Base(1).name(), "base-1");
        assert_eq!("base".parse::<Role>(), Ok(Role::Base(0)));
        assert_eq!("uav:3".parse::<Role>(), Ok(Role::Uav(3)));
        assert_eq!("uav-3".parse::<Role>(), Ok(Role::Uav(3)));
        assert_eq!(Role::of(acl::Role::Observer), None);
    }

    #[test]
    fn a_wrong_process_says_what_is_wrong() {
        let err = |s: &str| s.parse::<Role>().unwrap_err();
        assert_eq!(
            err("moon"),
            "'moon': expected world, base, base-K, uav:ID or router-H"
        );
        assert_eq!(
            err("observer"),
            "'observer': expected world, base, base-K, uav:ID or router-H"
        );
        let size = Size::new(2, 2);
        assert!(Role::parse("base-1", size).is_ok());
        let e = Role::parse("base-2", size).unwrap_err().to_string();
        assert_eq!(e, "'base-2': no base replica 2 in a fleet of 2 (--bases)");
        assert_eq!(err("uav:x"), "'uav:x': 'x' is not a UAV id");
        assert_eq!(err("uav-1024"), "'uav-1024': '1024' is not a UAV id");
        assert!("uav:1023".parse::<Role>().is_ok());
    }

    #[test]
    fn over_hosts_the_uavs_are_split_in_blocks_and_the_rest_is_on_host_0() {
        let size = Size {
            uavs: 10,
            bases: 2,
            hosts: 4,
        };
        let p = Placement::blocks(size);
        let hosts: Vec<u8> = (0..10).map(|i| p.host_of(Role::Uav(i)).unwrap()).collect();
        assert_eq!(hosts, vec![0, 0, 0, 1, 1, 2, 2, 2, 3, 3]);
        assert_eq!(p.host_of(Role::World), Some(0));
        assert_eq!(p.host_of(Role::Base(1)), Some(0));
        assert_eq!(p.host_of(Role::Router(3)), Some(3));
        assert_eq!(
            Placement::blocks(Size::new(10, 2)).host_of(Role::Uav(9)),
            None
        );
        // The routers come first, so that a client's router is up first.
        let roles: Vec<Role> = size.roles().take(5).collect();
        let first = [0, 1, 2, 3].map(Role::Router);
        assert_eq!(roles, [first.as_slice(), &[Role::World]].concat());
        assert_eq!("router-3".parse::<Role>(), Ok(Role::Router(3)));
        let e = Role::parse("router-4", size).unwrap_err().to_string();
        assert_eq!(e, "'router-4': no router 4 in a fleet of 4 hosts (--hosts)");
    }

    #[test]
    fn log_names_are_unchanged() {
        assert_eq!(Role::World.log_name(), "world.log");
        assert_eq!(Role::Base(0).log_name(), "base-0.log");
        assert_eq!(Role::Uav(2).log_name(), "uav-2.log");
    }
}
