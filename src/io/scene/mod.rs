//! Scene files: versioned TOML → validated domain objects → a `World` and its stages.
//!
//! Parsing is strict (`deny_unknown_fields`, so a typo is an error, not a silent default),
//! and every error names the file, the key, the value and what was expected.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::engine::boundary::{Segment, WallGroup, WallMotion};
use crate::engine::contact::{ContactLaw, Damping};
use crate::engine::integrate::Dashpot;
use crate::engine::math::{Rng, Vec2};
use crate::engine::particles::NewParticle;
use crate::engine::stage::{Stage, StageActions, StopWhen};
use crate::engine::world::{GuardSettings, Material, TimeStepPolicy, World};
use crate::io::format::{ChannelSettings, LogSettings};
use crate::lab::specimen::{Draw, SpecimenSpec};

/// The scene format this build reads.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: {key} = {value}: expected {expected}")]
    Invalid { file: String, key: String, value: String, expected: String },
    #[error("{file}: {key}: {message}")]
    Parse { file: String, key: String, message: String },
    #[error("{file}: TOML syntax error: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
}

mod shear;
mod specimen;
use shear::{shear_spec, RawSimpleShear};
use specimen::{specimen_spec, RawSpecimen};

// ---------------------------------------------------------------- raw (serde) layer

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawScene {
    format_version: u32,
    #[serde(default)]
    name: Option<String>,
    #[serde(default, deserialize_with = "seed_value")]
    seed: u64,
    #[serde(default)]
    gravity_m_s2: Option<[f64; 2]>,
    materials: BTreeMap<String, RawMaterial>,
    #[serde(default)]
    contact: RawContact,
    #[serde(default)]
    time_step: RawTimeStep,
    #[serde(default)]
    guard: RawGuard,
    #[serde(default)]
    particles: RawParticles,
    #[serde(default)]
    walls: BTreeMap<String, RawWallGroup>,
    #[serde(default)]
    stages: Vec<RawStage>,
    #[serde(default)]
    output: RawOutput,
    #[serde(default)]
    specimen: Option<RawSpecimen>,
    #[serde(default)]
    breakage: Option<RawBreakage>,
    #[serde(default)]
    simple_shear: Option<RawSimpleShear>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawBreakage {
    strength_1mm_pa: Option<f64>,
    size_exponent: Option<f64>,
    anisotropy_threshold: Option<f64>,
    d_min_break_m: Option<f64>,
    weibull_modulus: Option<f64>,
    check_interval_steps: Option<u64>,
    insertion: Option<String>,
    #[serde(default)]
    relaxation: RawRelaxation,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawRelaxation {
    unbalanced_force_ratio_below: Option<f64>,
    max_steps: Option<u64>,
    check_interval_steps: Option<u64>,
    growth_steps: Option<u64>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMaterial {
    density_kg_m3: f64,
    normal_stiffness_n_m: f64,
    tangential_stiffness_n_m: f64,
    friction: f64,
    damping: RawDamping,
}

#[derive(Deserialize, Debug)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
enum RawDamping {
    Constant { normal_n_s_m: f64, tangential_n_s_m: f64 },
    Ratio { normal: f64, tangential: f64 },
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawContact {
    #[serde(default)]
    allow_tension: bool,
    verlet_skin_m: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawTimeStep {
    safety_factor: Option<f64>,
    fixed_dt_s: Option<f64>,
    #[serde(default)]
    allow_beyond_limit: bool,
    dashpot: Option<String>,
    steps_per_contact: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawGuard {
    max_overlap_ratio: Option<f64>,
    energy_factor: Option<f64>,
    max_step_ratio: Option<f64>,
}

/// A seed is any u64: TOML integers stop at 2⁶³ − 1, so larger ones come as decimal strings
/// (`--seed` writes them so).
fn seed_value<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct Seed;
    impl serde::de::Visitor<'_> for Seed {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "an integer in 0 ..= {} (as a string above 2⁶³ − 1)", u64::MAX)
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<u64, E> {
            v.trim().parse().map_err(|_| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_any(Seed)
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawParticles {
    material: Option<String>,
    #[serde(default)]
    list: Vec<RawParticle>,
    file: Option<String>,
    #[serde(default)]
    lattice: Vec<RawLattice>,
    /// A specimen file saved by an earlier run (`specimen.parquet`).
    specimen: Option<String>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct RawParticle {
    x_m: f64,
    y_m: f64,
    radius_m: f64,
    #[serde(default)]
    vx_m_s: f64,
    #[serde(default)]
    vy_m_s: f64,
    #[serde(default)]
    omega_rad_s: f64,
    #[serde(default)]
    material: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawLattice {
    origin_m: [f64; 2],
    nx: u32,
    ny: u32,
    spacing_m: f64,
    radius_min_m: f64,
    radius_max_m: f64,
    #[serde(default)]
    velocity_m_s: [f64; 2],
    material: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawWallGroup {
    segments: Vec<[f64; 4]>,
    material: Option<String>,
    #[serde(default)]
    motion: RawMotion,
}

#[derive(Deserialize, Debug, Default, Clone)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawMotion {
    #[default]
    Fixed,
    Velocity {
        velocity_m_s: [f64; 2],
    },
    Free {
        axis: [f64; 2],
        mass_kg: f64,
        #[serde(default)]
        damping_n_s_m: f64,
    },
    Travel {
        direction: [f64; 2],
        distance_m: f64,
        max_speed_m_s: f64,
        max_stress_pa: Option<f64>,
        length_m: Option<f64>,
        #[serde(default = "default_gain")]
        gain: f64,
    },
    Servo {
        direction: [f64; 2],
        target_stress_pa: Option<f64>,
        target_force_n: Option<f64>,
        length_m: Option<f64>,
        #[serde(default = "default_gain")]
        gain: f64,
        max_speed_m_s: f64,
        /// A prescribed velocity across the servo direction (the top ring of a shear box).
        #[serde(default)]
        drive_velocity_m_s: [f64; 2],
    },
}

fn default_gain() -> f64 {
    0.5
}

/// The largest servo gain α a scene may ask for. At α = 1 the loop would close the force gap
/// in one step; reacting a step late, it overshoots and settles ≈ 10 % off its target (the
/// small shear consolidates to 181–220 kPa for 200 kPa), while 0.9 holds it within 1 %
/// (`tests/shear.rs`). docs/physics.md §5 recommends 0.5–0.8.
pub const MAX_SERVO_GAIN: f64 = 0.9;
const SERVO_GAIN_EXPECTED: &str =
    "a number in (0, 0.9] (the study's range: 0.5–0.8; at 1 the loop overshoots a step late)";

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawStage {
    name: String,
    max_steps: Option<u64>,
    max_time_s: Option<f64>,
    #[serde(default)]
    stop_when: RawStopWhen,
    #[serde(default = "default_check_interval")]
    check_interval_steps: u64,
    gravity_m_s2: Option<[f64; 2]>,
    friction: Option<f64>,
    #[serde(default)]
    wall_motion: BTreeMap<String, RawMotion>,
    radius_growth: Option<RawGrowth>,
    #[serde(default)]
    zero_velocities: bool,
    #[serde(default)]
    kinetic_damping: bool,
    breakage: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawGrowth {
    factor: f64,
    duration_s: f64,
}

fn default_check_interval() -> u64 {
    100
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawStopWhen {
    kinetic_energy_below_j: Option<f64>,
    unbalanced_force_ratio_below: Option<f64>,
    #[serde(default)]
    walls_arrived: bool,
    #[serde(default)]
    load_free_settles: bool,
    servo_within: Option<f64>,
    #[serde(default)]
    min_time_s: f64,
    #[serde(default)]
    required: bool,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    progress_interval_steps: Option<u64>,
    flush_interval_steps: Option<u64>,
    particles: Option<RawChannel>,
    contacts: Option<RawChannel>,
    walls: Option<RawChannel>,
    #[serde(rename = "macro")]
    macro_series: Option<RawChannel>,
    foxglove: Option<RawChannel>,
    checkpoint_interval_steps: Option<u64>,
    checkpoints_kept: Option<u64>,
    breakage: Option<bool>,
    specimen: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    interval_steps: u64,
    #[serde(default = "yes")]
    at_stage_end: bool,
}

fn yes() -> bool {
    true
}

// ---------------------------------------------------------------- validated layer

/// Output settings the engine's callers read.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSettings {
    pub progress_interval_steps: u64,
    /// What the log writes, and how often.
    pub log: LogSettings,
    /// Save the prepared specimen (`specimen.parquet`) when the scene prepares one.
    pub save_specimen: bool,
    /// Write a checkpoint every this many steps (`simulate --resume` continues from the newest).
    pub checkpoint_interval_steps: Option<u64>,
    /// How many checkpoints to keep.
    pub checkpoints_kept: usize,
}

/// A specimen this scene prepares: its spec, the draw, and where its box and stages are.
#[derive(Clone, Debug)]
pub struct SpecimenPlan {
    pub spec: SpecimenSpec,
    pub draw: Draw,
    /// Index of the box's first wall group (bottom, left, right, top follow).
    pub first_box_group: usize,
    /// The preparation stages are `stages[..stage_count]`.
    pub stage_count: usize,
}

/// A specimen file this scene starts from.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecimenSource {
    pub path: String,
    pub sha256: String,
    /// The provenance record stored in the file (JSON).
    pub provenance: String,
}

/// A validated scene, ready to build.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: String,
    /// The scene text after `--set` overrides (what the log will store verbatim).
    pub toml: String,
    pub name: String,
    pub seed: u64,
    pub world: World,
    pub stages: Vec<Stage>,
    pub output: OutputSettings,
    pub specimen: Option<SpecimenPlan>,
    pub source_specimen: Option<SpecimenSource>,
    /// The simple-shear apparatus this scene builds: what it was asked for, and where its wall
    /// groups are in `world.walls` (what its measurements read).
    pub shear: Option<crate::lab::shear::ShearBoxSpec>,
    pub shear_box: Option<crate::lab::shear::ShearBox>,
}

pub(super) struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn invalid(&self, key: &str, value: impl std::fmt::Display, expected: &str) -> SceneError {
        SceneError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
    fn positive(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, v, "a positive finite number"))
        }
    }
    fn non_negative(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, v, "a finite number ≥ 0"))
        }
    }
    fn finite(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, v, "a finite number"))
        }
    }
    fn vec(&self, key: &str, v: [f64; 2]) -> Result<Vec2, SceneError> {
        if v[0].is_finite() && v[1].is_finite() {
            Ok(Vec2::new(v[0], v[1]))
        } else {
            Err(self.invalid(key, format!("[{}, {}]", v[0], v[1]), "two finite numbers"))
        }
    }
    fn unit(&self, key: &str, v: [f64; 2]) -> Result<Vec2, SceneError> {
        self.vec(key, v)?
            .normalized()
            .ok_or_else(|| self.invalid(key, format!("[{}, {}]", v[0], v[1]), "a non-zero direction"))
    }
    fn material(&self, key: &str, name: &str, names: &[String]) -> Result<u16, SceneError> {
        names
            .iter()
            .position(|n| n == name)
            .map(|i| i as u16)
            .ok_or_else(|| self.invalid(key, format!("\"{name}\""), &format!("one of the materials {names:?}")))
    }
}

