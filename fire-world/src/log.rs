//! The world's durable log: an append-only file of checksummed records,
//! one per closed tick, from which a restarted world re-creates its exact
//! state (after etcd/raft's write-ahead log).
//!
//! How it works: the log's first record is a [`Entry::Header`] naming the
//! mission (a log of another mission is refused); then one
//! [`Entry::Tick`] per closed tick: the Moves the world applied (`None` =
//! the UAV held), which UAVs were online in that tick's frame, and the
//! world's counters after it. Replaying the Moves through `World::apply`
//! from state 0 gives state T again, the engine-failure stream included
//! (the draws are made by `begin_tick` as they were), so nothing but the
//! inputs need be kept: a few dozen bytes a tick.
//!
//! A record on disk is `len: u32 LE | crc32(body): u32 LE | body`, the body
//! in postcard (this is a file, not a message: it does not carry a
//! `wire_version`, the header's [`LOG_VERSION`] versions the file).
//! [`read`] returns every whole, intact record and the length of that
//! prefix; anything after it (a record cut short by a kill during the
//! write, or one whose checksum fails) is the torn tail, dropped: its tick
//! is played again. Records are written with one `write` each, which a
//! process kill cannot cut; a torn tail comes from a machine that stopped
//! mid-write, or from a test that cuts the file. A damaged record with
//! more records after it is no torn tail (a write cut short is the last
//! one): that log is refused, not cut, since cutting it would throw away
//! the ticks after the damage.
//!
//! Pure functions on bytes: the world's core emits [`frame`]d records as
//! `Command::Append`, the process's shell writes them, and the start-up
//! code reads the file with [`read`] before the core is made.

use messages::wire::uav_to_world::Move;
use serde::{Deserialize, Serialize};

/// The log's file name in the world's state folder.
pub const LOG_FILE: &str = "world.log";

/// Version of the log's records; a log of another version is refused.
pub const LOG_VERSION: u32 = 1;

/// Bytes before a record's body: its length and its checksum.
pub const RECORD_OVERHEAD: usize = 8;

/// A body larger than this is taken for garbage (a 64-UAV tick is ~2 kB).
pub const MAX_BODY: u32 = 1 << 20;

/// One record of the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Entry {
    Header(LogHeader),
    Tick(TickEntry),
}

/// What the log is of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogHeader {
    pub version: u32,
    /// The mission, as the trace header says it (JSON): the same flags
    /// give the same text.
    pub mission: String,
}

/// A closed tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickEntry {
    /// The tick applied: state `tick + 1` followed.
    pub tick: u32,
    /// What the world applied, per slot (`None`: the UAV held).
    pub moves: Vec<Option<Move>>,
    /// The UAVs online in the frame of `tick`.
    pub online: Vec<bool>,
    pub counters: Counters,
}

/// The world's counters for its result, after the tick: what a resumed
/// world counts on from, and what its result reports.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    pub moves: MoveCounts,
    /// Times a UAV's token went away during the run.
    pub uavs_lost: u32,
    /// Times this world was started again from its log.
    pub restarts: u32,
}

/// The world's counts of the Moves it refused, missed or dropped; in the
/// log (as part of [`Counters`]) and, flattened, in the result's JSON line
/// (`FleetResult`), under these names.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MoveCounts {
    /// Refused Moves per slot (`outcome.faults` is their sum).
    pub faults_per_uav: Vec<u32>,
    /// Ticks a live UAV held for want of a valid Move (paced deadline,
    /// per-tick bound, too many refusals).
    pub missed_per_uav: Vec<u32>,
    /// Samples that did not decode, or came on a key of no UAV.
    pub malformed: u32,
    /// Moves for an earlier tick, or repeated: duplicates of the re-send.
    pub duplicates: u32,
}

impl Counters {
    /// Nothing counted yet, for a fleet of `uavs`.
    pub fn new(uavs: u16) -> Counters {
        let n = usize::from(uavs);
        Counters {
            moves: MoveCounts {
                faults_per_uav: vec![0; n],
                missed_per_uav: vec![0; n],
                ..MoveCounts::default()
            },
            ..Counters::default()
        }
    }
}

/// The bytes of one record, ready to append.
pub fn frame(entry: &Entry) -> Vec<u8> {
    let body = postcard::to_allocvec(entry).expect("postcard serialization of owned data");
    let len = u32::try_from(body.len()).expect("a record is far below 4 GiB");
    let mut out = Vec::with_capacity(RECORD_OVERHEAD + body.len());
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// What [`read`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    pub entries: Vec<Entry>,
    /// Length of the intact prefix: the file is cut to this before appending.
    pub valid_len: u64,
    /// Bytes after it (the torn tail), and why they were dropped.
    pub dropped: u64,
    pub torn: Option<Torn>,
    /// More than the damaged record follows the intact prefix: the log is
    /// damaged in the middle, not torn at its end.
    pub mid_log: bool,
}

