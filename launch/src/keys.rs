//! `launch keys`, and the credentials of a `launch fleet` run
//! (docs/security.md).
//!
//! A fleet is secure unless `--insecure` is given: with `--keys DIR` it
//! runs on a provisioned key folder (made by `launch keys`), checked for
//! every role before any process starts; without, it makes a fresh folder
//! for the run ([`fleet_runtime::net::security::run_keys_dir`]) and removes it when
//! the run ends.

use anyhow::{Result, bail};
use fleet_runtime::net::acl::Role;
use fleet_runtime::net::config::ZenohArgs;
use fleet_runtime::net::security::{self, CA_CERT};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `launch keys`'s flags.
#[derive(Debug, Clone, clap::Args)]
pub struct KeysArgs {
    /// The folder to write (created mode 0700). Keys already there are never overwritten.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of UAVs: certificates uav-0 .. uav-(N-1).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=i64::from(messages::UavId::MAX_FLEET)))]
    pub uavs: u16,
    /// Number of base replicas: certificates base-0 .. base-(K-1).
    #[arg(long, default_value_t = 1,
          value_parser = clap::value_parser!(u8).range(1..=i64::from(fleet_runtime::net::acl::MAX_BASES)))]
    pub bases: u8,
    /// Number of hosts the fleet spreads over: certificates router-0 ..
    /// router-(H-1), one for each host's Zenoh router.
    #[arg(long, default_value_t = 1,
          value_parser = clap::value_parser!(u8).range(1..=i64::from(fleet_runtime::net::acl::MAX_HOSTS)))]
    pub hosts: u8,
}

/// `launch keys`: a fleet CA (its key kept in `ca.key`, to issue more
/// later) and a key and certificate per role. Exit 2 if the folder already
/// holds a CA or cannot be written.
pub fn keys_cmd(a: &KeysArgs) -> Result<ExitCode> {
    let ca = a.out.join(CA_CERT);
    if ca.exists() {
        eprintln!(
            "launch: {}: exists: keys are never overwritten (choose another --out)",
            ca.display()
        );
        return Ok(ExitCode::from(2));
    }
    match security::make_keys(&a.out, a.uavs, a.bases, a.hosts, true) {
        Ok(roles) => {
            println!(
                "{} certificates of one fleet CA in {} (world, {}, {}, observer, {}); keep ca.key \
                 off the drones",
                roles.len(),
                a.out.display(),
                span("base", a.bases.into()),
                span("uav", a.uavs),
                span("router", a.hosts.into())
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("launch: {e}");
            Ok(ExitCode::from(2))
        }
    }
}

/// The names of `n` numbered roles: `uav-0`, or `uav-0..uav-2`.
pub(crate) fn span(role: &str, n: u16) -> String {
    match n {
        1 => format!("{role}-0"),
        _ => format!("{role}-0..{role}-{}", n - 1),
    }
}

/// The key folder of a run, removed at its end if the run made it.
#[derive(Debug)]
pub enum RunKeys {
    /// `--insecure`.
    None,
    /// `--keys DIR`: provisioned, kept.
    Given(PathBuf),
    /// Made for this run, deleted on drop.
    Fresh(PathBuf),
}

impl RunKeys {
    /// The credentials a fleet of `uavs` UAVs, `bases` base replicas and
    /// `hosts` routers (0: peer to peer) in run `run` runs with: every role's files checked (the first bad
    /// one is the error, naming its file), or a fresh folder made. Called
    /// before any process starts.
    pub fn prepare(
        insecure: bool,
        keys: Option<&Path>,
        run: &str,
        (uavs, bases, hosts): (u16, u8, u8),
    ) -> Result<RunKeys> {
        if insecure {
            return Ok(RunKeys::None);
        }
        if let Some(dir) = keys {
            check_fleet(dir, uavs, bases, hosts)?;
            return Ok(RunKeys::Given(dir.to_path_buf()));
        }
        let dir = security::run_keys_dir(run);
        if dir.exists() {
            bail!("{}: exists already (a run with this id?)", dir.display());
        }
        let fresh = RunKeys::Fresh(dir.clone());
        if let Err(e) = security::make_keys(&dir, uavs, bases, hosts, false) {
            bail!("making the run's keys: {e}");
        }
        Ok(fresh)
    }

    /// A provisioned folder checked for `roles` only: a host of a plan
    /// holds its own processes' certificates.
    pub fn given_for(dir: &Path, roles: impl IntoIterator<Item = Role>) -> Result<RunKeys> {
        for r in roles {
            if let Err(e) = security::check(dir, r) {
                bail!("{e}");
            }
        }
        Ok(RunKeys::Given(dir.to_path_buf()))
    }

    /// The folder, if secure.
    pub fn dir(&self) -> Option<&Path> {
        match self {
            RunKeys::None => None,
            RunKeys::Given(d) | RunKeys::Fresh(d) => Some(d),
        }
    }

    /// `"mtls+acl"` or `"none"`.
    pub fn name(&self) -> &'static str {
        match self {
            RunKeys::None => "none",
            _ => "mtls+acl",
        }
    }

    /// The flags every child gets: `--keys DIR` or `--insecure`, written
    /// by [`ZenohArgs::to_args`] as the child reads them.
    pub fn child_flags(&self) -> Vec<String> {
        ZenohArgs {
            keys: self.dir().map(Path::to_path_buf),
            insecure: self.dir().is_none(),
            ..ZenohArgs::default()
        }
        .to_args()
    }
}

