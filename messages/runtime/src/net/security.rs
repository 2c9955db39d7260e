//! The fleet's identities on disk (feature `keys`): a fleet CA and one key
//! and certificate per [`Role`], made with `rcgen`, and checked before
//! Zenoh starts with the verifier Zenoh's TLS (rustls) uses itself.
//!
//! A key folder (`launch keys --out DIR`, or the one `launch fleet` makes
//! per run, [`run_keys_dir`]) holds `ca.pem`, optionally `ca.key` (only to
//! issue more certificates; keep it off the drones), and `ROLE.pem` /
//! `ROLE.key` per role (`world`, `base`, `uav-0`.., `observer`). Key files
//! are written mode 0600 and their content is never logged.
//!
//! Why check before Zenoh: Zenoh's TLS link fails at handshake time with a
//! log line and retries forever, so a wrong file would show as a fleet that
//! never comes up. [`check`] names the bad file in one line instead.

use crate::net::acl::Role;
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer, UnixTime};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The fleet CA's certificate in a key folder.
pub const CA_CERT: &str = "ca.pem";
/// The fleet CA's private key (needed only to issue certificates).
pub const CA_KEY: &str = "ca.key";

/// How long the certificates `launch keys` makes are valid: a season of
/// flying; re-issue with `launch keys` after that.
pub const VALID_DAYS: i64 = 365;

/// The certificate of `role` in `dir`: `dir/uav-3.pem`.
pub fn cert_file(dir: &Path, role: Role) -> PathBuf {
    dir.join(format!("{}.pem", role.name()))
}

/// The private key of `role` in `dir`: `dir/uav-3.key`.
pub fn key_file(dir: &Path, role: Role) -> PathBuf {
    dir.join(format!("{}.key", role.name()))
}

/// Where `launch fleet` writes the fresh key folder of run `run` (when no
/// `--keys` is given): `$TMPDIR/<run>.keys`, removed when the run ends. An
/// observer joining that run reads `observer.pem` / `observer.key` there.
pub fn run_keys_dir(run: &str) -> PathBuf {
    std::env::temp_dir().join(format!("{run}.keys"))
}

/// A bad credential file: the file and why, as one line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {why}", path.display())]
pub struct CredError {
    pub path: PathBuf,
    pub why: String,
}

