//! Real links across hosts: the base and the world in one network
//! namespace, each drone in its own, joined by veth pairs. The drones' ends
//! drop packets at random with nftables and are capped with tbf. Root only.
//!
//! Addresses come from 198.18.0.0/15, the block RFC 2544 sets aside for
//! benchmarking network devices: they exist only inside the namespaces made
//! here, and nothing in those namespaces routes anywhere else (a drone's
//! default route is its link to the hub, which forwards nothing). Drone `i`'s
//! link is 198.18.i.0/30: the hub end is .1, the drone end .2.
//!
//! [`Topology`] removes everything it made when dropped (deleting a
//! namespace deletes its veth ends), also when a test fails half-way. If
//! its process dies without dropping it (SIGKILL), a small reaper process
//! started with it deletes the namespaces: it waits for the end of its
//! stdin, a pipe only the owner holds, which closes when the owner dies.
//! [`sweep_stale`] (run by every [`Topology::create`]) removes what is
//! left when even the reaper could not run (killed with its owner).

use anyhow::{Context, Result, bail};
use std::net::Ipv4Addr;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// Every namespace this module makes starts with this.
pub const PREFIX: &str = "uavf";

/// What to build.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spec {
    /// At most 256: drone i links over 198.18.i.0/24.
    pub drones: u16,
    /// Percent of packets dropped at random on each drone's end, each way.
    pub loss_percent: u8,
    /// A tbf rate cap on each drone's end (tc syntax, e.g. "1mbit").
    pub rate: Option<String>,
}

/// One drone's namespace and link.
#[derive(Debug, Clone)]
pub struct DroneNs {
    pub ns: String,
    /// The hub end of the link (where the world and base listen for it).
    pub hub_addr: Ipv4Addr,
    /// The drone end.
    pub drone_addr: Ipv4Addr,
}

/// The namespaces of one run; removed on drop.
#[derive(Debug)]
pub struct Topology {
    pub hub: String,
    pub drones: Vec<DroneNs>,
    made: Vec<String>,
    /// Deletes the namespaces if this process dies without dropping us.
    reaper: Option<Child>,
}

fn effective_uid_is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// Why namespaces cannot be made here, if they cannot.
pub fn unavailable() -> Option<String> {
    if !effective_uid_is_root() {
        return Some("network namespaces need root".into());
    }
    for tool in ["ip", "nft", "tc"] {
        let ok = Command::new(tool)
            .arg("-V")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok();
        if !ok {
            return Some(format!(
                "'{tool}' is not installed (apt-get install iproute2 nftables)"
            ));
        }
    }
    // Root in a container without CAP_NET_ADMIN cannot make one either: try.
    // Named like a run's (PREFIX, pid, 'x'), so `sweep_stale` finds it if
    // this process dies in between; the serial keeps parallel callers apart.
    let probe = format!(
        "{PREFIX}{}xprobe{}",
        std::process::id(),
        SERIAL.fetch_add(1, Ordering::Relaxed)
    );
    if let Err(e) = run(&["ip", "netns", "add", &probe], None) {
        return Some(format!("cannot make a network namespace here: {e:#}"));
    }
    let _ = run(&["ip", "netns", "del", &probe], None);
    None
}

