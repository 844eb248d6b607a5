//! The MCAP backend: one file per run, zstd chunks, summary and indexes. The logger flushes
//! after every bulk frame and at least every `flush_interval_steps`; a flush closes the
//! chunk, so a killed run leaves every complete chunk readable.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use arrow_array::RecordBatch;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde_json::Value;

use super::logger::{Backend, Channel};
use super::schema::{self, field_table_json, json_schema, FieldSpec};
use super::{log_time_ns, LogSettings, ARROW_ENCODING, ARROW_SCHEMA_ENCODING};
use crate::sink::{SinkError, SinkResult};

pub struct McapLog<W: Write + Seek = BufWriter<File>> {
    out: Option<Writer<W>>,
    /// Channel id by `Channel as usize`; `None` where the scene did not ask for the channel.
    ids: [Option<u16>; 6],
    seq: u32,
    buf: Vec<u8>,
}

fn err(e: impl std::error::Error + Send + Sync + 'static) -> SinkError {
    Box::new(e)
}

/// The JSON Schema of a small channel.
pub fn json_channel_schema(c: Channel) -> Value {
    match c {
        Channel::Macro => json_schema("crushdem.macro", schema::MACRO),
        Channel::Stage => json_schema("crushdem.stage", schema::STAGES),
        Channel::Breakage => schema::breakage_json_schema(),
        _ => Value::Null,
    }
}

/// The field list of a bulk channel.
pub fn bulk_fields(c: Channel) -> Option<&'static [FieldSpec]> {
    match c {
        Channel::Particles => Some(schema::PARTICLES),
        Channel::Contacts => Some(schema::CONTACTS),
        Channel::Walls => Some(schema::WALLS),
        _ => None,
    }
}

impl McapLog<BufWriter<File>> {
    /// Creates `path` (truncating it) and writes the header.
    pub fn create(path: &Path, settings: &LogSettings) -> Result<Self, SinkError> {
        let f = File::create(path).map_err(|e| format!("cannot create log {}: {e}", path.display()))?;
        McapLog::new(BufWriter::with_capacity(1 << 20, f), settings)
    }
}

impl<W: Write + Seek> McapLog<W> {
    pub fn new(w: W, settings: &LogSettings) -> Result<Self, SinkError> {
        // Single-threaded compression: the bytes then depend on nothing but the messages.
        let opts = WriteOptions::new().profile("crushdem").compression(Some(Compression::Zstd)).compression_threads(0);
        let mut out = opts.create(w).map_err(err)?;
        let mut ids = [None; 6];
        for c in Channel::enabled(settings) {
            let t = c.topic();
            let id = if let Some(fields) = bulk_fields(c) {
                let name = format!("crushdem{}", t.replace('/', "."));
                let desc = field_table_json(&name, ARROW_ENCODING, fields).to_string();
                let sid = out.add_schema(&name, ARROW_SCHEMA_ENCODING, desc.as_bytes()).map_err(err)?;
                out.add_channel(sid, t, ARROW_ENCODING, &BTreeMap::new()).map_err(err)?
            } else {
                let s = json_channel_schema(c);
                let name = s["title"].as_str().unwrap_or(t).to_string();
                let sid = out.add_schema(&name, "jsonschema", s.to_string().as_bytes()).map_err(err)?;
                out.add_channel(sid, t, "json", &BTreeMap::new()).map_err(err)?
            };
            ids[c as usize] = Some(id);
        }
        Ok(McapLog { out: Some(out), ids, seq: 0, buf: Vec::with_capacity(1 << 16) })
    }

    fn writer(&mut self) -> Result<&mut Writer<W>, SinkError> {
        self.out.as_mut().ok_or_else(|| "the MCAP log is already finished".into())
    }

    fn write_buf(&mut self, c: Channel, sim_time_s: f64) -> SinkResult {
        let Some(channel_id) = self.ids[c as usize] else {
            return Err(format!("channel {} was not declared", c.topic()).into());
        };
        let t = log_time_ns(sim_time_s);
        self.seq = self.seq.wrapping_add(1);
        let header = MessageHeader { channel_id, sequence: self.seq, log_time: t, publish_time: t };
        let buf = std::mem::take(&mut self.buf);
        let res = self.writer()?.write_to_known_channel(&header, &buf).map_err(err);
        self.buf = buf;
        res
    }
}

impl<W: Write + Seek> Backend for McapLog<W> {
    fn metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> SinkResult {
        self.writer()?.write_metadata(&Metadata { name: name.into(), metadata: values.clone() }).map_err(err)
    }

    fn batch(&mut self, c: Channel, sim_time_s: f64, batch: &RecordBatch) -> SinkResult {
        self.buf.clear();
        let mut sw = arrow_ipc::writer::StreamWriter::try_new(&mut self.buf, &batch.schema()).map_err(err)?;
        sw.write(batch).map_err(err)?;
        sw.finish().map_err(err)?;
        drop(sw);
        self.write_buf(c, sim_time_s)
    }

    fn record(&mut self, c: Channel, sim_time_s: f64, value: &Value) -> SinkResult {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(err)?;
        self.write_buf(c, sim_time_s)
    }

    fn flush(&mut self) -> SinkResult {
        self.writer()?.flush().map_err(err)
    }

    fn finish(&mut self) -> SinkResult {
        let mut out = self.out.take().ok_or("the MCAP log is already finished")?;
        out.finish().map_err(err)?;
        out.into_inner().flush().map_err(err)
    }
}
