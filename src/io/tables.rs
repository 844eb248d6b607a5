//! Parquet tables from a replayed log: one file per channel (flat columns, SI units in the
//! names and in the field metadata) plus the run and materials tables. Every table starts with
//! the run's `run_id` column and carries the run's key-value metadata (`schema::TABLE_METADATA`)
//! both in the Parquet footer and in the Arrow schema it embeds. Rows stream through: memory is
//! one row group per table, not the log.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, RecordBatch, StringArray};
use arrow_schema::{Schema, SchemaRef};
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
    schema: SchemaRef,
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
    /// The run's metadata (`schema::TABLE_METADATA`), for the files created from now on.
    metadata: Vec<(String, String)>,
    /// The value of every row's `run_id`.
    run_id: String,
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
            metadata: Vec::new(),
            run_id: String::new(),
            tables: BTreeMap::new(),
            rows: BTreeMap::new(),
            next_event: 0,
            names,
        })
    }

    /// The run (its `crushdem.run` record) of the tables created from now on: their `run_id`
    /// column and key-value metadata.
    pub fn set_run_metadata(&mut self, run: &BTreeMap<String, String>) {
        self.metadata = run_metadata(run);
        self.run_id = run.get("run_id").cloned().unwrap_or_default();
    }

    fn table(&mut self, name: &'static str) -> Result<&mut Table, TableError> {
        if !self.tables.contains_key(name) {
            let path = self.out_dir.join(format!("{name}.parquet"));
            let werr = |e: &dyn std::fmt::Display| TableError::Write { path: path.clone(), reason: e.to_string() };
            // The Arrow schema carries the metadata too: pyarrow shows the embedded schema's
            // (not the footer's), and pandas reads `PANDAS_ATTRS` into `DataFrame.attrs`.
            let mut md: HashMap<String, String> = self.metadata.iter().cloned().collect();
            if !self.metadata.is_empty() {
                let attrs: serde_json::Map<String, Value> =
                    self.metadata.iter().map(|(k, v)| (k.clone(), Value::String(v.clone()))).collect();
                md.insert("PANDAS_ATTRS".into(), Value::Object(attrs).to_string());
            }
            let fields = schema::table_fields(name).expect("known table");
            let schema = Arc::new(Schema::clone(&arrow_schema(&fields)).with_metadata(md));
            let file = File::create(&path).map_err(|e| werr(&e))?;
            let props = WriterProperties::builder()
                .set_compression(Compression::ZSTD(ZstdLevel::try_new(1).map_err(|e| werr(&e))?))
                .set_max_row_group_size(ROW_GROUP_ROWS)
                // Dictionaries only where values repeat (a frame's step and time, names):
                // measured floats never do, and trying costs more than the encoding saves.
                .set_dictionary_enabled(false)
                .set_column_dictionary_enabled("run_id".into(), true)
                .set_column_dictionary_enabled("step".into(), true)
                .set_column_dictionary_enabled("sim_time_s".into(), true)
                .set_column_dictionary_enabled("name".into(), true)
                .set_column_dictionary_enabled("motion".into(), true)
                .set_column_dictionary_enabled("stage".into(), true)
                .set_key_value_metadata(Some(
                    self.metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect(),
                ))
                .build();
            let writer = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(|e| werr(&e))?;
            self.tables.insert(name, Table { path, schema, writer, rows: 0 });
        }
        Ok(self.tables.get_mut(name).expect("inserted above"))
    }

    /// Creates an empty table now, so a channel that was on but wrote nothing still has a file.
    pub fn ensure(&mut self, name: &'static str) -> Result<(), TableError> {
        self.table(name).map(|_| ())
    }

    /// Appends a batch of the table's own columns (`schema::table_columns`: a logged frame, or
    /// rows) under the table's documented schema, after the run's `run_id` (the log's own frames
    /// carry units only; the tables carry descriptions too).
    pub fn write_batch(&mut self, name: &'static str, batch: &RecordBatch) -> Result<(), TableError> {
        let run_id: ArrayRef =
            Arc::new(StringArray::from_iter_values(std::iter::repeat_n(self.run_id.as_str(), batch.num_rows())));
        let columns: Vec<ArrayRef> = std::iter::once(run_id).chain(batch.columns().iter().cloned()).collect();
        let t = self.table(name)?;
        let batch = RecordBatch::try_new(t.schema.clone(), columns).map_err(|e| TableError::Write {
            path: t.path.clone(),
            reason: format!("frame does not match the table: {e}"),
        })?;
        t.writer.write(&batch).map_err(|e| TableError::Write { path: t.path.clone(), reason: e.to_string() })?;
        t.rows += batch.num_rows() as u64;
        Ok(())
    }

    /// Appends one row (a JSON object with the table's own fields), batched.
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
        let fields = schema::table_columns(name).expect("known table");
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

    /// Flushes buffered rows, writes the run and materials tables and closes every file.
    pub fn finish(mut self, run_row: Value, materials: Vec<Value>) -> Result<Vec<(String, PathBuf, u64)>, TableError> {
        self.push_row("run", run_row)?;
        self.ensure("materials")?;
        for m in materials {
            self.push_row("materials", m)?;
        }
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
    let tables = set.finish(run_row, material_rows(&run))?;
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
        "thickness_m": run.get("thickness_m").and_then(|t| t.parse::<f64>().ok()),
        "threads": n(env, "threads"),
        "status": status,
        "final_step": last_step.unwrap_or(0),
        "final_sim_time_s": last_time_s.unwrap_or(0.0),
        "message": message,
    })
}

