//! HDF5 log reader (feature `hdf5`): frames of each group are read one at a time through the
//! frame index, small tables in blocks, and all of them merged back into step order.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt16Array, UInt32Array, UInt64Array,
};
use hdf5::types::VarLenUnicode;
use serde_json::{json, Value};

use super::{Ending, Entry, Frame, LogReader, ReplayError};
use crate::io::format::schema::hdf5_group as group_name;
use crate::io::format::schema::{self, arrow_schema, FieldSpec, FieldType};
use crate::io::format::Channel;

const BLOCK_ROWS: usize = 4096;

struct BulkSource {
    channel: Channel,
    group: hdf5::Group,
    fields: &'static [FieldSpec],
    steps: Vec<u64>,
    offsets: Vec<u64>,
    counts: Vec<u64>,
    next: usize,
}

struct RowTable {
    group: hdf5::Group,
    fields: Vec<FieldSpec>,
    rows: usize,
    next_row: usize,
    block: VecDeque<Value>,
}

impl RowTable {
    fn open(file: &hdf5::File, path: &str, fields: Vec<FieldSpec>) -> hdf5::Result<Option<RowTable>> {
        let Ok(group) = file.group(path) else { return Ok(None) };
        let rows = group.dataset(fields[0].name)?.size();
        Ok(Some(RowTable { group, fields, rows, next_row: 0, block: VecDeque::new() }))
    }
    fn fill(&mut self) -> hdf5::Result<()> {
        if !self.block.is_empty() || self.next_row >= self.rows {
            return Ok(());
        }
        let (a, b) = (self.next_row, (self.next_row + BLOCK_ROWS).min(self.rows));
        let mut rows = vec![serde_json::Map::new(); b - a];
        for f in &self.fields {
            let ds = self.group.dataset(f.name)?;
            macro_rules! put {
                ($t:ty, $null:expr) => {{
                    let v = ds.read_slice_1d::<$t, _>(a..b)?;
                    for (r, x) in rows.iter_mut().zip(v.iter()) {
                        let null: Option<$t> = $null;
                        r.insert(f.name.into(), if f.nullable && Some(*x) == null { Value::Null } else { json!(*x) });
                    }
                }};
            }
            match f.ty {
                FieldType::U64 => put!(u64, Some(u64::MAX)),
                FieldType::U32 => put!(u32, Some(u32::MAX)),
                FieldType::U16 => put!(u16, Some(u16::MAX)),
                FieldType::F64 => {
                    let v = ds.read_slice_1d::<f64, _>(a..b)?;
                    for (r, x) in rows.iter_mut().zip(v.iter()) {
                        r.insert(f.name.into(), if x.is_finite() { json!(*x) } else { Value::Null });
                    }
                }
                FieldType::Bool => {
                    let v = ds.read_slice_1d::<u8, _>(a..b)?;
                    for (r, x) in rows.iter_mut().zip(v.iter()) {
                        r.insert(f.name.into(), json!(*x != 0));
                    }
                }
                FieldType::Utf8 => {
                    let v = ds.read_slice_1d::<VarLenUnicode, _>(a..b)?;
                    for (r, x) in rows.iter_mut().zip(v.iter()) {
                        let s = x.as_str();
                        r.insert(f.name.into(), if f.nullable && s.is_empty() { Value::Null } else { json!(s) });
                    }
                }
            }
        }
        self.block.extend(rows.into_iter().map(Value::Object));
        self.next_row = b;
        Ok(())
    }
    fn peek(&mut self, key: &str) -> hdf5::Result<Option<u64>> {
        self.fill()?;
        Ok(self.block.front().and_then(|r| r[key].as_u64()))
    }
    fn pop(&mut self) -> Option<Value> {
        self.block.pop_front()
    }
}

pub struct Hdf5Reader {
    path: PathBuf,
    metadata: VecDeque<Entry>,
    bulk: Vec<BulkSource>,
    macro_rows: Option<RowTable>,
    stage_rows: Option<RowTable>,
    events: Option<RowTable>,
    fragments: Option<RowTable>,
    contacts: Option<RowTable>,
    payload_bytes: u64,
    file_bytes: u64,
    done: bool,
}

