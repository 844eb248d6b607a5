//! Bounded-memory readers of run logs. Both formats replay into the same `Entry` stream:
//! metadata records, then frames in the order they were written. A log that ends early
//! (a killed run) yields every complete chunk and then says where it ended.

#[cfg(feature = "hdf5")]
pub mod hdf5_read;
pub mod mcap_read;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;

use crate::engine::events::BreakageEvent;
use crate::io::format::records::{MacroSample, StageRecord};

pub use mcap_read::McapReader;

/// One decoded message.
#[derive(Clone, Debug)]
pub enum Frame {
    Particles(RecordBatch),
    Contacts(RecordBatch),
    Walls(RecordBatch),
    Macro(Box<MacroSample>),
    Stage(StageRecord),
    Breakage(Box<BreakageEvent>),
}

impl Frame {
    pub fn topic(&self) -> &'static str {
        use crate::io::format::topic::*;
        match self {
            Frame::Particles(_) => PARTICLES,
            Frame::Contacts(_) => CONTACTS,
            Frame::Walls(_) => WALLS,
            Frame::Macro(_) => MACRO,
            Frame::Stage(_) => STAGE,
            Frame::Breakage(_) => BREAKAGE,
        }
    }
}

#[derive(Clone, Debug)]
pub enum Entry {
    Metadata {
        name: String,
        values: BTreeMap<String, String>,
    },
    /// `step` and `sim_time_s` of the message (every message carries both).
    Frame {
        step: u64,
        sim_time_s: f64,
        frame: Frame,
    },
    /// A channel this version does not know (a newer writer): counted, not decoded.
    Unknown {
        topic: String,
        bytes: usize,
    },
    /// A message as stored, from a reader opened with `McapReader::open_raw` (log copying).
    Raw {
        topic: String,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
}

/// How the log ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Ending {
    /// Summary, footer and end magic all present.
    Complete,
    /// The file stops mid-record or before its footer (a killed run): all complete chunks were read.
    Truncated { at_byte: u64 },
    /// Bytes that cannot be read as a log (a corrupt chunk, a bad record). Everything before was read.
    Damaged { at_byte: u64, reason: String },
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: the file is empty, not a run log")]
    Empty { path: PathBuf },
    #[error("{path}: not an MCAP file ({reason})")]
    NotMcap { path: PathBuf, reason: String },
    #[error("{path}: no run log here (expected run.mcap{hdf5} in the directory)")]
    NoLog { path: PathBuf, hdf5: &'static str },
    #[error("{path}: message on `{topic}` at byte {at_byte} cannot be decoded: {reason}")]
    Decode { path: PathBuf, topic: String, at_byte: u64, reason: String },
    #[error("{path}: {reason}")]
    Hdf5 { path: PathBuf, reason: String },
    /// A well-formed file another tool wrote: every crushdem log records `crushdem.run` first.
    #[error("{path} is an {format} file but not a crushdem log: it has no `crushdem.run` metadata record ({detail})")]
    NotCrushdem { path: PathBuf, format: &'static str, detail: String },
}

impl ReplayError {
    /// The file is no log crushdem can read (empty, not MCAP, another tool's), as opposed to a
    /// path or I/O problem: `analyze` exits as for a damaged log.
    pub fn is_not_a_log(&self) -> bool {
        matches!(self, ReplayError::Empty { .. } | ReplayError::NotMcap { .. } | ReplayError::NotCrushdem { .. })
    }
}

/// Which log a path names: the file itself, or `run.mcap` (then `run.h5`) in a run directory.
pub fn find_log(path: &Path) -> Result<PathBuf, ReplayError> {
    if path.is_dir() {
        for name in ["run.mcap", "run.h5"] {
            let p = path.join(name);
            if p.is_file() {
                return Ok(p);
            }
        }
        let hdf5 = if cfg!(feature = "hdf5") { " or run.h5" } else { "" };
        return Err(ReplayError::NoLog { path: path.to_path_buf(), hdf5 });
    }
    if !path.exists() {
        return Err(ReplayError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or directory"),
        });
    }
    Ok(path.to_path_buf())
}

/// A reader of either format.
pub trait LogReader: Iterator<Item = Result<Entry, ReplayError>> {
    /// Valid once the iterator has returned `None`.
    fn ending(&self) -> Ending;
    /// Bytes of the file consumed so far.
    fn bytes_read(&self) -> u64;
    /// Uncompressed message payload decoded so far (the frame data).
    fn payload_bytes(&self) -> u64;
}

/// Opens a log by its content (MCAP magic or HDF5 signature), not its name. A file without the
/// `crushdem.run` record ends its stream with `ReplayError::NotCrushdem` (see `RunRecordFirst`).
pub fn open(path: &Path) -> Result<Box<dyn LogReader>, ReplayError> {
    let (reader, path, format) = open_any(path)?;
    Ok(Box::new(RunRecordFirst { inner: reader, path, format, seen_run: false, others: Vec::new(), failed: false }))
}

/// The reader of either format, the file it reads and the format's name; no check that the
/// file is a crushdem log (`inspect` says what any such file holds).
fn open_any(path: &Path) -> Result<(Box<dyn LogReader>, PathBuf, &'static str), ReplayError> {
    let path = find_log(path)?;
    let mut magic = [0u8; 8];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(&path).map_err(|e| ReplayError::Io { path: path.clone(), source: e })?;
        let mut n = 0;
        while n < 8 {
            match f.read(&mut magic[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) => return Err(ReplayError::Io { path: path.clone(), source: e }),
            }
        }
        n
    };
    if n == 0 {
        return Err(ReplayError::Empty { path });
    }
    if magic[..n] == b"\x89HDF\r\n\x1a\n"[..n] && n == 8 {
        #[cfg(feature = "hdf5")]
        return Ok((Box::new(hdf5_read::Hdf5Reader::open(&path)?), path, HDF5));
        #[cfg(not(feature = "hdf5"))]
        return Err(ReplayError::Hdf5 {
            path,
            reason: "an HDF5 log; this build lacks the `hdf5` feature (cargo build --features hdf5)".into(),
        });
    }
    Ok((Box::new(McapReader::open(&path)?), path, MCAP))
}

