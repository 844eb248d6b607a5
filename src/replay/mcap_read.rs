//! Streaming MCAP reader: pulls the file through mcap's sans-io linear reader, so memory is
//! one chunk plus one message, and a file without its summary (a killed run) reads to its
//! last complete chunk. Chunk CRCs are checked before any message of the chunk is used.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use super::{Ending, Entry, Frame, LogReader, ReplayError};
use crate::log::topic;

/// Largest read handed to the linear reader at once: a corrupt length cannot make us allocate
/// more than the file holds.
const READ_BYTES: usize = 1 << 20;

pub struct McapReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    /// Channel id → (topic, message encoding).
    channels: HashMap<u16, (String, String)>,
    bytes_read: u64,
    payload_bytes: u64,
    file_len: u64,
    seen_footer: bool,
    ending: Option<Ending>,
    started: bool,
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
            .with_prevalidate_chunk_crcs(true)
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
        })
    }

    fn next_entry(&mut self) -> Result<Option<Entry>, ReplayError> {
        loop {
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
                    let rec = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => return self.fail(e),
                    };
                    match rec {
                        Record::Channel(c) => {
                            self.channels.insert(c.id, (c.topic.clone(), c.message_encoding.clone()));
                        }
                        Record::Metadata(m) => {
                            return Ok(Some(Entry::Metadata { name: m.name, values: m.metadata }));
                        }
                        Record::Footer(_) => self.seen_footer = true,
                        Record::Message { header, data } => {
                            let Some((topic, _)) = self.channels.get(&header.channel_id) else {
                                return self.fail(McapError::UnknownChannel(header.sequence, header.channel_id));
                            };
                            let topic = topic.clone();
                            self.payload_bytes += data.len() as u64;
                            return match decode(&topic, &data) {
                                Ok(Some(frame)) => {
                                    let (step, sim_time_s) = stamp(&frame);
                                    Ok(Some(Entry::Frame { step, sim_time_s, frame }))
                                }
                                Ok(None) => Ok(Some(Entry::Unknown { topic, bytes: data.len() })),
                                Err(reason) => Err(ReplayError::Decode {
                                    path: self.path.clone(),
                                    topic,
                                    at_byte: self.bytes_read,
                                    reason,
                                }),
                            };
                        }
                        _ => {}
                    }
                }
            }
        }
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
            McapError::UnexpectedEoc | McapError::Parse(_) | McapError::DecompressionError(_) if at_end => {
                Ending::Truncated { at_byte }
            }
            e => Ending::Damaged { at_byte, reason: e.to_string() },
        });
        Ok(None)
    }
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
        topic::MACRO => Frame::Macro(serde_json::from_slice(data).map_err(json_err)?),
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

/// Metadata records of a log as one map per record name (for `inspect` and the tables).
pub type MetadataMap = BTreeMap<String, BTreeMap<String, String>>;
