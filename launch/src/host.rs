//! `launch host --plan FILE --host NAME`: one host's share of a fleet
//! spread over machines (docs/deploy.md).
//!
//! A plan file names the mission, the key folder, and each host: its
//! address, its router's port, and which processes it runs (the world, base
//! replicas, a range of UAV ids). Every host runs the same command with
//! its own name: its router (`router-<h>`, linked to the world's host's),
//! and its processes as the router's clients. The world's host follows the
//! run and prints its result, as `launch fleet` does; the others run until
//! their processes end.
//!
//! The plan is checked whole before anything starts, and a bad one is one
//! line naming the file and what is wrong: an unknown host, a UAV on two
//! hosts or on none, a world on no host, a key missing on this host.

use crate::fleet::FleetArgs;
use crate::fleet::role::{Placement, Role, Share};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::net::{Ipv4Addr, SocketAddrV4};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `launch host`: this host's router and processes; on the world's host,
/// the run followed and its result printed as `launch fleet` prints it.
/// Exit 2 for a bad plan, a host not in it, or a missing key.
pub fn host_cmd(a: &HostArgs) -> Result<ExitCode> {
    let (plan, f) = match Plan::load(&a.plan).and_then(|p| {
        let f = p.fleet_args(a)?;
        Ok((p, f))
    }) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("launch: {e:#}");
            return Ok(ExitCode::from(2));
        }
    };
    let share = f.share.as_ref().expect("fleet_args sets the share");
    if share.roles.contains(&Role::World) {
        return crate::fleet::fleet_cmd(&f);
    }
    let n = share.roles.len() - 1;
    match crate::fleet::run::run_share(&f, &crate::fleet::interrupt_flag()?) {
        Ok(0) => {
            eprintln!(
                "launch: host '{}': {n} processes ran to the end of run {}",
                a.host, plan.run
            );
            Ok(ExitCode::SUCCESS)
        }
        Ok(failed) => {
            eprintln!(
                "launch: host '{}': {failed} of {n} processes failed",
                a.host
            );
            Ok(ExitCode::from(1))
        }
        Err(e) => Ok(crate::fleet::exit_on(e)),
    }
}

/// `launch host`'s flags.
#[derive(Debug, Clone, clap::Args)]
pub struct HostArgs {
    /// The plan: the mission, the key folder, the hosts and their
    /// processes (TOML; docs/deploy.md).
    #[arg(long, value_name = "FILE")]
    pub plan: PathBuf,
    /// Which of the plan's hosts this is.
    #[arg(long, value_name = "NAME")]
    pub host: String,
    /// On the world's host: print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write each process's log (stderr) into this folder.
    #[arg(long, value_name = "DIR")]
    pub log_dir: Option<PathBuf>,
}

/// A plan as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    run: String,
    #[serde(default = "default_scenario")]
    scenario: String,
    uavs: u16,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    mode: Option<String>,
    #[serde(default = "one")]
    bases: u8,
    #[serde(default)]
    max_ticks: Option<u32>,
    /// The key folder, the same path on every host (relative: to the plan).
    keys: PathBuf,
    /// The trace, written on the world's host (relative: to the plan).
    #[serde(default)]
    trace: Option<PathBuf>,
    #[serde(rename = "host")]
    hosts: Vec<HostFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct HostFile {
    name: String,
    address: Ipv4Addr,
    #[serde(default = "default_port")]
    port: u16,
    #[serde(default)]
    world: bool,
    #[serde(default)]
    bases: Vec<u8>,
    /// UAV ids: "0-9", "12", "0-4,10-14".
    #[serde(default)]
    uavs: String,
}

