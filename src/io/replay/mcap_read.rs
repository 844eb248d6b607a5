//! Streaming MCAP reader. mcap's sans-io linear reader frames the top-level records; chunks
//! are unpacked here, every length checked against the bytes there are and the CRC checked
//! before any record of the chunk is used. Memory is one chunk plus one message, and a file
//! without its summary (a killed run) reads to its last complete chunk.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

use mcap::records::op;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::{Ending, Entry, Frame, LogReader, ReplayError};
use crate::io::format::topic;

/// Largest read handed to the linear reader at once: a corrupt length cannot make us allocate
/// more than the file holds.
const READ_BYTES: usize = 1 << 20;

pub struct McapReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    /// Channel id → topic.
    channels: HashMap<u16, String>,
    bytes_read: u64,
    payload_bytes: u64,
    file_len: u64,
    seen_footer: bool,
    ending: Option<Ending>,
    started: bool,
    /// The records of the chunk being read (decompressed here, see `unpack_chunk`).
    pending: Vec<u8>,
    pending_at: usize,
    /// Largest record or chunk accepted, from the file size.
    limit: usize,
    /// Messages come out undecoded, as `Entry::Raw` (for copying a log).
    raw: bool,
}

enum Step {
    Continue,
    Yield(Entry),
    Stop,
}

impl McapReader {
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        let file = File::open(path).map_err(|e| ReplayError::Io { path: path.to_path_buf(), source: e })?;
        let len = file.metadata().map(|m| m.len()).unwrap_or(0);
        if len == 0 {
            return Err(ReplayError::Empty { path: path.to_path_buf() });
        }
        // A record can be far larger than the file only if it lies; legit chunks compress < 64×.
        let limit = (len.saturating_mul(64)).clamp(64 << 20, 4 << 30) as usize;
        let opts = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(limit);
        Ok(McapReader {
            path: path.to_path_buf(),
            file,
            reader: LinearReader::new_with_options(opts),
            channels: HashMap::new(),
            bytes_read: 0,
            payload_bytes: 0,
            file_len: len,
            seen_footer: false,
            ending: None,
            started: false,
            pending: Vec::new(),
            pending_at: 0,
            limit,
            raw: false,
        })
    }

    /// A reader that yields every message undecoded (`Entry::Raw`), with its header.
    pub fn open_raw(path: &Path) -> Result<Self, ReplayError> {
        Ok(McapReader { raw: true, ..Self::open(path)? })
    }

    fn next_entry(&mut self) -> Result<Option<Entry>, ReplayError> {
        loop {
            // Records of the chunk being read come first.
            while self.pending_at < self.pending.len() {
                let buf = std::mem::take(&mut self.pending);
                let rest = &buf[self.pending_at..];
                let framed = (rest.len() >= 9)
                    .then(|| (rest[0], u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"))))
                    .filter(|&(_, len)| len <= (rest.len() - 9) as u64);
                let step = match framed {
                    Some((opcode, len)) => {
                        self.pending_at += 9 + len as usize;
                        self.handle_record(opcode, &rest[9..9 + len as usize])
                    }
                    None => Ok(self.damaged("a record overruns its chunk")),
                };
                self.pending = buf;
                match step? {
                    Step::Continue => {}
                    Step::Yield(e) => return Ok(Some(e)),
                    Step::Stop => return Ok(None),
                }
            }
            if self.ending.is_some() {
                return Ok(None);
            }
            let ev = match self.reader.next_event() {
                None => {
                    self.ending = Some(Ending::Complete);
                    return Ok(None);
                }
                Some(ev) => ev,
            };
            match ev {
                Err(e) => return self.fail(e),
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let want = n.clamp(1, READ_BYTES);
                    let buf = self.reader.insert(want);
                    let got = loop {
                        match self.file.read(buf) {
                            Ok(k) => break k,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => return Err(ReplayError::Io { path: self.path.clone(), source: e }),
                        }
                    };
                    self.bytes_read += got as u64;
                    self.reader.notify_read(got);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    self.started = true;
                    let step = if opcode == op::CHUNK {
                        match unpack_chunk(data, self.limit) {
                            Ok(records) => {
                                self.pending = records;
                                self.pending_at = 0;
                                Step::Continue
                            }
                            Err(reason) => self.damaged(&reason),
                        }
                    } else {
                        let owned = data.to_vec();
                        self.handle_record(opcode, &owned)?
                    };
                    match step {
                        Step::Continue => {}
                        Step::Yield(e) => return Ok(Some(e)),
                        Step::Stop => return Ok(None),
                    }
                }
            }
        }
    }

    /// Only the records replay needs, parsed with every length checked against the record
    /// (mcap's own parser trusts string lengths and can try to allocate gigabytes on a
    /// damaged file).
    fn handle_record(&mut self, opcode: u8, data: &[u8]) -> Result<Step, ReplayError> {
        Ok(match opcode {
            op::CHANNEL => match parse_channel(data) {
                Some((id, topic)) => {
                    self.channels.insert(id, topic);
                    Step::Continue
                }
                None => self.damaged("a channel record is malformed"),
            },
            op::METADATA => match parse_metadata(data) {
                Some((name, values)) => Step::Yield(Entry::Metadata { name, values }),
                None => self.damaged("a metadata record is malformed"),
            },
            op::FOOTER => {
                self.seen_footer = true;
                Step::Continue
            }
            op::MESSAGE => {
                let Some((channel_id, payload)) = parse_message(data) else {
                    return Ok(self.damaged("a message record is malformed"));
                };
                let Some(topic) = self.channels.get(&channel_id).cloned() else {
                    return Ok(self.damaged(&format!("a message names channel {channel_id}, which was never declared")));
                };
                self.payload_bytes += payload.len() as u64;
                if self.raw {
                    let mut c = Bytes(data);
                    let (_, sequence, log_time, publish_time) =
                        (c.u16().unwrap_or(0), c.u32().unwrap_or(0), c.u64().unwrap_or(0), c.u64().unwrap_or(0));
                    return Ok(Step::Yield(Entry::Raw {
                        topic,
                        sequence,
                        log_time,
                        publish_time,
                        data: payload.to_vec(),
                    }));
                }
                match decode(&topic, payload) {
                    Ok(Some(frame)) => {
                        let (step, sim_time_s) = stamp(&frame);
                        Step::Yield(Entry::Frame { step, sim_time_s, frame })
                    }
                    Ok(None) => Step::Yield(Entry::Unknown { topic, bytes: payload.len() }),
                    Err(reason) => {
                        return Err(ReplayError::Decode {
                            path: self.path.clone(),
                            topic,
                            at_byte: self.bytes_read,
                            reason,
                        })
                    }
                }
            }
            _ => Step::Continue,
        })
    }

    fn damaged(&mut self, reason: &str) -> Step {
        self.pending.clear();
        self.pending_at = 0;
        self.ending = Some(Ending::Damaged { at_byte: self.bytes_read, reason: reason.to_string() });
        Step::Stop
    }

    fn fail(&mut self, e: McapError) -> Result<Option<Entry>, ReplayError> {
        if !self.started {
            return Err(ReplayError::NotMcap { path: self.path.clone(), reason: e.to_string() });
        }
        let at_byte = self.bytes_read;
        // A record cut short by the end of the file is a truncation (a killed writer); anything
        // else, or anything before the end, is damage.
        let at_end = at_byte >= self.file_len && !self.seen_footer;
        self.ending = Some(match e {
            McapError::UnexpectedEof => Ending::Truncated { at_byte },
            // The writer leaves u64::MAX as the open chunk's length until it closes the chunk:
            // the chunk a killed run was filling.
            McapError::RecordTooLarge { len: u64::MAX, .. } => Ending::Truncated { at_byte },
            McapError::UnexpectedEoc | McapError::Parse(_) | McapError::DecompressionError(_) if at_end => {
                Ending::Truncated { at_byte }
            }
            e => Ending::Damaged { at_byte, reason: e.to_string() },
        });
        Ok(None)
    }
}

