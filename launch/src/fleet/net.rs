//! Which network a fleet runs on, and the one place where the addresses
//! each process listens on and connects to are chosen.
//!
//! - [`Net::Loopback`]: every process in launch's own network namespace,
//!   on 127.0.0.1.
//! - [`Net::Netns`]: the world and the base in the hub namespace of a
//!   [`Topology`], UAV `i` in its own, over its veth link 198.18.i.0/30
//!   (hub end .1, drone end .2) with random loss and a rate cap. The world
//!   and the base reach each other over the hub's loopback.
//!
//! In both, the links are the same (the rules of
//! [`endpoints`]): each base replica connects to the world, a UAV to the
//! world and to every base replica, and neither the UAVs nor the replicas
//! have links to each other. Only the addresses differ; nothing ever
//! listens on 0.0.0.0.
//!
//! A fleet over hosts (`--hosts H`) has a router per host instead
//! (`routed`): each process is a client of its own host's router, on
//! that host's loopback, and the routers of hosts 1.. connect to host 0's.
//! On loopback the hosts are the routers' ports; with `--netns` each host
//! is a namespace, joined to the hub (host 0) by its veth link.

use crate::fleet::role::{Ports, Role};
use crate::netns::{Spec, Topology};
use fleet_runtime::net::config::ZenohArgs;
use std::net::{Ipv4Addr, SocketAddrV4};
use std::path::Path;
use std::process::Command;

/// The network of one run. A [`Topology`] lives as long as this does and
/// removes its namespaces when dropped.
#[derive(Debug)]
pub enum Net {
    Loopback,
    Netns {
        topology: Topology,
        spec: Spec,
    },
    /// One host of a plan (`launch host`): its processes on its loopback,
    /// its router linked to the world's host's router at `hub` (or, on
    /// the world's host, listening there too).
    Plan {
        hub: SocketAddrV4,
    },
}

/// One drone's link: the hub end (in the hub namespace) and the drone end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Link {
    pub hub: Ipv4Addr,
    pub drone: Ipv4Addr,
}

/// The addresses of a network, without its namespaces: what the endpoint
/// plan needs, so that it is a pure function.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Layout {
    Loopback,
    /// One link per UAV, in UAV order (or per host but host 0).
    Links(Vec<Link>),
    /// A plan's host: the world's host's router is at `hub`.
    Plan {
        hub: SocketAddrV4,
    },
}

/// Where a process listens and what it connects to (Zenoh endpoints).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Endpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

fn tcp(addr: Ipv4Addr, port: u16) -> String {
    format!("tcp/{addr}:{port}")
}

/// The endpoint plan: role -> listen and connect endpoints.
///
/// Each pair of processes that talk has one link, opened by one side: the
/// base connects to the world, a UAV to the world and to the base; the
/// world only listens. A Zenoh peer re-connects by itself to the endpoints
/// it was given, so a restarted process is found again: a restarted UAV
/// connects out again, and the UAVs connect again to a restarted base or
/// world. Two peers that both connect to each other open two links at
/// once; with 200 UAVs on 2 cores Zenoh then closed one of the pair while
/// declarations travelled on it ("Resource remapped", "Unknown
/// subscriber"), and the base's orders to some UAVs were lost.
pub fn endpoints(layout: &Layout, ports: &Ports, host: Option<u8>, role: Role) -> Endpoints {
    let lo = Ipv4Addr::LOCALHOST;
    if let Some(host) = host {
        return routed(layout, ports, host, role);
    }
    match layout {
        Layout::Loopback | Layout::Plan { .. } => match role {
            Role::World => Endpoints {
                listen: vec![tcp(lo, ports.world)],
                connect: Vec::new(),
            },
            Role::Base(_) => Endpoints {
                listen: vec![tcp(lo, ports.of(role))],
                connect: vec![tcp(lo, ports.world)],
            },
            Role::Uav(_) => Endpoints {
                listen: vec![tcp(lo, ports.of(role))],
                connect: std::iter::once(ports.world)
                    .chain(ports.bases.iter().copied())
                    .map(|p| tcp(lo, p))
                    .collect(),
            },
            Role::Router(_) => Endpoints::default(),
        },
        Layout::Links(links) => match role {
            // The hub's loopback for the base, and the hub end of every link.
            Role::World => Endpoints {
                listen: std::iter::once(lo)
                    .chain(links.iter().map(|l| l.hub))
                    .map(|a| tcp(a, ports.world))
                    .collect(),
                connect: Vec::new(),
            },
            Role::Base(_) => Endpoints {
                listen: std::iter::once(lo)
                    .chain(links.iter().map(|l| l.hub))
                    .map(|a| tcp(a, ports.of(role)))
                    .collect(),
                connect: vec![tcp(lo, ports.world)],
            },
            Role::Router(_) => Endpoints::default(),
            Role::Uav(i) => {
                let l = links[usize::from(i)];
                Endpoints {
                    listen: vec![tcp(l.drone, ports.of(role))],
                    connect: std::iter::once(ports.world)
                        .chain(ports.bases.iter().copied())
                        .map(|p| tcp(l.hub, p))
                        .collect(),
                }
            }
        },
    }
}

