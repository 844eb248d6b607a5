//! `[walls.<name>]`: wall groups of segments, and the motion laws (`motion`, also a stage's
//! `wall_motion`).

use std::collections::BTreeMap;

use super::raw::{RawMotion, RawWallGroup};
use super::{Ctx, MaterialNames, SceneError};
use crate::engine::boundary::{Segment, WallGroup, WallMotion, Walls};
use crate::engine::math::THICKNESS_M;

/// Every wall group in name order, its segments in the file's order.
pub(super) fn walls(c: &Ctx, raw: &BTreeMap<String, RawWallGroup>, m: &MaterialNames) -> Result<Walls, SceneError> {
    let mut walls = Walls::default();
    for (name, g) in raw {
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
        let material = c.material_or(&k("material"), &g.material, m)?;
        let motion = motion(c, &k("motion"), &g.motion, length)?;
        walls.groups.push(WallGroup::new(name, motion, material));
    }
    Ok(walls)
}

/// A motion law at `key` for a group of total length `group_length_m` (what a stress target
/// or limit is taken over unless the law gives `length_m`).
pub(super) fn motion(c: &Ctx, key: &str, m: &RawMotion, group_length_m: f64) -> Result<WallMotion, SceneError> {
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
        RawMotion::Travel { .. } => travel(c, key, m, group_length_m)?,
        RawMotion::Servo { .. } => servo(c, key, m, group_length_m)?,
    })
}

/// `kind = "travel"`: a set distance at a capped speed, slowed by a stress limit.
fn travel(c: &Ctx, key: &str, m: &RawMotion, group_length_m: f64) -> Result<WallMotion, SceneError> {
    let RawMotion::Travel { direction, distance_m, max_speed_m_s, max_stress_pa, length_m, gain } = *m else {
        unreachable!("`motion` hands on travel laws only")
    };
    c.gain(&format!("{key}.gain"), gain)?;
    let length = match length_m {
        Some(l) => c.positive(&format!("{key}.length_m"), l)?,
        None => group_length_m,
    };
    Ok(WallMotion::Travel {
        direction: c.unit(&format!("{key}.direction"), direction)?,
        distance_m: c.non_negative(&format!("{key}.distance_m"), distance_m)?,
        target_m: f64::NAN,
        max_speed_m_s: c.positive(&format!("{key}.max_speed_m_s"), max_speed_m_s)?,
        max_force_n: max_stress_pa
            .map(|s| c.positive(&format!("{key}.max_stress_pa"), s).map(|s| s * length * THICKNESS_M))
            .transpose()?,
        gain,
    })
}

/// `kind = "servo"`: a stress or force target held by a gain, with an optional drive across it.
fn servo(c: &Ctx, key: &str, m: &RawMotion, group_length_m: f64) -> Result<WallMotion, SceneError> {
    let RawMotion::Servo {
        direction,
        target_stress_pa,
        target_force_n,
        length_m,
        gain,
        max_speed_m_s,
        drive_velocity_m_s,
    } = *m
    else {
        unreachable!("`motion` hands on servo laws only")
    };
    let target_force_n = match (target_stress_pa, target_force_n) {
        (Some(s), None) => {
            let l = match length_m {
                Some(l) => c.positive(&format!("{key}.length_m"), l)?,
                None => group_length_m,
            };
            c.positive(&format!("{key}.target_stress_pa"), s)? * l * THICKNESS_M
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
    c.gain(&format!("{key}.gain"), gain)?;
    let direction = c.unit(&format!("{key}.direction"), direction)?;
    let drive_m_s = c.vec(&format!("{key}.drive_velocity_m_s"), drive_velocity_m_s)?;
    if drive_m_s.dot(direction).abs() > 1e-12 * drive_m_s.norm() {
        return Err(c.invalid(
            &format!("{key}.drive_velocity_m_s"),
            format!("{drive_velocity_m_s:?}"),
            "a velocity across the servo direction (their dot product 0)",
        ));
    }
    Ok(WallMotion::Servo {
        direction,
        target_force_n,
        gain,
        max_speed_m_s: c.positive(&format!("{key}.max_speed_m_s"), max_speed_m_s)?,
        drive_m_s,
    })
}
