//! The MCAP backend: one file per run, zstd chunks of about 1 MiB, summary and indexes. The
//! logger flushes at least every `flush_interval_steps` and at stage ends; a flush closes the
//! chunk, so a killed run leaves every complete chunk readable.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use arrow_array::RecordBatch;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde_json::Value;

use super::logger::Backend;
use crate::engine::sink::{SinkError, SinkResult};
use crate::io::format::schema::{self, field_table_json};
use crate::io::format::Channel;
use crate::io::format::{log_time_ns, LogSettings, ARROW_ENCODING, ARROW_SCHEMA_ENCODING};

/// The simulation thread only builds the frames; Arrow IPC encoding, compression and file
/// I/O run on a writer thread fed through a bounded queue, so they overlap the next steps
/// and memory stays bounded. Messages are written in the order they were sent.
pub struct McapLog {
    tx: Option<SyncSender<Cmd>>,
    thread: Option<JoinHandle<()>>,
    /// The writer thread's first error, reported by the next call.
    failed: Arc<Mutex<Option<String>>>,
    /// Channel id by `Channel as usize`; `None` where the scene did not ask for the channel.
    ids: [Option<u16>; 7],
    /// Buffers coming back from the writer thread, reused for the next messages.
    spare: Receiver<Vec<u8>>,
}

enum Cmd {
    Message {
        channel_id: u16,
        log_time: u64,
        data: Vec<u8>,
    },
    /// Encoded to Arrow IPC on the writer thread.
    Batch {
        channel_id: u16,
        log_time: u64,
        batch: RecordBatch,
    },
    Metadata(Metadata),
    Flush,
    Finish(mpsc::Sender<Result<(), String>>),
}

/// Messages in flight between the simulation and the writer thread (each at most a frame).
const QUEUE: usize = 4;

/// An error with its causes ("I/O error from writing: No space left on device").
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

fn err(e: impl std::error::Error + Send + Sync + 'static) -> SinkError {
    chain(&e).into()
}

/// What a log file holds, finished or not: its run id (from the `crushdem.run` record) and how
/// many messages read back before its end or its first damage (the prefix a resume can use).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LogProbe {
    pub run_id: Option<String>,
    pub messages: u64,
}

/// Reads `path` through once (a missing or unreadable file holds nothing).
pub fn probe(path: &Path) -> LogProbe {
    use crate::io::replay::Entry;
    let mut p = LogProbe::default();
    let Ok(reader) = crate::io::replay::McapReader::open_raw(path) else { return p };
    for e in reader {
        match e {
            Ok(Entry::Metadata { name, values }) if name == crate::io::format::META_RUN => {
                p.run_id = values.get("run_id").cloned()
            }
            Ok(Entry::Raw { .. }) => p.messages += 1,
            Ok(_) => {}
            Err(_) => break,
        }
    }
    p
}

