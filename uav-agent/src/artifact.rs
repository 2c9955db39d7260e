//! The controller artifact: every goal's packed strategy in one file, each
//! goal readable on its own.
//!
//! An artifact is a file, not a wire message, so it is written with postcard
//! directly (not `messages::encode`). Layout:
//!
//! ```text
//! magic (8) | format version (u16 LE) | header length (u32 LE) | header checksum (u64 LE)
//! header: postcard of { map checksum, map picture, index }
//! entries: postcard of one goal's table each, back to back
//! ```
//!
//! The index lists, per family and goal, where its entry lies and the
//! entry's checksum (FNV-1a 64: it catches damage, not tampering). Loading
//! checks the magic and version, the header checksum, the map checksum (an
//! artifact for another map is refused by name) and picture, that the
//! entries tile the rest of the file, then each entry's checksum and every
//! table size against the map. An agent reads the header and then only the
//! entries of the goals it gets ([`open_lazy`]). Nothing in a damaged file
//! can make the loader panic.

use crate::controllers::{
    ChainTable, ControllerKind, Controllers, Family, GoalLoad, GoalSource, GoalTable, Tables,
};
use crate::error::{Error, Result};
use crate::table::Packed;
use messages::{Cell, Map};
use serde::{Deserialize, Serialize};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const MAGIC: [u8; 8] = *b"UAVCTRL\0";
/// Bumped on any change of the layout or of the tables' encoding.
pub const FORMAT_VERSION: u16 = 2;
/// Magic, version, header length, header checksum.
const PREFIX: usize = 8 + 2 + 4 + 8;
/// A header larger than this is not ours (a 64 x 64 map's is ~150 KB).
const MAX_HEADER: usize = 16 << 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct IndexEntry {
    /// 0 whole-grid, 1 receding horizon.
    family: u8,
    cell: u16,
    /// From the start of the entries.
    offset: u64,
    len: u32,
    checksum: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Header {
    map_checksum: u64,
    map_picture: String,
    /// Which families the file holds (whole, rh): a family may hold no goal.
    families: [bool; 2],
    index: Vec<IndexEntry>,
}

fn family_code(kind: ControllerKind) -> u8 {
    match kind {
        ControllerKind::Whole => 0,
        ControllerKind::Rh => 1,
    }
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
    let mut index = Vec::new();
    let mut entries: Vec<u8> = Vec::new();
    let mut push = |family: u8, cell: usize, bytes: Vec<u8>| {
        index.push(IndexEntry {
            family,
            cell: cell as u16,
            offset: entries.len() as u64,
            len: bytes.len() as u32,
            checksum: fnv1a(&bytes),
        });
        entries.extend_from_slice(&bytes);
    };
    let ser = "postcard serialization of owned tables does not fail";
    for (i, t) in tables.whole.iter().flatten().enumerate() {
        if let Some(t) = t {
            push(0, i, postcard::to_allocvec(t).expect(ser));
        }
    }
    for (i, t) in tables.rh.iter().flatten().enumerate() {
        if let Some(t) = t {
            push(1, i, postcard::to_allocvec(t).expect(ser));
        }
    }
    let header = postcard::to_allocvec(&Header {
        map_checksum: map_checksum(map),
        map_picture: map.to_picture(),
        families: [tables.whole.is_some(), tables.rh.is_some()],
        index,
    })
    .expect(ser);
    let mut out = Vec::with_capacity(PREFIX + header.len() + entries.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(&fnv1a(&header).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&entries);
    out
}

/// Why bytes are not an artifact for this map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// Not ours, damaged, of another version, or with bad tables.
    Damaged(String),
    /// Made for the map with this checksum.
    OtherMap(u64),
}

fn damaged(s: impl Into<String>) -> Refusal {
    Refusal::Damaged(s.into())
}

/// The header length from the fixed prefix, checked.
fn read_prefix(prefix: &[u8]) -> std::result::Result<(usize, u64), Refusal> {
    if prefix.len() < PREFIX && MAGIC.starts_with(&prefix[..prefix.len().min(8)]) {
        return Err(damaged(format!(
            "cut short: {} bytes, less than an artifact's {PREFIX}-byte prefix",
            prefix.len()
        )));
    }
    if prefix.len() < PREFIX || prefix[..8] != MAGIC {
        return Err(damaged("not a controller artifact (bad magic)"));
    }
    let version = u16::from_le_bytes([prefix[8], prefix[9]]);
    if version != FORMAT_VERSION {
        return Err(damaged(format!(
            "format version {version}, this build reads {FORMAT_VERSION}"
        )));
    }
    let len = u32::from_le_bytes([prefix[10], prefix[11], prefix[12], prefix[13]]) as usize;
    if len > MAX_HEADER {
        return Err(damaged("header too large: the file is damaged"));
    }
    let mut c = [0u8; 8];
    c.copy_from_slice(&prefix[14..22]);
    Ok((len, u64::from_le_bytes(c)))
}

/// The header, checked against its checksum, the map and the entries'
/// total length.
fn read_header(
    bytes: &[u8],
    checksum: u64,
    map: &Map,
    entries_len: u64,
) -> std::result::Result<Header, Refusal> {
    if fnv1a(bytes) != checksum {
        return Err(damaged("checksum mismatch: the file is damaged"));
    }
    let (h, rest): (Header, &[u8]) = postcard::take_from_bytes(bytes)
        .map_err(|e| damaged(format!("header does not decode ({e})")))?;
    if !rest.is_empty() {
        return Err(damaged("header does not match its length"));
    }
    if h.map_checksum != map_checksum(map) {
        return Err(Refusal::OtherMap(h.map_checksum));
    }
    if h.map_picture != map.to_picture() {
        return Err(damaged("header does not match its map"));
    }
    // The entries tile the rest of the file, in order, each for a cell of
    // the map and a family the file says it holds.
    let mut at = 0u64;
    for e in &h.index {
        if e.offset != at
            || usize::from(e.cell) >= map.cell_count()
            || !h
                .families
                .get(usize::from(e.family))
                .copied()
                .unwrap_or(false)
        {
            return Err(damaged("index does not match the entries"));
        }
        at += u64::from(e.len);
    }
    if at != entries_len {
        return Err(damaged(format!(
            "entries take {entries_len} bytes, the index says {at}"
        )));
    }
    Ok(h)
}

fn decode_entry(e: &IndexEntry, bytes: &[u8]) -> std::result::Result<GoalTable, Refusal> {
    if fnv1a(bytes) != e.checksum {
        return Err(damaged("checksum mismatch: the file is damaged"));
    }
    let bad = |what: &str| damaged(format!("{what} of cell {} does not decode", e.cell));
    let t = match e.family {
        0 => GoalTable::Whole(
            postcard::from_bytes::<Packed>(bytes).map_err(|_| bad("whole-grid table"))?,
        ),
        _ => GoalTable::Rh(postcard::from_bytes::<ChainTable>(bytes).map_err(|_| bad("chain"))?),
    };
    Ok(t)
}

/// Reads artifact bytes made for `map`.
pub fn from_bytes(bytes: &[u8], map: &Map) -> std::result::Result<Tables, Refusal> {
    let (len, checksum) = read_prefix(bytes)?;
    let Some(header) = bytes.get(PREFIX..PREFIX + len) else {
        return Err(damaged("the file is truncated"));
    };
    let entries = &bytes[PREFIX + len..];
    let h = read_header(header, checksum, map, entries.len() as u64)?;
    let cells = map.cell_count();
    let mut tables = Tables {
        whole: h.families[0].then(|| vec![None; cells]),
        rh: h.families[1].then(|| vec![None; cells]),
    };
    for e in &h.index {
        let at = e.offset as usize;
        let t = decode_entry(e, &entries[at..at + e.len as usize])?;
        let i = usize::from(e.cell);
        match (t, &mut tables.whole, &mut tables.rh) {
            (GoalTable::Whole(t), Some(w), _) => w[i] = Some(t),
            (GoalTable::Rh(c), _, Some(r)) => r[i] = Some(c),
            _ => return Err(damaged("an entry of a family the file does not hold")),
        }
    }
    Ok(tables)
}

/// Writes the artifact atomically (a temporary file in the same folder,
/// then a rename): a reader never sees half a file. Returns its size.
pub fn save(path: &Path, map: &Map, tables: &Tables) -> Result<usize> {
    let bytes = to_bytes(map, tables);
    write_atomically(path, &bytes)?;
    Ok(bytes.len())
}

/// `bytes` to `path` through a temporary file and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |error| Error::Io {
        path: path.to_path_buf(),
        error,
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.map_err(io)
}