impl Scene {
    /// Reads a scene file and applies `--set key.path=value` overrides.
    pub fn from_file(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| SceneError::Io { file: file.clone(), message: e.to_string() })?;
        Scene::from_str(&text, &file, path.parent(), overrides)
    }

    /// Parses scene text; `base_dir` resolves relative particle files.
    pub fn from_str(
        text: &str,
        file: &str,
        base_dir: Option<&Path>,
        overrides: &[String],
    ) -> Result<Scene, SceneError> {
        let mut table: toml::Table = toml::from_str(text)
            .map_err(|e| SceneError::Syntax { file: file.to_string(), message: e.message().to_string() })?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let toml_text =
            if overrides.is_empty() { text.to_string() } else { toml::to_string(&table).unwrap_or_default() };
        let raw: RawScene = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            SceneError::Parse { file: file.to_string(), key: e.path().to_string(), message: e.inner().to_string() }
        })?;
        build(raw, file, base_dir, toml_text)
    }
}

/// `a.b.0.c=value`: the value is read as TOML (`1e-3`, `true`, `[0, 1]`, `"text"`), and a
/// bare word that is not TOML is taken as a string.
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), SceneError> {
    let err = |m: String| SceneError::Override { assignment: assignment.to_string(), message: m };
    let (path, raw) = assignment.split_once('=').ok_or_else(|| err("expected key.path=value".into()))?;
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(err("empty key in path".into()));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &keys, value).map_err(err);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(cur: &mut toml::Value, keys: &[&str], value: toml::Value) -> Result<(), String> {
    let (key, rest) = (keys[0], &keys[1..]);
    let child = match cur {
        toml::Value::Table(t) => {
            if rest.is_empty() {
                t.insert(key.to_string(), value);
                return Ok(());
            }
            t.entry(key.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
        }
        toml::Value::Array(a) => {
            let n = a.len();
            let i =
                key.parse::<usize>().map_err(|_| format!("`{key}` must be an index into an array of {n} entries"))?;
            let slot = a.get_mut(i).ok_or_else(|| format!("index {i} is out of range: the array has {n} entries"))?;
            if rest.is_empty() {
                *slot = value;
                return Ok(());
            }
            slot
        }
        other => return Err(format!("cannot enter `{key}`: the value there is a {}, not a table", other.type_str())),
    };
    set_path(child, rest, value)
}

fn build(raw: RawScene, file: &str, base_dir: Option<&Path>, toml_text: String) -> Result<Scene, SceneError> {
    let c = Ctx { file };
    if raw.format_version != FORMAT_VERSION {
        return Err(c.invalid(
            "format_version",
            raw.format_version,
            &format!("{FORMAT_VERSION} (the version this build reads)"),
        ));
    }

    // Materials, in name order (a BTreeMap), so indices do not depend on file layout.
    if raw.materials.is_empty() {
        return Err(c.invalid("materials", "{}", "at least one material table, e.g. [materials.grain]"));
    }
    let names: Vec<String> = raw.materials.keys().cloned().collect();
    let mut materials = Vec::new();
    for (name, m) in &raw.materials {
        let k = |f: &str| format!("materials.{name}.{f}");
        let damping = match m.damping {
            RawDamping::Constant { normal_n_s_m, tangential_n_s_m } => Damping::Constant {
                normal_n_s_m: c.non_negative(&k("damping.normal_n_s_m"), normal_n_s_m)?,
                tangential_n_s_m: c.non_negative(&k("damping.tangential_n_s_m"), tangential_n_s_m)?,
            },
            RawDamping::Ratio { normal, tangential } => Damping::Ratio {
                normal: c.non_negative(&k("damping.normal"), normal)?,
                tangential: c.non_negative(&k("damping.tangential"), tangential)?,
            },
        };
        materials.push(Material {
            name: name.clone(),
            density_kg_m3: c.positive(&k("density_kg_m3"), m.density_kg_m3)?,
            law: ContactLaw {
                normal_stiffness_n_m: c.positive(&k("normal_stiffness_n_m"), m.normal_stiffness_n_m)?,
                tangential_stiffness_n_m: c.non_negative(&k("tangential_stiffness_n_m"), m.tangential_stiffness_n_m)?,
                damping,
                friction: c.non_negative(&k("friction"), m.friction)?,
                allow_tension: raw.contact.allow_tension,
            },
        });
    }

    // Particles: explicit list, file, lattices.
    let default_material = match &raw.particles.material {
        Some(n) => c.material("particles.material", n, &names)?,
        None => 0,
    };
    let mut new_particles = Vec::new();
    // Where each run of particles came from: (first index, the key that placed them).
    let mut sources: Vec<(usize, String)> = Vec::new();
    for (i, p) in raw.particles.list.iter().enumerate() {
        sources.push((new_particles.len(), format!("particles.list[{i}]")));
        new_particles.push(particle(&c, &format!("particles.list[{i}]"), p, default_material, &names)?);
    }
    if let Some(f) = &raw.particles.file {
        let path = match base_dir {
            Some(d) if Path::new(f).is_relative() => d.join(f),
            _ => PathBuf::from(f),
        };
        sources.push((new_particles.len(), format!("particles.file (\"{}\")", path.display())));
        for p in read_particle_csv(&c, &path, default_material, &names)? {
            new_particles.push(p);
        }
    }
    let mut source_specimen = None;
    let mut specimen_box = None;
    if let Some(f) = &raw.particles.specimen {
        let path = match base_dir {
            Some(d) if Path::new(f).is_relative() => d.join(f),
            _ => PathBuf::from(f),
        };
        let loaded = crate::io::specimen_file::read(&path).map_err(|e| {
            c.invalid("particles.specimen", format!("\"{}\"", path.display()), &format!("a specimen file: {e}"))
        })?;
        sources.push((new_particles.len(), format!("particles.specimen (\"{}\")", path.display())));
        for (p, material) in &loaded.particles {
            let m = match &raw.particles.material {
                Some(_) => default_material,
                None => c.material("particles.specimen (material of the specimen)", material, &names)?,
            };
            new_particles.push(NewParticle { material: m, ..*p });
        }
        specimen_box = loaded.provenance.pointer("/spec/box_m").and_then(|b| {
            let v: Vec<f64> = b.as_array()?.iter().filter_map(serde_json::Value::as_f64).collect();
            <[f64; 4]>::try_from(v).ok()
        });
        source_specimen = Some(SpecimenSource {
            path: path.display().to_string(),
            sha256: loaded.sha256,
            provenance: loaded.provenance.to_string(),
        });
    }
    let mut ids = std::collections::HashSet::new();
    if let Some(p) = new_particles.iter().find(|p| p.id.is_some_and(|id| !ids.insert(id))) {
        return Err(c.invalid("particles.specimen", p.id.unwrap_or(0), "particle ids that appear once"));
    }
    for (i, l) in raw.particles.lattice.iter().enumerate() {
        let k = |f: &str| format!("particles.lattice[{i}].{f}");
        let origin = c.vec(&k("origin_m"), l.origin_m)?;
        let spacing = c.positive(&k("spacing_m"), l.spacing_m)?;
        let rmin = c.positive(&k("radius_min_m"), l.radius_min_m)?;
        let rmax = c.positive(&k("radius_max_m"), l.radius_max_m)?;
        if rmax < rmin {
            return Err(c.invalid(&k("radius_max_m"), rmax, &format!("≥ radius_min_m = {rmin}")));
        }
        if 2.0 * rmax > spacing {
            return Err(c.invalid(&k("spacing_m"), spacing, &format!("≥ 2 × radius_max_m = {}", 2.0 * rmax)));
        }
        let v = c.vec(&k("velocity_m_s"), l.velocity_m_s)?;
        let material = match &l.material {
            Some(n) => c.material(&k("material"), n, &names)?,
            None => default_material,
        };
        let count = u64::from(l.nx) * u64::from(l.ny);
        check_particle_budget(&c, &k("nx"), format!("{} (× ny = {} → {count} discs)", l.nx, l.ny), count)?;
        sources.push((new_particles.len(), format!("particles.lattice[{i}]")));
        // One random stream per lattice, so adding a lattice never changes another's radii.
        let mut rng = Rng::stream(raw.seed, 0x1A77_1CE0 + i as u64);
        for row in 0..l.ny {
            for col in 0..l.nx {
                let x = origin + Vec2::new(col as f64 * spacing, row as f64 * spacing);
                let r = if rmax > rmin { rng.range(rmin, rmax) } else { rmin };
                new_particles.push(NewParticle { v, material, ..NewParticle::at(x, r) });
            }
        }
    }

    // Walls.
    let mut walls = crate::engine::boundary::Walls::default();
    for (name, g) in &raw.walls {
        let k = |f: &str| format!("walls.{name}.{f}");
        if g.segments.is_empty() {
            return Err(c.invalid(&k("segments"), "[]", "at least one segment [x0, y0, x1, y1]"));
        }
        let gi = walls.groups.len() as u16;
        let mut length = 0.0;
        for (s, seg) in g.segments.iter().enumerate() {
            let key = k(&format!("segments[{s}]"));
            let a = c.vec(&key, [seg[0], seg[1]])?;
            let b = c.vec(&key, [seg[2], seg[3]])?;
            if (b - a).norm() == 0.0 {
                return Err(c.invalid(&key, format!("{seg:?}"), "a segment of non-zero length"));
            }
            length += (b - a).norm();
            walls.segments.push(Segment { a, b, group: gi });
        }
        let material = match &g.material {
            Some(n) => c.material(&k("material"), n, &names)?,
            None => default_material,
        };
        let motion = motion(&c, &k("motion"), &g.motion, length)?;
        walls.groups.push(WallGroup::new(name, motion, material));
    }

    // A specimen drawn from a grading: particles, its box and its preparation stages.
    let mut stages = Vec::new();
    let specimen = match &raw.specimen {
        None => None,
        Some(s) => {
            if !new_particles.is_empty() {
                return Err(c.invalid(
                    "specimen",
                    "(with particles.list / file / lattice / specimen)",
                    "one source of particles: a [specimen] draws its own",
                ));
            }
            if let Some(name) = raw.walls.keys().find(|n| crate::lab::specimen::BOX_GROUPS.contains(&n.as_str())) {
                return Err(c.invalid(
                    &format!("walls.{name}"),
                    format!("\"{name}\""),
                    "a name other than the specimen box's groups box_bottom, box_left, box_right, box_top",
                ));
            }
            let spec = specimen_spec(&c, s, &raw.materials, &names, default_material)?;
            let layout = crate::lab::specimen::layout(&spec, raw.seed).map_err(|e| {
                let key = match spec.compaction {
                    crate::lab::specimen::Compaction::RadiusGrowth { .. } => {
                        "specimen.compaction.initial_radius_factor"
                    }
                    crate::lab::specimen::Compaction::WallServo { .. } => "specimen.compaction.initial_height_factor",
                };
                c.invalid(
                    key,
                    match spec.compaction {
                        crate::lab::specimen::Compaction::RadiusGrowth { initial_radius_factor, .. } => {
                            initial_radius_factor
                        }
                        crate::lab::specimen::Compaction::WallServo { initial_height_factor, .. } => {
                            initial_height_factor
                        }
                    },
                    &format!(
                        "a looser placement: disc {} of {} (D = {:.3e} m) found no free place in {} attempts at solid \
                         fraction {:.3} (or raise specimen.placement_attempts)",
                        e.index + 1,
                        e.count,
                        2.0 * e.radius_m,
                        e.attempts,
                        e.solid_fraction
                    ),
                )
            })?;
            sources.push((new_particles.len(), "specimen".to_string()));
            let first_box_group = crate::lab::specimen::add_box(&mut walls, &layout, spec.material);
            stages = crate::lab::specimen::stages(&spec, &layout, first_box_group + 3);
            new_particles.extend(layout.particles.iter().copied());
            Some(SpecimenPlan { stage_count: stages.len(), spec, draw: layout.draw, first_box_group })
        }
    };

    // The simple-shear apparatus around a prepared specimen: its walls and its two stages.
    let shear = match &raw.simple_shear {
        None => None,
        Some(s) => {
            if raw.specimen.is_some() {
                return Err(c.invalid(
                    "simple_shear",
                    "(with [specimen])",
                    "a scene that starts from a prepared specimen (particles.specimen = \"…/specimen.parquet\"); \
                     prepare it with its own scene first",
                ));
            }
            if let Some(name) = raw.walls.keys().next() {
                return Err(c.invalid(
                    &format!("walls.{name}"),
                    "(a wall group)",
                    "no [walls] with [simple_shear]: the apparatus is the scene's walls",
                ));
            }
            let material = match s.material() {
                Some(n) => c.material("simple_shear.material", n, &names)?,
                None => default_material,
            };
            let centres: Vec<(Vec2, f64)> = new_particles.iter().map(|p| (p.x, p.radius_m)).collect();
            let frictions: Vec<f64> = materials.iter().map(|m| m.law.friction).collect();
            let spec = shear_spec(&c, s, material, &frictions, specimen_box, &centres)?;
            let sb = crate::lab::shear::add_apparatus(&mut walls, &spec);
            stages = crate::lab::shear::stages(&spec, sb.cap, raw.breakage.is_some());
            Some((spec, sb))
        }
    };

    // Stages.
    if raw.stages.is_empty() && specimen.is_none() && shear.is_none() {
        return Err(c.invalid("stages", "[]", "at least one [[stages]] table"));
    }
    for (i, s) in raw.stages.iter().enumerate() {
        let k = |f: &str| format!("stages[{i}].{f}");
        if s.max_steps.is_none() && s.max_time_s.is_none() {
            return Err(c.invalid(&k("max_time_s"), "(missing)", "max_time_s or max_steps, so the stage ends"));
        }
        if let Some(t) = s.max_time_s {
            c.positive(&k("max_time_s"), t)?;
        }
        let mut wall_motions = Vec::new();
        for (g, m) in &s.wall_motion {
            let key = k(&format!("wall_motion.{g}"));
            let gi = walls.group_index(g).ok_or_else(|| {
                c.invalid(
                    &key,
                    format!("\"{g}\""),
                    &format!("a wall group, one of {:?}", raw.walls.keys().collect::<Vec<_>>()),
                )
            })?;
            let length: f64 =
                walls.segments.iter().filter(|seg| seg.group as usize == gi).map(|seg| (seg.b - seg.a).norm()).sum();
            wall_motions.push((gi, motion(&c, &key, m, length)?));
        }
        let sw = &s.stop_when;
        stages.push(Stage {
            name: s.name.clone(),
            max_steps: s.max_steps,
            max_time_s: s.max_time_s,
            stop_when: StopWhen {
                kinetic_energy_below_j: sw
                    .kinetic_energy_below_j
                    .map(|v| c.positive(&k("stop_when.kinetic_energy_below_j"), v))
                    .transpose()?,
                unbalanced_force_ratio_below: sw
                    .unbalanced_force_ratio_below
                    .map(|v| c.positive(&k("stop_when.unbalanced_force_ratio_below"), v))
                    .transpose()?,
                walls_arrived: sw.walls_arrived,
                load_free_settles: sw.load_free_settles,
                servo_within: sw.servo_within.map(|v| c.positive(&k("stop_when.servo_within"), v)).transpose()?,
                min_time_s: c.non_negative(&k("stop_when.min_time_s"), sw.min_time_s)?,
                required: sw.required,
            },
            check_interval_steps: s.check_interval_steps.max(1),
            actions: StageActions {
                gravity_m_s2: s.gravity_m_s2.map(|g| c.vec(&k("gravity_m_s2"), g)).transpose()?,
                friction: s.friction.map(|f| c.non_negative(&k("friction"), f)).transpose()?,
                wall_motions,
                zero_velocities: s.zero_velocities,
                breakage: s.breakage,
                kinetic_damping: s.kinetic_damping,
                mark_loading_start: false,
                radius_growth: match &s.radius_growth {
                    None => None,
                    Some(g) => Some((
                        c.positive(&k("radius_growth.factor"), g.factor)?,
                        c.positive(&k("radius_growth.duration_s"), g.duration_s)?,
                    )),
                },
            },
        });
    }

    // Numerics.
    let min_radius = new_particles.iter().map(|p| p.radius_m).fold(f64::INFINITY, f64::min);
    let skin = match raw.contact.verlet_skin_m {
        Some(s) => c.positive("contact.verlet_skin_m", s)?,
        // A quarter of the smallest radius: the accuracy benchmark's cheapest skin (the Verlet
        // bound is exact, so the skin changes only the cost).
        None if min_radius.is_finite() => 0.25 * min_radius,
        None => 1e-3,
    };
    let mut time_step = TimeStepPolicy { allow_beyond_limit: raw.time_step.allow_beyond_limit, ..Default::default() };
    if let Some(f) = raw.time_step.safety_factor {
        let max = if time_step.allow_beyond_limit { 10.0 } else { 1.0 };
        if !(f > 0.0 && f <= max) {
            let expected = if time_step.allow_beyond_limit {
                "a number in (0, 10]"
            } else {
                "a number in (0, 1] (beyond 1 only with time_step.allow_beyond_limit = true)"
            };
            return Err(c.invalid("time_step.safety_factor", f, expected));
        }
        time_step.safety_factor = f;
    }
    time_step.fixed_dt_s = raw.time_step.fixed_dt_s.map(|d| c.positive("time_step.fixed_dt_s", d)).transpose()?;
    if let Some(n) = raw.time_step.steps_per_contact {
        if !(n == 0.0 || (1.0..=1e6).contains(&n)) {
            return Err(c.invalid(
                "time_step.steps_per_contact",
                n,
                "0 (Δt from stability alone) or a number of steps per contact in [1, 1e6]",
            ));
        }
        time_step.steps_per_contact = n;
    }
    time_step.dashpot = match raw.time_step.dashpot.as_deref() {
        None => Dashpot::default(),
        Some("explicit") => Dashpot::Explicit,
        Some("semi_implicit") => Dashpot::SemiImplicit,
        Some(other) => {
            return Err(c.invalid("time_step.dashpot", format!("{other:?}"), "\"explicit\" or \"semi_implicit\""))
        }
    };
    let mut guard = GuardSettings::default();
    if let Some(r) = raw.guard.max_overlap_ratio {
        guard.max_overlap_ratio = c.positive("guard.max_overlap_ratio", r)?;
    }
    if let Some(e) = raw.guard.energy_factor {
        if !(e.is_finite() && e >= 1.0) {
            return Err(c.invalid("guard.energy_factor", e, "a number ≥ 1"));
        }
        guard.energy_factor = e;
    }
    if let Some(r) = raw.guard.max_step_ratio {
        guard.max_step_ratio = c.positive("guard.max_step_ratio", r)?;
    }
    let source_of = |k: usize| {
        let at = sources.partition_point(|(first, _)| *first <= k).saturating_sub(1);
        let (first, key) = sources.get(at).map_or((0, "particles"), |(f, key)| (*f, key.as_str()));
        if key.starts_with("particles.list[") {
            key.to_string()
        } else {
            format!("{key}, its particle {}", k - first)
        }
    };
    check_domain(&c, &new_particles, &walls, min_radius, &source_of)?;
    check_initial_overlaps(&c, &new_particles, &walls, guard.max_overlap_ratio, &source_of)?;

    let breakage = raw.breakage.as_ref().map(|b| breakage_settings(&c, b, raw.seed)).transpose()?;
    let mut world = World::new(materials, skin);
    world.breakage = breakage;
    world.gravity_m_s2 = match raw.gravity_m_s2 {
        Some(g) => c.vec("gravity_m_s2", g)?,
        None => Vec2::ZERO,
    };
    world.time_step = time_step;
    world.guard = guard;
    world.walls = walls;
    let (shear, mut shear_box) = shear.unzip();
    for p in new_particles {
        world.add_particle(p);
    }
    if let Some(sb) = shear_box.as_mut() {
        // From the particles' own masses, as every later B_r: the same sum, so an unbroken
        // specimen's B_r is exactly 0.
        let p = &world.particles;
        let diameters: Vec<f64> = p.radius_m.iter().map(|r| 2.0 * r).collect();
        sb.initial_breakage_potential = crate::lab::psd::hardin_potential_of(&diameters, &p.mass_kg);
    }
    world
        .refresh_time_step()
        .map_err(|e| c.invalid("time_step.fixed_dt_s", raw.time_step.fixed_dt_s.unwrap_or(0.0), &e.to_string()))?;

    Ok(Scene {
        file: file.to_string(),
        toml: toml_text,
        name: raw.name.unwrap_or_else(|| {
            Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        }),
        seed: raw.seed,
        world,
        stages,
        output: output_settings(&c, &raw.output, specimen.is_some())?,
        specimen,
        source_specimen,
        shear,
        shear_box,
    })
}

/// The engine holds about this much per particle (tests/engine_memory.rs keeps it under it).
const BYTES_PER_PARTICLE: u64 = 1024;

/// Memory this machine can give a run now: Linux's `MemAvailable`, else a fixed 16 GiB.
fn available_memory_bytes() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
            line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kib| kib * 1024)
        })
        .unwrap_or(16 << 30)
}

