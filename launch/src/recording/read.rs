//! A recording read back (with the mcap crate, not the SDK that wrote it):
//! its header and, per state, what the trace holds of it (every cell and
//! every UAV's pose, water and flags), so `launch replay` can compare a
//! recording with its re-run state by state.

use super::scene::{CELL_CODES, uav_entity};
use super::{Frame, METADATA};
use fire_world::trace::Header;
use foxglove::Decode;
use foxglove::messages::{Grid, SceneUpdate};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// The MCAP magic: how `replay` tells a recording from a trace.
pub const MAGIC: &[u8] = mcap::MAGIC;

/// One UAV at one state, as the trace has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UavState {
    pub id: u16,
    pub x: u8,
    pub y: u8,
    pub heading: String,
    pub water: u8,
    pub landed: bool,
    pub failure: bool,
}

impl fmt::Display for UavState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "uav-{} at ({},{}) heading {} water {}",
            self.id, self.x, self.y, self.heading, self.water
        )?;
        if self.landed {
            write!(f, ", landed")?;
        }
        if self.failure {
            write!(f, ", engine failure")?;
        }
        Ok(())
    }
}

/// One state: its cells' letters (map order) and its UAVs (id order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct State {
    pub tick: u32,
    pub cells: String,
    pub uavs: Vec<UavState>,
}

impl State {
    /// The state of a view's frame.
    pub fn of(f: &Frame) -> State {
        State {
            tick: f.tick,
            cells: f.cells.clone(),
            uavs: f
                .uavs
                .iter()
                .map(|u| UavState {
                    id: u.id,
                    x: u.x,
                    y: u.y,
                    heading: u.heading.clone(),
                    water: u.water,
                    landed: u.landed,
                    failure: u.failure,
                })
                .collect(),
        }
    }

    /// What differs between this state (the recording's) and `other`
    /// (the replay's), in words; `None` if nothing.
    pub fn differs(&self, other: &State, width: u8) -> Option<String> {
        for (a, b) in self.uavs.iter().zip(&other.uavs) {
            if a != b {
                return Some(format!("recording: {a}\n  replay:    {b}"));
            }
        }
        if self.uavs.len() != other.uavs.len() {
            return Some(format!(
                "recording: {} UAVs\n  replay:    {} UAVs",
                self.uavs.len(),
                other.uavs.len()
            ));
        }
        let w = usize::from(width.max(1));
        let cell = self
            .cells
            .chars()
            .zip(other.cells.chars())
            .position(|(a, b)| a != b);
        if let Some(i) = cell {
            let letter = |s: &str| s.chars().nth(i).unwrap_or('?');
            return Some(format!(
                "recording: cell ({},{}) '{}'\n  replay:    cell ({},{}) '{}'",
                i % w,
                i / w,
                letter(&self.cells),
                i % w,
                i / w,
                letter(&other.cells)
            ));
        }
        (self.cells.len() != other.cells.len()).then(|| "the maps differ in size".to_string())
    }
}

/// A recording: its header and its states in tick order.
#[derive(Debug, Clone)]
pub struct Recording {
    pub header: Header,
    pub metadata: BTreeMap<String, String>,
    pub states: Vec<State>,
}

impl Recording {
    /// Who made the recording, from its metadata: e.g. "recorded by
    /// `launch fleet`, version 0.1.0" (a file from elsewhere may lack
    /// either key).
    pub fn origin(&self) -> String {
        let source = self.metadata.get("source").map(String::as_str);
        let version = self.metadata.get("version").map(String::as_str);
        match (source, version) {
            (Some(s), Some(v)) => format!("recorded by `launch {s}`, version {v}"),
            (Some(s), None) => format!("recorded by `launch {s}`"),
            (None, Some(v)) => format!("recorded by launch version {v}"),
            (None, None) => "recorded by an unnamed source".to_string(),
        }
    }
}

/// The largest file `replay` reads, recording or trace: a trace of 100k
/// ticks is a few hundred MB (its recording, compressed, smaller), so this
/// leaves room and still stops a device or a wrong file early.
pub const MAX_FILE: u64 = 1 << 30;

/// The longest trace line: a line is one UAV's state, one fire or the
/// radio's counts (about 200 bytes a UAV), a few KB in any fleet.
pub const MAX_LINE: usize = 1 << 20;