const MCAP: &str = "MCAP";
const HDF5: &str = "HDF5";

/// Why a file without the run record is another tool's: `first_message` is the topic of a message
/// that came before any run record, `others` the metadata records it does have.
fn not_crushdem(path: &Path, format: &'static str, first_message: Option<&str>, others: &[String]) -> ReplayError {
    let detail = match (first_message, format) {
        (Some(topic), _) => {
            format!("none precedes its first message, on `{topic}`; a crushdem log starts with one")
        }
        (None, HDF5) => "no group `/metadata/crushdem.run`, and no crushdem channel".to_string(),
        (None, _) if others.is_empty() => "the file is whole and holds no message and no metadata".to_string(),
        (None, _) => {
            format!("the file is whole, holds no message, and its metadata records are `{}`", others.join("`, `"))
        }
    };
    ReplayError::NotCrushdem { path: path.to_path_buf(), format, detail }
}

/// A reader that refuses a file some other tool wrote. crushdem writes `crushdem.run` before its
/// first message, so a message (or an undecodable one) before it, or a whole file without it, is
/// no crushdem log; a file cut before the record (a run killed at once) is only cut.
struct RunRecordFirst {
    inner: Box<dyn LogReader>,
    path: PathBuf,
    format: &'static str,
    seen_run: bool,
    /// Names of the other metadata records seen before the run record.
    others: Vec<String>,
    failed: bool,
}

