//! Scene files: versioned TOML → validated domain objects → a `World` and its stages.
//!
//! Parsing is strict (`deny_unknown_fields`, so a typo is an error, not a silent default),
//! and every error names the file, the key, the value and what was expected. `build` is the
//! recipe; each of its steps reads its tables in its module: the serde layer (`raw`),
//! `materials`, `particles`, `walls`, the apparatus (`specimen`, `shear`), `stages`,
//! `numerics`, `checks`, `breakage` and `output`. The steps run in a fixed order, which is the
//! order of the errors a scene with several gets.

use std::path::Path;

use crate::engine::math::Vec2;
use crate::engine::stage::Stage;
use crate::engine::world::World;
use crate::io::format::LogSettings;
use crate::lab::specimen::{Draw, SpecimenSpec};

mod breakage;
mod checks;
mod materials;
mod numerics;
mod output;
mod overrides;
mod particles;
mod raw;
mod shear;
mod specimen;
mod stages;
mod state;
mod walls;

use raw::RawScene;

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

/// The largest servo gain α a scene may ask for. At α = 1 the loop would close the force gap
/// in one step; reacting a step late, it overshoots and settles ≈ 10 % off its target (the
/// small shear consolidates to 181–220 kPa for 200 kPa), while 0.9 holds it within 1 %
/// (`tests/shear.rs`). docs/physics.md §5 recommends 0.5–0.8.
pub const MAX_SERVO_GAIN: f64 = 0.9;
const SERVO_GAIN_EXPECTED: &str =
    "a number in (0, 0.9] (the study's range: 0.5–0.8; at 1 the loop overshoots a step late)";

/// Output settings the engine's callers read.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSettings {
    pub progress_interval_steps: u64,
    /// What the log writes, and how often.
    pub log: LogSettings,
    /// Save the prepared specimen (`specimen.parquet`) when the scene prepares one.
    pub save_specimen: bool,
    /// Save the state at every stage's end (`RUN_DIR/states/`, `io::state_file`).
    pub save_states: bool,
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
    /// The state file the scene starts from (`particles.state`; its provenance as JSON).
    pub source_state: Option<SpecimenSource>,
    /// The simple-shear apparatus this scene builds: what it was asked for, and where its wall
    /// groups are in `world.walls` (what its measurements read).
    pub shear: Option<crate::lab::shear::ShearBoxSpec>,
    pub shear_box: Option<crate::lab::shear::ShearBox>,
}

/// The materials' names, in index order, and the index a disc or wall without a `material`
/// of its own takes.
pub(super) struct MaterialNames {
    names: Vec<String>,
    default: u16,
}

/// What every validation step reads: the file the errors name.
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
    /// The material `name` given at `key`, or the default without one.
    fn material_or(&self, key: &str, name: &Option<String>, m: &MaterialNames) -> Result<u16, SceneError> {
        match name {
            Some(n) => self.material(key, n, &m.names),
            None => Ok(m.default),
        }
    }
    /// A servo's gain α (`MAX_SERVO_GAIN`).
    fn gain(&self, key: &str, gain: f64) -> Result<f64, SceneError> {
        if gain > 0.0 && gain <= MAX_SERVO_GAIN {
            Ok(gain)
        } else {
            Err(self.invalid(key, gain, SERVO_GAIN_EXPECTED))
        }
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
            overrides::apply_override(&mut table, o)?;
        }
        let toml_text =
            if overrides.is_empty() { text.to_string() } else { toml::to_string(&table).unwrap_or_default() };
        let raw: RawScene = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            SceneError::Parse { file: file.to_string(), key: e.path().to_string(), message: e.inner().to_string() }
        })?;
        build(raw, file, base_dir, toml_text)
    }
}