fn bad(path: &Path, why: impl Into<String>) -> CredError {
    CredError {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

/// Checked credential files of one role, ready for Zenoh's TLS settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

fn read(path: &Path) -> Result<Vec<u8>, CredError> {
    match std::fs::read(path) {
        Ok(b) => Ok(b),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(bad(
            path,
            "missing (make a key folder with `launch keys --out DIR`)",
        )),
        Err(e) => Err(bad(path, format!("cannot be read: {e}"))),
    }
}

fn read_cert(path: &Path) -> Result<CertificateDer<'static>, CredError> {
    let bytes = read(path)?;
    CertificateDer::from_pem_slice(&bytes)
        .map_err(|_| bad(path, "not a PEM certificate"))
        .and_then(|der| {
            x509_parser::parse_x509_certificate(&der)
                // The parser's own error names DER tags, not what is wrong.
                .map_err(|_| bad(path, "a PEM block that is no X.509 certificate"))?;
            Ok(der)
        })
}

fn common_name(der: &CertificateDer<'_>) -> Option<String> {
    let (_, c) = x509_parser::parse_x509_certificate(der).ok()?;
    c.subject()
        .iter_common_name()
        .next()
        .and_then(|a| a.as_str().ok().map(str::to_string))
}

fn validity(der: &CertificateDer<'_>) -> Option<(String, String)> {
    let (_, c) = x509_parser::parse_x509_certificate(der).ok()?;
    let v = c.validity();
    Some((v.not_before.to_string(), v.not_after.to_string()))
}

/// Checks the credentials of `role` in `dir` as a TLS peer of the fleet
/// would: `ca.pem` is a certificate; `ROLE.pem` is signed by it, valid now,
/// for both client and server use, with common name `ROLE`; `ROLE.key` is
/// readable by its owner only and is the key of that certificate. The
/// first problem is the error, naming its file.
pub fn check(dir: &Path, role: Role) -> Result<Credentials, CredError> {
    let (ca, cert, key) = (dir.join(CA_CERT), cert_file(dir, role), key_file(dir, role));
    let ca_der = read_cert(&ca)?;
    let anchor = webpki::anchor_from_trusted_cert(&ca_der)
        .map_err(|e| bad(&ca, format!("not a usable CA certificate: {e}")))?;
    let cert_der = read_cert(&cert)?;
    let want = role.name();
    match common_name(&cert_der) {
        Some(cn) if cn == want => {}
        Some(cn) => {
            return Err(bad(
                &cert,
                format!("is the certificate of '{cn}', not of '{want}'"),
            ));
        }
        None => {
            return Err(bad(
                &cert,
                format!("has no common name (expected '{want}')"),
            ));
        }
    }
    let ee = webpki::EndEntityCert::try_from(&cert_der)
        .map_err(|e| bad(&cert, format!("not a usable certificate: {e}")))?;
    let now = UnixTime::now();
    for usage in [
        webpki::KeyUsage::client_auth(),
        webpki::KeyUsage::server_auth(),
    ] {
        ee.verify_for_usage(
            webpki::ALL_VERIFICATION_ALGS,
            std::slice::from_ref(&anchor),
            &[],
            now,
            usage,
            None,
            None,
        )
        .map_err(|e| {
            let (from, to) = validity(&cert_der).unwrap_or_default();
            let why = match e {
                webpki::Error::CertExpired { .. } => format!("expired (valid until {to})"),
                webpki::Error::CertNotValidYet { .. } => format!("not valid before {from}"),
                webpki::Error::UnknownIssuer | webpki::Error::InvalidSignatureForPublicKey => {
                    format!("not issued by the fleet CA in {}", ca.display())
                }
                webpki::Error::RequiredEkuNotFoundContext(_) => {
                    "lacks the client and server uses a fleet link needs".into()
                }
                other => format!("refused: {other}"),
            };
            bad(&cert, why)
        })?;
    }
    let key_bytes = read(&key)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        if let Ok(m) = std::fs::metadata(&key) {
            let mode = m.permissions().mode() & 0o777;
            if mode & 0o077 != 0 {
                return Err(bad(
                    &key,
                    format!("readable by others (mode {mode:o}): chmod 600 it"),
                ));
            }
        }
    }
    let key_der = PrivateKeyDer::from_pem_slice(&key_bytes)
        .map_err(|_| bad(&key, "not a PEM private key"))?;
    let pair = rcgen::KeyPair::try_from(&key_der)
        .map_err(|e| bad(&key, format!("not a usable private key: {e}")))?;
    let (_, parsed) = x509_parser::parse_x509_certificate(&cert_der)
        .map_err(|_| bad(&cert, "a PEM block that is no X.509 certificate"))?;
    if parsed.public_key().subject_public_key.data.as_ref() != pair.public_key_raw() {
        return Err(bad(&key, format!("is not the key of {}", cert.display())));
    }
    Ok(Credentials { ca, cert, key })
}

/// A fleet CA: its certificate and the key that signs the fleet's
/// certificates.
#[derive(Debug)]
pub struct Authority {
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
    cert_pem: String,
    key_pem: String,
}

/// A certificate and its key, in PEM.
#[derive(Debug, Clone)]
pub struct Issued {
    pub cert_pem: String,
    pub key_pem: String,
}

