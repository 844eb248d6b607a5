//! The HDF5 backend (feature `hdf5`): the same content as the MCAP log, as a group per
//! channel of extendible, chunked 1-D columns. Bulk channels add a `frame_index` group
//! (step, sim_time_s, row_offset, row_count) so variable particle counts are natural.
//! HDF5 has no nulls: a null id or group is the type's maximum, a null text is "", a null
//! float is NaN (see `schemas/hdf5/`). Run metadata are string attributes of `/metadata/<record>`.

use std::collections::BTreeMap;
use std::path::Path;
use std::str::FromStr;

use arrow_array::cast::AsArray;
use arrow_array::types::ArrowPrimitiveType;
use arrow_array::types::{Float64Type, UInt16Type, UInt32Type, UInt64Type};
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::DataType;
use hdf5::types::VarLenUnicode;
use serde_json::Value;

use super::logger::Backend;
use crate::engine::sink::{SinkError, SinkResult};
use crate::io::format::records::{batch_from_rows, breakage_rows};
use crate::io::format::schema::{
    self, hdf5_group as group_name, hdf5_tables as tables_of, FieldSpec, HDF5_FRAME_INDEX as FRAME_INDEX,
};
use crate::io::format::Channel;
use crate::io::format::LogSettings;

/// Rows of a small channel collected before they are appended (one HDF5 call per column).
const ROW_BUFFER: usize = 1024;
/// Chunk rows of bulk columns and of small tables (small chunks keep short runs small).
const CHUNK_ROWS: usize = 16 * 1024;
const SMALL_CHUNK_ROWS: usize = 512;

pub struct Hdf5Log {
    file: Option<hdf5::File>,
    rows: BTreeMap<&'static str, Vec<Value>>,
    next_event: u64,
}

fn err(e: impl std::fmt::Display) -> SinkError {
    e.to_string().into()
}

fn new_column<T: hdf5::H5Type>(g: &hdf5::Group, name: &str, chunk: usize) -> hdf5::Result<hdf5::Dataset> {
    g.new_dataset::<T>().chunk(chunk).shape(0..).create(name)
}

/// Creates the columns of a field list in `g`.
fn create_table(g: &hdf5::Group, fields: &[FieldSpec], chunk: usize) -> hdf5::Result<()> {
    for f in fields {
        let ds = match f.ty {
            schema::FieldType::U64 => new_column::<u64>(g, f.name, chunk)?,
            schema::FieldType::U32 => new_column::<u32>(g, f.name, chunk)?,
            schema::FieldType::U16 => new_column::<u16>(g, f.name, chunk)?,
            schema::FieldType::F64 => new_column::<f64>(g, f.name, chunk)?,
            schema::FieldType::Bool => new_column::<u8>(g, f.name, chunk)?,
            schema::FieldType::Utf8 => new_column::<VarLenUnicode>(g, f.name, chunk)?,
        };
        put_attr(&ds, "unit", f.unit)?;
        put_attr(&ds, "description", f.doc)?;
    }
    Ok(())
}

fn put_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v = VarLenUnicode::from_str(value).map_err(|e| hdf5::Error::from(e.to_string().as_str()))?;
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&v)
}

fn append<T: hdf5::H5Type>(ds: &hdf5::Dataset, values: &[T]) -> hdf5::Result<()> {
    let n0 = ds.size();
    ds.resize(n0 + values.len())?;
    ds.write_slice(values, n0..n0 + values.len())
}

/// A primitive column's values with nulls replaced by the HDF5 layout's sentinel.
fn with_nulls_as<T: ArrowPrimitiveType>(col: &ArrayRef, null: T::Native) -> Vec<T::Native> {
    let a = col.as_primitive::<T>();
    (0..a.len()).map(|k| if a.is_null(k) { null } else { a.value(k) }).collect()
}

/// Appends every column of `batch` to the same-named datasets of `g`.
fn append_batch(g: &hdf5::Group, batch: &RecordBatch) -> Result<(), SinkError> {
    if batch.num_rows() == 0 {
        return Ok(());
    }
    for (field, col) in batch.schema().fields().iter().zip(batch.columns()) {
        let ds = g.dataset(field.name()).map_err(err)?;
        match field.data_type() {
            DataType::UInt64 => append(&ds, &with_nulls_as::<UInt64Type>(col, u64::MAX)).map_err(err)?,
            DataType::UInt32 => append(&ds, &with_nulls_as::<UInt32Type>(col, u32::MAX)).map_err(err)?,
            DataType::UInt16 => append(&ds, &with_nulls_as::<UInt16Type>(col, u16::MAX)).map_err(err)?,
            DataType::Float64 => append(&ds, &with_nulls_as::<Float64Type>(col, f64::NAN)).map_err(err)?,
            DataType::Boolean => {
                let a = col.as_boolean();
                let v: Vec<u8> = (0..a.len()).map(|k| u8::from(!a.is_null(k) && a.value(k))).collect();
                append(&ds, &v).map_err(err)?
            }
            DataType::Utf8 => {
                let a = col.as_string::<i32>();
                let v = (0..a.len())
                    .map(|k| VarLenUnicode::from_str(if a.is_null(k) { "" } else { a.value(k) }).map_err(err))
                    .collect::<Result<Vec<_>, _>>()?;
                append(&ds, &v).map_err(err)?
            }
            other => {
                return Err(format!("column {} has type {other}, which the HDF5 log cannot hold", field.name()).into())
            }
        }
    }
    Ok(())
}

