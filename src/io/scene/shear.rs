//! The `[simple_shear]` table: its serde layer, its validation into a `ShearBoxSpec`, and the
//! apparatus it expands into (wall groups and two stages). Every error names
//! `simple_shear.<key>`.

use serde::Deserialize;

use super::particles::Placed;
use super::raw::RawScene;
use super::{Ctx, MaterialNames, SceneError};
use crate::engine::boundary::Walls;
use crate::engine::math::Vec2;
use crate::engine::particles::Particles;
use crate::engine::stage::Stage;
use crate::lab::shear::{Consolidation, ShearBox, ShearBoxSpec};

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

/// `[simple_shear]` → the apparatus around the prepared specimen `placed` (its wall groups
/// added to `walls`, which must have none of the scene's own) and its consolidate and shear
/// stages; `frictions` are the materials'.
pub(super) fn apparatus(
    c: &Ctx,
    raw: &RawScene,
    s: &RawSimpleShear,
    m: &MaterialNames,
    frictions: &[f64],
    placed: &Placed,
    walls: &mut Walls,
) -> Result<(ShearBoxSpec, ShearBox, Vec<Stage>), SceneError> {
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
    let material = c.material_or("simple_shear.material", &s.material, m)?;
    let centres: Vec<(Vec2, f64)> = placed.particles.iter().map(|p| (p.x, p.radius_m)).collect();
    let spec = shear_spec(c, s, material, frictions, placed.specimen_box, &centres)?;
    let sb = crate::lab::shear::add_apparatus(walls, &spec);
    let stages = crate::lab::shear::stages(&spec, sb.cap, raw.breakage.is_some());
    Ok((spec, sb, stages))
}

/// Sets the apparatus's reference B_r from the particles' own masses, as every later B_r is:
/// the same sum, so an unbroken specimen's B_r is exactly 0.
pub(super) fn set_initial_breakage_potential(sb: &mut ShearBox, p: &Particles) {
    let diameters: Vec<f64> = p.radius_m.iter().map(|r| 2.0 * r).collect();
    sb.initial_breakage_potential = crate::lab::psd::hardin_potential_of(&diameters, &p.mass_kg);
}

/// The key of `[simple_shear]`'s field `f`.
fn key(f: &str) -> String {
    format!("simple_shear.{f}")
}

/// Validates `[simple_shear]`. `specimen_box` is the box of the specimen file the scene starts
/// from (if any); `particles` are (centre, radius) pairs, all of which must lie inside the box.
fn shear_spec(
    c: &Ctx,
    s: &RawSimpleShear,
    material: u16,
    frictions: &[f64],
    specimen_box: Option<[f64; 4]>,
    particles: &[(Vec2, f64)],
) -> Result<ShearBoxSpec, SceneError> {
    let b = specimen_box_m(c, s.box_m, specimen_box)?;
    let (lo, hi) = (Vec2::new(b[0], b[1]), Vec2::new(b[2], b[3]));
    let d = ShearBoxSpec::study(lo, hi, 0.0, 0.0);
    let gain = c.gain(&key("servo.gain"), s.servo.gain.unwrap_or(d.servo_gain))?;
    let tolerance = s.consolidation.stress_tolerance.unwrap_or(d.consolidation.stress_tolerance);
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err(c.invalid(&key("consolidation.stress_tolerance"), tolerance, "a fraction in (0, 1)"));
    }
    let strain = s.target_shear_strain.unwrap_or(d.target_shear_strain);
    if !(strain > 0.0 && strain <= 1.0) {
        return Err(c.invalid(&key("target_shear_strain"), strain, "a number in (0, 1] (the study: 0.35)"));
    }
    let ring_count = s.ring_count.unwrap_or(d.ring_count);
    if ring_count == 0 || ring_count > 1000 {
        return Err(c.invalid(&key("ring_count"), ring_count, "a whole number in [1, 1000] (the study: 8)"));
    }
    let check = s.consolidation.check_interval_steps.unwrap_or(d.consolidation.check_interval_steps);
    if check == 0 {
        return Err(c.invalid(&key("consolidation.check_interval_steps"), 0, "a whole number of steps ≥ 1"));
    }
    let spec = ShearBoxSpec {
        box_min_m: lo,
        box_max_m: hi,
        base_ring_height_m: c
            .positive(&key("base_ring_height_m"), s.base_ring_height_m.unwrap_or(d.base_ring_height_m))?,
        top_ring_height_m: c.positive(&key("top_ring_height_m"), s.top_ring_height_m.unwrap_or(d.top_ring_height_m))?,
        ring_count,
        ring_mass_kg: c.positive(&key("ring_mass_kg"), s.ring_mass_kg.unwrap_or(d.ring_mass_kg))?,
        ring_damping_n_s_m: c
            .non_negative(&key("ring_damping_n_s_m"), s.ring_damping_n_s_m.unwrap_or(d.ring_damping_n_s_m))?,
        ring_end_chamfer_m: c
            .non_negative(&key("ring_end_chamfer_m"), s.ring_end_chamfer_m.unwrap_or(d.ring_end_chamfer_m))?,
        vertical_stress_pa: c.positive(&key("vertical_stress_pa"), s.vertical_stress_pa)?,
        servo_gain: gain,
        servo_max_speed_m_s: c
            .positive(&key("servo.max_speed_m_s"), s.servo.max_speed_m_s.unwrap_or(d.servo_max_speed_m_s))?,
        shear_speed_m_s: c.positive(&key("shear_speed_m_s"), s.shear_speed_m_s)?,
        target_shear_strain: strain,
        consolidation: consolidation(c, &s.consolidation, &d.consolidation, (tolerance, check), frictions)?,
        material,
    };
    check_geometry(c, &spec)?;
    check_particles_inside(c, b, particles)?;
    Ok(spec)
}

