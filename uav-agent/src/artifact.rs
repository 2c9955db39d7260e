//! The controller artifact: every goal's packed strategy in one file.
//!
//! An artifact is a file, not a wire message, so it is written with postcard
//! directly (not `messages::encode`), inside its own envelope:
//! `magic, format version, map checksum, body checksum, body`. The body is
//! the postcard of the map's picture and its [`Tables`]. Loading checks, in
//! order: the envelope parses, the magic and version, the map checksum
//! (an artifact for another map is refused by name), the body checksum
//! (FNV-1a 64 over the body bytes: it catches damage, not tampering), then
//! the body itself and every table size against the map. Nothing in a
//! damaged file can make the loader panic.

use crate::controllers::{ControllerKind, Controllers, Tables};
use crate::error::{Error, Result};
use messages::Map;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

const MAGIC: [u8; 8] = *b"UAVCTRL\0";
/// Bumped on any change of [`Tables`] or of the envelope.
pub const FORMAT_VERSION: u16 = 1;

#[derive(Serialize, Deserialize)]
struct Envelope {
    magic: [u8; 8],
    version: u16,
    map_checksum: u64,
    body_checksum: u64,
    body: Vec<u8>,
}

#[derive(Serialize, Deserialize)]
struct Body {
    map_picture: String,
    tables: Tables,
}

/// FNV-1a, 64 bits.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The checksum naming a map: FNV-1a of its picture.
pub fn map_checksum(map: &Map) -> u64 {
    fnv1a(map.to_picture().as_bytes())
}

/// The artifact bytes of `tables` for `map`.
pub fn to_bytes(map: &Map, tables: &Tables) -> Vec<u8> {
    let body = postcard::to_allocvec(&Body {
        map_picture: map.to_picture(),
        tables: tables.clone(),
    })
    .expect("postcard serialization of owned tables does not fail");
    postcard::to_allocvec(&Envelope {
        magic: MAGIC,
        version: FORMAT_VERSION,
        map_checksum: map_checksum(map),
        body_checksum: fnv1a(&body),
        body,
    })
    .expect("postcard serialization of owned bytes does not fail")
}

/// Why bytes are not an artifact for this map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// Not ours, damaged, of another version, or with bad tables.
    Damaged(String),
    /// Made for the map with this checksum.
    OtherMap(u64),
}

/// Reads artifact bytes made for `map`.
pub fn from_bytes(bytes: &[u8], map: &Map) -> std::result::Result<Tables, Refusal> {
    let damaged = |s: &str| Refusal::Damaged(s.to_string());
    let (env, rest): (Envelope, &[u8]) = postcard::take_from_bytes(bytes)
        .map_err(|e| Refusal::Damaged(format!("not a controller artifact ({e})")))?;
    if env.magic != MAGIC {
        return Err(damaged("not a controller artifact (bad magic)"));
    }
    if env.version != FORMAT_VERSION {
        return Err(Refusal::Damaged(format!(
            "format version {}, this build reads {FORMAT_VERSION}",
            env.version
        )));
    }
    if !rest.is_empty() {
        return Err(Refusal::Damaged(format!("{} trailing byte(s)", rest.len())));
    }
    if env.map_checksum != map_checksum(map) {
        return Err(Refusal::OtherMap(env.map_checksum));
    }
    if fnv1a(&env.body) != env.body_checksum {
        return Err(damaged("checksum mismatch: the file is damaged"));
    }
    let (body, rest): (Body, &[u8]) = postcard::take_from_bytes(&env.body)
        .map_err(|e| Refusal::Damaged(format!("body does not decode ({e})")))?;
    if !rest.is_empty() || body.map_picture != map.to_picture() {
        return Err(damaged("body does not match its header"));
    }
    Ok(body.tables)
}

/// Writes the artifact; returns its size in bytes.
pub fn save(path: &Path, map: &Map, tables: &Tables) -> Result<usize> {
    let bytes = to_bytes(map, tables);
    std::fs::write(path, &bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(bytes.len())
}

/// Loads the controllers of `kind` for `map` from an artifact file.
pub fn load(path: &Path, map: &Map, kind: ControllerKind) -> Result<Arc<Controllers>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let tables = from_bytes(&bytes, map).map_err(|r| match r {
        Refusal::Damaged(reason) => Error::Artifact {
            path: path.to_path_buf(),
            reason,
        },
        Refusal::OtherMap(found) => Error::WrongMap {
            path: path.to_path_buf(),
            expected: map_checksum(map),
            found,
        },
    })?;
    let missing = match kind {
        ControllerKind::Whole => tables.whole.is_none(),
        ControllerKind::Rh => tables.rh.is_none(),
    };
    if missing {
        return Err(Error::MissingFamily {
            path: path.to_path_buf(),
            family: kind.name(),
        });
    }
    Controllers::new(map.clone(), kind, tables)
        .map(Arc::new)
        .map_err(|reason| Error::Artifact {
            path: path.to_path_buf(),
            reason,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::synthesize;
    use crate::test_util::{ring_map, tiny_map};
    use proptest::prelude::*;

    fn ring_tables() -> Tables {
        static T: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
        T.get_or_init(|| {
            synthesize(&ring_map(), ControllerKind::Whole)
                .expect("ring synthesizes")
                .tables()
                .clone()
        })
        .clone()
    }

    #[test]
    fn an_artifact_round_trips() {
        let m = ring_map();
        let t = ring_tables();
        let bytes = to_bytes(&m, &t);
        assert_eq!(from_bytes(&bytes, &m), Ok(t));
    }

    #[test]
    fn an_artifact_for_another_map_is_refused() {
        let bytes = to_bytes(&ring_map(), &ring_tables());
        assert_eq!(
            from_bytes(&bytes, &tiny_map()),
            Err(Refusal::OtherMap(map_checksum(&ring_map())))
        );
    }

    #[test]
    fn a_flipped_body_byte_fails_the_checksum() {
        let m = ring_map();
        let mut bytes = to_bytes(&m, &ring_tables());
        let last = bytes.len() - 1;
        bytes[last] ^= 0x40;
        assert_eq!(
            from_bytes(&bytes, &m),
            Err(Refusal::Damaged(
                "checksum mismatch: the file is damaged".into()
            ))
        );
    }

    #[test]
    fn load_names_the_file_and_the_reason() {
        let dir = std::env::temp_dir().join(format!("uav-agent-artifact-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ring.ctl");
        save(&path, &ring_map(), &ring_tables()).unwrap();
        let e = load(&path, &tiny_map(), ControllerKind::Whole).unwrap_err();
        assert!(e.to_string().contains("another map"), "{e}");
        let e = load(&path, &ring_map(), ControllerKind::Rh).unwrap_err();
        assert!(e.to_string().contains("no receding-horizon"), "{e}");
        assert!(load(&path, &ring_map(), ControllerKind::Whole).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn arbitrary_bytes_never_panic_the_loader(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = from_bytes(&bytes, &tiny_map());
        }

        #[test]
        fn any_damaged_byte_is_refused(pos in 0usize..10_000, bit in 0u8..8) {
            let m = ring_map();
            let mut bytes = to_bytes(&m, &ring_tables());
            let pos = pos % bytes.len();
            bytes[pos] ^= 1 << bit;
            prop_assert!(from_bytes(&bytes, &m).is_err());
        }
    }
}