impl Hdf5Log {
    pub fn create(path: &Path, settings: &LogSettings) -> Result<Self, SinkError> {
        let file = hdf5::File::create(path).map_err(|e| format!("cannot create HDF5 log {}: {e}", path.display()))?;
        put_attr(&file, "crushdem.schema_version", &schema::SCHEMA_VERSION.to_string()).map_err(err)?;
        file.create_group("metadata").map_err(err)?;
        for c in Channel::enabled(settings) {
            if c == Channel::Breakage {
                file.create_group("breakage").map_err(err)?;
            }
            for (path, fields) in tables_of(c) {
                let g = file.create_group(&path).map_err(err)?;
                let bulk = matches!(c, Channel::Particles | Channel::Contacts);
                create_table(&g, &fields, if bulk { CHUNK_ROWS } else { SMALL_CHUNK_ROWS }).map_err(err)?;
                if bulk || c == Channel::Walls {
                    create_table(&g.create_group("frame_index").map_err(err)?, FRAME_INDEX, SMALL_CHUNK_ROWS)
                        .map_err(err)?;
                }
            }
        }
        Ok(Hdf5Log { file: Some(file), rows: BTreeMap::new(), next_event: 0 })
    }

    fn file(&self) -> Result<&hdf5::File, SinkError> {
        self.file.as_ref().ok_or_else(|| "the HDF5 log is already finished".into())
    }

    fn push_row(&mut self, table: &'static str, row: Value) -> SinkResult {
        let buf = self.rows.entry(table).or_default();
        buf.push(row);
        if buf.len() >= ROW_BUFFER {
            self.flush_rows(table)?;
        }
        Ok(())
    }

    fn flush_rows(&mut self, table: &'static str) -> SinkResult {
        let rows = std::mem::take(self.rows.entry(table).or_default());
        if rows.is_empty() {
            return Ok(());
        }
        let fields = match table {
            "macro" => schema::MACRO.to_vec(),
            "stages" => schema::STAGES.to_vec(),
            "breakage/events" => schema::breakage_events_table(),
            "breakage/fragments" => schema::breakage_fragments_table(),
            _ => schema::breakage_contacts_table(),
        };
        let batch = batch_from_rows(&fields, &rows).map_err(err)?;
        append_batch(&self.file()?.group(table).map_err(err)?, &batch)
    }
}

impl Backend for Hdf5Log {
    fn metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> SinkResult {
        let g = self.file()?.group("metadata").map_err(err)?.create_group(name).map_err(err)?;
        for (k, v) in values {
            put_attr(&g, k, v).map_err(err)?;
        }
        Ok(())
    }

    fn batch(&mut self, c: Channel, sim_time_s: f64, batch: &RecordBatch) -> SinkResult {
        let g = self.file()?.group(group_name(c)).map_err(err)?;
        let offset = g.dataset("step").map_err(err)?.size() as u64;
        append_batch(&g, batch)?;
        let step = crate::io::replay::mcap_read::stamp_of_batch(batch).0;
        let idx = g.group("frame_index").map_err(err)?;
        let put = |name: &str, v: u64| append(&idx.dataset(name).map_err(err)?, &[v]).map_err(err);
        put("step", step)?;
        append(&idx.dataset("sim_time_s").map_err(err)?, &[sim_time_s]).map_err(err)?;
        put("row_offset", offset)?;
        put("row_count", batch.num_rows() as u64)
    }

    fn record(&mut self, c: Channel, _sim_time_s: f64, value: &Value) -> SinkResult {
        match c {
            Channel::Scene => Ok(()),
            Channel::Macro => self.push_row("macro", value.clone()),
            Channel::Stage => self.push_row("stages", value.clone()),
            Channel::Breakage => {
                let rows = breakage_rows(self.next_event, value);
                self.next_event += 1;
                for r in rows.fragments {
                    self.push_row("breakage/fragments", r)?;
                }
                for r in rows.contacts {
                    self.push_row("breakage/contacts", r)?;
                }
                self.push_row("breakage/events", rows.event)
            }
            _ => Err(format!("{} is not a record channel", c.topic()).into()),
        }
    }

    fn flush(&mut self) -> SinkResult {
        let tables: Vec<&'static str> = self.rows.keys().copied().collect();
        for t in tables {
            self.flush_rows(t)?;
        }
        self.file()?.flush().map_err(err)
    }

    fn finish(&mut self) -> SinkResult {
        self.flush()?;
        let f = self.file.take().ok_or("the HDF5 log is already finished")?;
        f.close().map_err(err)
    }
}