/// A plan's hosts, each checked, in router order: the world's host, then
/// the others as written.
fn routers(hosts: &[HostFile]) -> Result<Vec<&HostFile>> {
    let max_hosts = usize::from(fleet_runtime::net::acl::MAX_HOSTS);
    if hosts.is_empty() || hosts.len() > max_hosts {
        bail!(
            "a plan has 1 to {max_hosts} [[host]] tables, not {}",
            hosts.len()
        );
    }
    let mut names = BTreeSet::new();
    let mut listens = BTreeSet::new();
    for (i, h) in hosts.iter().enumerate() {
        // `--host NAME` picks a host, and lines name it.
        if h.name.trim().is_empty() || h.name.chars().any(char::is_control) {
            bail!("host {} has no name (name = \"...\", printable)", i + 1);
        }
        if !names.insert(h.name.as_str()) {
            bail!("host '{}' is named twice", h.name);
        }
        // Two routers cannot listen on one socket: the second would fail
        // at start, said only in its log.
        if !listens.insert((h.address, h.port)) {
            bail!(
                "host '{}': {}:{} is another host's address and port",
                h.name,
                h.address,
                h.port
            );
        }
        if h.port == 0 {
            bail!("host '{}': port 0 is no port", h.name);
        }
        if h.address.is_unspecified() {
            bail!("host '{}': 0.0.0.0 is no address to reach it at", h.name);
        }
    }
    let worlds: Vec<&HostFile> = hosts.iter().filter(|h| h.world).collect();
    let hub = match worlds.as_slice() {
        [one] => *one,
        [] => bail!("no host runs the world (world = true)"),
        [a, b, ..] => bail!("the world is on two hosts: '{}' and '{}'", a.name, b.name),
    };
    Ok(std::iter::once(hub)
        .chain(hosts.iter().filter(|h| !h.world))
        .collect())
}

/// The router of each UAV and each base replica: every one on exactly one
/// of the `ordered` hosts.
fn place(f: &PlanFile, ordered: &[&HostFile]) -> Result<Placement> {
    let mut uav_host: Vec<Option<(u8, &str)>> = vec![None; usize::from(f.uavs)];
    let mut base_host: Vec<Option<(u8, &str)>> = vec![None; usize::from(f.bases)];
    for (router, h) in (0u8..).zip(ordered) {
        for id in ids(&h.uavs).with_context(|| format!("host '{}': uavs", h.name))? {
            put_on(&mut uav_host, "UAV", usize::from(id), router, &h.name)?;
        }
        for &k in &h.bases {
            put_on(
                &mut base_host,
                "base replica",
                usize::from(k),
                router,
                &h.name,
            )?;
        }
    }
    let router_of = |what: &str, slots: &[Option<(u8, &str)>]| -> Result<Vec<u8>> {
        slots
            .iter()
            .enumerate()
            .map(|(id, h)| match h {
                Some((r, _)) => Ok(*r),
                None => bail!("{what} {id} is on no host"),
            })
            .collect()
    };
    let uavs = router_of("UAV", &uav_host)?;
    let bases = router_of("base replica", &base_host)?;
    Ok(Placement::new(
        u8::try_from(ordered.len()).unwrap_or(u8::MAX),
        uavs,
        bases,
    ))
}

/// Puts `what` number `id` (a UAV, a base replica) on host `name`, the
/// router `router`: an error if the fleet has no such one, or another
/// host has it.
fn put_on<'a>(
    slots: &mut [Option<(u8, &'a str)>],
    what: &str,
    id: usize,
    router: u8,
    name: &'a str,
) -> Result<()> {
    let fleet = slots.len();
    let slot = slots
        .get_mut(id)
        .with_context(|| format!("host '{name}': no {what} {id} in a fleet of {fleet}"))?;
    match slot {
        Some((_, other)) if *other == name => bail!("host '{name}': {what} {id} is listed twice"),
        Some((_, other)) => bail!("{what} {id} is on two hosts: '{other}' and '{name}'"),
        None => {}
    }
    *slot = Some((router, name));
    Ok(())
}

fn default_scenario() -> String {
    "S1".into()
}

fn one() -> u8 {
    1
}

/// Zenoh's own port.
pub const DEFAULT_PORT: u16 = 7447;

fn default_port() -> u16 {
    DEFAULT_PORT
}

/// One host of a checked plan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host {
    pub name: String,
    pub address: Ipv4Addr,
    pub port: u16,
    /// Its router's number: 0 for the world's host, then in file order.
    pub router: u8,
}

/// A checked plan.
#[derive(Debug, Clone)]
pub struct Plan {
    pub run: String,
    pub scenario: String,
    pub uavs: u16,
    pub seed: u64,
    pub mode: Option<String>,
    pub bases: u8,
    pub max_ticks: Option<u32>,
    pub keys: PathBuf,
    pub trace: Option<PathBuf>,
    /// In router order: the world's host first.
    pub hosts: Vec<Host>,
    pub placement: Placement,
}