/// The specimen's box: `simple_shear.box_m`, else the box the specimen file was prepared in.
fn specimen_box_m(c: &Ctx, box_m: Option<[f64; 4]>, specimen_box: Option<[f64; 4]>) -> Result<[f64; 4], SceneError> {
    let b =
        match (box_m, specimen_box) {
            (Some(b), _) | (None, Some(b)) => b,
            (None, None) => return Err(c.invalid(
                &key("box_m"),
                "(missing)",
                "[x0, y0, x1, y1] of the specimen, or particles.specimen from a prepared specimen (whose box it uses)",
            )),
        };
    let lo = c.vec(&key("box_m"), [b[0], b[1]])?;
    let hi = c.vec(&key("box_m"), [b[2], b[3]])?;
    if !(hi.x > lo.x && hi.y > lo.y) {
        return Err(c.invalid(&key("box_m"), format!("{b:?}"), "[x0, y0, x1, y1] with x1 > x0 and y1 > y0"));
    }
    Ok(b)
}

/// `[simple_shear.consolidation]` with the study's defaults `d`; its stress tolerance and check
/// interval come checked.
fn consolidation(
    c: &Ctx,
    r: &RawConsolidation,
    d: &Consolidation,
    (stress_tolerance, check_interval_steps): (f64, u64),
    frictions: &[f64],
) -> Result<Consolidation, SceneError> {
    Ok(Consolidation {
        stress_tolerance,
        unbalanced_force_ratio_below: c.positive(
            &key("consolidation.unbalanced_force_ratio_below"),
            r.unbalanced_force_ratio_below.unwrap_or(d.unbalanced_force_ratio_below),
        )?,
        max_time_s: c.positive(&key("consolidation.max_time_s"), r.max_time_s.unwrap_or(d.max_time_s))?,
        check_interval_steps,
        breakage: r.breakage.unwrap_or(d.breakage),
        friction: match (r.friction, frictions) {
            (None, _) => None,
            (Some(mu), &[working]) => Some((c.non_negative(&key("consolidation.friction"), mu)?, working)),
            (Some(mu), _) => {
                return Err(c.invalid(
                    &key("consolidation.friction"),
                    mu,
                    "a scene with one material (shearing restores that material's friction)",
                ))
            }
        },
    })
}

/// The rings must leave a shear zone, their chamfers a face, and the top ring's travel the
/// specimen's width.
fn check_geometry(c: &Ctx, spec: &ShearBoxSpec) -> Result<(), SceneError> {
    let zone = spec.zone_height_m();
    if zone <= 0.0 {
        return Err(c.invalid(
            &key("base_ring_height_m"),
            spec.base_ring_height_m,
            &format!(
                "base and top ring heights ({} + {} m) below the specimen height {} m, leaving a shear zone",
                spec.base_ring_height_m,
                spec.top_ring_height_m,
                spec.box_max_m.y - spec.box_min_m.y
            ),
        ));
    }
    // A chamfer takes at most a quarter of the thinnest ring at each end (the consolidated zone is
    // a few per cent shorter than drawn, so the face keeps a length).
    let thinnest = (zone / spec.ring_count as f64).min(spec.base_ring_height_m).min(spec.top_ring_height_m);
    if spec.ring_end_chamfer_m > 0.25 * thinnest {
        return Err(c.invalid(
            &key("ring_end_chamfer_m"),
            spec.ring_end_chamfer_m,
            &format!("a chamfer of at most a quarter of the thinnest ring ({:.4} m)", 0.25 * thinnest),
        ));
    }
    let strain = spec.target_shear_strain;
    let top_travel = strain * zone;
    if top_travel >= spec.width_m() {
        return Err(c.invalid(
            &key("target_shear_strain"),
            strain,
            &format!("a top-ring travel γ·H = {top_travel:.4} m below the specimen width {} m", spec.width_m()),
        ));
    }
    Ok(())
}

/// Every particle centre inside the box `b` (to a micrometre: a prepared specimen's walls
/// carry overlaps of that order).
fn check_particles_inside(c: &Ctx, b: [f64; 4], particles: &[(Vec2, f64)]) -> Result<(), SceneError> {
    let (lo, hi) = (Vec2::new(b[0], b[1]), Vec2::new(b[2], b[3]));
    let slack = 1e-6 * (hi - lo).norm().max(1.0);
    if let Some((x, r)) = particles
        .iter()
        .find(|(x, _)| x.x < lo.x - slack || x.x > hi.x + slack || x.y < lo.y - slack || x.y > hi.y + slack)
    {
        return Err(c.invalid(
            &key("box_m"),
            format!("{b:?}"),
            &format!(
                "a box holding every particle centre; the disc at ({:.4}, {:.4}) m, r = {r:.3e} m, is outside",
                x.x, x.y
            ),
        ));
    }
    Ok(())
}
