//! Builders shared by the integration tests.
#![allow(dead_code)]

use crushdem::boundary::{Segment, WallGroup, WallMotion};
use crushdem::contact::{ContactLaw, Damping};
use crushdem::math::Vec2;
use crushdem::particles::NewParticle;
use crushdem::stages::{Stage, StageActions, StopWhen};
use crushdem::world::{Material, World};

pub const RHO: f64 = 1900.0;

/// Both dashpot schemes: the closed-form tests run each (the explicit one is the study's letter).
pub const SCHEMES: [crushdem::integrate::Dashpot; 2] =
    [crushdem::integrate::Dashpot::Explicit, crushdem::integrate::Dashpot::SemiImplicit];

pub fn law(kn: f64, ks: f64, damping: Damping, mu: f64, tension: bool) -> ContactLaw {
    ContactLaw { normal_stiffness_n_m: kn, tangential_stiffness_n_m: ks, damping, friction: mu, allow_tension: tension }
}

pub fn world(law: ContactLaw) -> World {
    World::new(vec![Material { name: "m".into(), density_kg_m3: RHO, law }], 1e-4)
}

pub fn disc(w: &mut World, x: Vec2, r: f64, v: Vec2, omega: f64) -> u64 {
    w.add_particle(NewParticle { v, omega, ..NewParticle::at(x, r) })
}

pub fn fixed_wall(w: &mut World, name: &str, segs: &[(Vec2, Vec2)]) {
    let g = w.walls.groups.len() as u16;
    w.walls.groups.push(WallGroup::new(name, WallMotion::Fixed, 0));
    for &(a, b) in segs {
        w.walls.segments.push(Segment { a, b, group: g });
    }
}

pub fn stage(name: &str, max_time_s: f64) -> Stage {
    Stage {
        name: name.into(),
        max_steps: None,
        max_time_s: Some(max_time_s),
        stop_when: StopWhen::default(),
        check_interval_steps: 100,
        actions: StageActions::default(),
    }
}

/// Mass of a disc of radius r at the test density.
pub fn mass(r: f64) -> f64 {
    RHO * std::f64::consts::PI * r * r
}

/// A fresh, empty scratch directory for one test (under the system temp dir), removed when
/// the test lets go of it — unless the test is failing, so what it wrote can be looked at.
#[allow(dead_code)]
pub fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("crushdem-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    Scratch(d)
}

/// `scratch`'s directory: a path, removed on drop unless the thread is panicking.
pub struct Scratch(std::path::PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The default deposition scene, shortened, as a string.
#[allow(dead_code)]
pub const DEPOSITION: &str = include_str!("../../examples/deposition.toml");

/// Runs a scene text with the MCAP logger (and HDF5 with the feature, if `hdf5`) into `dir`.
#[allow(dead_code)]
pub fn run_logged(
    text: &str,
    overrides: &[&str],
    dir: &std::path::Path,
    hdf5: bool,
) -> (crushdem::scene::Scene, Result<(), crushdem::world::EngineError>) {
    use crushdem::log::{Backend, Logger, McapLog, RunInfo};
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut scene = crushdem::scene::Scene::from_str(text, "test.toml", None, &overrides).expect("scene loads");
    let info = RunInfo::of_scene(&scene, &overrides);
    #[allow(unused_mut)]
    let mut backends: Vec<Box<dyn Backend>> =
        vec![Box::new(McapLog::create(&dir.join("run.mcap"), &scene.output.log).expect("log opens"))];
    #[cfg(feature = "hdf5")]
    if hdf5 {
        backends.push(Box::new(
            crushdem::log::hdf5_log::Hdf5Log::create(&dir.join("run.h5"), &scene.output.log).expect("h5 opens"),
        ));
    }
    let _ = hdf5;
    let mut logger = Logger::new(backends, scene.output.log.clone(), info);
    let r = crushdem::stages::run(&mut scene.world, &scene.stages, &mut logger).map(|_| ());
    (scene, r)
}

/// Reads a whole Parquet file into one batch.
#[allow(dead_code)]
pub fn read_parquet(path: &std::path::Path) -> arrow_array::RecordBatch {
    let f = std::fs::File::open(path).expect("parquet exists");
    let r = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .expect("parquet")
        .build()
        .expect("reader");
    let batches: Vec<_> = r.map(|b| b.expect("batch")).collect();
    let schema = batches.first().map(|b| b.schema()).unwrap_or_else(|| {
        let f = std::fs::File::open(path).unwrap();
        parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f).unwrap().schema().clone()
    });
    arrow_select::concat::concat_batches(&schema, &batches).expect("concat")
}

/// The small specimen of `examples/shear_small_specimen.toml`, prepared once per test binary and
/// saved as a real specimen file (what the shear scenes' `particles.specimen` reads).
pub fn small_specimen_file() -> &'static std::path::PathBuf {
    // The directory lives as long as the test process (a static is never dropped).
    static FILE: std::sync::OnceLock<(Scratch, std::path::PathBuf)> = std::sync::OnceLock::new();
    &FILE
        .get_or_init(|| {
            let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
            let scene = crushdem::scene::Scene::from_file(&examples.join("shear_small_specimen.toml"), &[]).unwrap();
            let mut w = scene.world;
            crushdem::stages::run(&mut w, &scene.stages, &mut crushdem::sink::NullSink).unwrap();
            let dir = scratch("small-specimen");
            let path = dir.join("specimen.parquet");
            let provenance = serde_json::json!({ "spec": scene.specimen.unwrap().spec.describe() });
            crushdem::specimen_file::write(&path, &w, &provenance).unwrap();
            (dir, path)
        })
        .1
}
