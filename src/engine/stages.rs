//! Running stages one after another: each applies its actions, then steps until a limit or its
//! stop criteria hold (checked every `check_interval_steps`); between two steps the breakage
//! transaction and the relaxation after it (whose steps the stage's clock does not count).

use crate::engine::criterion::{Insertion, FRAGMENT_SCALE};
use crate::engine::math::Vec2;
use crate::engine::measure::{stored_energy, unbalanced_force_ratio};
use crate::engine::sink::EventSink;
use crate::engine::stage::{unsettled_state, Cursor, Stage, StageOutcome, StopReason};
use crate::engine::stepper::{ensure_forces, step};
use crate::engine::world::{EngineError, RadiusGrowth, World};

/// Breaks every disc that meets the criterion now (if the stage allows it and a check is due)
/// and reports each breakage; the new fragments' ids (empty when nothing broke).
fn crush(w: &mut World, sink: &mut dyn EventSink) -> Result<Vec<u64>, EngineError> {
    // Nothing is cloned or allocated per step: the settings are borrowed for the search, and the
    // energies are only taken around an actual replacement.
    let found = match &w.breakage {
        Some(s) if w.breakage_on && w.step.is_multiple_of(s.check_interval_steps.max(1)) => {
            crate::engine::breakage::find(w, s)
        }
        _ => return Ok(Vec::new()),
    };
    let before = |w: &World| w.particles.kinetic_energy_j() + stored_energy(w);
    if found.is_empty() {
        return Ok(Vec::new());
    }
    w.synchronize_velocities();
    let energy0 = before(w);
    let insertion = w.breakage.as_ref().map_or(Insertion::Enlarged, |s| s.insertion);
    let events = crate::engine::breakage::replace(w, &found, insertion);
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

/// The study's supplementary cycles after a breakage (docs/physics.md §4): prescribed wall motions paused,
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
    // The enlarged fragments start overlapped (docs/physics.md §4: up to ≈ 0.1 of a parent radius, more for a
    // small fragment next to a loaded contact). That is geometry, not instability: the guard
    // allows what the insertion made (+10 %) while it relaxes, and catches any growth beyond.
    let guard = w.guard.max_overlap_ratio;
    w.guard.max_overlap_ratio = guard.max(1.1 * w.max_overlap_ratio);
    let sink_err =
        |w: &World, e: crate::engine::sink::SinkError| EngineError::Sink { step: w.step, message: e.to_string() };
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
    let sink_err =
        |w: &World, e: crate::engine::sink::SinkError| EngineError::Sink { step: w.step, message: e.to_string() };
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

/// What `run` does before its first stage: Δt and the forces at the start, the ledger's initial
/// energies (at step 0), and the sink told. A caller that runs stages one at a time
/// (`run_stage`) starts with this and ends with `EventSink::run_ended`.
pub fn start_run(w: &mut World, first: Option<&Stage>, sink: &mut dyn EventSink) -> Result<(), EngineError> {
    w.refresh_time_step()?;
    ensure_forces(w)?;
    start_ledger(w);
    sink.run_started(w, first).map_err(|e| EngineError::Sink { step: w.step, message: e.to_string() })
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
            start_run(w, stages.first(), sink)?;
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