impl Drop for RunKeys {
    fn drop(&mut self) {
        if let RunKeys::Fresh(d) = self {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// Checks the files of every process of a fleet of `uavs` UAVs, `bases`
/// replicas and `hosts` routers in `dir` (the observer is no process).
pub fn check_fleet(dir: &Path, uavs: u16, bases: u8, hosts: u8) -> Result<()> {
    for r in Role::all(uavs, bases, hosts)
        .into_iter()
        .filter(|&r| r != Role::Observer)
    {
        if let Err(e) = security::check(dir, r) {
            bail!("{e}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_role_of_a_kind_is_named_alone_and_more_as_a_span() {
        assert_eq!(span("base", 1), "base-0");
        assert_eq!(span("uav", 3), "uav-0..uav-2");
    }

    #[test]
    fn a_fresh_run_folder_is_checked_and_removed_and_a_given_one_kept() {
        let run = format!("keys-test-{}", std::process::id());
        let k = RunKeys::prepare(false, None, &run, (2, 1, 0)).unwrap();
        let d = k.dir().unwrap().to_path_buf();
        assert_eq!(d, security::run_keys_dir(&run));
        check_fleet(&d, 2, 1, 0).unwrap();
        assert!(security::cert_file(&d, Role::Observer).exists());
        assert!(!d.join(security::CA_KEY).exists());
        assert_eq!(
            k.child_flags(),
            vec!["--keys".to_string(), d.display().to_string()]
        );
        drop(k);
        assert!(!d.exists());

        let given = std::env::temp_dir().join(format!("keys-given-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&given);
        security::make_keys(&given, 2, 1, 1, true).unwrap();
        let g = RunKeys::prepare(false, Some(&given), "r", (2, 1, 1)).unwrap();
        assert_eq!(g.name(), "mtls+acl");
        drop(g);
        assert!(given.join(CA_CERT).exists());
        // Too few UAV certificates for the fleet: the missing file is named.
        let e = RunKeys::prepare(false, Some(&given), "r", (3, 1, 0)).unwrap_err();
        assert!(e.to_string().contains("uav-2.pem: missing"), "{e}");
        // Too few replicas' certificates for `--bases 2`.
        let two = (2, 2, 1);
        let e = RunKeys::prepare(false, Some(&given), "r", two).unwrap_err();
        assert!(e.to_string().contains("base-1.pem: missing"), "{e}");
        // Too few routers' certificates for `--hosts 2`.
        let e = RunKeys::prepare(false, Some(&given), "r", (2, 1, 2)).unwrap_err();
        assert!(e.to_string().contains("router-1.pem: missing"), "{e}");
        let _ = std::fs::remove_dir_all(&given);

        let none = RunKeys::prepare(true, None, "r", (2, 1, 1)).unwrap();
        assert_eq!(
            (none.name(), none.child_flags()),
            ("none", vec!["--insecure".to_string()])
        );
    }
}
