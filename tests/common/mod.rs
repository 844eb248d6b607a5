//! Builders shared by the integration tests.
#![allow(dead_code)]

use crushdem::engine::boundary::{Segment, WallGroup, WallMotion};
use crushdem::engine::contact::{ContactLaw, Damping};
use crushdem::engine::math::Vec2;
use crushdem::engine::particles::NewParticle;
use crushdem::engine::stage::{Stage, StageActions, StopWhen};
use crushdem::engine::world::{Material, World};

pub const RHO: f64 = 1900.0;

/// Both dashpot schemes: the closed-form tests run each (the explicit one is the study's letter).
pub const SCHEMES: [crushdem::engine::integrate::Dashpot; 2] =
    [crushdem::engine::integrate::Dashpot::Explicit, crushdem::engine::integrate::Dashpot::SemiImplicit];

pub fn law(kn: f64, ks: f64, damping: Damping, mu: f64, tension: bool) -> ContactLaw {
    ContactLaw { normal_stiffness_n_m: kn, tangential_stiffness_n_m: ks, damping, friction: mu, allow_tension: tension }
}

/// The study's contact law (docs/physics.md §3): k_n = 3.5e7 N/m, k_s = 1.2e7 N/m, constant dashpots
/// η_n = 2.7e3, η_s = 1.6e3 N·s/m, μ = 0.5, no tension.
pub fn study_law() -> ContactLaw {
    law(3.5e7, 1.2e7, Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 }, 0.5, false)
}

/// Runs a binary with `args`: whether it succeeded, its stdout and its stderr.
pub fn run_bin(bin: &str, args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(bin).args(args).output().expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `simulate` with `args`: its exit code and stderr.
pub fn simulate(args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_simulate")).args(args).output().expect("simulate runs");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

pub fn world(law: ContactLaw) -> World {
    let mut w = World::new(vec![Material { name: "m".into(), density_kg_m3: RHO, law }], 1e-4);
    // These tests fix Δt or study the stability limit itself (tests/time_step.rs the accuracy rule).
    w.time_step = crushdem::engine::world::TimeStepPolicy::stability_only();
    w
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
) -> (crushdem::io::scene::Scene, Result<(), crushdem::engine::world::EngineError>) {
    use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut scene = crushdem::io::scene::Scene::from_str(text, "test.toml", None, &overrides).expect("scene loads");
    let info = RunInfo::of_scene(&scene, &overrides);
    #[allow(unused_mut)]
    let mut backends: Vec<Box<dyn Backend>> =
        vec![Box::new(McapLog::create(&dir.join("run.mcap"), &scene.output.log).expect("log opens"))];
    #[cfg(feature = "hdf5")]
    if hdf5 {
        backends.push(Box::new(
            crushdem::io::log::hdf5_log::Hdf5Log::create(&dir.join("run.h5"), &scene.output.log).expect("h5 opens"),
        ));
    }
    let _ = hdf5;
    let mut logger = Logger::new(backends, scene.output.log.clone(), info).with_shear_box(scene.shear_box.clone());
    let r = crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut logger).map(|_| ());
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
            let scene =
                crushdem::io::scene::Scene::from_file(&examples.join("shear_small_specimen.toml"), &[]).unwrap();
            let mut w = scene.world;
            crushdem::engine::stages::run(&mut w, &scene.stages, &mut crushdem::engine::sink::NullSink).unwrap();
            let dir = scratch("small-specimen");
            let path = dir.join("specimen.parquet");
            let provenance = serde_json::json!({ "spec": scene.specimen.unwrap().spec.describe() });
            crushdem::io::specimen_file::write(&path, &w, &provenance).unwrap();
            (dir, path)
        })
        .1
}

/// How many `/frame/particles` messages the chunks lying whole in `bytes[..cut]` hold, by a walk
/// of the MCAP records written for this test (opcode, length, content; chunks decompressed with
/// zstd), so the reader under test is not its own judge.
pub fn particle_frames_in_whole_chunks(bytes: &[u8], cut: usize) -> usize {
    let u16_at = |b: &[u8], o: usize| u16::from_le_bytes(b[o..o + 2].try_into().unwrap());
    let u32_at = |b: &[u8], o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap()) as usize;
    let (mut at, mut channel, mut frames) = (8, None, 0);
    let records = |b: &[u8], inner: bool, frames: &mut usize, channel: &mut Option<u16>| {
        let mut o = 0;
        while o + 9 <= b.len() {
            let (op, len) = (b[o], u64_at(b, o + 1));
            // An open chunk's length is u64::MAX until the writer closes it.
            if len > b.len() - o - 9 {
                break;
            }
            let c = &b[o + 9..o + 9 + len];
            match op {
                // Channel: id, schema id, topic.
                0x04 if &c[8..8 + u32_at(c, 4)] == b"/frame/particles" => *channel = Some(u16_at(c, 0)),
                0x05 if inner && Some(u16_at(c, 0)) == *channel => *frames += 1,
                _ => {}
            }
            o += 9 + len;
        }
    };
    while at + 9 <= cut {
        let (op, len) = (bytes[at], u64_at(bytes, at + 1));
        // An open chunk's length is u64::MAX until the writer closes it.
        if len > cut - at - 9 {
            break;
        }
        let c = &bytes[at + 9..at + 9 + len];
        match op {
            0x04 => records(&bytes[at..at + 9 + len], false, &mut frames, &mut channel),
            0x06 => {
                // Chunk: start and end time, uncompressed size and CRC, compression, records.
                let name_len = u32_at(c, 28);
                let body_at = 32 + name_len + 8;
                let body = &c[body_at..body_at + u64_at(c, 32 + name_len)];
                let plain =
                    if &c[32..32 + name_len] == b"zstd" { zstd::decode_all(body).unwrap() } else { body.to_vec() };
                records(&plain, true, &mut frames, &mut channel);
            }
            _ => {}
        }
        at += 9 + len;
    }
    frames
}

/// Restitution and contact time of a linear spring–dashpot impact, from its solution (overlap
/// and rate in every damping regime) by marching to the end of contact and bisecting.
/// `clip`: no tension (contact ends when the force vanishes, Schwager & Pöschel 2007).
#[allow(dead_code)]
pub fn impact_closed_form(omega: f64, zeta: f64, clip: bool) -> (f64, f64) {
    let beta = zeta * omega;
    // Overlap and rate per unit approach speed, for every damping regime.
    let xv = |t: f64| -> (f64, f64) {
        let e = (-beta * t).exp();
        if zeta < 1.0 {
            let wd = omega * (1.0 - zeta * zeta).sqrt();
            (e * (wd * t).sin() / wd, e * ((wd * t).cos() - beta / wd * (wd * t).sin()))
        } else if zeta == 1.0 {
            (t * e, e * (1.0 - beta * t))
        } else {
            let wt = omega * (zeta * zeta - 1.0).sqrt();
            (e * (wt * t).sinh() / wt, e * ((wt * t).cosh() - beta / wt * (wt * t).sinh()))
        }
    };
    // End of contact: overlap (tension) or force (clip) returns to zero.
    let end = |t: f64| {
        let (x, v) = xv(t);
        if clip {
            omega * omega * x + 2.0 * beta * v
        } else {
            x
        }
    };
    // March to the first sign change, then bisect.
    let dt = 1e-4 / omega;
    let mut t = dt;
    while end(t) > 0.0 {
        t += dt;
        assert!(t < 1e3 / omega, "no end of contact");
    }
    let (mut lo, mut hi) = (t - dt, t);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if end(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let tc = 0.5 * (lo + hi);
    (-xv(tc).1, tc)
}