/// The largest MCAP record, and the largest chunk decompressed: the
/// writer closes a chunk at 1 MiB and a message is at most a 255x255 grid,
/// so only a corrupted size comes near this; below it, the chunk's CRC
/// is checked before any of its records is used.
const MAX_RECORD: usize = 64 << 20;

/// Why a file is not a recording (or trace) that can be replayed; each is
/// one line.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{0}: cannot read: {1}")]
    Io(String, std::io::Error),
    #[error("{0}: larger than {mib} MiB, more than replay reads", mib = MAX_FILE >> 20)]
    TooLarge(String),
    #[error("{0}: not a complete MCAP file ({1}); was the recording cut short?")]
    Mcap(String, mcap::McapError),
    #[error("{0}: a corrupted MCAP file ({why})", why = one_line(.1))]
    Corrupt(String, mcap::McapError),
    #[error("{0}: an MCAP file, but not a recording of this fleet (no '{METADATA}' metadata)")]
    Foreign(String),
    #[error("{0}: the recording's header does not read: {1}")]
    Header(String, String),
    #[error("{0}: {1}")]
    Content(String, String),
}

/// An error's text on one line (a decompressor's may span several).
fn one_line(e: &mcap::McapError) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

impl ReadError {
    fn mcap(name: &str, e: mcap::McapError) -> ReadError {
        match e {
            mcap::McapError::UnexpectedEof => ReadError::Mcap(name.to_string(), e),
            e => ReadError::Corrupt(name.to_string(), e),
        }
    }
}

/// Opens a file to replay, refusing one larger than [`MAX_FILE`]; the
/// reader is capped too, for what has no size (a pipe, `/dev/zero`).
fn open(path: &Path, name: &str) -> Result<std::io::Take<std::fs::File>, ReadError> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| ReadError::Io(name.to_string(), e))?;
    let len = f
        .metadata()
        .map_err(|e| ReadError::Io(name.to_string(), e))?
        .len();
    if len > MAX_FILE {
        return Err(ReadError::TooLarge(name.to_string()));
    }
    Ok(f.take(MAX_FILE + 1))
}

/// Reads a trace to replay: UTF-8 lines of at most [`MAX_LINE`] bytes, at
/// most [`MAX_FILE`] in all.
pub fn trace(path: &Path) -> Result<String, ReadError> {
    let name = path.display().to_string();
    let f = open(path, &name)?;
    trace_text(std::io::BufReader::new(f), &name, MAX_LINE, MAX_FILE)
}

/// A trace's text from `r`, line by line so that a line without end (or
/// a file without end) is an error, not memory without end.
fn trace_text(
    mut r: impl std::io::BufRead,
    name: &str,
    max_line: usize,
    max_file: u64,
) -> Result<String, ReadError> {
    use std::io::{BufRead, Read};
    let mut text = String::new();
    let mut line = Vec::new();
    for n in 1.. {
        line.clear();
        let got = (&mut r)
            .take(max_line as u64 + 1)
            .read_until(b'\n', &mut line)
            .map_err(|e| ReadError::Io(name.to_string(), e))?;
        if got == 0 {
            break;
        }
        if line.len() > max_line && !line.ends_with(b"\n") {
            return Err(ReadError::Content(
                format!("{name}:{n}"),
                format!("a line longer than {max_line} bytes; not a trace"),
            ));
        }
        if (text.len() + line.len()) as u64 > max_file {
            return Err(ReadError::Content(
                name.to_string(),
                format!(
                    "more than {} MiB of trace, more than replay reads",
                    max_file >> 20
                ),
            ));
        }
        let s = std::str::from_utf8(&line).map_err(|_| {
            ReadError::Content(format!("{name}:{n}"), "not UTF-8 text; not a trace".into())
        })?;
        text.push_str(s);
    }
    Ok(text)
}

/// Reads a recording.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let name = path.display().to_string();
    let f = open(path, &name)?;
    read_from(f, &name)
}

