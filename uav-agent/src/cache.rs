//! The controller cache: one artifact per (map, family, format version)
//! under a cache folder, so that a second run on the same map starts
//! without synthesizing.
//!
//! - Folder: `--cache-dir DIR`, else `$XDG_CACHE_HOME/uav-fleet`, else
//!   `~/.cache/uav-fleet`; `--no-cache` turns it off.
//! - File name: `<map checksum>-<family>-v<format version>.uavctl`, so
//!   another map, family or build format never collides.
//! - Written atomically ([`crate::artifact::save`]): a run stopped midway
//!   leaves no entry, only the old one or none.
//! - A file that does not load (damaged, foreign, truncated) is reported in
//!   one line and rebuilt.

use crate::artifact;
use crate::controllers::{ControllerKind, Controllers, synthesize_watched};
use crate::error::{Error, Result};
use crate::work::Watch;
use messages::Map;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The cache's subfolder of the user's cache home.
pub const SUBDIR: &str = "uav-fleet";

/// The cache flags every command that needs controllers takes.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct CacheArgs {
    /// Controller cache folder (default: $XDG_CACHE_HOME/uav-fleet or ~/.cache/uav-fleet).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Neither read nor write the controller cache.
    #[arg(long, conflicts_with = "cache_dir")]
    pub no_cache: bool,
}

impl CacheArgs {
    /// The folder in use, `None` when the cache is off (or no home is known).
    pub fn dir(&self) -> Option<PathBuf> {
        if self.no_cache {
            return None;
        }
        self.cache_dir.clone().or_else(default_dir)
    }

    /// The flags as command-line arguments, for a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(d) = &self.cache_dir {
            v.push("--cache-dir".into());
            v.push(d.display().to_string());
        }
        if self.no_cache {
            v.push("--no-cache".into());
        }
        v
    }
}

/// `$XDG_CACHE_HOME/uav-fleet`, else `$HOME/.cache/uav-fleet` (XDG base
/// directories: a relative or empty value is ignored).
pub fn default_dir() -> Option<PathBuf> {
    let abs = |v: std::ffi::OsString| {
        let p = PathBuf::from(v);
        p.is_absolute().then_some(p)
    };
    std::env::var_os("XDG_CACHE_HOME")
        .and_then(abs)
        .or_else(|| {
            std::env::var_os("HOME")
                .and_then(abs)
                .map(|h| h.join(".cache"))
        })
        .map(|d| d.join(SUBDIR))
}

/// The cache file of `kind` for `map` in `dir`.
pub fn entry_path(dir: &Path, map: &Map, kind: ControllerKind) -> PathBuf {
    let family = match kind {
        ControllerKind::Whole => "whole",
        ControllerKind::Rh => "rh",
    };
    dir.join(format!(
        "{:016x}-{family}-v{}.uavctl",
        artifact::map_checksum(map),
        artifact::FORMAT_VERSION
    ))
}

/// How the controllers were found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Loaded from the cache file.
    Hit(PathBuf),
    /// Synthesized and stored.
    Stored(PathBuf),
    /// The file did not load (the reason); synthesized and stored again.
    Rebuilt(PathBuf, String),
    /// Cache off: synthesized, not stored.
    Off,
}

impl Outcome {
    /// The one line to tell the user, if any (a rebuilt entry).
    pub fn notice(&self) -> Option<String> {
        match self {
            Outcome::Rebuilt(p, why) => {
                Some(format!("controller cache {}: {why}; rebuilt", p.display()))
            }
            _ => None,
        }
    }

    pub fn path(&self) -> Option<&Path> {
        match self {
            Outcome::Hit(p) | Outcome::Stored(p) | Outcome::Rebuilt(p, _) => Some(p),
            Outcome::Off => None,
        }
    }
}

/// The controllers of `kind` for `map`: from the cache in `dir` if it holds
/// a good file, else synthesized (on `threads` threads, watched) and stored
/// there. `dir = None` synthesizes without the cache.
pub fn controllers(
    map: &Map,
    kind: ControllerKind,
    dir: Option<&Path>,
    threads: usize,
    watch: &dyn Watch,
) -> Result<(Arc<Controllers>, Outcome)> {
    let Some(dir) = dir else {
        let c = synthesize_watched(map, kind, threads, watch)?;
        return Ok((Arc::new(c), Outcome::Off));
    };
    let path = entry_path(dir, map, kind);
    let mut why = None;
    if path.exists() {
        match artifact::load(&path, map, kind) {
            Ok(c) => return Ok((c, Outcome::Hit(path))),
            Err(e) => why = Some(reason(&e)),
        }
    }
    let c = synthesize_watched(map, kind, threads, watch)?;
    std::fs::create_dir_all(dir).map_err(|error| Error::Io {
        path: dir.to_path_buf(),
        error,
    })?;
    artifact::save(&path, map, &c.tables())?;
    let outcome = match why {
        Some(w) => Outcome::Rebuilt(path, w),
        None => Outcome::Stored(path),
    };
    Ok((Arc::new(c), outcome))
}

/// The reason of a failed load, without the path (the notice names it).
fn reason(e: &Error) -> String {
    match e {
        Error::Artifact { reason, .. } => reason.clone(),
        Error::WrongMap { found, .. } => format!("made for another map ({found:016x})"),
        Error::Io { error, .. } => error.to_string(),
        other => other.to_string(),
    }
}