fn refusal_error(path: &Path, map: &Map, r: Refusal) -> Error {
    match r {
        Refusal::Damaged(reason) => Error::Artifact {
            path: path.to_path_buf(),
            reason,
        },
        Refusal::OtherMap(found) => Error::WrongMap {
            path: path.to_path_buf(),
            expected: map_checksum(map),
            found,
        },
    }
}

/// Loads the controllers of `kind` for `map` from an artifact file, every
/// goal at once.
pub fn load(path: &Path, map: &Map, kind: ControllerKind) -> Result<Arc<Controllers>> {
    let bytes = std::fs::read(path).map_err(|error| Error::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let tables = from_bytes(&bytes, map).map_err(|r| refusal_error(path, map, r))?;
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

/// One family of an artifact file, read a goal at a time.
#[derive(Debug)]
pub struct LazyFile {
    path: PathBuf,
    /// Where the entries start in the file.
    base: u64,
    /// Per cell index: the goal's entry.
    entries: Vec<Option<IndexEntry>>,
}

impl LazyFile {
    /// Reads and checks the header only.
    pub fn open(path: &Path, map: &Map, kind: ControllerKind) -> Result<LazyFile> {
        let io = |error| Error::Io {
            path: path.to_path_buf(),
            error,
        };
        let mut f = std::fs::File::open(path).map_err(io)?;
        let total = f.metadata().map_err(io)?.len();
        let mut prefix = [0u8; PREFIX];
        f.read_exact(&mut prefix).map_err(|_| {
            refusal_error(path, map, damaged("not a controller artifact (too short)"))
        })?;
        let (len, checksum) = read_prefix(&prefix).map_err(|r| refusal_error(path, map, r))?;
        let mut header = vec![0u8; len];
        f.read_exact(&mut header)
            .map_err(|_| refusal_error(path, map, damaged("the file is truncated")))?;
        let base = (PREFIX + len) as u64;
        let h = read_header(&header, checksum, map, total.saturating_sub(base))
            .map_err(|r| refusal_error(path, map, r))?;
        let code = family_code(kind);
        if !h.families[usize::from(code)] {
            return Err(Error::MissingFamily {
                path: path.to_path_buf(),
                family: kind.name(),
            });
        }
        let mut entries = vec![None; map.cell_count()];
        for e in h.index.into_iter().filter(|e| e.family == code) {
            entries[usize::from(e.cell)] = Some(e);
        }
        Ok(LazyFile {
            path: path.to_path_buf(),
            base,
            entries,
        })
    }
}

impl GoalSource for LazyFile {
    fn load(&self, Family { map, .. }: Family<'_>, goal: Cell) -> GoalLoad {
        let Some(e) = self.entries.get(map.index(goal)).copied().flatten() else {
            return Ok(None);
        };
        let mut f =
            std::fs::File::open(&self.path).map_err(|e| format!("{}: {e}", self.path.display()))?;
        let mut bytes = vec![0u8; e.len as usize];
        f.seek(SeekFrom::Start(self.base + e.offset))
            .and_then(|_| f.read_exact(&mut bytes))
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        decode_entry(&e, &bytes).map(Some).map_err(|r| match r {
            Refusal::Damaged(s) => format!("{}: {s}", self.path.display()),
            Refusal::OtherMap(_) => format!("{}: another map", self.path.display()),
        })
    }
}

/// The controllers of `kind` for `map` from an artifact file, each goal
/// read from it the first time a step needs it (the header is checked now).
pub fn open_lazy(path: &Path, map: &Map, kind: ControllerKind) -> Result<Arc<Controllers>> {
    let src = LazyFile::open(path, map, kind)?;
    Ok(Arc::new(Controllers::lazy(
        map.clone(),
        kind,
        Arc::new(src),
    )))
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
    fn an_artifact_cut_inside_its_prefix_is_said_cut_not_foreign() {
        let m = ring_map();
        let bytes = to_bytes(&m, &ring_tables());
        assert_eq!(
            from_bytes(&bytes[..16], &m),
            Err(Refusal::Damaged(format!(
                "cut short: 16 bytes, less than an artifact's {PREFIX}-byte prefix"
            )))
        );
        assert_eq!(
            from_bytes(b"not an artifact", &m),
            Err(Refusal::Damaged(
                "not a controller artifact (bad magic)".into()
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