/// Little-endian reads that fail instead of trusting a length.
struct Bytes<'a>(&'a [u8]);

impl<'a> Bytes<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.0.len() {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    fn string_map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()? as usize;
        let mut inner = Bytes(self.take(n)?);
        let mut m = BTreeMap::new();
        while !inner.0.is_empty() {
            let k = inner.string()?;
            m.insert(k, inner.string()?);
        }
        Some(m)
    }
}

/// Chunk record → its decompressed records, after checking sizes and the CRC. Done here
/// rather than by mcap's reader so that every length in a damaged chunk is checked first.
fn unpack_chunk(data: &[u8], limit: usize) -> Result<Vec<u8>, String> {
    let mut c = Bytes(data);
    let bad = || "a chunk header is malformed".to_string();
    c.take(16).ok_or_else(bad)?; // message start and end times
    let size = u64::from_le_bytes(c.take(8).ok_or_else(bad)?.try_into().map_err(|_| bad())?);
    let crc = c.u32().ok_or_else(bad)?;
    let compression = c.string().ok_or_else(bad)?;
    let n = u64::from_le_bytes(c.take(8).ok_or_else(bad)?.try_into().map_err(|_| bad())?);
    let records = c.take(usize::try_from(n).map_err(|_| bad())?).ok_or_else(bad)?;
    if size > limit as u64 {
        return Err(format!("a chunk claims {size} bytes uncompressed, more than this file can hold"));
    }
    let out = match compression.as_str() {
        "zstd" => {
            zstd::bulk::decompress(records, size as usize).map_err(|e| format!("a chunk does not decompress: {e}"))?
        }
        "" => records.to_vec(),
        other => return Err(format!("a chunk uses compression `{other}`, which crushdem logs never use")),
    };
    if out.len() as u64 != size {
        return Err(format!("a chunk decompressed to {} bytes, its header says {size}", out.len()));
    }
    if crc != 0 && crc32fast::hash(&out) != crc {
        return Err("a chunk fails its CRC check".into());
    }
    Ok(out)
}