/// Refuses a request for more particles than this machine's memory holds, before any is made.
pub(super) fn check_particle_budget(c: &Ctx, key: &str, value: String, count: u64) -> Result<(), SceneError> {
    let available = available_memory_bytes();
    if count.saturating_mul(BYTES_PER_PARTICLE) > available {
        return Err(c.invalid(
            key,
            value,
            &format!(
                "at most {} discs: the engine holds ≈ 1 KiB per disc and this machine has {:.1} GiB available",
                available / BYTES_PER_PARTICLE,
                available as f64 / f64::from(1u32 << 30)
            ),
        ));
    }
    Ok(())
}

fn check_domain(
    c: &Ctx,
    particles: &[NewParticle],
    walls: &crate::engine::boundary::Walls,
    min_radius: f64,
    source_of: &dyn Fn(usize) -> String,
) -> Result<(), SceneError> {
    if !min_radius.is_finite() {
        return Ok(());
    }
    let bound = crate::engine::world::DOMAIN_RADII * min_radius;
    let expected = format!(
        "coordinates within ±{bound:.3e} m ({:e} × the smallest radius {min_radius:.3e} m), where \
         positions still resolve the contacts: move the scene nearer the origin",
        crate::engine::world::DOMAIN_RADII
    );
    if let Some(k) = particles.iter().position(|p| p.x.x.abs() > bound || p.x.y.abs() > bound) {
        let p = &particles[k];
        return Err(c.invalid(&source_of(k), format!("a disc at ({:.4e}, {:.4e}) m", p.x.x, p.x.y), &expected));
    }
    if let Some(s) = walls.segments.iter().find(|s| [s.a.x, s.a.y, s.b.x, s.b.y].iter().any(|v| v.abs() > bound)) {
        let name = &walls.groups[s.group as usize].name;
        let seg = format!("[{:.4e}, {:.4e}, {:.4e}, {:.4e}]", s.a.x, s.a.y, s.b.x, s.b.y);
        return Err(c.invalid(&format!("walls.{name}.segments"), seg, &expected));
    }
    Ok(())
}

