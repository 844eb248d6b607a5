//! The numerics a scene may set: the Verlet skin (`contact.verlet_skin_m`), the time step and
//! the guard.

use super::raw::{RawGuard, RawTimeStep};
use super::{Ctx, SceneError};
use crate::engine::integrate::Dashpot;
use crate::engine::world::{GuardSettings, TimeStepPolicy};

/// The Verlet skin: the scene's, else a quarter of the smallest radius `min_radius` (infinite
/// without particles).
pub(super) fn verlet_skin(c: &Ctx, skin_m: Option<f64>, min_radius: f64) -> Result<f64, SceneError> {
    Ok(match skin_m {
        Some(s) => c.positive("contact.verlet_skin_m", s)?,
        // A quarter of the smallest radius: the accuracy benchmark's cheapest skin (the Verlet
        // bound is exact, so the skin changes only the cost).
        None if min_radius.is_finite() => 0.25 * min_radius,
        None => 1e-3,
    })
}

/// `[time_step]`: the safety factor (beyond 1 only if allowed), a fixed Δt, the dashpot scheme.
pub(super) fn time_step(c: &Ctx, raw: &RawTimeStep) -> Result<TimeStepPolicy, SceneError> {
    let mut time_step = TimeStepPolicy { allow_beyond_limit: raw.allow_beyond_limit, ..Default::default() };
    if let Some(f) = raw.safety_factor {
        let max = if time_step.allow_beyond_limit { 10.0 } else { 1.0 };
        if !(f > 0.0 && f <= max) {
            let expected = if time_step.allow_beyond_limit {
                "a number in (0, 10]"
            } else {
                "a number in (0, 1] (beyond 1 only with time_step.allow_beyond_limit = true)"
            };
            return Err(c.invalid("time_step.safety_factor", f, expected));
        }
        time_step.safety_factor = f;
    }
    time_step.fixed_dt_s = raw.fixed_dt_s.map(|d| c.positive("time_step.fixed_dt_s", d)).transpose()?;
    if let Some(n) = raw.steps_per_contact {
        if !(n == 0.0 || (1.0..=1e6).contains(&n)) {
            return Err(c.invalid(
                "time_step.steps_per_contact",
                n,
                "0 (Δt from stability alone) or a number of steps per contact in [1, 1e6]",
            ));
        }
        time_step.steps_per_contact = n;
    }
    time_step.dashpot = match raw.dashpot.as_deref() {
        None => Dashpot::default(),
        Some("explicit") => Dashpot::Explicit,
        Some("semi_implicit") => Dashpot::SemiImplicit,
        Some(other) => {
            return Err(c.invalid("time_step.dashpot", format!("{other:?}"), "\"explicit\" or \"semi_implicit\""))
        }
    };
    Ok(time_step)
}

/// `[guard]`: what the step refuses as an instability.
pub(super) fn guard(c: &Ctx, raw: &RawGuard) -> Result<GuardSettings, SceneError> {
    let mut guard = GuardSettings::default();
    if let Some(r) = raw.max_overlap_ratio {
        guard.max_overlap_ratio = c.positive("guard.max_overlap_ratio", r)?;
    }
    if let Some(e) = raw.energy_factor {
        if !(e.is_finite() && e >= 1.0) {
            return Err(c.invalid("guard.energy_factor", e, "a number ≥ 1"));
        }
        guard.energy_factor = e;
    }
    if let Some(r) = raw.max_step_ratio {
        guard.max_step_ratio = c.positive("guard.max_step_ratio", r)?;
    }
    Ok(guard)
}
