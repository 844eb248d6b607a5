//! Stages: small state machines with a stop condition, run one after another.
//!
//! A stage first applies its actions (gravity, friction, wall motions), then steps until a
//! limit or its stop criteria hold. Criteria are checked every `check_interval_steps`.

use crate::boundary::WallMotion;
use crate::math::Vec2;
use crate::measure::{stored_energy, unbalanced_force_ratio};
use crate::sink::EventSink;
use crate::stepper::{ensure_forces, step};
use crate::world::{EngineError, RadiusGrowth, World};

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
    /// Criteria are not checked before this much stage time has passed.
    pub min_time_s: f64,
}

impl StopWhen {
    pub fn is_empty(&self) -> bool {
        self.kinetic_energy_below_j.is_none() && self.unbalanced_force_ratio_below.is_none() && !self.walls_arrived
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
    fn apply(&self, w: &mut World) -> Result<(), EngineError> {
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
        w.growth = a.radius_growth.map(|(factor, duration_s)| RadiusGrowth::start(&w.particles, factor, duration_s));
        w.refresh_time_step()?;
        ensure_forces(w)
    }

    fn criteria_hold(&self, w: &World) -> bool {
        let s = &self.stop_when;
        if s.is_empty() {
            return false;
        }
        s.kinetic_energy_below_j.is_none_or(|e| w.energy.kinetic_j < e)
            && (!s.walls_arrived || w.walls.groups.iter().all(|g| g.travel_remaining_m() == 0.0))
            && s.unbalanced_force_ratio_below.is_none_or(|r| {
                (s.load_free_settles && w.max_overlap_ratio < LOAD_FREE_OVERLAP_RATIO) || unbalanced_force_ratio(w) < r
            })
    }
}

/// Sets the energy ledger's starting point (only at step 0, so a continued run keeps its account).
fn start_ledger(w: &mut World) {
    if w.step == 0 {
        let ke = crate::measure::kinetic_energy_j(w);
        let el = stored_energy(w);
        w.energy.initial_kinetic_j = ke;
        w.energy.initial_stored_j = el;
        w.energy.kinetic_j = ke;
        w.energy.input_bound_j = ke + el;
    }
}

/// Runs one stage to its end.
pub fn run_stage(
    w: &mut World,
    index: usize,
    stage: &Stage,
    sink: &mut dyn EventSink,
) -> Result<StageOutcome, EngineError> {
    stage.apply(w)?;
    let sink_err = |w: &World, e: crate::sink::SinkError| EngineError::Sink { step: w.step, message: e.to_string() };
    sink.stage_started(w, index, stage).map_err(|e| sink_err(w, e))?;
    let (step0, t0) = (w.step, w.time_s);
    let interval = stage.check_interval_steps.max(1);
    let reason = loop {
        let steps = w.step - step0;
        let elapsed = w.time_s - t0;
        if stage.max_steps.is_some_and(|n| steps >= n) {
            break StopReason::MaxSteps;
        }
        // Half a step of tolerance so a duration that is a multiple of Δt ends on time.
        if stage.max_time_s.is_some_and(|t| elapsed >= t - 0.5 * w.dt_s) {
            break StopReason::MaxTime;
        }
        if steps % interval == 0 && elapsed >= stage.stop_when.min_time_s && steps > 0 && stage.criteria_hold(w) {
            break StopReason::Settled;
        }
        step(w)?;
        sink.step_done(w).map_err(|e| sink_err(w, e))?;
        if sink.interrupted() {
            return Err(EngineError::Interrupted { step: w.step, time_s: w.time_s });
        }
    };
    w.growth = None;
    w.kinetic_damping = false;
    let outcome = StageOutcome { reason, steps: w.step - step0, time_s: w.time_s - t0 };
    sink.stage_ended(w, index, stage, &outcome).map_err(|e| sink_err(w, e))?;
    Ok(outcome)
}

/// Runs all stages in order. The sink's `run_ended` is called whatever happens.
pub fn run(w: &mut World, stages: &[Stage], sink: &mut dyn EventSink) -> Result<Vec<StageOutcome>, EngineError> {
    let result = (|| {
        w.refresh_time_step()?;
        ensure_forces(w)?;
        start_ledger(w);
        sink.run_started(w).map_err(|e| EngineError::Sink { step: w.step, message: e.to_string() })?;
        let mut outcomes = Vec::new();
        for (i, s) in stages.iter().enumerate() {
            outcomes.push(run_stage(w, i, s, sink)?);
        }
        Ok(outcomes)
    })();
    let end = sink.run_ended(w, result.as_ref().map(|_| ()));
    match (result, end) {
        (Err(e), _) => Err(e),
        (Ok(_), Err(e)) => Err(EngineError::Sink { step: w.step, message: e.to_string() }),
        (Ok(o), Ok(())) => Ok(o),
    }
}
