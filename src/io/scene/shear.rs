//! The `[simple_shear]` table: its serde layer and its validation into a `ShearBoxSpec`. Every
//! error names `simple_shear.<key>`.

use serde::Deserialize;

use super::{Ctx, SceneError};
use crate::engine::math::Vec2;
use crate::lab::shear::ShearBoxSpec;

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSimpleShear {
    material: Option<String>,
    /// The specimen's box; defaults to the box a `particles.specimen` file was prepared in.
    box_m: Option<[f64; 4]>,
    vertical_stress_pa: f64,
    shear_speed_m_s: f64,
    target_shear_strain: Option<f64>,
    ring_count: Option<u32>,
    base_ring_height_m: Option<f64>,
    top_ring_height_m: Option<f64>,
    ring_mass_kg: Option<f64>,
    ring_damping_n_s_m: Option<f64>,
    ring_end_chamfer_m: Option<f64>,
    #[serde(default)]
    servo: RawServo,
    #[serde(default)]
    consolidation: RawConsolidation,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawServo {
    gain: Option<f64>,
    max_speed_m_s: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct RawConsolidation {
    stress_tolerance: Option<f64>,
    unbalanced_force_ratio_below: Option<f64>,
    max_time_s: Option<f64>,
    check_interval_steps: Option<u64>,
    breakage: Option<bool>,
    friction: Option<f64>,
}

impl RawSimpleShear {
    pub(super) fn material(&self) -> Option<&str> {
        self.material.as_deref()
    }
}

/// Validates `[simple_shear]`. `specimen_box` is the box of the specimen file the scene starts
/// from (if any); `particles` are (centre, radius) pairs, all of which must lie inside the box.
pub(super) fn shear_spec(
    c: &Ctx,
    s: &RawSimpleShear,
    material: u16,
    frictions: &[f64],
    specimen_box: Option<[f64; 4]>,
    particles: &[(Vec2, f64)],
) -> Result<ShearBoxSpec, SceneError> {
    let k = |f: &str| format!("simple_shear.{f}");
    let b =
        match (s.box_m, specimen_box) {
            (Some(b), _) | (None, Some(b)) => b,
            (None, None) => return Err(c.invalid(
                &k("box_m"),
                "(missing)",
                "[x0, y0, x1, y1] of the specimen, or particles.specimen from a prepared specimen (whose box it uses)",
            )),
        };
    let lo = c.vec(&k("box_m"), [b[0], b[1]])?;
    let hi = c.vec(&k("box_m"), [b[2], b[3]])?;
    if !(hi.x > lo.x && hi.y > lo.y) {
        return Err(c.invalid(&k("box_m"), format!("{b:?}"), "[x0, y0, x1, y1] with x1 > x0 and y1 > y0"));
    }
    let d = ShearBoxSpec::study(lo, hi, 0.0, 0.0);
    let dc = &d.consolidation;
    let gain = s.servo.gain.unwrap_or(d.servo_gain);
    if !(gain > 0.0 && gain <= super::MAX_SERVO_GAIN) {
        return Err(c.invalid(&k("servo.gain"), gain, super::SERVO_GAIN_EXPECTED));
    }
    let tolerance = s.consolidation.stress_tolerance.unwrap_or(dc.stress_tolerance);
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err(c.invalid(&k("consolidation.stress_tolerance"), tolerance, "a fraction in (0, 1)"));
    }
    let strain = s.target_shear_strain.unwrap_or(d.target_shear_strain);
    if !(strain > 0.0 && strain <= 1.0) {
        return Err(c.invalid(&k("target_shear_strain"), strain, "a number in (0, 1] (the study: 0.35)"));
    }
    let ring_count = s.ring_count.unwrap_or(d.ring_count);
    if ring_count == 0 || ring_count > 1000 {
        return Err(c.invalid(&k("ring_count"), ring_count, "a whole number in [1, 1000] (the study: 8)"));
    }
    let check = s.consolidation.check_interval_steps.unwrap_or(dc.check_interval_steps);
    if check == 0 {
        return Err(c.invalid(&k("consolidation.check_interval_steps"), 0, "a whole number of steps ≥ 1"));
    }
    let spec = ShearBoxSpec {
        box_min_m: lo,
        box_max_m: hi,
        base_ring_height_m: c
            .positive(&k("base_ring_height_m"), s.base_ring_height_m.unwrap_or(d.base_ring_height_m))?,
        top_ring_height_m: c.positive(&k("top_ring_height_m"), s.top_ring_height_m.unwrap_or(d.top_ring_height_m))?,
        ring_count,
        ring_mass_kg: c.positive(&k("ring_mass_kg"), s.ring_mass_kg.unwrap_or(d.ring_mass_kg))?,
        ring_damping_n_s_m: c
            .non_negative(&k("ring_damping_n_s_m"), s.ring_damping_n_s_m.unwrap_or(d.ring_damping_n_s_m))?,
        ring_end_chamfer_m: c
            .non_negative(&k("ring_end_chamfer_m"), s.ring_end_chamfer_m.unwrap_or(d.ring_end_chamfer_m))?,
        vertical_stress_pa: c.positive(&k("vertical_stress_pa"), s.vertical_stress_pa)?,
        servo_gain: gain,
        servo_max_speed_m_s: c
            .positive(&k("servo.max_speed_m_s"), s.servo.max_speed_m_s.unwrap_or(d.servo_max_speed_m_s))?,
        shear_speed_m_s: c.positive(&k("shear_speed_m_s"), s.shear_speed_m_s)?,
        target_shear_strain: strain,
        consolidation: crate::lab::shear::Consolidation {
            stress_tolerance: tolerance,
            unbalanced_force_ratio_below: c.positive(
                &k("consolidation.unbalanced_force_ratio_below"),
                s.consolidation.unbalanced_force_ratio_below.unwrap_or(dc.unbalanced_force_ratio_below),
            )?,
            max_time_s: c
                .positive(&k("consolidation.max_time_s"), s.consolidation.max_time_s.unwrap_or(dc.max_time_s))?,
            check_interval_steps: check,
            breakage: s.consolidation.breakage.unwrap_or(dc.breakage),
            friction: match (s.consolidation.friction, frictions) {
                (None, _) => None,
                (Some(mu), &[working]) => Some((c.non_negative(&k("consolidation.friction"), mu)?, working)),
                (Some(mu), _) => {
                    return Err(c.invalid(
                        &k("consolidation.friction"),
                        mu,
                        "a scene with one material (shearing restores that material's friction)",
                    ))
                }
            },
        },
        material,
    };
    let zone = spec.zone_height_m();
    if zone <= 0.0 {
        return Err(c.invalid(
            &k("base_ring_height_m"),
            spec.base_ring_height_m,
            &format!(
                "base and top ring heights ({} + {} m) below the specimen height {} m, leaving a shear zone",
                spec.base_ring_height_m,
                spec.top_ring_height_m,
                hi.y - lo.y
            ),
        ));
    }
    // A chamfer takes at most a quarter of the thinnest ring at each end (the consolidated zone is
    // a few per cent shorter than drawn, so the face keeps a length).
    let thinnest = (zone / ring_count as f64).min(spec.base_ring_height_m).min(spec.top_ring_height_m);
    if spec.ring_end_chamfer_m > 0.25 * thinnest {
        return Err(c.invalid(
            &k("ring_end_chamfer_m"),
            spec.ring_end_chamfer_m,
            &format!("a chamfer of at most a quarter of the thinnest ring ({:.4} m)", 0.25 * thinnest),
        ));
    }
    let top_travel = strain * zone;
    if top_travel >= spec.width_m() {
        return Err(c.invalid(
            &k("target_shear_strain"),
            strain,
            &format!("a top-ring travel γ·H = {top_travel:.4} m below the specimen width {} m", spec.width_m()),
        ));
    }
    // A tolerance of a micrometre: a prepared specimen's walls carry overlaps of that order.
    let slack = 1e-6 * (hi - lo).norm().max(1.0);
    if let Some((x, r)) = particles
        .iter()
        .find(|(x, _)| x.x < lo.x - slack || x.x > hi.x + slack || x.y < lo.y - slack || x.y > hi.y + slack)
    {
        return Err(c.invalid(
            &k("box_m"),
            format!("{b:?}"),
            &format!(
                "a box holding every particle centre; the disc at ({:.4}, {:.4}) m, r = {r:.3e} m, is outside",
                x.x, x.y
            ),
        ));
    }
    Ok(spec)
}
