//! Parquet tables from a replayed log: one file per channel (flat columns, SI units in the
//! names and in the field metadata) plus the run table, each with the run's key-value
//! metadata. Rows stream through: memory is one row group per table, not the log.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde_json::{json, Value};

use crate::io::format::records::{batch_from_rows, breakage_rows};
use crate::io::format::schema::{self, arrow_schema};
use crate::io::format::{META_ENVIRONMENT, META_RUN, META_RUN_END};
use crate::io::replay::{self, Ending, Entry, Frame, ReplayError};

/// Rows per row group: bounds the writer's memory (~100 bytes a row) and stays large enough
/// for fast scans.
pub const ROW_GROUP_ROWS: usize = 128 * 1024;
/// Small-channel rows buffered before they become a batch.
const ROW_BUFFER: usize = 4096;

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Replay(#[from] ReplayError),
    #[error("{path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("cannot create the output directory {path}: {source}")]
    OutDir { path: PathBuf, source: std::io::Error },
}

struct Table {
    path: PathBuf,
    writer: ArrowWriter<File>,
    rows: u64,
}

/// What one replay wrote.
#[derive(Clone, Debug)]
pub struct TablesReport {
    pub tables: Vec<(String, PathBuf, u64)>,
    pub ending: Ending,
    /// The log's own end record (`status`, `final_step`, …), absent for a truncated log.
    pub run_end: Option<BTreeMap<String, String>>,
    pub last_step: Option<u64>,
    pub last_time_s: Option<f64>,
    pub bytes_read: u64,
    /// Uncompressed message payload decoded (bytes).
    pub payload_bytes: u64,
    /// A decoding error that stopped the replay early (the tables hold everything before it).
    pub error: Option<String>,
}

pub struct TableSet {
    out_dir: PathBuf,
    kv: Vec<KeyValue>,
    tables: BTreeMap<&'static str, Table>,
    rows: BTreeMap<&'static str, Vec<Value>>,
    next_event: u64,
    /// The tables this set owns: written, or removed when stale.
    names: Vec<&'static str>,
}

impl TableSet {
    /// The channel tables of a log.
    pub fn new(out_dir: &Path) -> Result<Self, TableError> {
        Self::owning(out_dir, schema::TABLES.to_vec())
    }

    /// The analysis tables (`log::schema::analysis_tables`).
    pub fn for_analysis(out_dir: &Path) -> Result<Self, TableError> {
        let names = schema::analysis_tables().into_iter().map(|(n, _)| n).filter(|n| *n != "event_history").collect();
        Self::owning(out_dir, names)
    }

    /// A set of the named tables (each known to `table_fields`).
    pub fn owning(out_dir: &Path, names: Vec<&'static str>) -> Result<Self, TableError> {
        std::fs::create_dir_all(out_dir).map_err(|e| TableError::OutDir { path: out_dir.to_path_buf(), source: e })?;
        Ok(TableSet {
            out_dir: out_dir.to_path_buf(),
            kv: Vec::new(),
            tables: BTreeMap::new(),
            rows: BTreeMap::new(),
            next_event: 0,
            names,
        })
    }

    /// Key-value metadata for every table created from now on.
    pub fn set_run_metadata(&mut self, run: &BTreeMap<String, String>) {
        let get = |k: &str| run.get(k).cloned().unwrap_or_default();
        self.kv = vec![
            KeyValue::new("crushdem.run_id".into(), get("run_id")),
            KeyValue::new("crushdem.scene_sha256".into(), get("scene_sha256")),
            KeyValue::new("crushdem.scene_name".into(), get("scene_name")),
            KeyValue::new("crushdem.seed".into(), get("seed")),
            KeyValue::new("crushdem.crate_version".into(), get("crate_version")),
            KeyValue::new("crushdem.schema_version".into(), get("schema_version")),
            KeyValue::new("crushdem.writer_version".into(), env!("CARGO_PKG_VERSION").to_string()),
        ];
    }