/// Discs placed (nearly) on top of each other, or centred on a wall, would fail at step 0 as a
/// "numerical instability": it is the input, so it is refused here, naming both.
fn check_initial_overlaps(
    c: &Ctx,
    particles: &[NewParticle],
    walls: &crate::engine::boundary::Walls,
    max_ratio: f64,
    source_of: &dyn Fn(usize) -> String,
) -> Result<(), SceneError> {
    let x: Vec<Vec2> = particles.iter().map(|p| p.x).collect();
    let r: Vec<f64> = particles.iter().map(|p| p.radius_m).collect();
    let (mut grid, mut pairs) = (crate::engine::neighbor::Grid::default(), Vec::new());
    crate::engine::neighbor::candidate_pairs(&x, &r, 0.0, &mut grid, &mut pairs);
    for &(i, j) in &pairs {
        let (i, j) = (i as usize, j as usize);
        let ratio = (r[i] + r[j] - (x[j] - x[i]).norm()) / r[i].min(r[j]);
        if ratio > max_ratio {
            return Err(c.invalid(
                &source_of(j),
                format!("a disc at ({:.4e}, {:.4e}) m of radius {:.3e} m", x[j].x, x[j].y, r[j]),
                &format!(
                    "a place clear of {} (at ({:.4e}, {:.4e}) m, radius {:.3e} m): they overlap {:.0} % of the \
                     smaller radius at the start, more than guard.max_overlap_ratio = {max_ratio}",
                    source_of(i),
                    x[i].x,
                    x[i].y,
                    r[i],
                    100.0 * ratio
                ),
            ));
        }
    }
    crate::engine::neighbor::wall_candidates(&x, &r, walls, 0.0, &mut pairs);
    for &(k, s) in &pairs {
        let (k, seg) = (k as usize, &walls.segments[s as usize]);
        let ratio = (r[k] - crate::engine::geometry::segment_distance(x[k], seg.a, seg.b)) / r[k];
        if ratio > max_ratio {
            return Err(c.invalid(
                &source_of(k),
                format!("a disc at ({:.4e}, {:.4e}) m of radius {:.3e} m", x[k].x, x[k].y, r[k]),
                &format!(
                    "a place clear of wall `{}`: it overlaps the wall by {:.0} % of its radius at the start, more \
                     than guard.max_overlap_ratio = {max_ratio}",
                    walls.groups[seg.group as usize].name,
                    100.0 * ratio
                ),
            ));
        }
    }
    Ok(())
}