impl McapLog {
    /// Creates `path` (truncating it), writes the header and the channel records, and starts
    /// the writer thread.
    pub fn create(path: &Path, settings: &LogSettings) -> Result<Self, SinkError> {
        let f = File::create(path).map_err(|e| format!("cannot create log {}: {e}", path.display()))?;
        // Single-threaded zstd: the bytes then depend on nothing but the messages.
        let opts = WriteOptions::new()
            .profile("crushdem")
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0);
        let werr = |e: mcap::McapError| -> SinkError {
            format!("cannot write the log {}: {}", path.display(), chain(&e)).into()
        };
        let mut out = opts.create(BufWriter::with_capacity(1 << 20, f)).map_err(werr)?;
        let mut ids = [None; 7];
        for c in Channel::enabled(settings) {
            let t = c.topic();
            let id = if let Some(fields) = schema::bulk_fields(c) {
                let name = format!("crushdem{}", t.replace('/', "."));
                let desc = field_table_json(&name, ARROW_ENCODING, fields).to_string();
                let sid = out.add_schema(&name, ARROW_SCHEMA_ENCODING, desc.as_bytes()).map_err(werr)?;
                out.add_channel(sid, t, ARROW_ENCODING, &BTreeMap::new()).map_err(werr)?
            } else if c == Channel::Scene {
                // Foxglove's own schema, byte for byte.
                let sch = crate::io::format::foxglove::SCENE_UPDATE_SCHEMA.as_bytes();
                let sid = out.add_schema("foxglove.SceneUpdate", "jsonschema", sch).map_err(werr)?;
                out.add_channel(sid, t, "json", &BTreeMap::new()).map_err(werr)?
            } else {
                let s = schema::json_channel_schema(c);
                let name = s["title"].as_str().unwrap_or(t).to_string();
                let sid = out.add_schema(&name, "jsonschema", s.to_string().as_bytes()).map_err(werr)?;
                out.add_channel(sid, t, "json", &BTreeMap::new()).map_err(werr)?
            };
            ids[c as usize] = Some(id);
        }
        let (tx, rx) = mpsc::sync_channel::<Cmd>(QUEUE);
        let (spare_tx, spare) = mpsc::channel();
        let failed = Arc::new(Mutex::new(None));
        let fail = failed.clone();
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || writer_loop(out, rx, spare_tx, fail))
            .map_err(err)?;
        Ok(McapLog { tx: Some(tx), thread: Some(thread), failed, ids, spare })
    }

    fn check(&self) -> SinkResult {
        match self.failed.lock().map_err(|_| "the MCAP writer thread panicked")?.as_ref() {
            Some(e) => Err(format!("writing the MCAP log failed: {e}").into()),
            None => Ok(()),
        }
    }

    fn send(&mut self, cmd: Cmd) -> SinkResult {
        self.check()?;
        let tx = self.tx.as_ref().ok_or("the MCAP log is already finished")?;
        tx.send(cmd).map_err(|_| "the MCAP writer thread stopped")?;
        Ok(())
    }

    fn buffer(&self) -> Vec<u8> {
        let mut b = self.spare.try_recv().unwrap_or_default();
        b.clear();
        b
    }

    /// Starts a resumed log: the metadata records and the first `messages` messages of `old` (a
    /// log written with the same settings), in order, then a flush. The writer numbers them as
    /// the original did, so the resumed log's messages equal an uninterrupted run's.
    pub fn copy_prefix(&mut self, old: &Path, messages: u64) -> SinkResult {
        use crate::io::replay::Entry;
        let mut n = 0u64;
        for e in crate::io::replay::McapReader::open_raw(old)? {
            if n >= messages {
                break;
            }
            match e? {
                Entry::Metadata { name, values } => self.send(Cmd::Metadata(Metadata { name, metadata: values }))?,
                Entry::Raw { topic, log_time, data, .. } => {
                    let c =
                        Channel::of_topic(&topic).ok_or_else(|| format!("{}: unknown topic {topic}", old.display()))?;
                    let channel_id = self.channel_id(c)?;
                    self.send(Cmd::Message { channel_id, log_time, data })?;
                    n += 1;
                }
                _ => {}
            }
        }
        if n < messages {
            return Err(
                format!("{} holds {n} messages; the checkpoint needs the first {messages}", old.display()).into()
            );
        }
        self.send(Cmd::Flush)
    }

    fn channel_id(&self, c: Channel) -> Result<u16, SinkError> {
        self.ids[c as usize].ok_or_else(|| format!("channel {} was not declared", c.topic()).into())
    }
}