    fn table(&mut self, name: &'static str, schema: SchemaRef) -> Result<&mut Table, TableError> {
        if !self.tables.contains_key(name) {
            let path = self.out_dir.join(format!("{name}.parquet"));
            let werr = |e: &dyn std::fmt::Display| TableError::Write { path: path.clone(), reason: e.to_string() };
            let file = File::create(&path).map_err(|e| werr(&e))?;
            let props = WriterProperties::builder()
                .set_compression(Compression::ZSTD(ZstdLevel::try_new(1).map_err(|e| werr(&e))?))
                .set_max_row_group_size(ROW_GROUP_ROWS)
                // Dictionaries only where values repeat (a frame's step and time, names):
                // measured floats never do, and trying costs more than the encoding saves.
                .set_dictionary_enabled(false)
                .set_column_dictionary_enabled("step".into(), true)
                .set_column_dictionary_enabled("sim_time_s".into(), true)
                .set_column_dictionary_enabled("name".into(), true)
                .set_column_dictionary_enabled("motion".into(), true)
                .set_column_dictionary_enabled("stage".into(), true)
                .set_key_value_metadata(Some(self.kv.clone()))
                .build();
            let writer = ArrowWriter::try_new(file, schema, Some(props)).map_err(|e| werr(&e))?;
            self.tables.insert(name, Table { path, writer, rows: 0 });
        }
        Ok(self.tables.get_mut(name).expect("inserted above"))
    }

    /// Creates an empty table now, so a channel that was on but wrote nothing still has a file.
    pub fn ensure(&mut self, name: &'static str) -> Result<(), TableError> {
        let fields = schema::table_fields(name).expect("known table");
        self.table(name, arrow_schema(&fields)).map(|_| ())
    }

    /// Appends a batch under the table's documented schema (the log's own frames carry units
    /// only; the tables carry descriptions too).
    pub fn write_batch(&mut self, name: &'static str, batch: &RecordBatch) -> Result<(), TableError> {
        let fields = schema::table_fields(name).expect("known table");
        let schema = arrow_schema(&fields);
        let path = self.out_dir.join(format!("{name}.parquet"));
        let batch = RecordBatch::try_new(schema.clone(), batch.columns().to_vec())
            .map_err(|e| TableError::Write { path, reason: format!("frame does not match the table: {e}") })?;
        let batch = &batch;
        let t = self.table(name, schema)?;
        t.writer.write(batch).map_err(|e| TableError::Write { path: t.path.clone(), reason: e.to_string() })?;
        t.rows += batch.num_rows() as u64;
        Ok(())
    }

    /// Appends one row (a JSON object with the table's fields), batched.
    pub fn push_row(&mut self, name: &'static str, row: Value) -> Result<(), TableError> {
        let buf = self.rows.entry(name).or_default();
        buf.push(row);
        if buf.len() >= ROW_BUFFER {
            self.flush_rows(name)?;
        }
        Ok(())
    }

    fn flush_rows(&mut self, name: &'static str) -> Result<(), TableError> {
        let rows = std::mem::take(self.rows.entry(name).or_default());
        let fields = schema::table_fields(name).expect("known table");
        let path = self.out_dir.join(format!("{name}.parquet"));
        let batch = batch_from_rows(&fields, &rows).map_err(|e| TableError::Write { path, reason: e.to_string() })?;
        self.write_batch(name, &batch)
    }

    pub fn frame(&mut self, frame: &Frame) -> Result<(), TableError> {
        let to_value = |v: serde_json::Result<Value>| v.expect("plain structs serialise");
        match frame {
            Frame::Particles(b) => self.write_batch("particles", b),
            Frame::Contacts(b) => self.write_batch("contacts", b),
            Frame::Walls(b) => self.write_batch("walls", b),
            Frame::Macro(m) => self.push_row("macro", to_value(serde_json::to_value(m))),
            Frame::Stage(s) => self.push_row("stages", to_value(serde_json::to_value(s))),
            Frame::Breakage(e) => {
                let rows = breakage_rows(self.next_event, &to_value(serde_json::to_value(e.as_ref())));
                self.next_event += 1;
                for r in rows.fragments {
                    self.push_row("breakage_fragments", r)?;
                }
                for r in rows.contacts {
                    self.push_row("breakage_contacts", r)?;
                }
                self.push_row("breakage_events", rows.event)
            }
        }
    }

    /// Flushes buffered rows, writes the run table and closes every file.
    pub fn finish(mut self, run_row: Value) -> Result<Vec<(String, PathBuf, u64)>, TableError> {
        self.push_row("run", run_row)?;
        self.close()
    }

