//! The breakage criterion and what a breakage makes (docs/physics.md §4), as pure functions of one grain:
//! the contact-force anisotropy A_f over 18 fixed bins, the size-dependent tensile strength
//! (optionally with a Weibull spread), the settings that hold them, and the eight-fragment
//! pattern of Tsoungui et al. (1999). `breakage` applies them to a world; `analysis` replays
//! them on a log.

use crate::engine::math::{Rng, Vec2, THICKNESS_M};

/// Fixed global bins of the contact directions: 18 × 20° over [0°, 360°).
pub const ANISOTROPY_BINS: usize = 18;

/// √(6/5): the unscaled pattern fills 5/6 of the parent's area.
pub const FRAGMENT_SCALE: f64 = 1.095_445_115_010_332_2;

/// Random stream of the Weibull strengths (with the particle id: one number per particle, the
/// same whatever the order of tests or the thread count).
const STRENGTH_STREAM: u64 = 0x57E6_1417;

/// How the eight fragments enter the packing. Each conserves the parent's mass exactly; they
/// differ in the room the fragments take at first.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Insertion {
    /// The study's (docs/physics.md §4): the tangent pattern scaled by √(6/5) at the material's density.
    /// The fragments reach 1.048 r and overlap each other and the neighbours at once.
    #[default]
    Enlarged,
    /// The tangent pattern inside the parent, each fragment with the mass of its enlarged
    /// size (a density 6/5 of the material's): no new overlap, 5/6 of the parent's area.
    Inscribed,
    /// Inserted as `Inscribed`, then grown at fixed mass to the enlarged size during the
    /// relaxation that follows, under the constant external load (the study's supplementary
    /// cycling): the packing makes room for the fragments instead of being pushed apart at once.
    Growing,
}

impl Insertion {
    pub fn as_str(self) -> &'static str {
        match self {
            Insertion::Enlarged => "enlarged",
            Insertion::Inscribed => "inscribed",
            Insertion::Growing => "growing",
        }
    }
}

/// What the study calls the crushing model, as scene parameters.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct BreakageSettings {
    /// σ_max,1mm: tensile strength of a disc of radius 1 mm (Pa).
    pub strength_1mm_pa: f64,
    /// k in σ_max(r) = σ_max,1mm (1 mm / r)^k; the study's law is k = 1.
    pub size_exponent: f64,
    /// A disc may break only when A_f exceeds this (the study: 0.33).
    pub anisotropy_threshold: f64,
    /// Discs smaller than this never break.
    pub d_min_break_m: f64,
    /// Weibull modulus m of a per-particle spread: strength = σ_max(r) (−ln U)^(1/m), U uniform
    /// from the seed and the id, so σ_max(r) is the strength 1/e of the discs survive.
    pub weibull_modulus: Option<f64>,
    pub seed: u64,
    /// Steps between breakage checks.
    pub check_interval_steps: u64,
    /// The relaxation after a breakage: until the unbalanced-force ratio is below this, at
    /// most `relaxation_max_steps` steps (a warning when the cap ends it).
    pub relaxation_unbalanced_force_ratio_below: f64,
    pub relaxation_max_steps: u64,
    pub relaxation_check_interval_steps: u64,
    /// How the fragments enter the packing.
    pub insertion: Insertion,
    /// `Insertion::Growing`: steps over which the fragments grow to their final size (the
    /// relaxation lasts at least this long).
    pub growth_steps: u64,
}

impl BreakageSettings {
    /// The study's model (docs/physics.md §1 and §4).
    pub fn study(seed: u64) -> Self {
        BreakageSettings {
            strength_1mm_pa: 5.0e6,
            size_exponent: 1.0,
            anisotropy_threshold: 0.33,
            d_min_break_m: 2.5e-3,
            weibull_modulus: None,
            seed,
            check_interval_steps: 1,
            relaxation_unbalanced_force_ratio_below: 0.01,
            relaxation_max_steps: 50_000,
            relaxation_check_interval_steps: 100,
            insertion: Insertion::Enlarged,
            growth_steps: 2000,
        }
    }