/// A recording from `src`, in one pass: its metadata, channels and the
/// `/map` and `/uavs` messages. Every CRC the file has is checked (each
/// chunk's before its records are used, the data and summary sections'),
/// so a corrupted file is reported rather than replayed.
fn read_from(mut src: impl std::io::Read, name: &str) -> Result<Recording, ReadError> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true),
    );
    let mut metadata = None;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut grids: BTreeMap<u64, String> = BTreeMap::new();
    let mut uavs: BTreeMap<u64, Vec<UavState>> = BTreeMap::new();
    // The first message that does not decode, told after the metadata
    // (a foreign file is foreign first).
    let mut bad = None;
    let mut data_end = false;
    let mut total = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| ReadError::mcap(name, e))? {
            LinearReadEvent::ReadRequest(need) => {
                total += feed(&mut reader, need, &mut src, name)?;
                if total > MAX_FILE {
                    return Err(ReadError::TooLarge(name.to_string()));
                }
            }
            LinearReadEvent::Record { opcode, data } => {
                match mcap::parse_record(opcode, data).map_err(|e| ReadError::mcap(name, e))? {
                    Record::Metadata(m) if m.name == METADATA => metadata = Some(m.metadata),
                    Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    Record::Message { header, data } => {
                        let Some(topic) = topics.get(&header.channel_id) else {
                            bad.get_or_insert_with(|| {
                                format!(
                                    "a message on channel {}, never announced",
                                    header.channel_id
                                )
                            });
                            continue;
                        };
                        if bad.is_some() {
                            continue;
                        }
                        let at = header.log_time;
                        bad = take_message(topic, at, &data, &mut grids, &mut uavs).err();
                    }
                    Record::DataEnd(_) => data_end = true,
                    _ => {}
                }
            }
        }
    }
    if !data_end {
        // Without it the data section's CRC was never checked.
        return Err(ReadError::Content(
            name.to_string(),
            "an MCAP file with no data end record (its CRC unchecked)".into(),
        ));
    }
    let metadata = metadata.ok_or_else(|| ReadError::Foreign(name.to_string()))?;
    let line = metadata
        .get("header")
        .ok_or_else(|| ReadError::Header(name.to_string(), "no 'header' entry".into()))?;
    let header: Header = serde_json::from_str(line)
        .map_err(|e| ReadError::Header(name.to_string(), e.to_string()))?;
    if let Some(s) = bad {
        return Err(ReadError::Content(name.to_string(), s));
    }
    let states = states(grids, uavs).map_err(|s| ReadError::Content(name.to_string(), s))?;
    Ok(Recording {
        header,
        metadata,
        states,
    })
}

/// Gives `reader` what it asks for (`need` bytes), in pieces of at most
/// 1 MiB: the bytes read.
fn feed(
    reader: &mut mcap::sans_io::LinearReader,
    need: usize,
    src: &mut impl std::io::Read,
    name: &str,
) -> Result<u64, ReadError> {
    let buf = reader.insert(need.min(1 << 20));
    let got = loop {
        match src.read(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            r => break r.map_err(|e| ReadError::Io(name.to_string(), e))?,
        }
    };
    reader.notify_read(got);
    Ok(got as u64)
}

/// A `/map` or `/uavs` message of log time `at`, kept as its state's part
/// (other topics are not read).
fn take_message(
    topic: &str,
    at: u64,
    data: &[u8],
    grids: &mut BTreeMap<u64, String>,
    uavs: &mut BTreeMap<u64, Vec<UavState>>,
) -> Result<(), String> {
    match topic {
        "/map" => {
            let g =
                Grid::decode(data).map_err(|e| format!("a /map message does not decode: {e}"))?;
            grids.insert(at, cells(&g)?);
        }
        "/uavs" => {
            let u = SceneUpdate::decode(data)
                .map_err(|e| format!("a /uavs message does not decode: {e}"))?;
            uavs.insert(at, scene_uavs(&u)?);
        }
        _ => {}
    }
    Ok(())
}

/// The states of a recording: each `/map` grid with the `/uavs` update of
/// the same log time.
fn states(
    grids: BTreeMap<u64, String>,
    mut uavs: BTreeMap<u64, Vec<UavState>>,
) -> Result<Vec<State>, String> {
    let per_tick = super::scene::log_time(1);
    grids
        .into_iter()
        .map(|(at, cells)| {
            let tick = u32::try_from(at / per_tick)
                .map_err(|_| format!("log time {at} is past any tick"))?;
            let uavs = uavs
                .remove(&at)
                .ok_or_else(|| format!("tick {tick} has a /map grid but no /uavs update"))?;
            Ok(State { tick, cells, uavs })
        })
        .collect()
}