impl Plan {
    /// Reads and checks the plan at `path`; an error is one line naming it.
    pub fn load(path: &Path) -> Result<Plan> {
        let text =
            messages::read_input(path).with_context(|| format!("reading {}", path.display()))?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Plan::parse(&text, &dir).with_context(|| format!("{}", path.display()))
    }

    /// Checks a plan's text; relative paths are taken from `dir`.
    pub fn parse(text: &str, dir: &Path) -> Result<Plan> {
        let f: PlanFile =
            toml::from_str(text).map_err(|e| anyhow::anyhow!(messages::toml_error(text, &e)))?;
        crate::fleet::role::check_sizes(f.uavs, f.bases)?;
        let ordered = routers(&f.hosts)?;
        let placement = place(&f, &ordered)?;
        let path = |p: &Path| {
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                dir.join(p)
            }
        };
        Ok(Plan {
            run: f.run.clone(),
            scenario: f.scenario.clone(),
            uavs: f.uavs,
            seed: f.seed,
            mode: f.mode.clone(),
            bases: f.bases,
            max_ticks: f.max_ticks,
            keys: path(&f.keys),
            trace: f.trace.as_deref().map(path),
            hosts: (0u8..)
                .zip(&ordered)
                .map(|(router, h)| Host {
                    name: h.name.clone(),
                    address: h.address,
                    port: h.port,
                    router,
                })
                .collect(),
            placement,
        })
    }

    /// The host named `name`, or an error listing the plan's hosts.
    pub fn host(&self, name: &str) -> Result<&Host> {
        self.hosts.iter().find(|h| h.name == name).with_context(|| {
            let names: Vec<&str> = self.hosts.iter().map(|h| h.name.as_str()).collect();
            format!("no host '{name}' (the plan's hosts: {})", names.join(", "))
        })
    }

    /// `launch fleet`'s flags for host `a.host`'s share of the plan.
    pub fn fleet_args(&self, a: &HostArgs) -> Result<FleetArgs> {
        let host = self.host(&a.host)?;
        let mut flags: Vec<String> = [
            "--run-id",
            &self.run,
            "--scenario",
            &self.scenario,
            "--uavs",
            &self.uavs.to_string(),
            "--seed",
            &self.seed.to_string(),
            "--bases",
            &self.bases.to_string(),
            "--hosts",
            &self.hosts.len().to_string(),
        ]
        .map(String::from)
        .to_vec();
        flags.push("--keys".into());
        flags.push(self.keys.display().to_string());
        let mut opt = |flag: &str, v: Option<String>| {
            if let Some(v) = v {
                flags.push(flag.into());
                flags.push(v);
            }
        };
        opt("--mode", self.mode.clone());
        opt("--max-ticks", self.max_ticks.map(|t| t.to_string()));
        opt(
            "--trace",
            self.trace.as_ref().map(|t| t.display().to_string()),
        );
        opt(
            "--log-dir",
            a.log_dir.as_ref().map(|d| d.display().to_string()),
        );
        if a.json {
            flags.push("--json".into());
        }
        let mut f = FleetArgs::from_flags(flags).map_err(|e| {
            anyhow::anyhow!(
                "{}",
                fleet_runtime::process::refused(&e, "").unwrap_or_else(|l| l)
            )
        })?;
        let hub = &self.hosts[0];
        f.share = Some(Share {
            roles: self.roles_on(host.router),
            placement: self.placement.clone(),
            router_ports: self.hosts.iter().map(|h| h.port).collect(),
            hub: SocketAddrV4::new(hub.address, hub.port),
        });
        Ok(f)
    }

    /// The processes host `router` runs: its router first.
    pub fn roles_on(&self, router: u8) -> Vec<Role> {
        self.placement
            .size(self.uavs, self.bases)
            .roles()
            .filter(|&r| self.placement.host_of(r) == Some(router))
            .collect()
    }
}

