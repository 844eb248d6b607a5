//! The log: `EventSink` implementations that write a run to MCAP (and HDF5 with the `hdf5`
//! feature), the schema constants they share, and the run's metadata. The engine above
//! knows nothing of this module.

pub mod checkpoint;
#[cfg(feature = "hdf5")]
pub mod hdf5_log;
pub mod logger;
pub mod mcap_log;

use std::collections::BTreeMap;

use serde_json::json;
use sha2::{Digest, Sha256};

use crate::engine::world::World;
use crate::io::format::{schema, LogSettings, LOG_TIME_MEANING};

pub use logger::{Backend, Logger};
pub use mcap_log::McapLog;

#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    pub scene_name: String,
    pub scene_file: String,
    /// The effective scene text (after `--set`), stored verbatim.
    pub scene_toml: String,
    pub overrides: Vec<String>,
    pub seed: u64,
    pub threads: u32,
    /// The specimen file the scene starts from, if any.
    pub specimen_source: Option<crate::io::scene::SpecimenSource>,
    /// The state file the scene starts from, if any (provenance: `io::state_file::Provenance`).
    pub state_source: Option<crate::io::scene::SpecimenSource>,
}

/// Source revision baked in at build time (see build.rs), or `unknown`.
pub fn git_revision() -> &'static str {
    option_env!("CRUSHDEM_GIT_REVISION").unwrap_or("unknown")
}

/// Cargo features compiled in.
pub fn features() -> Vec<&'static str> {
    let mut f = Vec::new();
    if cfg!(feature = "hdf5") {
        f.push("hdf5");
    }
    f
}

impl RunInfo {
    /// The run of `scene` (loaded with `overrides`) on the current rayon pool.
    pub fn of_scene(scene: &crate::io::scene::Scene, overrides: &[String]) -> RunInfo {
        RunInfo {
            scene_name: scene.name.clone(),
            scene_file: scene.file.clone(),
            scene_toml: scene.toml.clone(),
            overrides: overrides.to_vec(),
            seed: scene.seed,
            threads: rayon::current_num_threads() as u32,
            specimen_source: scene.source_specimen.clone(),
            state_source: scene.source_state.clone(),
        }
    }

    pub fn scene_sha256(&self) -> String {
        scene_sha256(&self.scene_toml)
    }
    /// Same scene text (seed included) ⇒ same id: two such runs are bit-identical.
    pub fn run_id(&self) -> String {
        run_id_of(&self.scene_toml)
    }

    /// The `crushdem.run` record: deterministic for a scene and seed.
    pub fn metadata(&self, w: &World, settings: &LogSettings) -> BTreeMap<String, String> {
        let materials: Vec<_> = w
            .materials
            .iter()
            .enumerate()
            .map(|(k, m)| json!({ "index": k, "name": m.name, "density_kg_m3": m.density_kg_m3 }))
            .collect();
        let walls: Vec<_> = w
            .walls
            .groups
            .iter()
            .enumerate()
            .map(|(g, grp)| {
                let segs: Vec<_> = w
                    .walls
                    .segments
                    .iter()
                    .filter(|s| s.group as usize == g)
                    .map(|s| {
                        [
                            s.a.x - grp.displacement_m.x,
                            s.a.y - grp.displacement_m.y,
                            s.b.x - grp.displacement_m.x,
                            s.b.y - grp.displacement_m.y,
                        ]
                    })
                    .collect();
                json!({ "group": g, "name": grp.name, "material": grp.material, "segments_m": segs })
            })
            .collect();
        let units = json!({
            "length": "m", "time": "s", "mass": "kg", "force": "N (per thickness_m of disc)",
            "torque": "N m", "energy": "J", "stress": "Pa", "angle": "rad", "step": "integer counter",
        });
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("run_id", self.run_id());
        put("scene_name", self.scene_name.clone());
        put("scene_file", self.scene_file.clone());
        put("scene_sha256", self.scene_sha256());
        put("scene_toml", self.scene_toml.clone());
        put("scene_overrides", json!(self.overrides).to_string());
        put("seed", self.seed.to_string());
        put("crate_version", env!("CARGO_PKG_VERSION").to_string());
        put("git_revision", git_revision().to_string());
        put("schema_version", schema::SCHEMA_VERSION.to_string());
        put("features", features().join(","));
        put("log_time", LOG_TIME_MEANING.to_string());
        put("units", units.to_string());
        put("thickness_m", crate::engine::math::THICKNESS_M.to_string());
        put("materials", json!(materials).to_string());
        put("walls", json!(walls).to_string());
        put("channels", settings.json().to_string());
        let ts = &w.time_step;
        let numerics = json!({
            "dashpot": ts.dashpot.name(),
            "safety_factor": ts.safety_factor,
            "fixed_dt_s": ts.fixed_dt_s,
            "verlet_skin_m": w.verlet.skin_m,
        });
        put("numerics", numerics.to_string());
        if let Some(s) = &self.specimen_source {
            let provenance: serde_json::Value = serde_json::from_str(&s.provenance).unwrap_or_default();
            put("specimen_source", json!({ "path": s.path, "sha256": s.sha256, "provenance": provenance }).to_string());
        }
        if let Some(s) = &self.state_source {
            let provenance: serde_json::Value = serde_json::from_str(&s.provenance).unwrap_or_default();
            put("state_source", json!({ "path": s.path, "sha256": s.sha256, "provenance": provenance }).to_string());
        }
        m
    }

    /// The `crushdem.environment` record: what may differ between two runs with equal logs.
    pub fn environment(&self) -> BTreeMap<String, String> {
        let simd = crate::engine::simd::path().to_string(); // the pair loop's form (engine::simd)
        BTreeMap::from([("threads".to_string(), self.threads.to_string()), ("simd".to_string(), simd)])
    }

    /// Key-value metadata every Parquet table carries.
    pub fn table_metadata(&self) -> Vec<(String, String)> {
        vec![
            ("crushdem.run_id".into(), self.run_id()),
            ("crushdem.scene_sha256".into(), self.scene_sha256()),
            ("crushdem.seed".into(), self.seed.to_string()),
            ("crushdem.crate_version".into(), env!("CARGO_PKG_VERSION").into()),
            ("crushdem.schema_version".into(), schema::SCHEMA_VERSION.to_string()),
        ]
    }
}

/// SHA-256 of an effective scene text, in hex.
pub fn scene_sha256(scene_toml: &str) -> String {
    Sha256::digest(scene_toml.as_bytes()).iter().map(|b| format!("{b:02x}")).collect()
}

/// The run id of an effective scene text: its hash's first 16 hex digits.
pub fn run_id_of(scene_toml: &str) -> String {
    scene_sha256(scene_toml)[..16].to_string()
}

/// How a run ended, as `crushdem.run_end` records it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEnd {
    pub status: &'static str,
    pub final_step: u64,
    pub final_sim_time_s: f64,
    pub message: String,
}

impl RunEnd {
    pub fn of(w: &World, result: Result<(), &crate::engine::world::EngineError>) -> RunEnd {
        let (status, message) = match result {
            Ok(()) => ("completed", "all stages ended".to_string()),
            Err(e @ crate::engine::world::EngineError::Interrupted { .. }) => ("interrupted", e.to_string()),
            Err(e) => ("failed", e.to_string()),
        };
        RunEnd { status, final_step: w.step, final_sim_time_s: w.time_s, message }
    }
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("status".to_string(), self.status.to_string()),
            ("final_step".to_string(), self.final_step.to_string()),
            ("final_sim_time_s".to_string(), self.final_sim_time_s.to_string()),
            ("message".to_string(), self.message.clone()),
        ])
    }
}