    /// Flushes buffered rows and closes every file; removes the set's tables that this replay
    /// did not write.
    pub fn close(mut self) -> Result<Vec<(String, PathBuf, u64)>, TableError> {
        let names: Vec<&'static str> = self.rows.keys().copied().collect();
        for n in names {
            if !self.rows[n].is_empty() {
                self.flush_rows(n)?;
            }
        }
        let mut out = Vec::new();
        for name in std::mem::take(&mut self.names) {
            if let Some(t) = self.tables.remove(name) {
                t.writer.close().map_err(|e| TableError::Write { path: t.path.clone(), reason: e.to_string() })?;
                out.push((name.to_string(), t.path, t.rows));
            } else {
                // A table an earlier replay left here must not pass for this log's.
                let stale = self.out_dir.join(format!("{name}.parquet"));
                if stale.is_file() {
                    std::fs::remove_file(&stale)
                        .map_err(|e| TableError::Write { path: stale.clone(), reason: e.to_string() })?;
                }
            }
        }
        Ok(out)
    }
}

/// Replays the log at `log` (a file or run directory) into Parquet tables under `out_dir`.
pub fn write_tables(log: &Path, out_dir: &Path) -> Result<TablesReport, TableError> {
    let mut reader = replay::open(log)?;
    let mut set = TableSet::new(out_dir)?;
    let mut run = BTreeMap::new();
    let mut env = BTreeMap::new();
    let mut run_end = None;
    let (mut last_step, mut last_time_s) = (None, None);
    let mut error = None;
    for entry in reader.by_ref() {
        match entry {
            Ok(Entry::Metadata { name, values }) => match name.as_str() {
                META_RUN => {
                    set.set_run_metadata(&values);
                    // Channels that were on get a table even if they wrote no row.
                    let ch: Value =
                        values.get("channels").and_then(|c| serde_json::from_str(c).ok()).unwrap_or_default();
                    for (key, table) in
                        [("particles", "particles"), ("contacts", "contacts"), ("walls", "walls"), ("macro", "macro")]
                    {
                        if !ch[key].is_null() {
                            set.ensure(table)?;
                        }
                    }
                    for t in ["stages", "breakage_events", "breakage_fragments", "breakage_contacts"] {
                        set.ensure(t)?;
                    }
                    run = values;
                }
                META_ENVIRONMENT => env = values,
                META_RUN_END => run_end = Some(values),
                _ => {}
            },
            Ok(Entry::Frame { step, sim_time_s, frame }) => {
                last_step = Some(step);
                last_time_s = Some(sim_time_s);
                set.frame(&frame)?;
            }
            Ok(Entry::Unknown { .. } | Entry::Raw { .. }) => {}
            Err(e @ ReplayError::Decode { .. }) => {
                error = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e.into()),
        }
    }
    let ending = reader.ending();
    let run_row = run_row(&run, &env, run_end.as_ref(), &ending, last_step, last_time_s);
    let tables = set.finish(run_row)?;
    Ok(TablesReport {
        tables,
        ending,
        run_end,
        last_step,
        last_time_s,
        bytes_read: reader.bytes_read(),
        payload_bytes: reader.payload_bytes(),
        error,
    })
}

fn run_row(
    run: &BTreeMap<String, String>,
    env: &BTreeMap<String, String>,
    end: Option<&BTreeMap<String, String>>,
    ending: &Ending,
    last_step: Option<u64>,
    last_time_s: Option<f64>,
) -> Value {
    let s = |k: &str| run.get(k).cloned().unwrap_or_default();
    let n = |m: &BTreeMap<String, String>, k: &str| m.get(k).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let (status, message) = match (end, ending) {
        (Some(e), _) => (e.get("status").cloned().unwrap_or_default(), e.get("message").cloned().unwrap_or_default()),
        (None, Ending::Damaged { at_byte, reason }) => {
            ("damaged".into(), format!("log damaged at byte {at_byte}: {reason}"))
        }
        (None, Ending::Truncated { at_byte }) => {
            ("truncated".into(), format!("log ends at byte {at_byte} without its end record"))
        }
        (None, Ending::Complete) => ("truncated".into(), "log has no end record".into()),
    };
    json!({
        "run_id": s("run_id"),
        "scene_name": s("scene_name"),
        "scene_file": s("scene_file"),
        "scene_sha256": s("scene_sha256"),
        "scene_toml": s("scene_toml"),
        "seed": n(run, "seed"),
        "crate_version": s("crate_version"),
        "git_revision": s("git_revision"),
        "schema_version": n(run, "schema_version"),
        "features": s("features"),
        "dashpot": run
            .get("numerics")
            .and_then(|t| serde_json::from_str::<Value>(t).ok())
            .and_then(|t| t["dashpot"].as_str().map(str::to_string))
            .unwrap_or_default(),
        "threads": n(env, "threads"),
        "status": status,
        "final_step": last_step.unwrap_or(0),
        "final_sim_time_s": last_time_s.unwrap_or(0.0),
        "message": message,
    })
}