/// Channel record: id, schema id, topic, message encoding, metadata.
fn parse_channel(data: &[u8]) -> Option<(u16, String)> {
    let mut c = Bytes(data);
    let id = c.u16()?;
    c.u16()?;
    Some((id, c.string()?))
}

/// Metadata record: name, string map.
fn parse_metadata(data: &[u8]) -> Option<(String, BTreeMap<String, String>)> {
    let mut c = Bytes(data);
    Some((c.string()?, c.string_map()?))
}

/// Message record: channel id, sequence, log time, publish time, payload.
fn parse_message(data: &[u8]) -> Option<(u16, &[u8])> {
    let mut c = Bytes(data);
    let ch = c.u16()?;
    c.take(4 + 8 + 8)?;
    Some((ch, c.0))
}

/// Decodes one message by its topic; `None` for a topic this version does not know.
fn decode(topic: &str, data: &[u8]) -> Result<Option<Frame>, String> {
    let batch = || -> Result<_, String> {
        let mut r = arrow_ipc::reader::StreamReader::try_new(Cursor::new(data), None).map_err(|e| e.to_string())?;
        r.next().ok_or("no record batch in the message")?.map_err(|e| e.to_string())
    };
    let json_err = |e: serde_json::Error| e.to_string();
    Ok(Some(match topic {
        topic::PARTICLES => Frame::Particles(batch()?),
        topic::CONTACTS => Frame::Contacts(batch()?),
        topic::WALLS => Frame::Walls(batch()?),
        topic::MACRO => Frame::Macro(Box::new(serde_json::from_slice(data).map_err(json_err)?)),
        topic::STAGE => Frame::Stage(serde_json::from_slice(data).map_err(json_err)?),
        topic::BREAKAGE => Frame::Breakage(Box::new(serde_json::from_slice(data).map_err(json_err)?)),
        _ => return Ok(None),
    }))
}

/// Step and time of a bulk frame (columns `step` and `sim_time_s`; 0 for an empty frame).
pub fn stamp_of_batch(b: &arrow_array::RecordBatch) -> (u64, f64) {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, UInt64Type};
    use arrow_array::Array;
    let step = b.column_by_name("step").and_then(|c| c.as_primitive_opt::<UInt64Type>()).filter(|c| !c.is_empty());
    let t = b.column_by_name("sim_time_s").and_then(|c| c.as_primitive_opt::<Float64Type>()).filter(|c| !c.is_empty());
    (step.map_or(0, |c| c.value(0)), t.map_or(0.0, |c| c.value(0)))
}

/// Step and time of a frame (bulk frames carry them as columns; all rows share them).
pub fn stamp(frame: &Frame) -> (u64, f64) {
    match frame {
        Frame::Particles(b) | Frame::Contacts(b) | Frame::Walls(b) => stamp_of_batch(b),
        Frame::Macro(m) => (m.step, m.sim_time_s),
        Frame::Stage(s) => (s.step, s.sim_time_s),
        Frame::Breakage(e) => (e.step, e.sim_time_s),
    }
}

impl Iterator for McapReader {
    type Item = Result<Entry, ReplayError>;
    fn next(&mut self) -> Option<Self::Item> {
        match self.next_entry() {
            Ok(Some(e)) => Some(Ok(e)),
            Ok(None) => None,
            Err(e) => {
                // A decode error ends the stream like damage does; the caller sees the error once.
                if let ReplayError::Decode { at_byte, reason, .. } = &e {
                    self.ending = Some(Ending::Damaged { at_byte: *at_byte, reason: reason.clone() });
                } else {
                    self.ending.get_or_insert(Ending::Damaged { at_byte: self.bytes_read, reason: e.to_string() });
                }
                Some(Err(e))
            }
        }
    }
}

impl LogReader for McapReader {
    fn ending(&self) -> Ending {
        self.ending.clone().unwrap_or(Ending::Truncated { at_byte: self.bytes_read })
    }
    fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
    fn payload_bytes(&self) -> u64 {
        self.payload_bytes
    }
}