/// The endpoints of `role`, on `host`, in a fleet with a router per host:
/// the links are one per host (its router to host 0's, over the host's
/// link with `--netns`) and one per process (to its host's router, on the
/// host's loopback). Nothing else listens.
fn routed(layout: &Layout, ports: &Ports, host: u8, role: Role) -> Endpoints {
    let lo = Ipv4Addr::LOCALHOST;
    let hub = ports.routers[0];
    match role {
        Role::Router(0) => Endpoints {
            listen: std::iter::once(lo)
                .chain(match layout {
                    Layout::Loopback => Vec::new(),
                    Layout::Links(links) => links.iter().map(|l| l.hub).collect(),
                    Layout::Plan { hub } => Some(*hub.ip())
                        .filter(|a| !a.is_loopback())
                        .into_iter()
                        .collect(),
                })
                .map(|a| tcp(a, hub))
                .collect(),
            connect: Vec::new(),
        },
        Role::Router(h) => Endpoints {
            listen: vec![tcp(lo, ports.of(role))],
            connect: vec![match layout {
                Layout::Loopback => tcp(lo, hub),
                Layout::Links(links) => tcp(links[usize::from(h) - 1].hub, hub),
                Layout::Plan { hub } => tcp(*hub.ip(), hub.port()),
            }],
        },
        _ => Endpoints {
            listen: Vec::new(),
            connect: vec![tcp(lo, ports.routers[usize::from(host)])],
        },
    }
}

/// The Zenoh flags of a process: its endpoints (over TLS if `tls`: the
/// same addresses, `tls/` for `tcp/`), then `extra` endpoints to connect
/// to (`launch fleet --connect`, loopback only). Written by
/// [`ZenohArgs::to_args`], the flags' one writer, as the child reads them.
pub fn zenoh_flags(
    layout: &Layout,
    ports: &Ports,
    host: Option<u8>,
    role: Role,
    extra: &[String],
    tls: bool,
) -> Vec<String> {
    let e = endpoints(layout, ports, host, role);
    let scheme = |x: String| match x.strip_prefix("tcp/") {
        Some(rest) if tls => format!("tls/{rest}"),
        _ => x,
    };
    let routed = host.is_some();
    // A client has one router; an endpoint of the caller's (a monitor, a
    // test's fixture) is linked to the fleet through host 0's.
    let extra = match role {
        _ if !routed => extra,
        Role::Router(0) => extra,
        _ => &[],
    };
    ZenohArgs {
        listen: e.listen.into_iter().map(scheme).collect(),
        connect: e
            .connect
            .into_iter()
            .map(scheme)
            .chain(extra.iter().cloned())
            .collect(),
        client: routed && !matches!(role, Role::Router(_)),
        router: matches!(role, Role::Router(_)),
        ..ZenohArgs::default()
    }
    .to_args()
}

/// How a report names a network and its links: "loopback, 1 router",
/// "netns loss 5%, 4 hosts", "loopback, peer to peer".
pub fn describe_links(net: &str, hosts: u8) -> String {
    match hosts {
        0 => format!("{net}, peer to peer"),
        1 => format!("{net}, 1 router"),
        h => format!("{net}, {h} hosts"),
    }
}