/// The recipe: each step validates its tables and hands on what it made.
fn build(raw: RawScene, file: &str, base_dir: Option<&Path>, toml_text: String) -> Result<Scene, SceneError> {
    let c = Ctx { file };
    if raw.format_version != FORMAT_VERSION {
        return Err(c.invalid(
            "format_version",
            raw.format_version,
            &format!("{FORMAT_VERSION} (the version this build reads)"),
        ));
    }
    if let Some(f) = &raw.particles.state {
        let materials = match raw.materials.is_empty() {
            true => None,
            false => Some(materials::materials(&c, &raw.materials, raw.contact.allow_tension)?),
        };
        return from_state(&c, &raw, state::load(&c, &raw, f, base_dir)?, materials, toml_text);
    }
    let materials = materials::materials(&c, &raw.materials, raw.contact.allow_tension)?;
    let names = materials::names(&c, &raw.materials, &raw.particles)?;
    let mut placed = particles::given(&c, &raw.particles, raw.seed, base_dir, &names)?;
    let mut walls = walls::walls(&c, &raw.walls, &names)?;

    // An apparatus adds its wall groups and its stages, which the scene's own follow: a
    // specimen to draw from a grading, or the simple-shear box around a prepared one.
    let mut stages = Vec::new();
    let specimen = match &raw.specimen {
        None => None,
        Some(s) => {
            let (plan, preparation) = specimen::prepare(&c, &raw, s, &names, &mut placed, &mut walls)?;
            stages.extend(preparation);
            Some(plan)
        }
    };
    let frictions: Vec<f64> = materials.iter().map(|m| m.law.friction).collect();
    let shear = match &raw.simple_shear {
        None => None,
        Some(s) => {
            let (spec, sb, shearing) = shear::apparatus(&c, &raw, s, &names, &frictions, &placed, &mut walls)?;
            stages.extend(shearing);
            Some((spec, sb))
        }
    };
    if raw.stages.is_empty() && specimen.is_none() && shear.is_none() {
        return Err(c.invalid("stages", "[]", "at least one [[stages]] table"));
    }
    stages.extend(stages::stages(&c, &raw.stages, &walls)?);

    let min_radius = placed.particles.iter().map(|p| p.radius_m).fold(f64::INFINITY, f64::min);
    let skin = numerics::verlet_skin(&c, raw.contact.verlet_skin_m, min_radius)?;
    let time_step = numerics::time_step(&c, &raw.time_step)?;
    let guard = numerics::guard(&c, &raw.guard)?;
    checks::domain(&c, &placed.particles, &walls, min_radius, &placed.sources)?;
    checks::initial_overlaps(&c, &placed.particles, &walls, guard.max_overlap_ratio, &placed.sources)?;

    let mut world = World::new(materials, skin);
    settings(&c, &raw, &mut world, time_step, guard)?;
    let (shear, mut shear_box) = shear.unzip();
    world.walls = walls;
    // In order: each takes the next id, or keeps its own.
    for p in placed.particles {
        world.add_particle(p);
    }
    if let Some(sb) = shear_box.as_mut() {
        shear::set_initial_breakage_potential(sb, &world.particles);
    }
    refresh_time_step(&c, &raw, &mut world)?;

    Ok(Scene {
        file: file.to_string(),
        toml: toml_text,
        name: scene_name(&raw, file),
        seed: raw.seed,
        world,
        stages,
        output: output::settings(&c, &raw.output, specimen.is_some())?,
        specimen,
        source_specimen: placed.source_specimen,
        source_state: None,
        shear,
        shear_box,
    })
}

/// The scene's own settings of the world: breakage, gravity, numerics.
fn settings(
    c: &Ctx,
    raw: &RawScene,
    world: &mut World,
    time_step: crate::engine::world::TimeStepPolicy,
    guard: crate::engine::world::GuardSettings,
) -> Result<(), SceneError> {
    world.breakage = raw.breakage.as_ref().map(|b| breakage::settings(c, b, raw.seed)).transpose()?;
    world.gravity_m_s2 = match raw.gravity_m_s2 {
        Some(g) => c.vec("gravity_m_s2", g)?,
        None => Vec2::ZERO,
    };
    world.time_step = time_step;
    world.guard = guard;
    Ok(())
}

fn refresh_time_step(c: &Ctx, raw: &RawScene, world: &mut World) -> Result<(), SceneError> {
    world
        .refresh_time_step()
        .map_err(|e| c.invalid("time_step.fixed_dt_s", raw.time_step.fixed_dt_s.unwrap_or(0.0), &e.to_string()))
}

/// A scene that starts from a state (`particles.state`, module `state`): the state's world
/// with the scene's materials and settings, and the scene's stages over the state's walls.
fn from_state(
    c: &Ctx,
    raw: &RawScene,
    from: state::FromState,
    materials: Option<Vec<crate::engine::world::Material>>,
    toml_text: String,
) -> Result<Scene, SceneError> {
    let state::FromState { mut world, shear_box, source } = from;
    if raw.stages.is_empty() {
        return Err(c.invalid("stages", "[]", "at least one [[stages]] table"));
    }
    let stages = stages::stages(c, &raw.stages, &world.walls)?;
    if let Some(m) = materials {
        state::take_materials(c, &mut world, m)?;
    }
    let time_step = numerics::time_step(c, &raw.time_step)?;
    let guard = numerics::guard(c, &raw.guard)?;
    settings(c, raw, &mut world, time_step, guard)?;
    // The skin the state's neighbour list was built with, unless the scene names another
    // (then the list is rebuilt before the first step).
    if let Some(s) = raw.contact.verlet_skin_m {
        let skin = c.positive("contact.verlet_skin_m", s)?;
        if skin != world.verlet.skin_m {
            world.verlet.skin_m = skin;
            world.verlet.invalidate();
            world.forces_current = false;
        }
    }
    refresh_time_step(c, raw, &mut world)?;
    Ok(Scene {
        file: c.file.to_string(),
        toml: toml_text,
        name: scene_name(raw, c.file),
        seed: raw.seed,
        world,
        stages,
        output: output::settings(c, &raw.output, false)?,
        specimen: None,
        source_specimen: None,
        source_state: Some(source),
        shear: None,
        shear_box,
    })
}

fn scene_name(raw: &RawScene, file: &str) -> String {
    raw.name
        .clone()
        .unwrap_or_else(|| Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default())
}