fn output_settings(c: &Ctx, o: &RawOutput, prepares_specimen: bool) -> Result<OutputSettings, SceneError> {
    if o.specimen == Some(true) && !prepares_specimen {
        return Err(c.invalid("output.specimen", true, "a scene with a [specimen] table to prepare"));
    }
    let channel = |name: &str, ch: &Option<RawChannel>| -> Result<Option<ChannelSettings>, SceneError> {
        match ch {
            None => Ok(None),
            Some(r) if r.interval_steps == 0 => Err(c.invalid(
                &format!("output.{name}.interval_steps"),
                0,
                "a whole number of steps ≥ 1 (leave the table out to turn the channel off)",
            )),
            Some(r) => Ok(Some(ChannelSettings { interval_steps: r.interval_steps, at_stage_end: r.at_stage_end })),
        }
    };
    let positive = |key: &str, v: Option<u64>, default: u64| match v {
        Some(0) => Err(c.invalid(key, 0, "a whole number of steps ≥ 1")),
        Some(n) => Ok(n),
        None => Ok(default),
    };
    Ok(OutputSettings {
        progress_interval_steps: positive("output.progress_interval_steps", o.progress_interval_steps, 1000)?,
        log: LogSettings {
            particles: channel("particles", &o.particles)?,
            contacts: channel("contacts", &o.contacts)?,
            walls: channel("walls", &o.walls)?,
            macro_series: channel("macro", &o.macro_series)?,
            foxglove: channel("foxglove", &o.foxglove)?,
            breakage: o.breakage.unwrap_or(true),
            flush_interval_steps: positive("output.flush_interval_steps", o.flush_interval_steps, 10_000)?,
        },
        save_specimen: o.specimen.unwrap_or(prepares_specimen),
        checkpoint_interval_steps: match o.checkpoint_interval_steps {
            None => None,
            Some(n) => Some(positive("output.checkpoint_interval_steps", Some(n), 1)?),
        },
        checkpoints_kept: match o.checkpoints_kept {
            Some(n) if n < 2 => {
                return Err(c.invalid("output.checkpoints_kept", n, "at least 2 (one may be cut by a kill)"))
            }
            Some(n) => n as usize,
            None => 2,
        },
    })
}