/// How a report names a network: "netns loss 5%", "netns loss 5% rate 1mbit".
pub fn describe_spec(spec: &Spec) -> String {
    let mut s = format!("netns loss {}%", spec.loss_percent);
    if let Some(r) = &spec.rate {
        s.push_str(&format!(" rate {r}"));
    }
    s
}

impl Net {
    pub fn layout(&self) -> Layout {
        match self {
            Net::Loopback => Layout::Loopback,
            Net::Plan { hub } => Layout::Plan { hub: *hub },
            Net::Netns { topology, .. } => Layout::Links(
                topology
                    .drones
                    .iter()
                    .map(|d| Link {
                        hub: d.hub_addr,
                        drone: d.drone_addr,
                    })
                    .collect(),
            ),
        }
    }

    /// "loopback", or the namespaces' loss and rate.
    pub fn describe(&self) -> String {
        match self {
            Net::Loopback => "loopback".into(),
            Net::Plan { hub } => format!("a plan's host, hub {hub}"),
            Net::Netns { spec, .. } => describe_spec(spec),
        }
    }

    /// The namespace a role runs in (`None`: launch's own): peer to peer,
    /// a UAV's own; over hosts, its host's (host 0 is the hub).
    pub fn namespace(&self, role: Role, host: Option<u8>) -> Option<&str> {
        match self {
            Net::Loopback | Net::Plan { .. } => None,
            Net::Netns { topology, .. } => match (host, role) {
                (Some(0), _) | (None, Role::World | Role::Base(_) | Role::Router(_)) => {
                    Some(&topology.hub)
                }
                (Some(h), _) => topology
                    .drones
                    .get(usize::from(h) - 1)
                    .map(|d| d.ns.as_str()),
                (None, Role::Uav(i)) => topology.drones.get(usize::from(i)).map(|d| d.ns.as_str()),
            },
        }
    }

