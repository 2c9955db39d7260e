//! `launch fleet`'s flags, and their checks before anything starts.

use crate::fleet::faults::{self, At, Fault, FreezeAt};
use crate::fleet::net::Net;
use crate::mission::MissionArgs;
use crate::sim::Mission;
use anyhow::{Context, Result, bail};
use clap::Args;
use messages::Scenario;
use std::path::PathBuf;

/// `launch fleet`'s flags.
#[derive(Debug, Clone, Args)]
pub struct FleetArgs {
    /// The mission: the same flags as `launch sim`, and the same run.
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Paced mode: a tick every T ms, missed Moves counted per UAV
    /// (default: lockstep, the same run as `launch sim`).
    #[arg(long, value_name = "T")]
    pub tick_ms: Option<u64>,
    /// Kill a process (-9) when the world reaches a tick: uav:ID@TICK,
    /// base@TICK (replica 0), base-K@TICK or world@TICK. Repeatable.
    #[arg(long, value_name = "WHO@TICK")]
    pub kill: Vec<At>,
    /// Start a killed process again at a tick: uav:ID@TICK, base@TICK,
    /// base-K@TICK or world@TICK (the world resumes from its log). Repeatable.
    #[arg(long, value_name = "WHO@TICK")]
    pub restart: Vec<At>,
    /// Freeze a process (SIGSTOP, then SIGCONT after MS): WHO@TICK:MS. Repeatable.
    #[arg(long, value_name = "WHO@TICK:MS")]
    pub freeze: Vec<FreezeAt>,
    /// Replay a fault schedule (TOML, as `launch chaos` writes them; see
    /// docs/fleet.md), with any --kill/--restart/--freeze.
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    /// The folder of the world's durable log (default: a fresh temporary
    /// one, removed at the end). Must not hold a log already.
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    /// Run the world without its log (it cannot then be restarted).
    #[arg(long)]
    pub no_world_log: bool,
    /// No progress line (for callers with their own, e.g. `launch chaos`).
    #[arg(skip)]
    pub quiet: bool,
    /// Write the trace (JSON lines, as `launch sim --trace`) to this file.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also print the benchmark figures (tick rate and latency, memory per
    /// agent, time from a kill to the base's re-allocation).
    #[arg(long)]
    pub bench: bool,
    /// Write each process's log (stderr) into this folder instead of the terminal.
    #[arg(long)]
    pub log_dir: Option<PathBuf>,
    /// Give up if the fleet is not up this many seconds after its processes
    /// are started (synthesis before that does not count).
    #[arg(long, default_value_t = 120)]
    pub start_timeout_s: u64,
    /// Give up (exit 1) if the run has not ended this many seconds after its
    /// processes are started.
    #[arg(long, default_value_t = 3600)]
    pub timeout_s: u64,
    /// The run id (every key is under `fleet/<run>/`); default: a fresh one.
    #[arg(long)]
    pub run_id: Option<String>,
    /// An endpoint every process also connects to (Zenoh syntax, e.g. a
    /// router or a monitor: tls/127.0.0.1:7447, or tcp/ with --insecure).
    /// Repeatable. Not with --netns.
    #[arg(long = "connect", value_name = "ENDPOINT", value_parser = fleet_runtime::net::config::endpoint)]
    pub connect: Vec<String>,
    /// Run across network namespaces (root only): the world and the base in
    /// a hub namespace, each UAV in its own, each joined to the hub by a veth
    /// link with random loss (--netns-loss) and an optional rate cap
    /// (--netns-rate). The namespaces are deleted when the run ends.
    #[arg(long)]
    pub netns: bool,
    /// With --netns: percent of packets each UAV's link drops at random, each
    /// way (0..=100) [default: 5].
    #[arg(long, value_name = "PCT", value_parser = clap::value_parser!(u8).range(0..=100))]
    pub netns_loss: Option<u8>,
    /// With --netns: cap each UAV's link at this rate (tc syntax: 1mbit,
    /// 500kbit) [default: no cap].
    #[arg(long, value_name = "RATE")]
    pub netns_rate: Option<String>,
    /// Spread the fleet over H hosts, each with a Zenoh router (mutual TLS,
    /// the fleet's access control) that its processes join as clients; the
    /// routers link to host 0's, which runs the world and the bases. The
    /// UAVs are split in blocks of consecutive ids. On loopback the hosts
    /// share this machine; with --netns each is a namespace, joined to
    /// host 0 by a veth link. 0: no routers, every process a peer linked to
    /// the world and the bases [default: 0 up to 64 UAVs, 1 from 65; with
    /// --netns, 0: a namespace and a lossy link per UAV].
    #[arg(long, value_name = "H",
          value_parser = clap::value_parser!(u8).range(0..=i64::from(fleet_runtime::net::acl::MAX_HOSTS)))]
    pub hosts: Option<u8>,
    /// A provisioned key folder (`launch keys`); default: a fresh one per
    /// run, in `$TMPDIR/<run-id>.keys`, removed at the end.
    #[arg(long, value_name = "DIR", conflicts_with = "insecure")]
    pub keys: Option<PathBuf>,
    /// Plain TCP links, no certificates, no access control (for plain
    /// Zenoh tools; see docs/security.md).
    #[arg(long)]
    pub insecure: bool,
    /// Serve a live view of the run on 127.0.0.1 (default: a free port),
    /// read over Zenoh as a subscriber only. Not with --netns.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::view::DEFAULT_ADDR)]
    pub view: Option<String>,
    /// With --view: start the fleet only once a browser shows the page, so
    /// that a fast (lockstep) mission is watched from its first tick.
    #[arg(long, requires = "view")]
    pub view_wait: bool,
    /// `--mcap FILE`, `--foxglove [ADDR]`: the run's every state, read over
    /// Zenoh as `--view` reads it (the world and the base then publish
    /// their views on every tick). Not with --netns.
    #[command(flatten)]
    pub record: crate::recording::RecordArgs,
    /// `launch host`: this host's share of a plan (none: the whole fleet).
    #[arg(skip)]
    pub share: Option<crate::fleet::role::Share>,
}