fn particle(
    c: &Ctx,
    key: &str,
    p: &RawParticle,
    default_material: u16,
    names: &[String],
) -> Result<NewParticle, SceneError> {
    let x = Vec2::new(c.finite(&format!("{key}.x_m"), p.x_m)?, c.finite(&format!("{key}.y_m"), p.y_m)?);
    let r = c.positive(&format!("{key}.radius_m"), p.radius_m)?;
    let v = Vec2::new(c.finite(&format!("{key}.vx_m_s"), p.vx_m_s)?, c.finite(&format!("{key}.vy_m_s"), p.vy_m_s)?);
    let omega = c.finite(&format!("{key}.omega_rad_s"), p.omega_rad_s)?;
    let material = match &p.material {
        Some(n) => c.material(&format!("{key}.material"), n, names)?,
        None => default_material,
    };
    Ok(NewParticle { v, omega, material, ..NewParticle::at(x, r) })
}

/// `[breakage]` → `BreakageSettings`; defaults are the study's (docs/physics.md §1, §4).
fn breakage_settings(
    c: &Ctx,
    b: &RawBreakage,
    seed: u64,
) -> Result<crate::engine::criterion::BreakageSettings, SceneError> {
    let d = crate::engine::criterion::BreakageSettings::study(seed);
    let whole = |key: &str, v: Option<u64>, default: u64| match v {
        Some(0) => Err(c.invalid(key, 0, "a whole number ≥ 1")),
        Some(n) => Ok(n),
        None => Ok(default),
    };
    let threshold = b.anisotropy_threshold.unwrap_or(d.anisotropy_threshold);
    if !(threshold.is_finite() && (0.0..1.0).contains(&threshold)) {
        return Err(c.invalid(
            "breakage.anisotropy_threshold",
            threshold,
            "a number in [0, 1) (A_f lies in [1/18, 1])",
        ));
    }
    use crate::engine::criterion::Insertion;
    let insertion = match b.insertion.as_deref() {
        None => d.insertion,
        Some(name) => [Insertion::Enlarged, Insertion::Inscribed, Insertion::Growing]
            .into_iter()
            .find(|i| i.as_str() == name)
            .ok_or_else(|| {
                c.invalid("breakage.insertion", format!("{name:?}"), "\"enlarged\", \"inscribed\" or \"growing\"")
            })?,
    };
    let r = &b.relaxation;
    Ok(crate::engine::criterion::BreakageSettings {
        strength_1mm_pa: c.positive("breakage.strength_1mm_pa", b.strength_1mm_pa.unwrap_or(d.strength_1mm_pa))?,
        size_exponent: c.finite("breakage.size_exponent", b.size_exponent.unwrap_or(d.size_exponent))?,
        anisotropy_threshold: threshold,
        d_min_break_m: c.non_negative("breakage.d_min_break_m", b.d_min_break_m.unwrap_or(d.d_min_break_m))?,
        weibull_modulus: b.weibull_modulus.map(|m| c.positive("breakage.weibull_modulus", m)).transpose()?,
        seed,
        check_interval_steps: whole("breakage.check_interval_steps", b.check_interval_steps, d.check_interval_steps)?,
        relaxation_unbalanced_force_ratio_below: c.positive(
            "breakage.relaxation.unbalanced_force_ratio_below",
            r.unbalanced_force_ratio_below.unwrap_or(d.relaxation_unbalanced_force_ratio_below),
        )?,
        relaxation_max_steps: whole("breakage.relaxation.max_steps", r.max_steps, d.relaxation_max_steps)?,
        relaxation_check_interval_steps: whole(
            "breakage.relaxation.check_interval_steps",
            r.check_interval_steps,
            d.relaxation_check_interval_steps,
        )?,
        insertion,
        growth_steps: whole("breakage.relaxation.growth_steps", r.growth_steps, d.growth_steps)?,
    })
}

