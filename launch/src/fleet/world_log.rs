//! The world's durable log in a fleet run: the folder it is kept in, and
//! the torn write a `kill ... torn` fault leaves in it.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// The world's state folder for one run: the one asked for, or a fresh
/// temporary one removed when the run is over.
#[derive(Debug)]
pub struct StateDir {
    path: PathBuf,
    temporary: bool,
}

impl StateDir {
    /// The folder `asked` (`--state-dir`), or a fresh one; `None` when the
    /// world keeps no log (`--no-world-log`).
    pub fn make(asked: Option<&Path>, no_log: bool, run_id: &str) -> Result<Option<StateDir>> {
        if no_log {
            return Ok(None);
        }
        let (path, temporary) = match asked {
            Some(d) => {
                let log = d.join(fire_world::log::LOG_FILE);
                if log.exists() {
                    bail!(
                        "{} already holds a world log: remove it or give another --state-dir \
                         (to resume that world, start fire-world run with its flags)",
                        d.display()
                    );
                }
                (
                    std::path::absolute(d).unwrap_or_else(|_| d.to_path_buf()),
                    false,
                )
            }
            None => (std::env::temp_dir().join(format!("{run_id}.state")), true),
        };
        std::fs::create_dir_all(&path).with_context(|| format!("creating {}", path.display()))?;
        Ok(Some(StateDir { path, temporary }))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for StateDir {
    fn drop(&mut self) {
        if self.temporary {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// Cuts the world's log inside its last record, as a machine stopping
/// mid-write would. Returns the bytes cut.
pub fn tear_log(path: &Path) -> Result<u64> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let r = fire_world::log::read(&bytes);
    let Some(last) = r.entries.last() else {
        return Ok(0);
    };
    let len = fire_world::log::frame(last).len() as u64;
    // Half the record goes: its header stays, its body is cut short.
    let cut = len / 2;
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(r.valid_len - cut))
        .with_context(|| format!("cutting {}", path.display()))?;
    Ok(cut + r.dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tearing_a_log_cuts_its_last_record_only() {
        use fire_world::log::{Entry, LogHeader, frame, read};
        let path = std::env::temp_dir().join(format!("tear-{}.log", std::process::id()));
        let h = |m: &str| {
            Entry::Header(LogHeader {
                version: 1,
                mission: m.into(),
            })
        };
        let mut bytes = frame(&h("first"));
        bytes.extend(frame(&h("second record")));
        std::fs::write(&path, &bytes).unwrap();
        assert!(tear_log(&path).unwrap() > 0);
        let r = read(&std::fs::read(&path).unwrap());
        assert_eq!(r.entries, vec![h("first")]);
        assert!(r.torn.is_some());
        std::fs::remove_file(&path).unwrap();
    }
}
