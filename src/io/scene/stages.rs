//! `[[stages]]`: the scene's own stages, each with its actions and stop criteria.

use super::raw::{RawStage, RawStopWhen};
use super::{walls::motion, Ctx, SceneError};
use crate::engine::boundary::Walls;
use crate::engine::stage::{Stage, StageActions, StopWhen};

/// Every `[[stages]]` table in order; `walls` are the scene's groups (its own and an
/// apparatus's, or a state's), which a stage's `wall_motion` names.
pub(super) fn stages(c: &Ctx, raw: &[RawStage], walls: &Walls) -> Result<Vec<Stage>, SceneError> {
    raw.iter().enumerate().map(|(i, s)| stage(c, i, s, walls)).collect()
}

fn stage(c: &Ctx, i: usize, s: &RawStage, walls: &Walls) -> Result<Stage, SceneError> {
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
                &format!("a wall group, one of {:?}", walls.groups.iter().map(|g| &g.name).collect::<Vec<_>>()),
            )
        })?;
        let length: f64 =
            walls.segments.iter().filter(|seg| seg.group as usize == gi).map(|seg| (seg.b - seg.a).norm()).sum();
        wall_motions.push((gi, motion(c, &key, m, length)?));
    }
    Ok(Stage {
        name: s.name.clone(),
        max_steps: s.max_steps,
        max_time_s: s.max_time_s,
        stop_when: stop_when(c, &k, &s.stop_when)?,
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
    })
}

/// A stage's `stop_when`; `k` makes its keys.
fn stop_when(c: &Ctx, k: &dyn Fn(&str) -> String, sw: &RawStopWhen) -> Result<StopWhen, SceneError> {
    Ok(StopWhen {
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
    })
}