fn h5err(path: &Path) -> impl Fn(hdf5::Error) -> ReplayError + '_ {
    move |e| ReplayError::Hdf5 { path: path.to_path_buf(), reason: e.to_string() }
}

impl Hdf5Reader {
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        let e = h5err(path);
        let file = hdf5::File::open(path).map_err(&e)?;
        let mut metadata = VecDeque::new();
        if let Ok(md) = file.group("metadata") {
            for name in
                [crate::io::format::META_RUN, crate::io::format::META_ENVIRONMENT, crate::io::format::META_RUN_END]
            {
                let Ok(g) = md.group(name) else { continue };
                let mut values = std::collections::BTreeMap::new();
                for a in g.attr_names().map_err(&e)? {
                    let v: VarLenUnicode = g.attr(&a).map_err(&e)?.read_scalar().map_err(&e)?;
                    values.insert(a, v.as_str().to_string());
                }
                metadata.push_back(Entry::Metadata { name: name.to_string(), values });
            }
        }
        let mut bulk = Vec::new();
        for (c, fields) in [
            (Channel::Particles, schema::PARTICLES),
            (Channel::Contacts, schema::CONTACTS),
            (Channel::Walls, schema::WALLS),
        ] {
            let Ok(group) = file.group(group_name(c)) else { continue };
            let idx = group.group("frame_index").map_err(&e)?;
            let read = |n: &str| idx.dataset(n).and_then(|d| d.read_raw::<u64>());
            bulk.push(BulkSource {
                channel: c,
                fields,
                steps: read("step").map_err(&e)?,
                offsets: read("row_offset").map_err(&e)?,
                counts: read("row_count").map_err(&e)?,
                group,
                next: 0,
            });
        }
        let file_bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        Ok(Hdf5Reader {
            macro_rows: RowTable::open(&file, "macro", schema::MACRO.to_vec()).map_err(&e)?,
            stage_rows: RowTable::open(&file, "stages", schema::STAGES.to_vec()).map_err(&e)?,
            events: RowTable::open(&file, "breakage/events", schema::breakage_events_table()).map_err(&e)?,
            fragments: RowTable::open(&file, "breakage/fragments", schema::breakage_fragments_table()).map_err(&e)?,
            contacts: RowTable::open(&file, "breakage/contacts", schema::breakage_contacts_table()).map_err(&e)?,
            path: path.to_path_buf(),
            metadata,
            bulk,
            payload_bytes: 0,
            file_bytes,
            done: false,
        })
    }

    fn read_frame(&mut self, k: usize) -> hdf5::Result<(u64, Frame)> {
        let src = &mut self.bulk[k];
        let i = src.next;
        src.next += 1;
        let (a, n) = (src.offsets[i] as usize, src.counts[i] as usize);
        let r = a..a + n;
        let mut cols: Vec<ArrayRef> = Vec::new();
        for f in src.fields {
            let ds = src.group.dataset(f.name)?;
            let col: ArrayRef = match f.ty {
                FieldType::U64 => {
                    let v = ds.read_slice_1d::<u64, _>(r.clone())?;
                    Arc::new(UInt64Array::from_iter(v.iter().map(|&x| (!(f.nullable && x == u64::MAX)).then_some(x))))
                }
                FieldType::U32 => Arc::new(UInt32Array::from(ds.read_slice_1d::<u32, _>(r.clone())?.to_vec())),
                FieldType::U16 => {
                    let v = ds.read_slice_1d::<u16, _>(r.clone())?;
                    Arc::new(UInt16Array::from_iter(v.iter().map(|&x| (!(f.nullable && x == u16::MAX)).then_some(x))))
                }
                FieldType::F64 => Arc::new(Float64Array::from(ds.read_slice_1d::<f64, _>(r.clone())?.to_vec())),
                FieldType::Bool => Arc::new(BooleanArray::from(
                    ds.read_slice_1d::<u8, _>(r.clone())?.iter().map(|&x| x != 0).collect::<Vec<_>>(),
                )),
                FieldType::Utf8 => {
                    let v = ds.read_slice_1d::<VarLenUnicode, _>(r.clone())?;
                    Arc::new(StringArray::from_iter_values(v.iter().map(|s| s.as_str().to_string())))
                }
            };
            cols.push(col);
        }
        let batch = RecordBatch::try_new(arrow_schema(src.fields), cols)
            .map_err(|e| hdf5::Error::from(e.to_string().as_str()))?;
        self.payload_bytes += batch.get_array_memory_size() as u64;
        let frame = match src.channel {
            Channel::Particles => Frame::Particles(batch),
            Channel::Contacts => Frame::Contacts(batch),
            _ => Frame::Walls(batch),
        };
        Ok((src.steps[i], frame))
    }

    fn next_entry(&mut self) -> Result<Option<Entry>, ReplayError> {
        if let Some(m) = self.metadata.pop_front() {
            return Ok(Some(m));
        }
        let path = self.path.clone();
        let e = h5err(&path);
        // The source with the smallest next step; ties in a fixed channel order.
        let mut best: Option<(u64, usize)> = None;
        let mut consider = |step: Option<u64>, rank: usize| {
            if let Some(s) = step {
                if best.is_none_or(|(b, _)| s < b) {
                    best = Some((s, rank));
                }
            }
        };
        let stage_step = match self.stage_rows.as_mut() {
            Some(t) => t.peek("step").map_err(&e)?,
            None => None,
        };
        consider(stage_step, 0);
        for (k, b) in self.bulk.iter().enumerate() {
            consider(b.steps.get(b.next).copied(), 1 + k);
        }
        let macro_step = match self.macro_rows.as_mut() {
            Some(t) => t.peek("step").map_err(&e)?,
            None => None,
        };
        consider(macro_step, 4);
        let event_step = match self.events.as_mut() {
            Some(t) => t.peek("step").map_err(&e)?,
            None => None,
        };
        consider(event_step, 5);
        let Some((_, rank)) = best else { return Ok(None) };
        let bad =
            |reason: String| ReplayError::Decode { path: path.clone(), topic: "hdf5 row".into(), at_byte: 0, reason };
        let frame = match rank {
            0 => {
                let row = self.stage_rows.as_mut().and_then(RowTable::pop).unwrap_or_default();
                Frame::Stage(serde_json::from_value(row).map_err(|x| bad(x.to_string()))?)
            }
            1..=3 => self.read_frame(rank - 1).map_err(&e)?.1,
            4 => {
                let row = self.macro_rows.as_mut().and_then(RowTable::pop).unwrap_or_default();
                Frame::Macro(Box::new(serde_json::from_value(row).map_err(|x| bad(x.to_string()))?))
            }
            _ => {
                let mut row = self.events.as_mut().and_then(RowTable::pop).unwrap_or_default();
                let k = row["event"].as_u64();
                let take = |t: &mut Option<RowTable>| -> Result<Vec<Value>, ReplayError> {
                    let mut out = Vec::new();
                    if let Some(t) = t.as_mut() {
                        while t.peek("event").map_err(&e)? == k && k.is_some() {
                            let mut r = t.pop().unwrap_or_default();
                            if let Some(o) = r.as_object_mut() {
                                for key in ["event", "step", "sim_time_s", "parent_id"] {
                                    o.remove(key);
                                }
                            }
                            out.push(r);
                        }
                    }
                    Ok(out)
                };
                let fragments = take(&mut self.fragments)?;
                let contacts = take(&mut self.contacts)?;
                if let Some(o) = row.as_object_mut() {
                    for key in ["event", "fragment_count", "contact_count"] {
                        o.remove(key);
                    }
                    o.insert("fragments".into(), Value::Array(fragments));
                    o.insert("contacts".into(), Value::Array(contacts));
                }
                Frame::Breakage(Box::new(serde_json::from_value(row).map_err(|x| bad(x.to_string()))?))
            }
        };
        let (step, sim_time_s) = super::mcap_read::stamp(&frame);
        Ok(Some(Entry::Frame { step, sim_time_s, frame }))
    }
}

impl Iterator for Hdf5Reader {
    type Item = Result<Entry, ReplayError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_entry() {
            Ok(Some(e)) => Some(Ok(e)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

impl LogReader for Hdf5Reader {
    fn ending(&self) -> Ending {
        Ending::Complete
    }
    fn bytes_read(&self) -> u64 {
        self.file_bytes
    }
    fn payload_bytes(&self) -> u64 {
        self.payload_bytes
    }
}
