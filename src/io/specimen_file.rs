//! A prepared specimen as a file: the particles frame (the columns of the `particles` table)
//! as one Parquet file, with the provenance and preparation report as the key-value metadata
//! `crushdem.specimen` (JSON). polars and pandas read it like any particles table; a scene
//! starts from it with `particles.specimen = "…/specimen.parquet"`, ids kept.

use std::fs::File;
use std::path::Path;

use arrow_array::{Array, Float64Array, RecordBatch, UInt16Array, UInt32Array, UInt64Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use crate::engine::math::Vec2;
use crate::engine::particles::{NewParticle, NO_PARENT};
use crate::engine::world::World;
use crate::io::format::frames::particles_batch;
use crate::io::format::schema::{arrow_schema, PARTICLES};

/// File name inside a run directory.
pub const SPECIMEN_FILE: &str = "specimen.parquet";
/// Key of the provenance record.
pub const METADATA_KEY: &str = "crushdem.specimen";
/// Version of this file layout.
pub const FORMAT_VERSION: u64 = 1;

/// Writes the world's particles and `provenance` (an object; `format_version` and the
/// material names are added) atomically: a partial file never has the final name.
pub fn write(path: &Path, world: &World, provenance: &Value) -> Result<(), String> {
    let mut meta = provenance.clone();
    if let Value::Object(m) = &mut meta {
        m.insert("format_version".into(), FORMAT_VERSION.into());
        m.insert("materials".into(), world.materials.iter().map(|m| Value::from(m.name.clone())).collect());
    }
    let batch = particles_batch(world).map_err(|e| e.to_string())?;
    let batch = RecordBatch::try_new(arrow_schema(PARTICLES), batch.columns().to_vec()).map_err(|e| e.to_string())?;
    let tmp = path.with_extension("parquet.partial");
    let result = (|| -> Result<(), String> {
        let file = File::create(&tmp).map_err(|e| e.to_string())?;
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).map_err(|e| e.to_string())?))
            .set_key_value_metadata(Some(vec![KeyValue::new(METADATA_KEY.into(), meta.to_string())]))
            .build();
        let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| e.to_string())?;
        w.write(&batch).map_err(|e| e.to_string())?;
        w.close().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| e.to_string())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| format!("{}: cannot write the specimen: {e}", path.display()))
}

/// A specimen read back: particles with their material names, the file's hash and provenance.
#[derive(Clone, Debug)]
pub struct LoadedSpecimen {
    pub particles: Vec<(NewParticle, String)>,
    pub sha256: String,
    pub provenance: Value,
}

/// Reads a specimen file; every problem is a message naming what is wrong.
///
/// The Parquet decoder can panic on corrupted pages (parquet 57 indexes out of bounds in its
/// RLE decoder on flipped bits); a damaged file is user input, so that panic is caught here and
/// reported as damage, with the panic hook silenced meanwhile so it prints no backtrace.
pub fn read(path: &Path) -> Result<LoadedSpecimen, String> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(|| read_unguarded(path));
    std::panic::set_hook(hook);
    match result {
        Ok(r) => r,
        Err(panic) => {
            let why = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("damaged: the Parquet decoder failed ({why})"))
        }
    }
}

fn read_unguarded(path: &Path) -> Result<LoadedSpecimen, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read it ({e})"))?;
    let sha256: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    drop(bytes);
    let file = File::open(path).map_err(|e| format!("cannot read it ({e})"))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| format!("not a Parquet file ({e})"))?;
    let kv = builder.metadata().file_metadata().key_value_metadata().cloned().unwrap_or_default();
    let meta = kv
        .iter()
        .find(|k| k.key == METADATA_KEY)
        .and_then(|k| k.value.clone())
        .ok_or_else(|| format!("no `{METADATA_KEY}` metadata: not a specimen written by simulate"))?;
    let provenance: Value = serde_json::from_str(&meta).map_err(|e| format!("`{METADATA_KEY}` is not JSON ({e})"))?;
    let version = provenance.get("format_version").and_then(Value::as_u64).unwrap_or(0);
    if version != FORMAT_VERSION {
        return Err(format!("specimen format_version {version}; this build reads {FORMAT_VERSION}"));
    }
    let materials: Vec<String> = provenance
        .get("materials")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(|v| v.as_str().map(String::from)).collect())
        .unwrap_or_default();
    let reader = builder.build().map_err(|e| e.to_string())?;
    let mut particles = Vec::new();
    let mut ids = std::collections::HashSet::new();
    for batch in reader {
        let batch = batch.map_err(|e| format!("damaged ({e})"))?;
        let col = |name: &str| batch.column_by_name(name).ok_or_else(|| format!("no column `{name}`"));
        let f64col = |name: &str| -> Result<&Float64Array, String> {
            col(name)?.as_any().downcast_ref::<Float64Array>().ok_or_else(|| format!("column `{name}` is not float64"))
        };
        let ids_col = col("id")?.as_any().downcast_ref::<UInt64Array>().ok_or("column `id` is not uint64")?;
        let parent =
            col("parent_id")?.as_any().downcast_ref::<UInt64Array>().ok_or("column `parent_id` is not uint64")?;
        let generation =
            col("generation")?.as_any().downcast_ref::<UInt32Array>().ok_or("column `generation` is not uint32")?;
        let material =
            col("material")?.as_any().downcast_ref::<UInt16Array>().ok_or("column `material` is not uint16")?;
        let (x, y, vx, vy, om, r) = (
            f64col("x_m")?,
            f64col("y_m")?,
            f64col("vx_m_s")?,
            f64col("vy_m_s")?,
            f64col("omega_rad_s")?,
            f64col("radius_m")?,
        );
        for k in 0..batch.num_rows() {
            let id = ids_col.value(k);
            let row = format!("particle id {id}");
            if !ids.insert(id) {
                return Err(format!("{row} appears twice"));
            }
            let vals = [x.value(k), y.value(k), vx.value(k), vy.value(k), om.value(k)];
            if vals.iter().any(|v| !v.is_finite()) || !(r.value(k).is_finite() && r.value(k) > 0.0) {
                return Err(format!("{row} has a non-finite value or a radius ≤ 0"));
            }
            let m = material.value(k) as usize;
            let name =
                materials.get(m).cloned().ok_or_else(|| format!("{row}: material index {m} is not in the file"))?;
            let p = NewParticle {
                v: Vec2::new(vx.value(k), vy.value(k)),
                omega: om.value(k),
                parent: if parent.is_null(k) { NO_PARENT } else { parent.value(k) },
                generation: generation.value(k),
                id: Some(id),
                ..NewParticle::at(Vec2::new(x.value(k), y.value(k)), r.value(k))
            };
            particles.push((p, name));
        }
    }
    Ok(LoadedSpecimen { particles, sha256, provenance })
}

/// The provenance a saved specimen carries (`crushdem.specimen`): the run that prepared it, the
/// instant, the specification and the report that passed its check. One recipe for `simulate`
/// and the Python bindings.
pub fn provenance(
    run: &crate::io::log::RunInfo,
    w: &World,
    spec: &crate::lab::specimen::SpecimenSpec,
    report: &crate::lab::specimen::SpecimenReport,
) -> Value {
    json!({
        "run_id": run.run_id(),
        "scene_name": run.scene_name,
        "scene_file": run.scene_file,
        "scene_sha256": run.scene_sha256(),
        "seed": run.seed,
        "crate_version": env!("CARGO_PKG_VERSION"),
        "git_revision": crate::io::log::git_revision(),
        "step": w.step,
        "sim_time_s": w.time_s,
        "spec": spec.describe(),
        "report": report,
    })
}