/// The smallest fleet whose processes join a router by default.
pub const ROUTED_FROM: u16 = 65;

/// Packets dropped per UAV link with `--netns` and no `--netns-loss`.
pub const DEFAULT_NETNS_LOSS: u8 = 5;

impl FleetArgs {
    /// How many processes of each kind.
    pub fn size(&self) -> crate::fleet::role::Size {
        crate::fleet::role::Size {
            uavs: self.mission.uavs,
            bases: self.mission.bases,
            hosts: self.hosts(),
        }
    }

    /// `--hosts`, or its default, the faster (BENCHMARKS, "Peer to peer
    /// or a router per host"): peer to peer for a small fleet (10 and 50
    /// UAVs ticked 20-35 % faster without the router's hop), one router on
    /// loopback from [`ROUTED_FROM`] UAVs (at 100 as fast, and a start-up
    /// 7x shorter; from 200 faster, and from 400 the only one that runs).
    /// With `--netns` peer to peer: its namespaces emulate a lossy link
    /// per drone.
    pub fn hosts(&self) -> u8 {
        self.hosts
            .unwrap_or(if self.netns || self.mission.uavs < ROUTED_FROM {
                0
            } else {
                1
            })
    }

    /// The base's mode as the processes and the report spell it.
    pub fn mode_name(&self) -> &'static str {
        self.mission.mode.name()
    }

    /// The faults its flags and `--faults` file ask for.
    pub fn asked_faults(&self) -> faults::Asked<'_> {
        faults::Asked {
            file: self.faults.as_deref(),
            kill: &self.kill,
            restart: &self.restart,
            freeze: &self.freeze,
            no_world_log: self.no_world_log,
        }
    }

    /// The flags of `launch` with no arguments: S1, 3 UAVs, lockstep.
    pub fn default_fleet() -> FleetArgs {
        FleetArgs::from_flags(Vec::new()).expect("the defaults parse")
    }

    /// `launch fleet`'s flags from `flags` (without the subcommand).
    pub fn from_flags(flags: Vec<String>) -> Result<FleetArgs, clap::Error> {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            a: FleetArgs,
        }
        let all = std::iter::once("fleet".to_string()).chain(flags);
        <Wrap as clap::Parser>::try_parse_from(all).map(|w| w.a)
    }
}

