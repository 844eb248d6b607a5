//! The `[specimen]` table: its serde layer and its validation into a `SpecimenSpec`. Every
//! error names `specimen.<key>`.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::{Ctx, RawMaterial, SceneError};
use crate::engine::math::Vec2;
use crate::lab::psd::{Grading, SamplerKind};
use crate::lab::specimen::SpecimenSpec;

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

/// `[specimen]` → a validated `SpecimenSpec`; errors name `specimen.<key>`.
pub(super) fn specimen_spec(
    c: &Ctx,
    s: &RawSpecimen,
    materials: &BTreeMap<String, RawMaterial>,
    names: &[String],
    default_material: u16,
) -> Result<SpecimenSpec, SceneError> {
    use crate::lab::specimen::{Compaction, Equilibrium};
    let material = match &s.material {
        Some(n) => c.material("specimen.material", n, names)?,
        None => default_material,
    };
    let b = s.box_m;
    let shown = format!("[{}, {}, {}, {}]", b[0], b[1], b[2], b[3]);
    if !(b.iter().all(|v| v.is_finite()) && b[2] > b[0] && b[3] > b[1]) {
        return Err(c.invalid(
            "specimen.box_m",
            shown,
            "[x_min, y_min, x_max, y_max] with x_max > x_min, y_max > y_min",
        ));
    }
    let grading = match &s.grading {
        RawGrading::PowerLaw { d_min_m, d_max_m, exponent } => {
            Grading::PowerLaw { d_min_m: *d_min_m, d_max_m: *d_max_m, exponent: *exponent }
        }
        RawGrading::Table { diameters_m, passing } => {
            Grading::Table { diameters_m: diameters_m.clone(), passing: passing.clone() }
        }
    }
    .validated()
    .map_err(|e| c.invalid(&format!("specimen.grading.{}", e.field), e.value, &e.expected))?;
    let side = (b[2] - b[0]).min(b[3] - b[1]);
    if side < 2.0 * grading.d_max_m() {
        return Err(c.invalid(
            "specimen.box_m",
            shown,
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
    // The draw makes discs until their area fills the box: refuse a count no memory holds
    // (a tiny D₁ asks for billions) before drawing any.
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
    super::check_particle_budget(
        c,
        key,
        format!("{d_min} (≈ {expected:.2e} discs in specimen.box_m at e₀ = {})", s.void_ratio),
        if expected.is_finite() { expected.ceil() as u64 } else { u64::MAX },
    )?;
    let sampler = match s.sampler.as_str() {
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
        let rate = crate::lab::psd::Sampler::new(sampler, grading.number_distribution()).expected_acceptance();
        // NaN (a degenerate density) is refused too.
        if rate.is_nan() || rate < 1e-6 {
            return Err(c.invalid(
                "specimen.sampler",
                "\"acceptance_rejection\"",
                &format!("\"inverse_cdf\" for this grading: acceptance–rejection would accept {rate:.1e} of its draws"),
            ));
        }
    }
    let k = &s.compaction;
    let friction = c.non_negative("specimen.compaction.friction", k.friction)?;
    let unused = |key: &str, v: Option<f64>, method: &str| match v {
        Some(v) => Err(c.invalid(
            &format!("specimen.compaction.{key}"),
            v,
            &format!("no such setting for method = \"{method}\""),
        )),
        None => Ok(()),
    };
    let compaction = match k.method.as_str() {
        "radius_growth" => {
            for (key, v) in [
                ("initial_height_factor", k.initial_height_factor),
                ("speed_m_s", k.speed_m_s),
                ("max_stress_pa", k.max_stress_pa),
                ("gain", k.gain),
                ("max_time_s", k.max_time_s),
            ] {
                unused(key, v, "radius_growth")?;
            }
            let f = k.initial_radius_factor.unwrap_or(0.7);
            if !(f > 0.0 && f < 1.0) {
                return Err(c.invalid("specimen.compaction.initial_radius_factor", f, "a number in (0, 1)"));
            }
            Compaction::RadiusGrowth {
                initial_radius_factor: f,
                duration_s: c.positive("specimen.compaction.duration_s", k.duration_s.unwrap_or(0.02))?,
            }
        }
        "wall_servo" => {
            for (key, v) in [("initial_radius_factor", k.initial_radius_factor), ("duration_s", k.duration_s)] {
                unused(key, v, "wall_servo")?;
            }
            let h = k.initial_height_factor.unwrap_or(1.8);
            if !(h.is_finite() && h > 1.0) {
                return Err(c.invalid("specimen.compaction.initial_height_factor", h, "a number > 1"));
            }
            let speed = c.positive("specimen.compaction.speed_m_s", k.speed_m_s.unwrap_or(0.5))?;
            let gain = k.gain.unwrap_or(0.5);
            if !(gain > 0.0 && gain <= super::MAX_SERVO_GAIN) {
                return Err(c.invalid("specimen.compaction.gain", gain, super::SERVO_GAIN_EXPECTED));
            }
            let travel_s = (h - 1.0) * (b[3] - b[1]) / speed;
            Compaction::WallServo {
                initial_height_factor: h,
                speed_m_s: speed,
                max_stress_pa: c.positive("specimen.compaction.max_stress_pa", k.max_stress_pa.unwrap_or(1e6))?,
                gain,
                max_time_s: c.positive("specimen.compaction.max_time_s", k.max_time_s.unwrap_or(3.0 * travel_s))?,
            }
        }
        other => {
            return Err(c.invalid(
                "specimen.compaction.method",
                format!("\"{other}\""),
                "\"radius_growth\" or \"wall_servo\"",
            ))
        }
    };
    let e = &s.equilibrium;
    let working = materials.values().nth(material as usize).map_or(0.0, |m| m.friction);
    let attempts = if s.placement_attempts == 0 {
        return Err(c.invalid("specimen.placement_attempts", 0, "a whole number ≥ 1"));
    } else {
        s.placement_attempts
    };
    Ok(SpecimenSpec {
        material,
        box_min_m: Vec2::new(b[0], b[1]),
        box_max_m: Vec2::new(b[2], b[3]),
        void_ratio: s.void_ratio,
        grading,
        sampler,
        compaction,
        compaction_friction: friction,
        working_friction: working,
        equilibrium: Equilibrium {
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
        },
        max_overlap_ratio: c.positive("specimen.max_overlap_ratio", s.max_overlap_ratio)?,
        void_ratio_tolerance: c.positive("specimen.void_ratio_tolerance", s.void_ratio_tolerance)?,
        placement_attempts: attempts,
    })
}