/// Why the tail was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Torn {
    /// The file ends inside a record's length and checksum.
    ShortHeader,
    /// The file ends inside a record's body.
    ShortBody,
    /// The checksum does not match the body.
    Checksum,
    /// A length no record has.
    BadLength,
    /// The checksum matches but the body does not decode (another version).
    Undecodable,
}

/// Reads a log: every intact record up to the first torn one.
pub fn read(bytes: &[u8]) -> Recovered {
    let mut entries = Vec::new();
    let mut at = 0usize;
    // Each damage with how many bytes it may take: bytes past them are more
    // records, so the log is damaged in the middle.
    let torn = loop {
        let rest = &bytes[at..];
        if rest.is_empty() {
            break None;
        }
        if rest.len() < RECORD_OVERHEAD {
            break Some((Torn::ShortHeader, rest.len()));
        }
        let len = u32::from_le_bytes(rest[0..4].try_into().expect("4 bytes"));
        let crc = u32::from_le_bytes(rest[4..8].try_into().expect("4 bytes"));
        if len == 0 || len > MAX_BODY {
            // A machine that stops mid-write may leave zeros where the
            // record was to go; anything else is damage.
            let zeros = rest.iter().all(|&b| b == 0);
            break Some((Torn::BadLength, if zeros { rest.len() } else { 0 }));
        }
        let end = RECORD_OVERHEAD + len as usize;
        if rest.len() < end {
            // A record cut short is what is left of the file.
            break Some((Torn::ShortBody, rest.len()));
        }
        let body = &rest[RECORD_OVERHEAD..end];
        if crc32fast::hash(body) != crc {
            break Some((Torn::Checksum, end));
        }
        match postcard::from_bytes::<Entry>(body) {
            Ok(e) => entries.push(e),
            Err(_) => break Some((Torn::Undecodable, end)),
        }
        at += end;
    };
    let dropped = bytes.len() - at;
    Recovered {
        entries,
        valid_len: at as u64,
        dropped: dropped as u64,
        mid_log: torn.is_some_and(|(_, n)| dropped > n),
        torn: torn.map(|(why, _)| why),
    }
}