/// The checked mission (as `launch sim` would run it), the scenario as the
/// children are to be given it, and the faults in tick order.
pub fn check_args(a: &FleetArgs) -> Result<(Mission, String, Vec<Fault>)> {
    if a.mission.uavs == 0 {
        bail!("--uavs 0: a fleet needs at least one UAV process");
    }
    if a.tick_ms == Some(0) {
        bail!("--tick-ms must be at least 1");
    }
    if !a.netns {
        if a.netns_loss.is_some() {
            bail!("--netns-loss needs --netns");
        }
        if a.netns_rate.is_some() {
            bail!("--netns-rate needs --netns");
        }
    } else {
        if a.view.is_some() || a.record.any() {
            let flag = if a.view.is_some() {
                "--view"
            } else if a.record.mcap.is_some() {
                "--mcap"
            } else {
                "--foxglove"
            };
            bail!("{flag} cannot be used with --netns: the fleet is not on this host's loopback");
        }
        if let Some(e) = a.connect.first() {
            bail!(
                "--connect {e} cannot be used with --netns: the processes run in their own \
                 network namespaces, from where no other endpoint is reachable"
            );
        }
        if a.netns_rate.as_deref().is_some_and(|r| r.trim().is_empty()) {
            bail!("--netns-rate is empty: give a tc rate such as 1mbit");
        }
    }
    if a.share.is_some() && a.hosts() == 0 {
        bail!("a plan's hosts each run a router");
    }
    if !a.insecure {
        if let Some(e) = a.connect.iter().find(|e| !e.starts_with("tls/")) {
            bail!("--connect {e}: a secure fleet links over tls/ only (or run with --insecure)");
        }
    }
    let mission = a.mission.mission()?;
    let name = &a.mission.scenario;
    // Children may run in another folder: a scenario file goes by its full path.
    let scenario_arg = if Scenario::builtin(name).is_some() {
        name.clone()
    } else {
        std::fs::canonicalize(name)
            .with_context(|| format!("resolving {name}"))?
            .display()
            .to_string()
    };
    let faults = faults::schedule(a.asked_faults(), a.size())?;
    Ok((mission, scenario_arg, faults))
}