/// The ids of "0-9,12,20-29" (empty: none), each written once.
fn ids(s: &str) -> Result<Vec<u16>> {
    let mut v = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let num = |x: &str| -> Result<u16> {
            x.trim()
                .parse()
                .with_context(|| format!("'{x}' is not a UAV id (write \"0-9,12\")"))
        };
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => (num(part)?, num(part)?),
        };
        if a > b {
            bail!("'{part}' is an empty range");
        }
        v.extend(a..=b);
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
run = "demo"
scenario = "S6"
uavs = 6
seed = 3
keys = "keys"
trace = "run.jsonl"

[[host]]
name = "rack-a"
address = "10.0.0.2"
uavs = "2-3"

[[host]]
name = "ground"
address = "10.0.0.1"
port = 7500
world = true
bases = [0]
uavs = "0-1"

[[host]]
name = "rack-b"
address = "10.0.0.3"
uavs = "4,5"
"#;

    fn err(text: &str) -> String {
        format!("{:#}", Plan::parse(text, Path::new("/p")).unwrap_err())
    }

    #[test]
    fn a_plan_puts_the_worlds_host_first_and_each_process_on_one_host() {
        let p = Plan::parse(GOOD, Path::new("/p")).unwrap();
        let names: Vec<&str> = p.hosts.iter().map(|h| h.name.as_str()).collect();
        assert_eq!(names, ["ground", "rack-a", "rack-b"]);
        assert_eq!(p.host("ground").unwrap().port, 7500);
        assert_eq!(p.host("rack-b").unwrap().port, DEFAULT_PORT);
        assert_eq!(p.keys, PathBuf::from("/p/keys"));
        assert_eq!(p.trace, Some(PathBuf::from("/p/run.jsonl")));
        assert_eq!(
            p.roles_on(0),
            [
                Role::Router(0),
                Role::World,
                Role::Base(0),
                Role::Uav(0),
                Role::Uav(1)
            ]
        );
        assert_eq!(p.roles_on(1), [Role::Router(1), Role::Uav(2), Role::Uav(3)]);
        assert_eq!(p.roles_on(2), [Role::Router(2), Role::Uav(4), Role::Uav(5)]);
        let e = format!("{:#}", p.host("moon").unwrap_err());
        assert_eq!(
            e,
            "no host 'moon' (the plan's hosts: ground, rack-a, rack-b)"
        );
    }

    #[test]
    fn a_bad_plan_is_one_line_saying_what_is_wrong() {
        let cases = [
            (
                "\"4,5\"",
                "\"3-5\"",
                "UAV 3 is on two hosts: 'rack-a' and 'rack-b'",
            ),
            ("\"4,5\"", "\"4\"", "UAV 5 is on no host"),
            (
                "\"4,5\"",
                "\"4-6\"",
                "host 'rack-b': no UAV 6 in a fleet of 6",
            ),
            ("\"4,5\"", "\"4-x\"", "'x' is not a UAV id"),
            ("world = true", "", "no host runs the world"),
            (
                "bases = [0]",
                "bases = [1]",
                "no base replica 1 in a fleet of 1",
            ),
            ("bases = [0]", "", "base replica 0 is on no host"),
            ("rack-b", "rack-a", "host 'rack-a' is named twice"),
            ("10.0.0.3", "10.0.0.2", ":7447 is another host's address"),
            ("\"0-1\"", "\"0-1,1\"", "'ground': UAV 1 is listed twice"),
            ("10.0.0.3", "0.0.0.0", "0.0.0.0 is no address"),
            ("10.0.0.3", "somewhere", "line 24: invalid IPv4 address"),
            ("name = \"rack-b\"", "name = \"\"", "host 3 has no name"),
            ("seed = 3", "sead = 3", "unknown field `sead`"),
            ("uavs = 6", "uavs = 0", "at least one UAV"),
        ];
        for (from, to, want) in cases {
            let e = err(&GOOD.replace(from, to));
            assert!(e.contains(want), "{want:?} not in {e:?}");
            assert!(!e.contains('\n'), "{e:?}");
        }
    }

    #[test]
    fn ids_read_ranges_and_lists() {
        assert_eq!(ids("0-2, 5").unwrap(), vec![0, 1, 2, 5]);
        assert_eq!(ids("").unwrap(), Vec::<u16>::new());
        assert!(ids("3-1").is_err());
    }
}