/// Opens the log in `dir` for a world about to start: reads it (none yet:
/// empty), cuts a torn tail off the file so that appends follow the last
/// intact record, and returns what it holds. Creates `dir` if need be.
pub fn recover(dir: &std::path::Path) -> std::io::Result<(std::path::PathBuf, Recovered)> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join(LOG_FILE);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(e),
    };
    let r = read(&bytes);
    if let (true, Some(why)) = (r.mid_log, r.torn) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "{}: damaged at byte {} ({why:?}) with {} bytes of records after it: not a torn tail, so \
                 not cut (move the log away to start afresh)",
                path.display(),
                r.valid_len,
                r.dropped
            ),
        ));
    }
    if r.dropped > 0 {
        std::fs::OpenOptions::new()
            .write(true)
            .open(&path)?
            .set_len(r.valid_len)?;
    }
    Ok((path, r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::{Cell, Heading, Tick, UavId, UavState, WIRE_VERSION, Water};

    fn tick_entry(t: u32) -> Entry {
        Entry::Tick(TickEntry {
            tick: t,
            moves: vec![
                Some(Move {
                    wire_version: WIRE_VERSION,
                    tick: Tick(t),
                    uav: UavId(0),
                    next: UavState {
                        cell: Cell::new(1, 4),
                        heading: Heading::E,
                        water: Water(3),
                    },
                    dropped: t % 2 == 0,
                }),
                None,
            ],
            online: vec![true, false],
            counters: Counters {
                moves: MoveCounts {
                    faults_per_uav: vec![t, 0],
                    missed_per_uav: vec![0, t],
                    malformed: 1,
                    duplicates: 2,
                },
                uavs_lost: 1,
                restarts: 0,
            },
        })
    }

    fn log(ticks: u32) -> (Vec<Entry>, Vec<u8>) {
        let mut entries = vec![Entry::Header(LogHeader {
            version: LOG_VERSION,
            mission: "{\"scenario\":\"S1\"}".into(),
        })];
        entries.extend((0..ticks).map(tick_entry));
        let bytes = entries.iter().flat_map(frame).collect();
        (entries, bytes)
    }

    #[test]
    fn records_read_back_as_written() {
        let (entries, bytes) = log(5);
        let r = read(&bytes);
        assert_eq!(r.entries, entries);
        assert_eq!(
            (r.valid_len, r.dropped, r.torn),
            (bytes.len() as u64, 0, None)
        );
        assert_eq!(read(&[]).entries, Vec::<Entry>::new());
    }

    #[test]
    fn a_record_cut_anywhere_is_dropped_with_what_follows() {
        let (entries, bytes) = log(3);
        let last = frame(&entries[3]).len();
        let whole = bytes.len() - last;
        for cut in 1..last {
            let r = read(&bytes[..whole + cut]);
            assert_eq!(r.entries, entries[..3], "cut {cut}");
            assert_eq!(r.valid_len, whole as u64);
            assert_eq!(r.dropped, cut as u64);
            let want = if cut < RECORD_OVERHEAD {
                Torn::ShortHeader
            } else {
                Torn::ShortBody
            };
            assert_eq!(r.torn, Some(want), "cut {cut}");
        }
    }

    #[test]
    fn a_flipped_bit_fails_the_checksum_and_ends_the_log_there() {
        let (entries, mut bytes) = log(4);
        let second = frame(&entries[0]).len() + frame(&entries[1]).len();
        // A bit of the third record's body.
        bytes[second + RECORD_OVERHEAD + 2] ^= 0x10;
        let r = read(&bytes);
        assert_eq!(r.entries, entries[..2]);
        assert_eq!(r.valid_len, second as u64);
        assert_eq!(r.torn, Some(Torn::Checksum));
        // Records follow it: damaged in the middle, not torn.
        assert!(r.mid_log);
    }

    #[test]
    fn a_last_record_cut_short_is_a_torn_tail_whatever_its_length() {
        // The cut record longer than the intact one before it.
        let header = Entry::Header(LogHeader {
            version: LOG_VERSION,
            mission: String::new(),
        });
        let (short, long) = (frame(&header), frame(&tick_entry(0)));
        assert!(long.len() > short.len() + 1);
        let mut bytes = short.clone();
        bytes.extend_from_slice(&long[..long.len() - 1]);
        let r = read(&bytes);
        assert_eq!(
            (r.entries, r.torn, r.mid_log),
            (vec![header], Some(Torn::ShortBody), false)
        );
    }

    #[test]
    fn only_the_last_record_is_a_torn_tail() {
        let (entries, mut bytes) = log(4);
        let last = bytes.len() - frame(entries.last().unwrap()).len();
        bytes[last + RECORD_OVERHEAD + 2] ^= 0x10;
        let r = read(&bytes);
        assert_eq!(
            (r.entries.len(), r.torn, r.mid_log),
            (entries.len() - 1, Some(Torn::Checksum), false)
        );
    }

    #[test]
    fn recover_refuses_a_log_damaged_in_the_middle_and_leaves_it_whole() {
        let dir = std::env::temp_dir().join(format!("fw-log-mid-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let (entries, mut bytes) = log(4);
        let second = frame(&entries[0]).len() + frame(&entries[1]).len();
        bytes[second + RECORD_OVERHEAD + 2] ^= 0x10;
        let path = dir.join(LOG_FILE);
        std::fs::write(&path, &bytes).unwrap();
        let e = recover(&dir).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("not a torn tail, so not cut"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "nothing is cut");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn garbage_lengths_and_bodies_are_torn_tails_not_panics() {
        let (entries, bytes) = log(1);
        let mut b = bytes.clone();
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(&[0; 12]);
        let r = read(&b);
        assert_eq!((r.entries.len(), r.torn), (2, Some(Torn::BadLength)));
        assert!(
            r.mid_log,
            "a length no record has is damage, not a torn tail"
        );
        let mut b = bytes.clone();
        b.extend_from_slice(&[0; 8]);
        let r = read(&b);
        assert_eq!(
            (r.torn, r.mid_log),
            (Some(Torn::BadLength), false),
            "zeros: torn"
        );
        // A body whose checksum holds but that is no record.
        let junk = [0xffu8; 5];
        let mut b = bytes;
        b.extend_from_slice(&5u32.to_le_bytes());
        b.extend_from_slice(&crc32fast::hash(&junk).to_le_bytes());
        b.extend_from_slice(&junk);
        let r = read(&b);
        assert_eq!(r.entries, entries);
        assert_eq!(r.torn, Some(Torn::Undecodable));
    }

    #[test]
    fn recover_cuts_the_torn_tail_off_the_file() {
        let dir = std::env::temp_dir().join(format!("fw-log-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (path, r) = recover(&dir).unwrap();
        assert!(r.entries.is_empty() && r.dropped == 0 && !path.exists());
        let (entries, bytes) = log(2);
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let (_, r) = recover(&dir).unwrap();
        assert_eq!(r.entries, entries[..2]);
        let len = std::fs::metadata(&path).unwrap().len();
        assert_eq!(len, r.valid_len);
        // Appending after recovery gives a whole log again.
        let mut b = std::fs::read(&path).unwrap();
        b.extend(frame(&entries[2]));
        std::fs::write(&path, &b).unwrap();
        assert_eq!(recover(&dir).unwrap().1.entries, entries);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
