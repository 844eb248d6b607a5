//! The `[specimen]` table: its serde layer, its validation into a `SpecimenSpec`, and what it
//! expands into (particles, a box and the preparation stages). Every error names
//! `specimen.<key>`.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::particles::{check_particle_budget, Placed};
use super::raw::{RawMaterial, RawScene};
use super::{Ctx, MaterialNames, SceneError, SpecimenPlan};
use crate::engine::boundary::Walls;
use crate::engine::math::Vec2;
use crate::engine::stage::Stage;
use crate::lab::psd::{Grading, Sampler, SamplerKind};
use crate::lab::specimen::{Compaction, Equilibrium, PlacementError, SpecimenSpec, BOX_GROUPS};

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSpecimen {
    material: Option<String>,
    box_m: [f64; 4],
    void_ratio: f64,
    grading: RawGrading,
    #[serde(default = "default_sampler")]
    sampler: String,
    #[serde(default)]
    compaction: RawCompaction,
    #[serde(default)]
    equilibrium: RawEquilibrium,
    #[serde(default = "default_specimen_overlap")]
    max_overlap_ratio: f64,
    #[serde(default = "default_void_tolerance")]
    void_ratio_tolerance: f64,
    #[serde(default = "default_attempts")]
    placement_attempts: u32,
}

fn default_sampler() -> String {
    "inverse_cdf".into()
}
/// 5 % of a radius: what consolidating the study's specimen to 200 kPa does to its smallest
/// discs (F ≈ σ D ≈ 2 kN, δ = F / k_n ≈ 57 µm of r = 1.25 mm); more means a stressed specimen.
fn default_specimen_overlap() -> f64 {
    0.05
}
fn default_void_tolerance() -> f64 {
    0.002
}
fn default_attempts() -> u32 {
    20_000
}

#[derive(Deserialize, Debug)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawGrading {
    PowerLaw { d_min_m: f64, d_max_m: f64, exponent: f64 },
    Table { diameters_m: Vec<f64>, passing: Vec<f64> },
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct RawCompaction {
    #[serde(default = "default_method")]
    method: String,
    #[serde(default = "default_compaction_friction")]
    friction: f64,
    initial_radius_factor: Option<f64>,
    duration_s: Option<f64>,
    initial_height_factor: Option<f64>,
    speed_m_s: Option<f64>,
    max_stress_pa: Option<f64>,
    gain: Option<f64>,
    max_time_s: Option<f64>,
}

impl Default for RawCompaction {
    fn default() -> Self {
        RawCompaction {
            method: default_method(),
            friction: default_compaction_friction(),
            initial_radius_factor: None,
            duration_s: None,
            initial_height_factor: None,
            speed_m_s: None,
            max_stress_pa: None,
            gain: None,
            max_time_s: None,
        }
    }
}