impl Iterator for RunRecordFirst {
    type Item = Result<Entry, ReplayError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let item = self.inner.next();
        if self.seen_run {
            return item;
        }
        let topic = match &item {
            Some(Ok(Entry::Metadata { name, .. })) if name == crate::io::format::META_RUN => {
                self.seen_run = true;
                return item;
            }
            Some(Ok(Entry::Metadata { name, .. })) => {
                self.others.push(name.clone());
                return item;
            }
            Some(Ok(Entry::Frame { frame, .. })) => Some(frame.topic().to_string()),
            Some(Ok(Entry::Unknown { topic, .. } | Entry::Raw { topic, .. }))
            | Some(Err(ReplayError::Decode { topic, .. })) => Some(topic.clone()),
            None if self.inner.ending() == Ending::Complete => None,
            _ => return item,
        };
        self.failed = true;
        Some(Err(not_crushdem(&self.path, self.format, topic.as_deref(), &self.others)))
    }
}

impl LogReader for RunRecordFirst {
    fn ending(&self) -> Ending {
        self.inner.ending()
    }
    fn bytes_read(&self) -> u64 {
        self.inner.bytes_read()
    }
    fn payload_bytes(&self) -> u64 {
        self.inner.payload_bytes()
    }
}

/// Messages of one channel in a log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChannelCount {
    pub messages: u64,
    pub first_step: u64,
    pub last_step: u64,
    pub first_time_s: f64,
    pub last_time_s: f64,
}

/// What `analyze inspect` reports.
#[derive(Clone, Debug)]
pub struct Inspection {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub channels: BTreeMap<String, ChannelCount>,
    pub ending: Ending,
    /// A message that could not be decoded (the count stops there).
    pub error: Option<String>,
}

impl Inspection {
    /// Complete means: the file's summary and footer are there and the run wrote its end record.
    pub fn is_complete(&self) -> bool {
        self.ending == Ending::Complete
            && self.metadata.contains_key(crate::io::format::META_RUN_END)
            && self.error.is_none()
    }
    pub fn steps(&self) -> Option<(u64, u64)> {
        let v = self.channels.values();
        Some((v.clone().map(|c| c.first_step).min()?, v.map(|c| c.last_step).max()?))
    }
    pub fn times_s(&self) -> Option<(f64, f64)> {
        let v = self.channels.values();
        Some((v.clone().map(|c| c.first_time_s).reduce(f64::min)?, v.map(|c| c.last_time_s).reduce(f64::max)?))
    }
}

/// Reads a whole log once and counts what it holds.
pub fn inspect(path: &Path) -> Result<Inspection, ReplayError> {
    let file = find_log(path)?;
    let file_bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    let (mut r, _, format) = open_any(&file)?;
    let mut metadata = BTreeMap::new();
    let mut channels: BTreeMap<String, ChannelCount> = BTreeMap::new();
    let mut error = None;
    let mut first_topic = None;
    for e in r.by_ref() {
        if first_topic.is_none() {
            first_topic = match &e {
                Ok(Entry::Frame { frame, .. }) => Some(frame.topic().to_string()),
                Ok(Entry::Unknown { topic, .. } | Entry::Raw { topic, .. })
                | Err(ReplayError::Decode { topic, .. }) => Some(topic.clone()),
                _ => None,
            };
        }
        match e {
            Ok(Entry::Metadata { name, values }) => {
                metadata.insert(name, values);
            }
            Ok(Entry::Frame { step, sim_time_s, frame }) => {
                let c = channels.entry(frame.topic().to_string()).or_default();
                if c.messages == 0 {
                    c.first_step = step;
                    c.first_time_s = sim_time_s;
                }
                c.messages += 1;
                c.last_step = step;
                c.last_time_s = sim_time_s;
            }
            Ok(Entry::Unknown { topic, .. } | Entry::Raw { topic, .. }) => {
                channels.entry(topic).or_default().messages += 1
            }
            Err(e @ ReplayError::Decode { .. }) => {
                error = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e),
        }
    }
    // Another tool's file: what it holds is counted above, why it is no crushdem log said here.
    let ending = r.ending();
    if !metadata.contains_key(crate::io::format::META_RUN) && (!channels.is_empty() || ending == Ending::Complete) {
        let first = first_topic.as_deref();
        let others: Vec<String> = metadata.keys().cloned().collect();
        error = Some(not_crushdem(&file, format, first, &others).to_string());
    }
    Ok(Inspection { path: file, file_bytes, metadata, channels, ending, error })
}
