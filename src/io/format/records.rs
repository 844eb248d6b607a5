//! The small channels' messages as serde structs (JSON in MCAP), and the one conversion
//! from JSON rows to Arrow columns that the Parquet and HDF5 writers share.

use std::sync::Arc;

use arrow_array::builder::{
    BooleanBuilder, Float64Builder, StringBuilder, UInt16Builder, UInt32Builder, UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::ArrowError;
use serde::{Deserialize, Serialize};

use crate::engine::events::f64_or_nan;
use serde_json::Value;

use super::schema::{arrow_schema, FieldSpec, FieldType};

/// `/series/macro`: the run's scalar state, every `interval_steps`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MacroSample {
    pub step: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub sim_time_s: f64,
    pub stage_index: u32,
    pub stage: String,
    #[serde(deserialize_with = "f64_or_nan")]
    pub dt_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub dt_limit_s: f64,
    /// What set `dt_s` (`TimeStepRule::name`); empty in logs before schema version 5.
    #[serde(default)]
    pub dt_rule: String,
    pub particle_count: u64,
    pub contact_count: u64,
    pub wall_contact_count: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub coordination_number: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub kinetic_energy_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub stored_energy_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub dissipated_normal_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub dissipated_tangential_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub gravity_work_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_work_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub energy_balance_error: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub unbalanced_force_ratio: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub max_overlap_ratio: f64,
    pub neighbor_rebuilds: u64,
    // Simple shear (docs/physics.md §5); null without a shear box. `None` and NaN both log as null.
    pub shear_strain: Option<f64>,
    pub volumetric_strain: Option<f64>,
    pub shear_stress_top_pa: Option<f64>,
    pub shear_stress_plane_pa: Option<f64>,
    pub vertical_stress_pa: Option<f64>,
    pub stress_ratio: Option<f64>,
    pub zone_stress_xx_pa: Option<f64>,
    pub zone_stress_yy_pa: Option<f64>,
    pub zone_stress_xy_pa: Option<f64>,
    pub relative_breakage: Option<f64>,
    pub d50_m: Option<f64>,
    pub inertial_number: Option<f64>,
    pub void_ratio: Option<f64>,
    pub relaxation_volumetric_strain: Option<f64>,
}

/// `/run/stage`: a stage started or ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRecord {
    pub step: u64,
    pub sim_time_s: f64,
    pub index: u32,
    pub name: String,
    pub event: String,
    pub reason: Option<String>,
    pub stage_steps: Option<u64>,
    pub stage_time_s: Option<f64>,
}

/// A breakage event as the rows of the three flat breakage tables (Parquet and HDF5 alike).
pub struct BreakageRows {
    pub event: Value,
    pub fragments: Vec<Value>,
    pub contacts: Vec<Value>,
}

/// Flattens the JSON of a breakage event numbered `k`: the event row gains `event` and the
/// two counts; each fragment and contact row gains `event`, `step`, `sim_time_s`, `parent_id`.
pub fn breakage_rows(k: u64, event: &Value) -> BreakageRows {
    let stamp = |mut v: Value| {
        for key in ["step", "sim_time_s", "parent_id"] {
            v[key] = event[key].clone();
        }
        v["event"] = k.into();
        v
    };
    let list = |key: &str| event[key].as_array().cloned().unwrap_or_default();
    let (fragments, contacts) = (list("fragments"), list("contacts"));
    let mut row = event.clone();
    if let Some(o) = row.as_object_mut() {
        o.remove("fragments");
        o.remove("contacts");
    }
    row["event"] = k.into();
    row["fragment_count"] = fragments.len().into();
    row["contact_count"] = contacts.len().into();
    BreakageRows {
        event: row,
        fragments: fragments.into_iter().map(stamp).collect(),
        contacts: contacts.into_iter().map(stamp).collect(),
    }
}

/// Why a column could not be built from JSON rows: the row, the field and what was there.
#[derive(Debug, thiserror::Error)]
pub enum RowError {
    #[error("row {row}: field `{field}` is {found}, expected {expected}")]
    Field { row: usize, field: String, found: String, expected: &'static str },
    #[error(transparent)]
    Arrow(#[from] ArrowError),
}

/// Builds a record batch with the columns of `fields` from JSON objects (missing or mistyped
/// fields are errors, so a message that disagrees with its schema cannot pass silently).
pub fn batch_from_rows(fields: &[FieldSpec], rows: &[Value]) -> Result<RecordBatch, RowError> {
    let mut cols: Vec<ArrayRef> = Vec::with_capacity(fields.len());
    for s in fields {
        let bad = |row: usize, v: &Value, expected: &'static str| RowError::Field {
            row,
            field: s.name.to_string(),
            found: if v.is_null() { "missing or null".into() } else { v.to_string() },
            expected,
        };
        let get = |r: &'_ Value| r.get(s.name).cloned().unwrap_or(Value::Null);
        macro_rules! column {
            ($builder:ty, $conv:expr, $expected:literal) => {{
                let mut b = <$builder>::with_capacity(rows.len());
                for (k, r) in rows.iter().enumerate() {
                    let v = get(r);
                    match (&v, $conv(&v)) {
                        (Value::Null, _) if s.nullable => b.append_null(),
                        (_, Some(x)) => b.append_value(x),
                        _ => return Err(bad(k, &v, $expected)),
                    }
                }
                Arc::new(b.finish()) as ArrayRef
            }};
        }
        let col = match s.ty {
            FieldType::U64 => column!(UInt64Builder, |v: &Value| v.as_u64(), "an unsigned integer"),
            FieldType::U32 => {
                column!(UInt32Builder, |v: &Value| v.as_u64().and_then(|x| u32::try_from(x).ok()), "a u32")
            }
            FieldType::U16 => {
                column!(UInt16Builder, |v: &Value| v.as_u64().and_then(|x| u16::try_from(x).ok()), "a u16")
            }
            // JSON null in a non-nullable float column is a non-finite value (see `f64_or_nan`).
            FieldType::F64 => {
                let mut b = Float64Builder::with_capacity(rows.len());
                for (k, r) in rows.iter().enumerate() {
                    let v = get(r);
                    match (&v, v.as_f64()) {
                        (Value::Null, _) if s.nullable => b.append_null(),
                        (Value::Null, _) => b.append_value(f64::NAN),
                        (_, Some(x)) => b.append_value(x),
                        _ => return Err(bad(k, &v, "a number")),
                    }
                }
                Arc::new(b.finish()) as ArrayRef
            }
            FieldType::Bool => column!(BooleanBuilder, |v: &Value| v.as_bool(), "a boolean"),
            FieldType::Utf8 => {
                let mut b = StringBuilder::with_capacity(rows.len(), rows.len() * 8);
                for (k, r) in rows.iter().enumerate() {
                    let v = get(r);
                    match &v {
                        Value::Null if s.nullable => b.append_null(),
                        Value::String(x) => b.append_value(x),
                        _ => return Err(bad(k, &v, "a string")),
                    }
                }
                Arc::new(b.finish()) as ArrayRef
            }
        };
        cols.push(col);
    }
    Ok(RecordBatch::try_new(arrow_schema(fields), cols)?)
}
