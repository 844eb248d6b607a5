//! What a stage is: its actions (gravity, friction, wall motions, radius growth, breakage on or
//! off), its limits and stop criteria, how it ended, and the cursor that says where a run is
//! inside one. `stages` runs them.

use crate::engine::boundary::WallMotion;
use crate::engine::math::Vec2;
use crate::engine::measure::unbalanced_force_ratio;
use crate::engine::stepper::ensure_forces;
use crate::engine::world::{EngineError, RadiusGrowth, World};

/// Overlap / radius below which a packing counts as carrying no load (`StopWhen::load_free_settles`).
pub const LOAD_FREE_OVERLAP_RATIO: f64 = 1e-9;

/// All given criteria must hold at once for the stage to end early.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StopWhen {
    pub kinetic_energy_below_j: Option<f64>,
    pub unbalanced_force_ratio_below: Option<f64>,
    /// Every travelling wall has arrived.
    pub walls_arrived: bool,
    /// The unbalanced-force criterion also holds when no contact carries load (every overlap
    /// below `LOAD_FREE_OVERLAP_RATIO` of a radius): the ratio of two vanishing means is noise.
    pub load_free_settles: bool,
    /// Every servo's measured force is within this fraction of its target.
    pub servo_within: Option<f64>,
    /// Criteria are not checked before this much stage time has passed.
    pub min_time_s: f64,
    /// The criteria must hold before the stage's limits end it: a stage that runs out of time
    /// or steps is then an error, not the start of the next stage (a consolidation that never
    /// reached its stress must not be sheared).
    pub required: bool,
}

impl StopWhen {
    pub fn is_empty(&self) -> bool {
        self.kinetic_energy_below_j.is_none()
            && self.unbalanced_force_ratio_below.is_none()
            && !self.walls_arrived
            && self.servo_within.is_none()
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageActions {
    pub gravity_m_s2: Option<Vec2>,
    pub friction: Option<f64>,
    /// (wall group index, new motion)
    pub wall_motions: Vec<(usize, WallMotion)>,
    /// Grow every radius by this factor over this time (s), at fixed density.
    pub radius_growth: Option<(f64, f64)>,
    /// Set every velocity and spin to zero when the stage starts (PFC's reset after a
    /// compaction: the kinetic energy the compaction left is not the specimen's).
    pub zero_velocities: bool,
    /// Kinetic damping (dynamic relaxation, Cundall 1987): every velocity is zeroed whenever
    /// the kinetic energy passes a peak. Not physics: a fast way to a static state when
    /// preparing a specimen.
    pub kinetic_damping: bool,
    /// `Some(false)`: no disc breaks in this stage even when the scene has a crushing model.
    pub breakage: Option<bool>,
    /// Every wall group records its displacement as where the loading starts
    /// (`WallGroup::loading_start_m`): an apparatus's strains count from here.
    pub mark_loading_start: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    pub name: String,
    pub max_steps: Option<u64>,
    pub max_time_s: Option<f64>,
    pub stop_when: StopWhen,
    pub check_interval_steps: u64,
    pub actions: StageActions,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    MaxSteps,
    MaxTime,
    /// The stop criteria held.
    Settled,
}

impl StopReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::MaxSteps => "max_steps",
            StopReason::MaxTime => "max_time",
            StopReason::Settled => "settled",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct StageOutcome {
    pub reason: StopReason,
    pub steps: u64,
    pub time_s: f64,
}

impl Stage {
    /// Puts the stage's actions in force and makes the forces current.
    pub(crate) fn apply(&self, w: &mut World) -> Result<(), EngineError> {
        let a = &self.actions;
        if let Some(g) = a.gravity_m_s2 {
            w.gravity_m_s2 = g;
        }
        if let Some(mu) = a.friction {
            w.set_friction(mu);
        }
        for &(g, motion) in &a.wall_motions {
            w.walls.groups[g].set_motion(motion);
        }
        if a.zero_velocities {
            w.zero_velocities();
        }
        w.kinetic_damping = a.kinetic_damping;
        if a.mark_loading_start {
            for g in &mut w.walls.groups {
                g.loading_start_m = Some(g.displacement_m);
            }
        }
        // Nothing breaks while radii grow: the growth follows particle indices.
        w.breakage_on = w.breakage.is_some() && a.breakage != Some(false) && a.radius_growth.is_none();
        w.growth = a.radius_growth.map(|(factor, duration_s)| RadiusGrowth::start(&w.particles, factor, duration_s));
        w.refresh_time_step()?;
        ensure_forces(w)
    }

    /// Every stop criterion holds now (false for a stage without criteria).
    pub(crate) fn criteria_hold(&self, w: &World) -> bool {
        let s = &self.stop_when;
        if s.is_empty() {
            return false;
        }
        s.kinetic_energy_below_j.is_none_or(|e| w.energy.kinetic_j < e)
            && (!s.walls_arrived || w.walls.groups.iter().all(|g| g.travel_remaining_m() == 0.0))
            && s.servo_within.is_none_or(|tol| w.walls.servos_within(tol))
            && s.unbalanced_force_ratio_below.is_none_or(|r| {
                (s.load_free_settles && w.max_overlap_ratio < LOAD_FREE_OVERLAP_RATIO) || unbalanced_force_ratio(w) < r
            })
    }
}

/// What a required stop criterion measured when the stage ran out: each criterion with its
/// value and what it wanted.
pub(crate) fn unsettled_state(w: &World, s: &StopWhen) -> String {
    let mut parts = Vec::new();
    if let Some(tol) = s.servo_within {
        for g in &w.walls.groups {
            if let Some((measured, target)) = g.servo_force_and_target_n() {
                parts.push(format!(
                    "servo {} at {:.4e} N of its {:.4e} N target (off by {:.2} %, wanted within {:.2} %)",
                    g.name,
                    measured,
                    target,
                    100.0 * (measured / target - 1.0).abs(),
                    100.0 * tol
                ));
            }
        }
    }
    if let Some(r) = s.unbalanced_force_ratio_below {
        parts.push(format!("unbalanced-force ratio {:.3e} (wanted < {r:.3e})", unbalanced_force_ratio(w)));
    }
    if let Some(e) = s.kinetic_energy_below_j {
        parts.push(format!("kinetic energy {:.3e} J (wanted < {e:.3e} J)", w.energy.kinetic_j));
    }
    if s.walls_arrived {
        parts.push("walls still travelling".into());
    }
    parts.join("; ")
}

/// Where a run is between two steps of a stage: with the world, all it needs to go on exactly
/// as it would have (the stage's own clock excludes relaxation, so that is kept too).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cursor {
    pub stage: usize,
    /// Step and time at which the stage started.
    pub step0: u64,
    pub t0_s: f64,
    /// Steps and time spent relaxing after breakages so far in this stage.
    pub paused_steps: u64,
    pub paused_s: f64,
}