fn default_method() -> String {
    "radius_growth".into()
}
fn default_compaction_friction() -> f64 {
    0.1
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawEquilibrium {
    unbalanced_force_ratio_below: Option<f64>,
    settle_unbalanced_force_ratio_below: Option<f64>,
    max_time_s: Option<f64>,
    check_interval_steps: Option<u64>,
}

/// `[specimen]` → the specimen drawn and placed in its box (the box's wall groups added to
/// `walls`, its discs to `placed`, which must have none), and its preparation stages.
pub(super) fn prepare(
    c: &Ctx,
    raw: &RawScene,
    s: &RawSpecimen,
    m: &MaterialNames,
    placed: &mut Placed,
    walls: &mut Walls,
) -> Result<(SpecimenPlan, Vec<Stage>), SceneError> {
    if !placed.particles.is_empty() {
        return Err(c.invalid(
            "specimen",
            "(with particles.list / file / lattice / specimen)",
            "one source of particles: a [specimen] draws its own",
        ));
    }
    if let Some(name) = raw.walls.keys().find(|n| BOX_GROUPS.contains(&n.as_str())) {
        return Err(c.invalid(
            &format!("walls.{name}"),
            format!("\"{name}\""),
            "a name other than the specimen box's groups box_bottom, box_left, box_right, box_top",
        ));
    }
    let spec = specimen_spec(c, s, &raw.materials, m)?;
    let layout = crate::lab::specimen::layout(&spec, raw.seed).map_err(|e| placement_error(c, &spec, &e))?;
    placed.add("specimen".to_string(), layout.particles.iter().copied());
    let first_box_group = crate::lab::specimen::add_box(walls, &layout, spec.material);
    let stages = crate::lab::specimen::stages(&spec, &layout, first_box_group + 3);
    Ok((SpecimenPlan { stage_count: stages.len(), spec, draw: layout.draw, first_box_group }, stages))
}

/// A disc that found no place, as an error of the setting that loosens the placement.
fn placement_error(c: &Ctx, spec: &SpecimenSpec, e: &PlacementError) -> SceneError {
    let (setting, value) = spec.compaction.looseness();
    c.invalid(
        &format!("specimen.compaction.{setting}"),
        value,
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
}

/// `[specimen]` → a validated `SpecimenSpec`; errors name `specimen.<key>`.
fn specimen_spec(
    c: &Ctx,
    s: &RawSpecimen,
    materials: &BTreeMap<String, RawMaterial>,
    m: &MaterialNames,
) -> Result<SpecimenSpec, SceneError> {
    let material = c.material_or("specimen.material", &s.material, m)?;
    let b = box_m(c, s.box_m)?;
    let grading = grading(c, &s.grading)?;
    let side = (b[2] - b[0]).min(b[3] - b[1]);
    if side < 2.0 * grading.d_max_m() {
        return Err(c.invalid(
            "specimen.box_m",
            shown(b),
            &format!(
                "a box at least 2 × D₂ = {} m on each side (the grading's largest grain, {} m, must not span it)",
                2.0 * grading.d_max_m(),
                grading.d_max_m()
            ),
        ));
    }
    if !(s.void_ratio.is_finite() && s.void_ratio > 0.0) {
        return Err(c.invalid("specimen.void_ratio", s.void_ratio, "a void ratio > 0 (e = voids / solids)"));
    }
    check_disc_count(c, s, b, &grading)?;
    let sampler = sampler(c, &s.sampler, &grading)?;
    let compaction_friction = c.non_negative("specimen.compaction.friction", s.compaction.friction)?;
    let compaction = compaction(c, &s.compaction, b)?;
    let working = materials.values().nth(material as usize).map_or(0.0, |m| m.friction);
    if s.placement_attempts == 0 {
        return Err(c.invalid("specimen.placement_attempts", 0, "a whole number ≥ 1"));
    }
    Ok(SpecimenSpec {
        material,
        box_min_m: Vec2::new(b[0], b[1]),
        box_max_m: Vec2::new(b[2], b[3]),
        void_ratio: s.void_ratio,
        grading,
        sampler,
        compaction,
        compaction_friction,
        working_friction: working,
        equilibrium: equilibrium(c, &s.equilibrium)?,
        max_overlap_ratio: c.positive("specimen.max_overlap_ratio", s.max_overlap_ratio)?,
        void_ratio_tolerance: c.positive("specimen.void_ratio_tolerance", s.void_ratio_tolerance)?,
        placement_attempts: s.placement_attempts,
    })
}

/// A box as the errors show it.
fn shown(b: [f64; 4]) -> String {
    format!("[{}, {}, {}, {}]", b[0], b[1], b[2], b[3])
}

/// `specimen.box_m`: finite, with its corners in order.
fn box_m(c: &Ctx, b: [f64; 4]) -> Result<[f64; 4], SceneError> {
    if !(b.iter().all(|v| v.is_finite()) && b[2] > b[0] && b[3] > b[1]) {
        return Err(c.invalid(
            "specimen.box_m",
            shown(b),
            "[x_min, y_min, x_max, y_max] with x_max > x_min, y_max > y_min",
        ));
    }
    Ok(b)
}

/// `specimen.grading`, validated (`Grading::validated`).
fn grading(c: &Ctx, g: &RawGrading) -> Result<Grading, SceneError> {
    match g {
        RawGrading::PowerLaw { d_min_m, d_max_m, exponent } => {
            Grading::PowerLaw { d_min_m: *d_min_m, d_max_m: *d_max_m, exponent: *exponent }
        }
        RawGrading::Table { diameters_m, passing } => {
            Grading::Table { diameters_m: diameters_m.clone(), passing: passing.clone() }
        }
    }
    .validated()
    .map_err(|e| c.invalid(&format!("specimen.grading.{}", e.field), e.value, &e.expected))
}

/// The draw makes discs until their area fills the box `b` at the void ratio: refuses a count
/// no memory holds (a tiny D₁ asks for billions) before drawing any.
fn check_disc_count(c: &Ctx, s: &RawSpecimen, b: [f64; 4], grading: &Grading) -> Result<(), SceneError> {
    let dist = grading.number_distribution();
    let quantiles = 4096;
    let mean_d2 = (0..quantiles).map(|k| dist.quantile((k as f64 + 0.5) / quantiles as f64).powi(2)).sum::<f64>()
        / quantiles as f64;
    let area = (b[2] - b[0]) * (b[3] - b[1]) / (1.0 + s.void_ratio);
    let expected = area / (std::f64::consts::FRAC_PI_4 * mean_d2);
    let (key, d_min) = match &s.grading {
        RawGrading::PowerLaw { d_min_m, .. } => ("specimen.grading.d_min_m", *d_min_m),
        RawGrading::Table { .. } => ("specimen.grading.diameters_m", grading.d_min_m()),
    };
    check_particle_budget(
        c,
        key,
        format!("{d_min} (≈ {expected:.2e} discs in specimen.box_m at e₀ = {})", s.void_ratio),
        if expected.is_finite() { expected.ceil() as u64 } else { u64::MAX },
    )
}

/// `specimen.sampler`; acceptance–rejection only where it accepts a useful share of its draws.
fn sampler(c: &Ctx, name: &str, grading: &Grading) -> Result<SamplerKind, SceneError> {
    let sampler = match name {
        "inverse_cdf" => SamplerKind::InverseCdf,
        "acceptance_rejection" => SamplerKind::AcceptanceRejection,
        other => {
            return Err(c.invalid(
                "specimen.sampler",
                format!("\"{other}\""),
                "\"inverse_cdf\" or \"acceptance_rejection\"",
            ))
        }
    };
    if sampler == SamplerKind::AcceptanceRejection {
        let rate = Sampler::new(sampler, grading.number_distribution()).expected_acceptance();
        // NaN (a degenerate density) is refused too.
        if rate.is_nan() || rate < 1e-6 {
            return Err(c.invalid(
                "specimen.sampler",
                "\"acceptance_rejection\"",
                &format!("\"inverse_cdf\" for this grading: acceptance–rejection would accept {rate:.1e} of its draws"),
            ));
        }
    }
    Ok(sampler)
}

/// `[specimen.compaction]` by its method, in the box `b`; a setting of the other method is an
/// error.
fn compaction(c: &Ctx, k: &RawCompaction, b: [f64; 4]) -> Result<Compaction, SceneError> {
    match k.method.as_str() {
        "radius_growth" => radius_growth(c, k),
        "wall_servo" => wall_servo(c, k, b[3] - b[1]),
        other => {
            Err(c.invalid("specimen.compaction.method", format!("\"{other}\""), "\"radius_growth\" or \"wall_servo\""))
        }
    }
}

/// Refuses the settings `unused` (key, value) that `method` has no use for.
fn no_settings(c: &Ctx, unused: &[(&str, Option<f64>)], method: &str) -> Result<(), SceneError> {
    match unused.iter().find_map(|&(key, v)| Some(key).zip(v)) {
        Some((key, v)) => Err(c.invalid(
            &format!("specimen.compaction.{key}"),
            v,
            &format!("no such setting for method = \"{method}\""),
        )),
        None => Ok(()),
    }
}

fn radius_growth(c: &Ctx, k: &RawCompaction) -> Result<Compaction, SceneError> {
    let unused = [
        ("initial_height_factor", k.initial_height_factor),
        ("speed_m_s", k.speed_m_s),
        ("max_stress_pa", k.max_stress_pa),
        ("gain", k.gain),
        ("max_time_s", k.max_time_s),
    ];
    no_settings(c, &unused, "radius_growth")?;
    let f = k.initial_radius_factor.unwrap_or(0.7);
    if !(f > 0.0 && f < 1.0) {
        return Err(c.invalid("specimen.compaction.initial_radius_factor", f, "a number in (0, 1)"));
    }
    Ok(Compaction::RadiusGrowth {
        initial_radius_factor: f,
        duration_s: c.positive("specimen.compaction.duration_s", k.duration_s.unwrap_or(0.02))?,
    })
}

/// The wall servo in a box of height `height_m`: its time cap defaults to three travels.
fn wall_servo(c: &Ctx, k: &RawCompaction, height_m: f64) -> Result<Compaction, SceneError> {
    no_settings(c, &[("initial_radius_factor", k.initial_radius_factor), ("duration_s", k.duration_s)], "wall_servo")?;
    let h = k.initial_height_factor.unwrap_or(1.8);
    if !(h.is_finite() && h > 1.0) {
        return Err(c.invalid("specimen.compaction.initial_height_factor", h, "a number > 1"));
    }
    let speed = c.positive("specimen.compaction.speed_m_s", k.speed_m_s.unwrap_or(0.5))?;
    let gain = c.gain("specimen.compaction.gain", k.gain.unwrap_or(0.5))?;
    let travel_s = (h - 1.0) * height_m / speed;
    Ok(Compaction::WallServo {
        initial_height_factor: h,
        speed_m_s: speed,
        max_stress_pa: c.positive("specimen.compaction.max_stress_pa", k.max_stress_pa.unwrap_or(1e6))?,
        gain,
        max_time_s: c.positive("specimen.compaction.max_time_s", k.max_time_s.unwrap_or(3.0 * travel_s))?,
    })
}

/// `[specimen.equilibrium]`: when the preparation counts as settled.
fn equilibrium(c: &Ctx, e: &RawEquilibrium) -> Result<Equilibrium, SceneError> {
    Ok(Equilibrium {
        unbalanced_force_ratio_below: c.positive(
            "specimen.equilibrium.unbalanced_force_ratio_below",
            e.unbalanced_force_ratio_below.unwrap_or(1e-3),
        )?,
        settle_unbalanced_force_ratio_below: c.positive(
            "specimen.equilibrium.settle_unbalanced_force_ratio_below",
            e.settle_unbalanced_force_ratio_below.unwrap_or(0.02),
        )?,
        max_time_s: c.positive("specimen.equilibrium.max_time_s", e.max_time_s.unwrap_or(0.05))?,
        check_interval_steps: match e.check_interval_steps {
            Some(0) => return Err(c.invalid("specimen.equilibrium.check_interval_steps", 0, "a whole number ≥ 1")),
            Some(n) => n,
            None => 200,
        },
    })
}