    /// A lower bound of every breakable disc's breaking force F = σ_max(r) π r t, or `None` when
    /// the strengths have no floor (Weibull: any disc may be weak). F ∝ r^(1−k) is monotone, so
    /// its least value over the breakable radii is at one end; a hair below, for rounding.
    pub fn breaking_force_floor_n(&self, radii_m: &[f64]) -> Option<f64> {
        if self.weibull_modulus.is_some() {
            return None;
        }
        let (r_min, r_max) = radii_m.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        let r_lo = r_min.max(0.5 * self.d_min_break_m);
        if !(r_lo > 0.0 && r_lo <= r_max) {
            return None;
        }
        let force = |r: f64| self.strength_pa(0, r) * std::f64::consts::PI * r * THICKNESS_M;
        Some(force(r_lo).min(force(r_max)) * (1.0 - 1e-9))
    }

    /// The strength particle `id` of radius `r` is tested against (Pa).
    pub fn strength_pa(&self, id: u64, radius_m: f64) -> f64 {
        // k = 1 (the study) without a powf: this runs for every loaded disc at every check.
        let ratio = 1e-3 / radius_m;
        let base =
            self.strength_1mm_pa * if self.size_exponent == 1.0 { ratio } else { ratio.powf(self.size_exponent) };
        match self.weibull_modulus {
            None => base,
            Some(m) => {
                let mut rng = Rng::stream(self.seed ^ id.wrapping_mul(0xD6E8_FEB8_6659_FD93), STRENGTH_STREAM);
                // U in (0, 1]: never ln 0.
                let u = 1.0 - rng.uniform();
                base * (-u.ln()).powf(1.0 / m)
            }
        }
    }
}

/// A_f = max_θ f_θ / Σ f_θ over 18 fixed 20° bins of the contact directions, f_θ the sum of the
/// normal force magnitudes in a bin. 0 for a disc without load.
pub fn anisotropy(contacts: impl IntoIterator<Item = (Vec2, f64)>) -> f64 {
    let mut bins = [0.0f64; ANISOTROPY_BINS];
    for (n, f) in contacts {
        bins[bin_of(n)] += f.abs();
    }
    let total: f64 = bins.iter().sum();
    if total > 0.0 {
        bins.iter().fold(0.0f64, |a, &b| a.max(b)) / total
    } else {
        0.0
    }
}

/// The bin of a direction: angle in [0, 2π) over 20°.
pub fn bin_of(n: Vec2) -> usize {
    let mut a = n.y.atan2(n.x);
    if a < 0.0 {
        a += std::f64::consts::TAU;
    }
    ((a / std::f64::consts::TAU * ANISOTROPY_BINS as f64) as usize).min(ANISOTROPY_BINS - 1)
}