/// The key-value metadata of a run's tables (`schema::TABLE_METADATA`, in its order).
pub fn run_metadata(run: &BTreeMap<String, String>) -> Vec<(String, String)> {
    schema::TABLE_METADATA
        .iter()
        .map(|(key, _)| {
            let from_log = |k: &str| run.get(k).cloned().unwrap_or_default();
            let value = match *key {
                "crushdem.writer_version" => env!("CARGO_PKG_VERSION").to_string(),
                "crushdem.materials" => Value::Array(material_rows(run)).to_string(),
                k => from_log(k.trim_start_matches("crushdem.")),
            };
            (key.to_string(), value)
        })
        .collect()
}

/// The materials table's rows (`schema::MATERIALS`) of a run: index, name and density from the
/// record's `materials` list (what the world was built with), the contact law from the logged
/// scene text's `[materials.NAME]` and `contact.allow_tension`. A value the scene text does not
/// give (a log not written by `simulate`) is null, NaN in a float column.
pub fn material_rows(run: &BTreeMap<String, String>) -> Vec<Value> {
    let logged: Vec<Value> = run
        .get("materials")
        .and_then(|m| serde_json::from_str::<Value>(m).ok())
        .and_then(|m| m.as_array().cloned())
        .unwrap_or_default();
    let scene: toml::Value = run
        .get("scene_toml")
        .and_then(|t| toml::from_str(t).ok())
        .unwrap_or_else(|| toml::Value::Table(Default::default()));
    let allow_tension =
        scene.get("contact").and_then(|c| c.get("allow_tension")).and_then(toml::Value::as_bool).unwrap_or(false);
    let number = |v: Option<&toml::Value>| -> Value {
        match v {
            Some(toml::Value::Float(x)) => json!(x),
            Some(toml::Value::Integer(i)) => json!(*i as f64),
            _ => Value::Null,
        }
    };
    logged
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let name = m["name"].as_str().unwrap_or_default();
            let law = scene.get("materials").and_then(|t| t.get(name));
            let get = |k: &str| number(law.and_then(|l| l.get(k)));
            let damping = law.and_then(|l| l.get("damping"));
            let model = damping.and_then(|d| d.get("model")).and_then(toml::Value::as_str).unwrap_or_default();
            let coefficient = |of: &str, k: &str| {
                if model == of {
                    number(damping.and_then(|d| d.get(k)))
                } else {
                    Value::Null
                }
            };
            json!({
                "material": m.get("index").filter(|i| i.is_u64()).cloned().unwrap_or(json!(k)),
                "name": name,
                "density_kg_m3": if m["density_kg_m3"].is_number() { m["density_kg_m3"].clone() } else { get("density_kg_m3") },
                "normal_stiffness_n_m": get("normal_stiffness_n_m"),
                "tangential_stiffness_n_m": get("tangential_stiffness_n_m"),
                "friction": get("friction"),
                "damping_model": model,
                "damping_normal_n_s_m": coefficient("constant", "normal_n_s_m"),
                "damping_tangential_n_s_m": coefficient("constant", "tangential_n_s_m"),
                "damping_ratio_normal": coefficient("ratio", "normal"),
                "damping_ratio_tangential": coefficient("ratio", "tangential"),
                "allow_tension": allow_tension,
            })
        })
        .collect()
}