fn writer_loop(
    mut writer: Writer<BufWriter<File>>,
    rx: Receiver<Cmd>,
    spare: mpsc::Sender<Vec<u8>>,
    failed: Arc<Mutex<Option<String>>>,
) {
    let mut seq = 0u32;
    let mut error: Option<String> = None;
    let mut ipc = Vec::with_capacity(1 << 20);
    for cmd in rx {
        if let Cmd::Finish(done) = cmd {
            let r = match error.take() {
                Some(e) => Err(e),
                None => finish(writer),
            };
            let _ = done.send(r);
            return;
        }
        if error.is_some() {
            continue; // Nothing more is written after a failure; `finish` reports it.
        }
        let r = match cmd {
            Cmd::Message { channel_id, log_time, data } => {
                seq = seq.wrapping_add(1);
                let header = MessageHeader { channel_id, sequence: seq, log_time, publish_time: log_time };
                let r = writer.write_to_known_channel(&header, &data).map_err(|e| chain(&e));
                let _ = spare.send(data);
                r
            }
            Cmd::Batch { channel_id, log_time, batch } => {
                seq = seq.wrapping_add(1);
                let header = MessageHeader { channel_id, sequence: seq, log_time, publish_time: log_time };
                ipc.clear();
                encode_ipc(&mut ipc, &batch)
                    .map_err(|e| chain(&e))
                    .and_then(|_| writer.write_to_known_channel(&header, &ipc).map_err(|e| chain(&e)))
            }
            Cmd::Metadata(m) => writer.write_metadata(&m).map_err(|e| chain(&e)),
            Cmd::Flush => writer.flush().map_err(|e| chain(&e)),
            Cmd::Finish(_) => unreachable!("handled above"),
        };
        if let Err(e) = r {
            if let Ok(mut f) = failed.lock() {
                *f = Some(e.clone());
            }
            error = Some(e);
        }
    }
    // The sender went away without `finish` (the process is ending): close the file properly.
    if error.is_none() {
        let _ = finish(writer);
    }
}

/// One complete Arrow IPC stream (schema + the batch), readable on its own.
fn encode_ipc(buf: &mut Vec<u8>, batch: &RecordBatch) -> Result<(), arrow_schema::ArrowError> {
    let mut sw = arrow_ipc::writer::StreamWriter::try_new(buf, &batch.schema())?;
    sw.write(batch)?;
    sw.finish()
}

fn finish(mut writer: Writer<BufWriter<File>>) -> Result<(), String> {
    writer.finish().map_err(|e| chain(&e))?;
    writer.into_inner().flush().map_err(|e| chain(&e))
}

impl Backend for McapLog {
    fn metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> SinkResult {
        self.send(Cmd::Metadata(Metadata { name: name.into(), metadata: values.clone() }))
    }

    fn batch(&mut self, c: Channel, sim_time_s: f64, batch: &RecordBatch) -> SinkResult {
        let channel_id = self.channel_id(c)?;
        self.send(Cmd::Batch { channel_id, log_time: log_time_ns(sim_time_s), batch: batch.clone() })
    }

    fn record(&mut self, c: Channel, sim_time_s: f64, value: &Value) -> SinkResult {
        let channel_id = self.channel_id(c)?;
        let mut data = self.buffer();
        serde_json::to_writer(&mut data, value).map_err(err)?;
        self.send(Cmd::Message { channel_id, log_time: log_time_ns(sim_time_s), data })
    }

    fn flush(&mut self) -> SinkResult {
        self.send(Cmd::Flush)
    }

    fn finish(&mut self) -> SinkResult {
        let (done_tx, done) = mpsc::channel();
        let sent = self.send(Cmd::Finish(done_tx));
        self.tx = None;
        let result = done.recv().map_err(|_| "the MCAP writer thread stopped".to_string()).and_then(|r| r);
        if let Some(t) = self.thread.take() {
            t.join().map_err(|_| "the MCAP writer thread panicked")?;
        }
        sent?;
        result.map_err(|e| format!("finishing the MCAP log failed: {e}").into())
    }
}

impl Drop for McapLog {
    /// A log dropped without `finish` (a panic upstream) still gets its summary if possible.
    fn drop(&mut self) {
        if self.tx.is_some() {
            let _ = Backend::finish(self);
        }
    }
}