/// Why a key folder could not be made or read.
#[derive(Debug, thiserror::Error)]
pub enum KeygenError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("making a certificate: {0}")]
    Rcgen(#[from] rcgen::Error),
    #[error("{}: {why}", path.display())]
    Bad { path: PathBuf, why: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> KeygenError + '_ {
    move |source| KeygenError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn days(n: i64) -> Duration {
    Duration::from_secs(u64::try_from(n.max(0)).unwrap_or(0) * 86_400)
}

impl Authority {
    /// A fresh CA, valid [`VALID_DAYS`] from now (a little before, so that
    /// clocks a few minutes apart agree).
    pub fn generate(name: &str) -> Result<Authority, KeygenError> {
        let mut p = rcgen::CertificateParams::new(Vec::<String>::new())?;
        p.distinguished_name
            .push(rcgen::DnType::CommonName, format!("{name} fleet CA"));
        p.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Constrained(0));
        p.key_usages = vec![
            rcgen::KeyUsagePurpose::KeyCertSign,
            rcgen::KeyUsagePurpose::CrlSign,
            rcgen::KeyUsagePurpose::DigitalSignature,
        ];
        let now = time::OffsetDateTime::now_utc();
        p.not_before = now - time::Duration::hours(1);
        p.not_after = now + time::Duration::days(VALID_DAYS);
        let key = rcgen::KeyPair::generate()?;
        let cert = p.self_signed(&key)?;
        Ok(Authority {
            cert_pem: cert.pem(),
            key_pem: key.serialize_pem(),
            issuer: rcgen::Issuer::new(p, key),
        })
    }

    /// The CA of a key folder (`ca.pem` and `ca.key`).
    pub fn load(dir: &Path) -> Result<Authority, KeygenError> {
        let (cp, kp) = (dir.join(CA_CERT), dir.join(CA_KEY));
        let cert_pem = std::fs::read_to_string(&cp).map_err(io(&cp))?;
        let key_pem = std::fs::read_to_string(&kp).map_err(io(&kp))?;
        let key = rcgen::KeyPair::from_pem(&key_pem).map_err(|e| KeygenError::Bad {
            path: kp.clone(),
            why: e.to_string(),
        })?;
        let issuer =
            rcgen::Issuer::from_ca_cert_pem(&cert_pem, key).map_err(|e| KeygenError::Bad {
                path: cp.clone(),
                why: e.to_string(),
            })?;
        Ok(Authority {
            issuer,
            cert_pem,
            key_pem,
        })
    }

    /// The CA's certificate (PEM).
    pub fn cert_pem(&self) -> &str {
        &self.cert_pem
    }

    /// A certificate for `role`, valid from `not_before` to `not_after`
    /// (seconds relative to now; negative is the past), common name and
    /// DNS name the role's name, for client and server use (a fleet
    /// process both listens and connects).
    pub fn issue_between(
        &self,
        role: Role,
        not_before_s: i64,
        not_after_s: i64,
    ) -> Result<Issued, KeygenError> {
        let name = role.name();
        let mut p = rcgen::CertificateParams::new(vec![name.clone()])?;
        p.distinguished_name
            .push(rcgen::DnType::CommonName, name.clone());
        p.is_ca = rcgen::IsCa::ExplicitNoCa;
        p.key_usages = vec![
            rcgen::KeyUsagePurpose::DigitalSignature,
            rcgen::KeyUsagePurpose::KeyEncipherment,
        ];
        p.extended_key_usages = vec![
            rcgen::ExtendedKeyUsagePurpose::ServerAuth,
            rcgen::ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let now = time::OffsetDateTime::now_utc();
        p.not_before = now + time::Duration::seconds(not_before_s);
        p.not_after = now + time::Duration::seconds(not_after_s);
        let key = rcgen::KeyPair::generate()?;
        let cert = p.signed_by(&key, &self.issuer)?;
        Ok(Issued {
            cert_pem: cert.pem(),
            key_pem: key.serialize_pem(),
        })
    }

    /// A certificate for `role`, valid [`VALID_DAYS`] from now.
    pub fn issue(&self, role: Role) -> Result<Issued, KeygenError> {
        self.issue_between(
            role,
            -3600,
            i64::try_from(days(VALID_DAYS).as_secs()).unwrap_or(0),
        )
    }

    /// Writes `ca.pem`, and `ca.key` (mode 0600) if `with_key`.
    pub fn write(&self, dir: &Path, with_key: bool) -> Result<(), KeygenError> {
        write_file(&dir.join(CA_CERT), self.cert_pem.as_bytes(), false)?;
        if with_key {
            write_file(&dir.join(CA_KEY), self.key_pem.as_bytes(), true)?;
        }
        Ok(())
    }
}

impl Issued {
    /// Writes `ROLE.pem` and `ROLE.key` (mode 0600) into `dir`.
    pub fn write(&self, dir: &Path, role: Role) -> Result<(), KeygenError> {
        write_file(&cert_file(dir, role), self.cert_pem.as_bytes(), false)?;
        write_file(&key_file(dir, role), self.key_pem.as_bytes(), true)
    }
}

/// Writes a file, replacing it; a secret is created mode 0600 (never
/// readable by others, not even for a moment).
fn write_file(path: &Path, bytes: &[u8], secret: bool) -> Result<(), KeygenError> {
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(if secret { 0o600 } else { 0o644 });
    }
    let _ = std::fs::remove_file(path);
    let mut f = o.open(path).map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))?;
    f.sync_all().map_err(io(path))
}