/// The network of a run: loopback, or (`--netns`) a fresh [`crate::netns::Topology`].
pub fn make_net(a: &FleetArgs) -> Result<Net> {
    if let Some(s) = &a.share {
        return Ok(Net::Plan { hub: s.hub });
    }
    if !a.netns {
        return Ok(Net::Loopback);
    }
    if let Some(why) = crate::netns::unavailable() {
        bail!("--netns cannot be used here: {why}");
    }
    // A namespace per UAV, or per host but host 0 (the hub's).
    let spec = crate::netns::Spec {
        drones: match a.hosts() {
            0 => a.mission.uavs,
            h => u16::from(h) - 1,
        },
        loss_percent: a.netns_loss.unwrap_or(DEFAULT_NETNS_LOSS),
        rate: a.netns_rate.clone(),
    };
    let topology =
        crate::netns::Topology::create(&spec).context("making the network namespaces")?;
    Ok(Net::Netns { topology, spec })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::role::Role;

    fn parse(extra: &[&str]) -> Result<FleetArgs, clap::Error> {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            a: FleetArgs,
        }
        let argv = std::iter::once("fleet").chain(extra.iter().copied());
        <Wrap as clap::Parser>::try_parse_from(argv).map(|w| w.a)
    }

    fn refusal(extra: &[&str]) -> String {
        let a = parse(extra).expect("the flags parse");
        format!("{:#}", check_args(&a).expect_err("refused"))
    }

    #[test]
    fn netns_flags_parse_and_check() {
        let a = parse(&["--netns", "--netns-loss", "10", "--netns-rate", "1mbit"]).unwrap();
        assert!(a.netns);
        assert_eq!(a.netns_loss, Some(10));
        assert_eq!(a.netns_rate.as_deref(), Some("1mbit"));
        assert!(check_args(&a).is_ok());
        let d = FleetArgs::default_fleet();
        assert!(!d.netns && d.netns_loss.is_none() && d.netns_rate.is_none());
    }

    #[test]
    fn a_loss_over_100_percent_is_refused_by_the_parser() {
        assert!(parse(&["--netns", "--netns-loss", "101"]).is_err());
        assert!(parse(&["--netns", "--netns-loss", "-1"]).is_err());
        assert!(parse(&["--netns", "--netns-loss", "100"]).is_ok());
    }

    #[test]
    fn netns_options_without_netns_are_refused() {
        assert!(refusal(&["--netns-loss", "5"]).contains("--netns-loss needs --netns"));
        assert!(refusal(&["--netns-rate", "1mbit"]).contains("--netns-rate needs --netns"));
    }

    #[test]
    fn extra_endpoints_are_refused_with_netns() {
        let e = refusal(&["--netns", "--connect", "tcp/127.0.0.1:7447"]);
        assert!(
            e.contains("--connect tcp/127.0.0.1:7447 cannot be used with --netns"),
            "{e}"
        );
        assert!(refusal(&["--netns", "--netns-rate", " "]).contains("empty"));
    }

    #[test]
    fn a_small_fleet_is_peer_to_peer_and_a_large_one_joins_a_router_by_default() {
        let hosts = |extra: &[&str]| parse(extra).unwrap().hosts();
        assert_eq!(hosts(&["--uavs", "64"]), 0);
        assert_eq!(hosts(&["--uavs", "65"]), 1);
        assert_eq!(hosts(&["--uavs", "300", "--netns"]), 0);
        assert_eq!(hosts(&["--uavs", "3", "--hosts", "2"]), 2);
        assert_eq!(FleetArgs::default_fleet().hosts(), 0);
    }

    #[test]
    fn without_netns_the_network_is_loopback() {
        let net = make_net(&FleetArgs::default_fleet()).unwrap();
        assert!(matches!(net, Net::Loopback));
        assert_eq!(net.describe(), "loopback");
    }

    #[test]
    fn netns_makes_one_namespace_per_uav_and_a_hub_and_says_so() {
        let mut a = parse(&["--netns", "--uavs", "2", "--netns-rate", "1mbit"]).unwrap();
        if let Some(why) = crate::netns::unavailable() {
            let e = format!("{:#}", make_net(&a).expect_err("refused"));
            assert!(e.contains(&why), "{e}");
            eprintln!("skipped: {why}");
            return;
        }
        let net = make_net(&a).unwrap();
        assert_eq!(net.describe(), "netns loss 5% rate 1mbit");
        let hub = net.namespace(Role::World, None).unwrap().to_string();
        assert_eq!(net.namespace(Role::Base(0), None), Some(hub.as_str()));
        let d1 = net.namespace(Role::Uav(1), None).unwrap().to_string();
        assert_ne!(hub, d1);
        assert!(crate::netns::exists(&hub) && crate::netns::exists(&d1));
        drop(net);
        assert!(!crate::netns::exists(&hub) && !crate::netns::exists(&d1));
        // A rate tc does not understand is its error, reported as such.
        a.netns_rate = Some("fast".into());
        let e = format!("{:#}", make_net(&a).expect_err("refused"));
        assert!(e.contains("making the network namespaces"), "{e}");
    }
}
