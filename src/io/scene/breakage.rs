//! `[breakage]`: the strength law, the check's interval, how fragments enter and the
//! relaxation after a breakage.

use super::raw::RawBreakage;
use super::{Ctx, SceneError};
use crate::engine::criterion::{BreakageSettings, Insertion};

/// `[breakage]` → `BreakageSettings`; defaults are the study's (docs/physics.md §1, §4).
pub(super) fn settings(c: &Ctx, b: &RawBreakage, seed: u64) -> Result<BreakageSettings, SceneError> {
    let d = BreakageSettings::study(seed);
    let whole = |key: &str, v: Option<u64>, default: u64| match v {
        Some(0) => Err(c.invalid(key, 0, "a whole number ≥ 1")),
        Some(n) => Ok(n),
        None => Ok(default),
    };
    let threshold = b.anisotropy_threshold.unwrap_or(d.anisotropy_threshold);
    if !(threshold.is_finite() && (0.0..1.0).contains(&threshold)) {
        return Err(c.invalid(
            "breakage.anisotropy_threshold",
            threshold,
            "a number in [0, 1) (A_f lies in [1/18, 1])",
        ));
    }
    let insertion = match b.insertion.as_deref() {
        None => d.insertion,
        Some(name) => [Insertion::Enlarged, Insertion::Inscribed, Insertion::Growing]
            .into_iter()
            .find(|i| i.as_str() == name)
            .ok_or_else(|| {
                c.invalid("breakage.insertion", format!("{name:?}"), "\"enlarged\", \"inscribed\" or \"growing\"")
            })?,
    };
    let r = &b.relaxation;
    Ok(BreakageSettings {
        strength_1mm_pa: c.positive("breakage.strength_1mm_pa", b.strength_1mm_pa.unwrap_or(d.strength_1mm_pa))?,
        size_exponent: c.finite("breakage.size_exponent", b.size_exponent.unwrap_or(d.size_exponent))?,
        anisotropy_threshold: threshold,
        d_min_break_m: c.non_negative("breakage.d_min_break_m", b.d_min_break_m.unwrap_or(d.d_min_break_m))?,
        weibull_modulus: b.weibull_modulus.map(|m| c.positive("breakage.weibull_modulus", m)).transpose()?,
        seed,
        check_interval_steps: whole("breakage.check_interval_steps", b.check_interval_steps, d.check_interval_steps)?,
        relaxation_unbalanced_force_ratio_below: c.positive(
            "breakage.relaxation.unbalanced_force_ratio_below",
            r.unbalanced_force_ratio_below.unwrap_or(d.relaxation_unbalanced_force_ratio_below),
        )?,
        relaxation_max_steps: whole("breakage.relaxation.max_steps", r.max_steps, d.relaxation_max_steps)?,
        relaxation_check_interval_steps: whole(
            "breakage.relaxation.check_interval_steps",
            r.check_interval_steps,
            d.relaxation_check_interval_steps,
        )?,
        insertion,
        growth_steps: whole("breakage.relaxation.growth_steps", r.growth_steps, d.growth_steps)?,
    })
}