/// The cell letters of a grid's `cell` field.
fn cells(g: &Grid) -> Result<String, String> {
    let stride = g.cell_stride.max(1) as usize;
    g.data
        .chunks(stride)
        .map(|c| {
            CELL_CODES
                .get(usize::from(c[0]))
                .copied()
                .ok_or_else(|| format!("a grid cell has code {}", c[0]))
        })
        .collect()
}

/// The UAVs of a `/uavs` update, from each entity's metadata.
fn scene_uavs(u: &SceneUpdate) -> Result<Vec<UavState>, String> {
    u.entities
        .iter()
        .map(|e| {
            let get = |k: &str| {
                e.metadata
                    .iter()
                    .find(|p| p.key == k)
                    .map(|p| p.value.as_str())
                    .ok_or_else(|| format!("entity '{}' has no '{k}'", e.id))
            };
            let num = |k: &str| -> Result<u16, String> {
                get(k)?
                    .parse()
                    .map_err(|_| format!("entity '{}': '{k}' is not a number", e.id))
            };
            let small = |k: &str| -> Result<u8, String> {
                u8::try_from(num(k)?)
                    .map_err(|_| format!("entity '{}': '{k}' is out of range", e.id))
            };
            let id = num("id")?;
            if e.id != uav_entity(id) {
                return Err(format!("entity '{}' says it is UAV {id}", e.id));
            }
            Ok(UavState {
                id,
                x: small("x")?,
                y: small("y")?,
                heading: get("heading")?.to_string(),
                water: small("water")?,
                landed: get("landed")? == "true",
                failure: get("failure")? == "true",
            })
        })
        .collect()
}

/// Whether a file is an MCAP file (by its magic), not a trace.
pub fn is_mcap(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == MAGIC)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_without_end_is_an_error_not_memory_without_end() {
        // `/dev/zero` as a trace: read whole, it grew without end.
        let zero = std::io::BufReader::new(std::io::repeat(0));
        let e = trace_text(zero, "/dev/zero", MAX_LINE, MAX_FILE).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("/dev/zero:1: a line longer than {MAX_LINE} bytes; not a trace")
        );
    }

    #[test]
    fn a_trace_reads_whole_within_its_caps_and_not_past_them() {
        let text = "{\"trace\":1}\nab\n\ncd";
        assert_eq!(trace_text(text.as_bytes(), "t", 12, 100).unwrap(), text);
        // The newline is not counted: the header is 11 bytes.
        assert_eq!(trace_text(text.as_bytes(), "t", 11, 100).unwrap(), text);
        let long = trace_text(text.as_bytes(), "t", 10, 100).unwrap_err();
        assert_eq!(
            long.to_string(),
            "t:1: a line longer than 10 bytes; not a trace"
        );
        let big = trace_text(text.as_bytes(), "t", 12, 16).unwrap_err();
        assert!(big.to_string().starts_with("t: more than"), "{big}");
        let bin = trace_text(&b"ok\n\xff\xfe\n"[..], "t", 12, 100).unwrap_err();
        assert_eq!(bin.to_string(), "t:2: not UTF-8 text; not a trace");
    }

    #[test]
    fn a_file_over_the_cap_is_refused_unread() {
        let path = std::env::temp_dir().join(format!("uav-fleet-{}-huge", std::process::id()));
        // Sparse: no disk is used, and neither reader reads it.
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(MAX_FILE + 1).unwrap();
        let t = trace(&path).unwrap_err();
        let r = read(&path).unwrap_err();
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(t, ReadError::TooLarge(_)), "{t}");
        assert!(matches!(r, ReadError::TooLarge(_)), "{r}");
    }

    #[test]
    fn an_endless_recording_stops_at_the_cap() {
        use std::io::Read;
        // The magic, then 1 MiB private records without end (a pipe).
        struct Endless(Vec<u8>, usize);
        impl Read for Endless {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                let n = buf.len().min(self.0.len() - self.1);
                buf[..n].copy_from_slice(&self.0[self.1..self.1 + n]);
                self.1 = (self.1 + n) % self.0.len();
                Ok(n)
            }
        }
        let mut record = vec![0x80];
        record.extend_from_slice(&((1u64 << 20) - 9).to_le_bytes());
        record.resize(1 << 20, 0);
        let e = read_from(MAGIC.chain(Endless(record, 0)), "fifo").unwrap_err();
        assert!(matches!(e, ReadError::TooLarge(_)), "{e}");
    }
}