fn run(args: &[&str], stdin: Option<&str>) -> Result<()> {
    let (prog, rest) = args.split_first().context("an empty command")?;
    let mut cmd = Command::new(prog);
    cmd.args(rest).stdout(Stdio::null()).stderr(Stdio::piped());
    if stdin.is_some() {
        cmd.stdin(Stdio::piped());
    }
    let mut child = cmd.spawn().with_context(|| format!("starting {prog}"))?;
    if let Some(text) = stdin {
        use std::io::Write;
        child
            .stdin
            .take()
            .context("stdin was piped")?
            .write_all(text.as_bytes())?;
    }
    let out = child.wait_with_output()?;
    if !out.status.success() {
        bail!(
            "`{}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

fn namespaces() -> Vec<String> {
    Command::new("ip")
        .args(["netns", "list"])
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter_map(|l| l.split_whitespace().next().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// Deletes namespaces left by runs whose process is gone (`uavf<pid>x...`).
pub fn sweep_stale() {
    for ns in namespaces() {
        let Some(rest) = ns.strip_prefix(PREFIX) else {
            continue;
        };
        let pid: String = rest.chars().take_while(char::is_ascii_digit).collect();
        let alive = pid
            .parse::<i32>()
            .is_ok_and(|p| std::path::Path::new(&format!("/proc/{p}")).exists());
        if !alive {
            let _ = run(&["ip", "netns", "del", &ns], None);
        }
    }
}

/// Drops `p` percent of the packets through `dv` (in `ns`) at random, each way.
fn drop_at_random(ns: &str, dv: &str, p: u8) -> Result<()> {
    let rules = format!(
        "table inet uavfleet {{\n\
         chain input {{ type filter hook input priority 0; policy accept; iifname \"{dv}\" numgen random mod 100 < {p} drop; }}\n\
         chain output {{ type filter hook output priority 0; policy accept; oifname \"{dv}\" numgen random mod 100 < {p} drop; }}\n\
         }}\n"
    );
    run(&["ip", "netns", "exec", ns, "nft", "-f", "-"], Some(&rules))
}

/// A run number, so one process can build several topologies.
static SERIAL: AtomicU32 = AtomicU32::new(0);

impl Topology {
    /// Builds the namespaces, links, loss and rate caps.
    pub fn create(spec: &Spec) -> Result<Topology> {
        if let Some(why) = unavailable() {
            bail!("cannot make network namespaces: {why}");
        }
        if spec.loss_percent > 100 {
            bail!("a loss of {}% is not a percentage", spec.loss_percent);
        }
        sweep_stale();
        let tag = format!(
            "{PREFIX}{}x{}",
            std::process::id(),
            SERIAL.fetch_add(1, Ordering::Relaxed)
        );
        let hub = format!("{tag}-hub");
        let drone_ns = |i: u16| format!("{tag}-d{i}");
        let mut all = vec![hub.clone()];
        all.extend((0..spec.drones).map(drone_ns));
        // Started before anything is made, so that nothing outlives us.
        let reaper = spawn_reaper(&all)?;
        let mut t = Topology {
            hub,
            drones: Vec::new(),
            made: Vec::new(),
            reaper: Some(reaper),
        };
        // On any error `t` is dropped, which deletes what was made so far.
        t.add_ns(&t.hub.clone())?;
        for i in 0..spec.drones {
            t.add_drone(spec, &tag, drone_ns(i), i)?;
        }
        Ok(t)
    }

    /// Drone `i`'s namespace `ns`, linked to the hub over 198.18.i.0/30,
    /// with the spec's loss and rate cap on its end.
    fn add_drone(&mut self, spec: &Spec, tag: &str, ns: String, i: u16) -> Result<()> {
        let octet = u8::try_from(i).context("a namespace fleet has at most 256 drones")?;
        self.add_ns(&ns)?;
        // Interface names are at most 15 bytes and must be unique in the
        // root namespace while they are created there.
        let serial = &tag[PREFIX.len()..];
        let (hv, dv) = (format!("h{serial}.{i}"), format!("d{serial}.{i}"));
        let (hv, dv) = (last15(&hv), last15(&dv));
        let hub_addr = Ipv4Addr::new(198, 18, octet, 1);
        let drone_addr = Ipv4Addr::new(198, 18, octet, 2);
        self.link_veth(&ns, (&hv, &dv), (hub_addr, drone_addr))?;
        if spec.loss_percent > 0 {
            drop_at_random(&ns, &dv, spec.loss_percent)?;
        }
        if let Some(rate) = &spec.rate {
            run(
                &[
                    "tc", "-n", &ns, "qdisc", "add", "dev", &dv, "root", "tbf", "rate", rate,
                    "burst", "32kbit", "latency", "400ms",
                ],
                None,
            )?;
        }
        self.drones.push(DroneNs {
            ns,
            hub_addr,
            drone_addr,
        });
        Ok(())
    }

    /// A veth pair `hv` (in the hub) - `dv` (in `ns`), addressed and up.
    fn link_veth(
        &self,
        ns: &str,
        (hv, dv): (&str, &str),
        (hub_addr, drone_addr): (Ipv4Addr, Ipv4Addr),
    ) -> Result<()> {
        run(
            &["ip", "link", "add", hv, "type", "veth", "peer", "name", dv],
            None,
        )?;
        run(&["ip", "link", "set", hv, "netns", &self.hub], None)?;
        run(&["ip", "link", "set", dv, "netns", ns], None)?;
        run(
            &[
                "ip",
                "-n",
                &self.hub,
                "addr",
                "add",
                &format!("{hub_addr}/30"),
                "dev",
                hv,
            ],
            None,
        )?;
        run(
            &[
                "ip",
                "-n",
                ns,
                "addr",
                "add",
                &format!("{drone_addr}/30"),
                "dev",
                dv,
            ],
            None,
        )?;
        run(&["ip", "-n", &self.hub, "link", "set", hv, "up"], None)?;
        run(&["ip", "-n", ns, "link", "set", dv, "up"], None)?;
        // Every address of the hub is reached over this link (the hub
        // answers for all of its own, and forwards nothing): a host of a
        // plan reaches the world's host at the one address the plan gives.
        let via = hub_addr.to_string();
        run(
            &["ip", "-n", ns, "route", "add", "default", "via", &via],
            None,
        )
    }

    fn add_ns(&mut self, ns: &str) -> Result<()> {
        run(&["ip", "netns", "add", ns], None)?;
        self.made.push(ns.to_string());
        run(&["ip", "-n", ns, "link", "set", "lo", "up"], None)
    }

    /// A command that runs `program` inside namespace `ns`.
    pub fn command(ns: &str, program: &std::path::Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(program);
        c
    }

    /// The namespaces made, hub first.
    pub fn names(&self) -> &[String] {
        &self.made
    }
}

/// The reaper: `sh` blocked in `read` on a pipe that only this process
/// writes to (and never does). When this process dies, the pipe closes,
/// `read` returns and the namespaces are deleted (a name already gone is
/// no error). It runs in its own process group, so a ctrl-c on the terminal
/// does not stop it before its owner has cleaned up.
fn spawn_reaper(names: &[String]) -> Result<Child> {
    Command::new("sh")
        .arg("-c")
        .arg(r#"read -r _; for n in "$@"; do ip netns del "$n"; done"#)
        .arg("uavf-reaper")
        .args(names)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .context("starting the namespace reaper (sh)")
}

fn last15(s: &str) -> String {
    let b = s.as_bytes();
    String::from_utf8_lossy(&b[b.len().saturating_sub(15)..]).into_owned()
}

impl Drop for Topology {
    fn drop(&mut self) {
        for ns in self.made.iter().rev() {
            let _ = run(&["ip", "netns", "del", ns], None);
        }
        // Nothing left for it to do: it is blocked in `read`, so a kill
        // interrupts nothing.
        if let Some(mut r) = self.reaper.take() {
            let _ = r.kill();
            let _ = r.wait();
        }
    }
}

/// Whether a namespace of that name exists now.
pub fn exists(ns: &str) -> bool {
    namespaces().iter().any(|n| n == ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether a namespace test skips: only where it is not root. As root
    /// (CI, where `.ci/run` installs the tools) namespaces that cannot be
    /// made fail the test, as in the tests crate's `netns` tests.
    fn skipped() -> bool {
        let Some(why) = unavailable() else {
            return false;
        };
        assert!(
            !effective_uid_is_root(),
            "running as root, yet {why}: the namespace tests must run here \
             (.ci/run installs iproute2 and nftables)"
        );
        eprintln!("skipped: {why}");
        true
    }

    #[test]
    fn namespaces_are_made_linked_and_removed() {
        if skipped() {
            return;
        }
        let t = Topology::create(&Spec {
            drones: 2,
            loss_percent: 10,
            rate: Some("1mbit".into()),
        })
        .unwrap();
        let names = t.names().to_vec();
        assert_eq!(names.len(), 3);
        assert!(names.iter().all(|n| exists(n)));
        // The drone end sees the hub end's address on its link.
        let out = Command::new("ip")
            .args(["-n", &t.drones[1].ns, "-4", "addr", "show"])
            .output()
            .unwrap();
        assert!(String::from_utf8_lossy(&out.stdout).contains("198.18.1.2/30"));
        let out = Command::new("ip")
            .args(["netns", "exec", &t.drones[0].ns, "nft", "list", "ruleset"])
            .output()
            .unwrap();
        assert!(String::from_utf8_lossy(&out.stdout).contains("numgen random mod 100 < 10"));
        drop(t);
        assert!(names.iter().all(|n| !exists(n)), "removed on drop");
    }

    /// What happens when the owner dies without dropping the topology: its
    /// end of the reaper's pipe closes (here closed by hand).
    #[test]
    fn the_reaper_deletes_the_namespaces_when_its_pipe_closes() {
        if skipped() {
            return;
        }
        let mut t = Topology::create(&Spec {
            drones: 1,
            loss_percent: 0,
            rate: None,
        })
        .unwrap();
        let names = t.names().to_vec();
        assert!(names.iter().all(|n| exists(n)));
        let mut reaper = t.reaper.take().expect("a reaper runs");
        drop(reaper.stdin.take());
        let status = reaper.wait().unwrap();
        assert!(status.success(), "{status}");
        assert!(names.iter().all(|n| !exists(n)), "deleted by the reaper");
        // Dropping the topology now finds nothing to delete, and says nothing.
        drop(t);
    }
}