/// A CSV with a header: `x_m,y_m,radius_m` and optionally `vx_m_s,vy_m_s,omega_rad_s,material`.
fn read_particle_csv(
    c: &Ctx,
    path: &Path,
    default_material: u16,
    names: &[String],
) -> Result<Vec<NewParticle>, SceneError> {
    let shown = path.display().to_string();
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| c.invalid("particles.file", format!("\"{shown}\""), &format!("a readable CSV file ({e})")))?;
    let mut out = Vec::new();
    for (row, rec) in reader.deserialize::<RawParticle>().enumerate() {
        let rec = rec.map_err(|e| {
            c.invalid(
                "particles.file",
                format!("\"{shown}\" row {}", row + 2),
                &format!("columns x_m,y_m,radius_m[,vx_m_s,vy_m_s,omega_rad_s,material] ({e})"),
            )
        })?;
        out.push(particle(c, &format!("particles.file \"{shown}\" row {}", row + 2), &rec, default_material, names)?);
    }
    Ok(out)
}

fn motion(c: &Ctx, key: &str, m: &RawMotion, group_length_m: f64) -> Result<WallMotion, SceneError> {
    Ok(match *m {
        RawMotion::Fixed => WallMotion::Fixed,
        RawMotion::Velocity { velocity_m_s } => {
            WallMotion::Velocity { velocity_m_s: c.vec(&format!("{key}.velocity_m_s"), velocity_m_s)? }
        }
        RawMotion::Free { axis, mass_kg, damping_n_s_m } => WallMotion::Free {
            axis: c.unit(&format!("{key}.axis"), axis)?,
            mass_kg: c.positive(&format!("{key}.mass_kg"), mass_kg)?,
            damping_n_s_m: c.non_negative(&format!("{key}.damping_n_s_m"), damping_n_s_m)?,
        },
        RawMotion::Travel { direction, distance_m, max_speed_m_s, max_stress_pa, length_m, gain } => {
            if !(gain > 0.0 && gain <= MAX_SERVO_GAIN) {
                return Err(c.invalid(&format!("{key}.gain"), gain, SERVO_GAIN_EXPECTED));
            }
            let length = match length_m {
                Some(l) => c.positive(&format!("{key}.length_m"), l)?,
                None => group_length_m,
            };
            WallMotion::Travel {
                direction: c.unit(&format!("{key}.direction"), direction)?,
                distance_m: c.non_negative(&format!("{key}.distance_m"), distance_m)?,
                target_m: f64::NAN,
                max_speed_m_s: c.positive(&format!("{key}.max_speed_m_s"), max_speed_m_s)?,
                max_force_n: max_stress_pa
                    .map(|s| {
                        c.positive(&format!("{key}.max_stress_pa"), s)
                            .map(|s| s * length * crate::engine::math::THICKNESS_M)
                    })
                    .transpose()?,
                gain,
            }
        }
        RawMotion::Servo {
            direction,
            target_stress_pa,
            target_force_n,
            length_m,
            gain,
            max_speed_m_s,
            drive_velocity_m_s,
        } => {
            let target_force_n = match (target_stress_pa, target_force_n) {
                (Some(s), None) => {
                    let l = match length_m {
                        Some(l) => c.positive(&format!("{key}.length_m"), l)?,
                        None => group_length_m,
                    };
                    c.positive(&format!("{key}.target_stress_pa"), s)? * l * crate::engine::math::THICKNESS_M
                }
                (None, Some(f)) => c.positive(&format!("{key}.target_force_n"), f)?,
                (Some(_), Some(f)) => {
                    return Err(c.invalid(
                        &format!("{key}.target_force_n"),
                        f,
                        "either target_stress_pa or target_force_n, not both",
                    ))
                }
                (None, None) => {
                    return Err(c.invalid(
                        &format!("{key}.target_stress_pa"),
                        "(missing)",
                        "target_stress_pa or target_force_n",
                    ))
                }
            };
            if !(gain > 0.0 && gain <= MAX_SERVO_GAIN) {
                return Err(c.invalid(&format!("{key}.gain"), gain, SERVO_GAIN_EXPECTED));
            }
            let direction = c.unit(&format!("{key}.direction"), direction)?;
            let drive_m_s = c.vec(&format!("{key}.drive_velocity_m_s"), drive_velocity_m_s)?;
            if drive_m_s.dot(direction).abs() > 1e-12 * drive_m_s.norm() {
                return Err(c.invalid(
                    &format!("{key}.drive_velocity_m_s"),
                    format!("{drive_velocity_m_s:?}"),
                    "a velocity across the servo direction (their dot product 0)",
                ));
            }
            WallMotion::Servo {
                direction,
                target_force_n,
                gain,
                max_speed_m_s: c.positive(&format!("{key}.max_speed_m_s"), max_speed_m_s)?,
                drive_m_s,
            }
        }
    })
}
