//! The build uses the patched `vendor/zenoh-link-tls` (the root
//! Cargo.toml's `[patch.crates-io]`, against eclipse-zenoh/zenoh#2557's
//! SIGILL). Cargo drops a patch that no longer matches the requested
//! version with only a warning, so a `cargo update` that moved zenoh on
//! would bring the crash back in silence: these tests make it loud.

use std::path::{Path, PathBuf};

/// The workspace root (the tests crate is one level below it).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate sits in the workspace")
        .to_path_buf()
}

/// One `[[package]]` of Cargo.lock: its `name`, `version` and `source`.
#[derive(Debug, Default)]
struct Locked {
    name: String,
    version: String,
    source: Option<String>,
}

/// The packages of a Cargo.lock (its `[[package]]` tables; the format is
/// one `key = "value"` a line, which is all this needs). Other tables
/// (`[[patch.unused]]`, where cargo records a dropped patch) end a package.
fn locked(lock: &str) -> Vec<Locked> {
    let mut all = Vec::new();
    let mut open: Option<Locked> = None;
    for line in lock.lines() {
        if line.starts_with('[') {
            all.extend(open.take());
            if line.trim() == "[[package]]" {
                open = Some(Locked::default());
            }
            continue;
        }
        let (Some(p), Some((key, value))) = (open.as_mut(), line.split_once(" = ")) else {
            continue;
        };
        let value = value.trim().trim_matches('"').to_string();
        match key.trim() {
            "name" => p.name = value,
            "version" => p.version = value,
            "source" => p.source = Some(value),
            _ => {}
        }
    }
    all.extend(open);
    all
}

/// The one locked package called `name`.
fn package<'a>(all: &'a [Locked], name: &str) -> &'a Locked {
    let found: Vec<&Locked> = all.iter().filter(|p| p.name == name).collect();
    assert_eq!(
        found.len(),
        1,
        "Cargo.lock has {} versions of {name}: {found:?}",
        found.len()
    );
    found[0]
}

#[test]
fn the_lock_file_builds_the_vendored_tls_link_of_zenohs_version() {
    let lock = std::fs::read_to_string(root().join("Cargo.lock")).expect("reading Cargo.lock");
    let all = locked(&lock);
    let zenoh = package(&all, "zenoh");
    let tls = package(&all, "zenoh-link-tls");
    // A path package has no source: a registry one means the patch was
    // dropped (cargo: "patch ... was not used in the crate graph").
    assert_eq!(
        tls.source, None,
        "zenoh-link-tls comes from {:?}, not vendor/zenoh-link-tls: the patch is not in use \
         (zenoh is {}; see the root Cargo.toml's [patch.crates-io])",
        tls.source, zenoh.version
    );
    assert_eq!(
        tls.version, zenoh.version,
        "vendor/zenoh-link-tls is {} but zenoh is {}: re-apply vendor/zenoh-link-tls.patch \
         to zenoh-link-tls {}",
        tls.version, zenoh.version, zenoh.version
    );
}

#[test]
fn the_vendored_tls_link_still_carries_the_patch() {
    let vendored = root().join("vendor/zenoh-link-tls");
    let unicast =
        std::fs::read_to_string(vendored.join("src/unicast.rs")).expect("reading unicast.rs");
    assert!(
        unicast.contains("uav-fleet patch"),
        "vendor/zenoh-link-tls/src/unicast.rs lost its \"uav-fleet patch\" marker"
    );
    assert!(
        !unicast.contains("UnsafeCell<"),
        "vendor/zenoh-link-tls/src/unicast.rs shares its TLS stream through an UnsafeCell again"
    );
    let patch =
        std::fs::read_to_string(root().join("vendor/zenoh-link-tls.patch")).expect("the .patch");
    assert!(
        patch.contains("+++ b/src/unicast.rs"),
        "vendor/zenoh-link-tls.patch no longer patches src/unicast.rs"
    );
}