    /// The command that starts `program` for `role`: directly, or through
    /// `ip netns exec`, which execs it (the child's pid is the program's,
    /// so kill, SIGTERM and the stdin pipe reach the program itself).
    pub fn command(&self, role: Role, host: Option<u8>, program: &Path) -> Command {
        match self.namespace(role, host) {
            None => Command::new(program),
            Some(ns) => Topology::command(ns, program),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::role::{Placement, Size};

    fn ports() -> Ports {
        Ports {
            world: 7000,
            bases: vec![7001, 7005],
            uavs: vec![7002, 7003, 7004],
            routers: vec![7100, 7101, 7102],
        }
    }

    /// The fleet of [`ports`], peer to peer.
    const P2P: Size = Size::new(3, 2);

    fn links() -> Layout {
        Layout::Links(
            (0..3)
                .map(|i| Link {
                    hub: Ipv4Addr::new(198, 18, i, 1),
                    drone: Ipv4Addr::new(198, 18, i, 2),
                })
                .collect(),
        )
    }

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    fn roles() -> Vec<Role> {
        P2P.roles().collect()
    }

    #[test]
    fn loopback_plan_links_bases_to_world_and_uavs_to_world_and_bases() {
        let (l, p) = (Layout::Loopback, ports());
        let extra = s(&["tcp/127.0.0.1:9000"]);
        assert_eq!(
            zenoh_flags(&l, &p, None, Role::World, &[], false),
            s(&["--listen", "tcp/127.0.0.1:7000"])
        );
        assert_eq!(
            zenoh_flags(&l, &p, None, Role::Base(0), &[], false),
            s(&[
                "--connect",
                "tcp/127.0.0.1:7000",
                "--listen",
                "tcp/127.0.0.1:7001",
            ])
        );
        assert_eq!(
            zenoh_flags(&l, &p, None, Role::Uav(1), &extra, false),
            s(&[
                "--connect",
                "tcp/127.0.0.1:7000",
                "--connect",
                "tcp/127.0.0.1:7001",
                "--connect",
                "tcp/127.0.0.1:7005",
                "--connect",
                "tcp/127.0.0.1:9000",
                "--listen",
                "tcp/127.0.0.1:7003",
            ])
        );
    }

    #[test]
    fn a_secure_fleet_links_over_tls_on_the_same_addresses() {
        let (l, p) = (Layout::Loopback, ports());
        let extra = s(&["tls/127.0.0.1:9000"]);
        assert_eq!(
            zenoh_flags(&l, &p, None, Role::Uav(0), &extra, true),
            s(&[
                "--connect",
                "tls/127.0.0.1:7000",
                "--connect",
                "tls/127.0.0.1:7001",
                "--connect",
                "tls/127.0.0.1:7005",
                "--connect",
                "tls/127.0.0.1:9000",
                "--listen",
                "tls/127.0.0.1:7002",
            ])
        );
    }

    #[test]
    fn netns_plan_uses_the_hub_loopback_and_each_drones_link() {
        let (l, p) = (links(), ports());
        assert_eq!(
            endpoints(&l, &p, None, Role::World),
            Endpoints {
                listen: s(&[
                    "tcp/127.0.0.1:7000",
                    "tcp/198.18.0.1:7000",
                    "tcp/198.18.1.1:7000",
                    "tcp/198.18.2.1:7000",
                ]),
                connect: vec![],
            }
        );
        assert_eq!(
            endpoints(&l, &p, None, Role::Base(1)),
            Endpoints {
                listen: s(&[
                    "tcp/127.0.0.1:7005",
                    "tcp/198.18.0.1:7005",
                    "tcp/198.18.1.1:7005",
                    "tcp/198.18.2.1:7005",
                ]),
                connect: s(&["tcp/127.0.0.1:7000"]),
            }
        );
        assert_eq!(
            endpoints(&l, &p, None, Role::Uav(2)),
            Endpoints {
                listen: s(&["tcp/198.18.2.2:7004"]),
                connect: s(&[
                    "tcp/198.18.2.1:7000",
                    "tcp/198.18.2.1:7001",
                    "tcp/198.18.2.1:7005",
                ]),
            }
        );
    }

    /// The namespace of a role in the netns layout: 0 the hub, i + 1 drone i.
    fn ns_of(role: Role) -> usize {
        match role {
            Role::World | Role::Base(_) | Role::Router(_) => 0,
            Role::Uav(i) => usize::from(i) + 1,
        }
    }

    /// Can a process in namespace `from` reach `addr`? Loopback only in
    /// its own namespace; a link's two ends from the hub and from its drone.
    fn reachable(from: usize, to: usize, addr: Ipv4Addr) -> bool {
        if addr.is_loopback() {
            return from == to;
        }
        let [198, 18, i, _] = addr.octets() else {
            return false;
        };
        let drone = usize::from(i) + 1;
        (from == 0 || from == drone) && (to == 0 || to == drone)
    }

    fn addr_of(endpoint: &str) -> Ipv4Addr {
        let hostport = endpoint.strip_prefix("tcp/").expect("a tcp endpoint");
        let (host, _) = hostport.rsplit_once(':').expect("host:port");
        host.parse().expect("an IPv4 address")
    }

    #[test]
    fn every_connect_reaches_a_listener_of_the_intended_peer_in_both_modes() {
        let p = ports();
        for (layout, netns) in [(Layout::Loopback, false), (links(), true)] {
            for from in roles() {
                let e = endpoints(&layout, &p, None, from);
                for l in e.listen.iter().chain(&e.connect) {
                    let a = addr_of(l);
                    assert!(!a.is_unspecified(), "{l}");
                    assert!(a.is_loopback() || netns, "{l} on loopback");
                }
                // Who `from` must talk to (the loopback topology's rules).
                let peers: Vec<Role> = match from {
                    Role::World | Role::Router(_) => vec![],
                    Role::Base(_) => vec![Role::World],
                    Role::Uav(_) => vec![Role::World, Role::Base(0), Role::Base(1)],
                };
                assert_eq!(e.connect.len(), peers.len(), "{from:?}");
                for (c, to) in e.connect.iter().zip(peers) {
                    let theirs = endpoints(&layout, &p, None, to);
                    assert!(theirs.listen.contains(c), "{from:?} -> {to:?}: {c}");
                    // One link per pair: the other side does not connect back.
                    assert!(
                        theirs.connect.iter().all(|b| !e.listen.contains(b)),
                        "{from:?} and {to:?} connect to each other"
                    );
                    if netns {
                        assert!(
                            reachable(ns_of(from), ns_of(to), addr_of(c)),
                            "{from:?} cannot reach {c}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_uav_listens_only_on_its_own_link_end() {
        let (l, p) = (links(), ports());
        for i in 0..3u16 {
            let e = endpoints(&l, &p, None, Role::Uav(i));
            for x in e.listen.iter().chain(&e.connect) {
                assert_eq!(u16::from(addr_of(x).octets()[2]), i, "{x}");
            }
        }
    }

    /// Three hosts: host 0 (router-0, the world, the bases, uav-0), host 1
    /// (router-1, uav-1), host 2 (router-2, uav-2).
    const HOSTS: Size = Size {
        uavs: 3,
        bases: 2,
        hosts: 3,
    };

    fn on(role: Role) -> Option<u8> {
        Placement::blocks(HOSTS).host_of(role)
    }

    #[test]
    fn over_hosts_each_process_is_a_client_of_its_hosts_router() {
        let (l, p) = (Layout::Loopback, ports());
        let caller = s(&["tls/127.0.0.1:9000"]);
        // Router 0 links to the caller's endpoint, router 2 to router 0.
        for (h, connect) in [(0, "tls/127.0.0.1:9000"), (2, "tls/127.0.0.1:7100")] {
            let listen = format!("tls/127.0.0.1:{}", 7100 + u16::from(h));
            assert_eq!(
                zenoh_flags(&l, &p, Some(h), Role::Router(h), &caller, true),
                s(&["--connect", connect, "--listen", &listen, "--router"])
            );
        }
        // A client listens nowhere and has one router; the caller's
        // endpoint is router 0's.
        for (role, router) in [
            (Role::World, "tcp/127.0.0.1:7100"),
            (Role::Base(1), "tcp/127.0.0.1:7100"),
            (Role::Uav(0), "tcp/127.0.0.1:7100"),
            (Role::Uav(1), "tcp/127.0.0.1:7101"),
            (Role::Uav(2), "tcp/127.0.0.1:7102"),
        ] {
            assert_eq!(
                zenoh_flags(&l, &p, on(role), role, &s(&["tcp/127.0.0.1:9000"]), false),
                s(&["--connect", router, "--client"]),
                "{role}"
            );
        }
    }

    #[test]
    fn over_emulated_hosts_the_routers_link_over_their_hosts_links() {
        let p = ports();
        let l = Layout::Links(
            (0..2)
                .map(|i| Link {
                    hub: Ipv4Addr::new(198, 18, i, 1),
                    drone: Ipv4Addr::new(198, 18, i, 2),
                })
                .collect(),
        );
        assert_eq!(
            endpoints(&l, &p, Some(0), Role::Router(0)).listen,
            s(&[
                "tcp/127.0.0.1:7100",
                "tcp/198.18.0.1:7100",
                "tcp/198.18.1.1:7100"
            ])
        );
        for h in [1u8, 2] {
            let e = endpoints(&l, &p, Some(h), Role::Router(h));
            assert_eq!(e.connect, vec![format!("tcp/198.18.{}.1:7100", h - 1)]);
            // Its host's namespace reaches the hub end of its own link.
            assert!(reachable(usize::from(h), 0, addr_of(&e.connect[0])));
            assert_eq!(
                e.listen,
                vec![format!("tcp/127.0.0.1:{}", 7100 + u16::from(h))]
            );
        }
        // Clients reach their router on their own host's loopback.
        let e = endpoints(&l, &p, on(Role::Uav(2)), Role::Uav(2));
        assert_eq!((e.listen, e.connect), (vec![], s(&["tcp/127.0.0.1:7102"])));
    }

    #[test]
    fn reports_name_the_network() {
        assert_eq!(describe_links("loopback", 0), "loopback, peer to peer");
        assert_eq!(describe_links("loopback", 1), "loopback, 1 router");
        assert_eq!(describe_links("netns loss 5%", 4), "netns loss 5%, 4 hosts");
        assert_eq!(Net::Loopback.describe(), "loopback");
        let mut spec = Spec {
            drones: 3,
            loss_percent: 5,
            rate: None,
        };
        assert_eq!(describe_spec(&spec), "netns loss 5%");
        spec.rate = Some("1mbit".into());
        assert_eq!(describe_spec(&spec), "netns loss 5% rate 1mbit");
    }
}
