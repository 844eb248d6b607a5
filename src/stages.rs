//! Stages: small state machines with a stop condition, run one after another.
//!
//! A stage first applies its actions (gravity, friction, wall motions), then steps until a
//! limit or its stop criteria hold. Criteria are checked every `check_interval_steps`.

use crate::boundary::WallMotion;
use crate::criterion::{Insertion, FRAGMENT_SCALE};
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

    fn criteria_hold(&self, w: &World) -> bool {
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
fn unsettled_state(w: &World, s: &StopWhen) -> String {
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

/// Breaks every disc that meets the criterion now (if the stage allows it and a check is due)
/// and reports each breakage; the new fragments' ids (empty when nothing broke).
fn crush(w: &mut World, sink: &mut dyn EventSink) -> Result<Vec<u64>, EngineError> {
    // Nothing is cloned or allocated per step: the settings are borrowed for the search, and the
    // energies are only taken around an actual replacement.
    let found = match &w.breakage {
        Some(s) if w.breakage_on && w.step.is_multiple_of(s.check_interval_steps.max(1)) => crate::breakage::find(w, s),
        _ => return Ok(Vec::new()),
    };
    let before = |w: &World| w.particles.kinetic_energy_j() + stored_energy(w);
    if found.is_empty() {
        return Ok(Vec::new());
    }
    w.synchronize_velocities();
    let energy0 = before(w);
    let insertion = w.breakage.as_ref().map_or(Insertion::Enlarged, |s| s.insertion);
    let events = crate::breakage::replace(w, &found, insertion);
    // The fragments' forces, so the state the sink sees is consistent again. The guard's overlap
    // check waits for the relaxation, which allows the insertion's overlaps.
    w.refresh_time_step()?;
    let guard = std::mem::replace(&mut w.guard.max_overlap_ratio, f64::INFINITY);
    let forces = ensure_forces(w);
    w.guard.max_overlap_ratio = guard;
    forces?;
    let put_in = before(w) - energy0;
    w.energy.breakage_energy_j += put_in;
    w.energy.input_bound_j += put_in.abs();
    w.energy.kinetic_j = w.particles.kinetic_energy_j();
    for e in &events {
        sink.breakage(w, e).map_err(|e| EngineError::Sink { step: w.step, message: e.to_string() })?;
    }
    Ok(events.iter().flat_map(|e| e.fragments.iter().map(|f| f.id)).collect())
}

/// The study's supplementary cycles after a breakage (SPEC §4): prescribed wall motions paused,
/// servos and free walls still acting, no breakage, Δt from the new smallest masses, until the
/// unbalanced-force ratio is below the threshold or the step cap ends it (with a warning).
///
/// With `Insertion::Growing` the fragments (`fragments`, by id) grow at fixed mass from their
/// inscribed to their mass-conserving size over the first `growth_steps`, and the relaxation
/// lasts at least that long. What the relaxation moved each wall group is appended to its
/// `relaxation_moves_m`.
fn relax(w: &mut World, sink: &mut dyn EventSink, fragments: &[u64]) -> Result<(), EngineError> {
    let Some(s) = w.breakage.clone() else { return Ok(()) };
    let saved = w.walls.pause_prescribed();
    let was_on = std::mem::replace(&mut w.breakage_on, false);
    let start_m: Vec<Vec2> = w.walls.groups.iter().map(|g| g.displacement_m).collect();
    let growing = s.insertion == Insertion::Growing && !fragments.is_empty();
    let saved_growth = if growing {
        let members: Vec<usize> = fragments.iter().filter_map(|&id| w.particles.index_of(id)).collect();
        let duration_s = s.growth_steps.max(1) as f64 * w.dt_s;
        w.growth.replace(RadiusGrowth::of_members(&w.particles, members, FRAGMENT_SCALE, duration_s))
    } else {
        w.growth.take()
    };
    let grown = |w: &World| w.growth.as_ref().is_none_or(|g| g.finished());
    // The enlarged fragments start overlapped (SPEC §4: up to ≈ 0.1 of a parent radius, more for a
    // small fragment next to a loaded contact). That is geometry, not instability: the guard
    // allows what the insertion made (+10 %) while it relaxes, and catches any growth beyond.
    let guard = w.guard.max_overlap_ratio;
    w.guard.max_overlap_ratio = guard.max(1.1 * w.max_overlap_ratio);
    let sink_err = |w: &World, e: crate::sink::SinkError| EngineError::Sink { step: w.step, message: e.to_string() };
    let check = s.relaxation_check_interval_steps.max(1);
    let mut n = 0u64;
    let result = loop {
        if n.is_multiple_of(check)
            && n > 0
            && grown(w)
            && unbalanced_force_ratio(w) < s.relaxation_unbalanced_force_ratio_below
        {
            break Ok(());
        }
        if n >= s.relaxation_max_steps {
            let message = format!(
                "relaxation after breakage at step {} stopped by its cap of {} steps with an unbalanced-force ratio \
                 of {:.3e} (wanted < {:.3e}); loading resumes",
                w.step - n,
                s.relaxation_max_steps,
                unbalanced_force_ratio(w),
                s.relaxation_unbalanced_force_ratio_below
            );
            break sink.warning(w, &message).map_err(|e| sink_err(w, e));
        }
        if let Err(e) = step(w) {
            break Err(e);
        }
        n += 1;
        if let Err(e) = sink.step_done(w) {
            break Err(sink_err(w, e));
        }
        if sink.interrupted() {
            break Err(EngineError::Interrupted { step: w.step, time_s: w.time_s });
        }
    };
    w.breakage_on = was_on;
    w.guard.max_overlap_ratio = guard;
    w.growth = saved_growth;
    for (g, d0) in w.walls.groups.iter_mut().zip(start_m) {
        g.relaxation_moves_m.push(g.displacement_m - d0);
    }
    let result = match result {
        Ok(()) if w.max_overlap_ratio > guard => Err(EngineError::UnrelaxedBreakage {
            step: w.step,
            particle_id: w.max_overlap_particle,
            overlap_ratio: w.max_overlap_ratio,
            limit: guard,
        }),
        other => other,
    };
    w.walls.resume(saved);
    result
}

/// Sets the energy ledger's starting point (only at step 0, so a continued run keeps its account).
fn start_ledger(w: &mut World) {
    if w.step == 0 {
        let ke = w.particles.kinetic_energy_j();
        let el = stored_energy(w);
        w.energy.initial_kinetic_j = ke;
        w.energy.initial_stored_j = el;
        w.energy.kinetic_j = ke;
        w.energy.input_bound_j = ke + el;
    }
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

/// Runs one stage to its end.
pub fn run_stage(
    w: &mut World,
    index: usize,
    stage: &Stage,
    sink: &mut dyn EventSink,
) -> Result<StageOutcome, EngineError> {
    run_stage_from(w, index, stage, sink, None)
}

/// A stage from its start, or (`resume`) from a cursor a checkpoint saved: then the stage's
/// actions are already in the world and its start was already reported.
fn run_stage_from(
    w: &mut World,
    index: usize,
    stage: &Stage,
    sink: &mut dyn EventSink,
    resume: Option<Cursor>,
) -> Result<StageOutcome, EngineError> {
    let sink_err = |w: &World, e: crate::sink::SinkError| EngineError::Sink { step: w.step, message: e.to_string() };
    let mut at = match resume {
        Some(c) => c,
        None => {
            stage.apply(w)?;
            sink.stage_started(w, index, stage).map_err(|e| sink_err(w, e))?;
            Cursor { stage: index, step0: w.step, t0_s: w.time_s, paused_steps: 0, paused_s: 0.0 }
        }
    };
    let (step0, t0) = (at.step0, at.t0_s);
    let interval = stage.check_interval_steps.max(1);
    let reason = loop {
        sink.between_steps(w, &at).map_err(|e| sink_err(w, e))?;
        // Relaxation after breakage pauses the stage: its steps and time do not count.
        let (paused_steps, paused_s) = (at.paused_steps, at.paused_s);
        let steps = w.step - step0 - paused_steps;
        let elapsed = w.time_s - t0 - paused_s;
        if stage.max_steps.is_some_and(|n| steps >= n) {
            break StopReason::MaxSteps;
        }
        // Half a step of tolerance so a duration that is a multiple of Δt ends on time.
        if stage.max_time_s.is_some_and(|t| elapsed >= t - 0.5 * w.dt_s) {
            break StopReason::MaxTime;
        }
        if steps.is_multiple_of(interval)
            && elapsed >= stage.stop_when.min_time_s
            && steps > 0
            && stage.criteria_hold(w)
        {
            break StopReason::Settled;
        }
        step(w)?;
        let fragments = crush(w, sink)?;
        sink.step_done(w).map_err(|e| sink_err(w, e))?;
        if sink.interrupted() {
            return Err(EngineError::Interrupted { step: w.step, time_s: w.time_s });
        }
        if !fragments.is_empty() {
            let (s0, t) = (w.step, w.time_s);
            relax(w, sink, &fragments)?;
            at.paused_steps += w.step - s0;
            at.paused_s += w.time_s - t;
        }
    };
    if stage.stop_when.required && reason != StopReason::Settled {
        return Err(EngineError::Unsettled {
            step: w.step,
            time_s: w.time_s,
            stage: stage.name.clone(),
            limit: match reason {
                StopReason::MaxSteps => format!("{} steps", stage.max_steps.unwrap_or_default()),
                _ => format!("{} s", stage.max_time_s.unwrap_or_default()),
            },
            state: unsettled_state(w, &stage.stop_when),
        });
    }
    w.growth = None;
    w.kinetic_damping = false;
    w.breakage_on = false;
    let outcome = StageOutcome { reason, steps: w.step - step0, time_s: w.time_s - t0 };
    sink.stage_ended(w, index, stage, &outcome).map_err(|e| sink_err(w, e))?;
    Ok(outcome)
}

/// Runs all stages in order. The sink's `run_ended` is called whatever happens.
pub fn run(w: &mut World, stages: &[Stage], sink: &mut dyn EventSink) -> Result<Vec<StageOutcome>, EngineError> {
    run_from(w, stages, sink, None)
}

/// `run`, or (`resume`) its continuation from a checkpoint's world and cursor: bit for bit what
/// the uninterrupted run would have done from there. Outcomes are those of the stages run here.
pub fn run_from(
    w: &mut World,
    stages: &[Stage],
    sink: &mut dyn EventSink,
    resume: Option<Cursor>,
) -> Result<Vec<StageOutcome>, EngineError> {
    let result = (|| {
        if resume.is_none() {
            w.refresh_time_step()?;
            ensure_forces(w)?;
            start_ledger(w);
            sink.run_started(w).map_err(|e| EngineError::Sink { step: w.step, message: e.to_string() })?;
        }
        let first = resume.map_or(0, |c| c.stage);
        if resume.is_some() && first >= stages.len() {
            return Err(EngineError::Resume(format!(
                "the checkpoint is in stage {first}, the scene has {} stages",
                stages.len()
            )));
        }
        let mut outcomes = Vec::new();
        for (i, s) in stages.iter().enumerate().skip(first) {
            outcomes.push(run_stage_from(w, i, s, sink, resume.filter(|_| i == first))?);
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