/// Makes a key folder for a fleet of `uavs` UAVs and `bases` base
/// replicas: a fresh CA (its key kept in `ca.key` only if `keep_ca_key`)
/// and a certificate and key for every role of [`Role::all`]. The folder
/// is created mode 0700.
pub fn make_keys(
    dir: &Path,
    uavs: u16,
    bases: u8,
    hosts: u8,
    keep_ca_key: bool,
) -> Result<Vec<Role>, KeygenError> {
    let mut b = std::fs::DirBuilder::new();
    b.recursive(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::DirBuilderExt;
        b.mode(0o700);
    }
    b.create(dir).map_err(io(dir))?;
    let ca = Authority::generate("uav")?;
    ca.write(dir, keep_ca_key)?;
    let roles = Role::all(uavs, bases, hosts);
    for &r in &roles {
        ca.issue(r)?.write(dir, r)?;
    }
    Ok(roles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::model::types::UavId;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sec-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_fresh_key_folder_checks_for_every_role_and_keys_are_private() {
        let d = scratch("fresh");
        let roles = make_keys(&d, 2, 1, 1, false).unwrap();
        assert_eq!(roles.len(), 6);
        for r in roles {
            let c = check(&d, r).unwrap();
            assert_eq!(c.cert, cert_file(&d, r));
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let m = std::fs::metadata(key_file(&d, r)).unwrap().permissions();
                assert_eq!(m.mode() & 0o777, 0o600);
            }
        }
        assert!(!d.join(CA_KEY).exists(), "the CA key is not kept");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn each_bad_file_is_named_with_its_fault() {
        let d = scratch("bad");
        make_keys(&d, 3, 1, 1, true).unwrap();
        let u1 = Role::Uav(UavId(1));
        let err = |d: &Path, r: Role| check(d, r).unwrap_err().to_string();
        // Missing.
        let e = err(&d, Role::Uav(UavId(7)));
        assert!(e.contains("uav-7.pem: missing"), "{e}");
        // Wrong role: uav-2's certificate in uav-1's place.
        std::fs::copy(cert_file(&d, Role::Uav(UavId(2))), cert_file(&d, u1)).unwrap();
        let e = err(&d, u1);
        assert!(
            e.contains("uav-1.pem: is the certificate of 'uav-2'"),
            "{e}"
        );
        // Expired, from the right CA.
        let ca = Authority::load(&d).unwrap();
        ca.issue_between(u1, -7200, -3600)
            .unwrap()
            .write(&d, u1)
            .unwrap();
        let e = err(&d, u1);
        assert!(e.contains("uav-1.pem: expired"), "{e}");
        // Another CA's.
        let other = Authority::generate("other").unwrap();
        other.issue(u1).unwrap().write(&d, u1).unwrap();
        let e = err(&d, u1);
        assert!(e.contains("uav-1.pem: not issued by the fleet CA"), "{e}");
        // The right certificate with another key.
        let good = ca.issue(u1).unwrap();
        good.write(&d, u1).unwrap();
        assert!(check(&d, u1).is_ok());
        let k = key_file(&d, Role::Base(0));
        std::fs::copy(&k, key_file(&d, u1)).unwrap();
        let e = err(&d, u1);
        assert!(e.contains("uav-1.key: is not the key of"), "{e}");
        // A key others may read.
        good.write(&d, u1).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let kf = key_file(&d, u1);
            std::fs::set_permissions(&kf, std::fs::Permissions::from_mode(0o644)).unwrap();
            let e = err(&d, u1);
            assert!(
                e.contains("uav-1.key: readable by others (mode 644)"),
                "{e}"
            );
            std::fs::set_permissions(&kf, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
        // Not PEM at all.
        std::fs::write(d.join(CA_CERT), "hello").unwrap();
        let e = err(&d, u1);
        assert!(e.contains("ca.pem: not a PEM certificate"), "{e}");
        // PEM around bytes that are no certificate: said so, not in DER tags.
        std::fs::write(
            d.join(CA_CERT),
            "-----BEGIN CERTIFICATE-----\nAQIDBAUGBwgJCgsMDQ4P\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        let e = err(&d, u1);
        assert!(
            e.ends_with("ca.pem: a PEM block that is no X.509 certificate"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