/// The eight fragments of a parent at `x` with radius `r`, oriented by the unit vector `e_f`
/// towards its F_max contact: (centre, radius). `scale` is 1 for the mutually tangent pattern
/// and `FRAGMENT_SCALE` for the mass-conserving one; centres do not depend on it.
pub fn fragment_pattern(x: Vec2, r: f64, e_f: Vec2, scale: f64) -> [(Vec2, f64); 8] {
    let e_p = e_f.perp();
    let (big, mid, small) = (scale * r / 2.0, scale * r / 3.0, scale * r / 6.0);
    let a = e_f * (2.0 * r / 3.0);
    let b = e_p * (r / 2.0);
    [
        (x + b, big),
        (x - b, big),
        (x + a, mid),
        (x - a, mid),
        (x + a + b, small),
        (x + a - b, small),
        (x - a + b, small),
        (x - a - b, small),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(deg: f64) -> Vec2 {
        let a = deg.to_radians();
        Vec2::new(a.cos(), a.sin())
    }

    #[test]
    fn anisotropy_of_hand_built_contact_sets() {
        // Three equal forces at 120°: one bin each, 1/3.
        let a = anisotropy([(dir(10.0), 5.0), (dir(130.0), 5.0), (dir(250.0), 5.0)]);
        assert!((a - 1.0 / 3.0).abs() < 1e-15);
        // A hydrostatic cross: 1/4.
        let a = anisotropy([(dir(5.0), 2.0), (dir(95.0), 2.0), (dir(185.0), 2.0), (dir(275.0), 2.0)]);
        assert!((a - 0.25).abs() < 1e-15);
        // Two forces in one bin (0–20°) against one: (3 + 4) / (3 + 4 + 7) = 1/2.
        let a = anisotropy([(dir(1.0), 3.0), (dir(19.0), 4.0), (dir(180.0 + 10.0), 7.0)]);
        assert!((a - 0.5).abs() < 1e-15);
        // A disc between two platens: 1/2; no load: 0.
        assert_eq!(anisotropy([(dir(90.0), 1.0), (dir(270.0), 1.0)]), 0.5);
        assert_eq!(anisotropy([]), 0.0);
        // Bins are [0°, 20°), [20°, 40°), …: 359.9° is the last, −0.1° too.
        assert_eq!(bin_of(dir(359.9)), 17);
        assert_eq!(bin_of(dir(-0.1)), 17);
        assert_eq!(bin_of(dir(20.1)), 1);
    }

    #[test]
    fn the_unscaled_pattern_is_mutually_tangent_inside_the_parent() {
        let (x, r) = (Vec2::new(0.3, -0.2), 0.01);
        let pat = fragment_pattern(x, r, dir(37.0), 1.0);
        let tol = 1e-15 * 4.0;
        for (k, &(c, rf)) in pat.iter().enumerate() {
            // Inside the parent, touching it (every fragment of this pattern touches the rim).
            assert!(((c - x).norm() + rf - r).abs() < tol, "fragment {k} is not inscribed");
            for &(c2, r2) in &pat[..k] {
                let d = (c - c2).norm();
                assert!(d > 1e-6 * r, "two centres coincide");
                assert!(d >= rf + r2 - tol, "fragments overlap");
            }
        }
        // Tangencies: each half touches both thirds and all four sixths touch a half and a third.
        let touching = |a: usize, b: usize| ((pat[a].0 - pat[b].0).norm() - pat[a].1 - pat[b].1).abs() < tol;
        for (a, b) in [(0, 2), (0, 3), (1, 2), (1, 3), (4, 0), (4, 2), (7, 1), (7, 3)] {
            assert!(touching(a, b), "{a} and {b} are not tangent");
        }
        // Area: 5/6 of the parent unscaled, all of it scaled.
        let area = |s: f64| fragment_pattern(x, r, dir(37.0), s).iter().map(|(_, rf)| rf * rf).sum::<f64>();
        assert!((area(1.0) / (r * r) - 5.0 / 6.0).abs() < 1e-15);
        assert!((area(FRAGMENT_SCALE) / (r * r) - 1.0).abs() < 1e-15);
        assert!((FRAGMENT_SCALE * FRAGMENT_SCALE - 1.2).abs() < 1e-15);
    }

    #[test]
    fn the_study_law_breaks_every_radius_at_the_same_force() {
        // σ_t = F/(π r t) ≥ σ₁ (1 mm / r) ⇔ F ≥ π t σ₁ · 1 mm ≈ 15.7 kN, for any r.
        let s = BreakageSettings::study(1);
        for r in [1.3e-3, 5e-3, 30e-3] {
            let f = s.strength_pa(0, r) * std::f64::consts::PI * r * THICKNESS_M;
            assert!((f - std::f64::consts::PI * 5.0e6 * 1e-3).abs() < 1e-9, "{f}");
        }
    }

    #[test]
    fn weibull_strengths_are_per_particle_and_follow_the_law() {
        let s = BreakageSettings { weibull_modulus: Some(3.0), ..BreakageSettings::study(7) };
        assert_eq!(s.strength_pa(42, 0.01), s.strength_pa(42, 0.01));
        assert_ne!(s.strength_pa(42, 0.01), s.strength_pa(43, 0.01));
        // Survival P(σ > x) = exp(−(x/σ₀)^m): a third of the discs (1/e) are stronger than σ₀.
        let n = 20_000;
        let base = BreakageSettings::study(7).strength_pa(0, 0.01);
        let stronger = (0..n).filter(|&id| s.strength_pa(id, 0.01) > base).count() as f64 / n as f64;
        let sigma = ((1.0 / std::f64::consts::E) * (1.0 - 1.0 / std::f64::consts::E) / n as f64).sqrt();
        assert!((stronger - 1.0 / std::f64::consts::E).abs() < 4.5 * sigma, "{stronger}");
    }
}
