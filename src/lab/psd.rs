//! Gradings and size distributions (docs/physics.md §2): the cumulative mass distribution Φ(D), the
//! number density of diameters p(D) = (dΦ/dD / V_D) / ∫ dΦ/V_D with V_D = π D²/4, its CDF and
//! inverse in closed form, the two samplers, and the mass PSD of a particle set.
//!
//! A table is interpolated linearly in ln D, so on each interval dΦ/dD = s/D and every integral
//! of p is closed-form: sampling is exact, not a quadrature.

use crate::engine::math::Rng;

/// A cumulative mass distribution on [D₁, D₂] with Φ(D₁) = 0 and Φ(D₂) = 1.
#[derive(Clone, Debug, PartialEq)]
pub enum Grading {
    /// `Φ(D) = (Dⁿ − D₁ⁿ) / (D₂ⁿ − D₁ⁿ)`, n > 0 (docs/physics.md §2's stand-in for the study's Figure 3a).
    PowerLaw { d_min_m: f64, d_max_m: f64, exponent: f64 },
    /// Points (D_k, Φ_k), D strictly increasing, Φ non-decreasing from 0 to 1.
    Table { diameters_m: Vec<f64>, passing: Vec<f64> },
}

/// Which field of a grading is wrong, its value, and what was expected.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidGrading {
    pub field: String,
    pub value: String,
    pub expected: String,
}

fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> InvalidGrading {
    InvalidGrading { field: field.into(), value: value.to_string(), expected: expected.into() }
}

impl Grading {
    /// Checks the grading and returns it; the error names the field.
    pub fn validated(self) -> Result<Grading, InvalidGrading> {
        match &self {
            Grading::PowerLaw { d_min_m, d_max_m, exponent } => {
                if !(d_min_m.is_finite() && *d_min_m > 0.0) {
                    return Err(invalid("d_min_m", d_min_m, "a positive diameter (m)"));
                }
                if !(d_max_m.is_finite() && d_max_m > d_min_m) {
                    return Err(invalid("d_max_m", d_max_m, &format!("a diameter > d_min_m = {d_min_m} m")));
                }
                // Beyond ≈ 20, D^n under- or overflows for grain sizes in metres (Φ turns NaN), and
                // Φ is a step at D₂ anyway: a narrow grading says that better.
                if !(exponent.is_finite() && *exponent > 0.0 && *exponent <= 20.0) {
                    return Err(invalid(
                        "exponent",
                        exponent,
                        "an exponent n in (0, 20] (Φ must increase with D; larger n is a step at D₂)",
                    ));
                }
            }
            Grading::Table { diameters_m: d, passing: phi } => {
                if d.len() < 2 || d.len() != phi.len() {
                    return Err(invalid(
                        "passing",
                        format!("{} values for {} diameters", phi.len(), d.len()),
                        "at least two points, one passing fraction per diameter",
                    ));
                }
                for k in 0..d.len() {
                    if !(d[k].is_finite() && d[k] > 0.0) {
                        return Err(invalid(&format!("diameters_m[{k}]"), d[k], "a positive diameter (m)"));
                    }
                    if k > 0 && d[k] <= d[k - 1] {
                        return Err(invalid(
                            &format!("diameters_m[{k}]"),
                            d[k],
                            &format!("strictly increasing diameters (> diameters_m[{}] = {})", k - 1, d[k - 1]),
                        ));
                    }
                    if !(phi[k].is_finite() && (0.0..=1.0).contains(&phi[k])) {
                        return Err(invalid(&format!("passing[{k}]"), phi[k], "a mass fraction in [0, 1]"));
                    }
                    if k > 0 && phi[k] < phi[k - 1] {
                        return Err(invalid(
                            &format!("passing[{k}]"),
                            phi[k],
                            &format!("a non-decreasing curve (≥ passing[{}] = {})", k - 1, phi[k - 1]),
                        ));
                    }
                }
                if phi[0] != 0.0 {
                    return Err(invalid("passing[0]", phi[0], "0 (the grading starts at D₁ with nothing passing)"));
                }
                let last = phi.len() - 1;
                if phi[last] != 1.0 {
                    return Err(invalid(&format!("passing[{last}]"), phi[last], "1 (everything passes D₂)"));
                }
            }
        }
        Ok(self)
    }

    pub fn d_min_m(&self) -> f64 {
        match self {
            Grading::PowerLaw { d_min_m, .. } => *d_min_m,
            Grading::Table { diameters_m, .. } => diameters_m[0],
        }
    }

    pub fn d_max_m(&self) -> f64 {
        match self {
            Grading::PowerLaw { d_max_m, .. } => *d_max_m,
            Grading::Table { diameters_m, .. } => diameters_m[diameters_m.len() - 1],
        }
    }

    /// Φ(D): mass fraction of diameters ≤ D.
    pub fn mass_passing(&self, d: f64) -> f64 {
        let (d1, d2) = (self.d_min_m(), self.d_max_m());
        if d <= d1 {
            return 0.0;
        }
        if d >= d2 {
            return 1.0;
        }
        match self {
            Grading::PowerLaw { exponent: n, .. } => (d.powf(*n) - d1.powf(*n)) / (d2.powf(*n) - d1.powf(*n)),
            Grading::Table { diameters_m: ds, passing } => {
                let k = ds.partition_point(|&x| x <= d) - 1;
                let t = (d / ds[k]).ln() / (ds[k + 1] / ds[k]).ln();
                passing[k] + t * (passing[k + 1] - passing[k])
            }
        }
    }

    /// The same curve in the form sampling needs.
    pub fn number_distribution(&self) -> NumberDistribution {
        let (d1, d2) = (self.d_min_m(), self.d_max_m());
        match self {
            Grading::PowerLaw { exponent, .. } => {
                NumberDistribution::PowerLaw { d1, d2, m: exponent - 2.0, l2: (d2 / d1).ln() }
            }
            Grading::Table { diameters_m: ds, passing } => {
                // On interval k, dΦ/dD = s_k / D and dN ∝ dΦ / V_D = (4 s_k / π) D⁻³ dD, whose
                // integral from D_k is (2 s_k / π)(D_k⁻² − D⁻²).
                let mut slope = Vec::with_capacity(ds.len() - 1);
                let mut cum = vec![0.0];
                for k in 0..ds.len() - 1 {
                    let s = (passing[k + 1] - passing[k]) / (ds[k + 1] / ds[k]).ln();
                    slope.push(s);
                    let w = 2.0 * s / std::f64::consts::PI * (ds[k].powi(-2) - ds[k + 1].powi(-2));
                    cum.push(cum[k] + w);
                }
                NumberDistribution::Table { d: ds.clone(), slope, cum }
            }
        }
    }
}

/// The number distribution of diameters derived from a grading: density, CDF and inverse.
#[derive(Clone, Debug, PartialEq)]
pub enum NumberDistribution {
    /// p ∝ D^(n−3): with m = n − 2 and L = ln(D/D₁), F = expm1(m L) / expm1(m L₂) (L / L₂ at m = 0).
    PowerLaw { d1: f64, d2: f64, m: f64, l2: f64 },
    /// `cum[k]` is the unnormalised number below `d[k]`; `slope[k]` = dΦ/d ln D on interval k.
    Table { d: Vec<f64>, slope: Vec<f64>, cum: Vec<f64> },
}

impl NumberDistribution {
    pub fn d_min_m(&self) -> f64 {
        match self {
            NumberDistribution::PowerLaw { d1, .. } => *d1,
            NumberDistribution::Table { d, .. } => d[0],
        }
    }
    pub fn d_max_m(&self) -> f64 {
        match self {
            NumberDistribution::PowerLaw { d2, .. } => *d2,
            NumberDistribution::Table { d, .. } => d[d.len() - 1],
        }
    }

    /// p(D), normalised to ∫ p dD = 1 on [D₁, D₂] (1/m).
    pub fn density(&self, x: f64) -> f64 {
        if x < self.d_min_m() || x > self.d_max_m() {
            return 0.0;
        }
        match self {
            NumberDistribution::PowerLaw { d1, m, l2, .. } => {
                let l = (x / d1).ln();
                if *m == 0.0 {
                    1.0 / (x * l2)
                } else {
                    m * (m * l).exp() / (x * (m * l2).exp_m1())
                }
            }
            NumberDistribution::Table { d, slope, cum } => {
                let k = (d.partition_point(|&v| v <= x).max(1) - 1).min(slope.len() - 1);
                4.0 * slope[k] / std::f64::consts::PI * x.powi(-3) / cum[cum.len() - 1]
            }
        }
    }

    /// F(D): fraction of particles (by number) with diameter ≤ D.
    pub fn cdf(&self, x: f64) -> f64 {
        if x <= self.d_min_m() {
            return 0.0;
        }
        if x >= self.d_max_m() {
            return 1.0;
        }
        match self {
            NumberDistribution::PowerLaw { d1, m, l2, .. } => {
                let l = (x / d1).ln();
                if *m == 0.0 {
                    l / l2
                } else {
                    (m * l).exp_m1() / (m * l2).exp_m1()
                }
            }
            NumberDistribution::Table { d, slope, cum } => {
                let k = d.partition_point(|&v| v <= x) - 1;
                let partial = 2.0 * slope[k] / std::f64::consts::PI * (d[k].powi(-2) - x.powi(-2));
                (cum[k] + partial) / cum[cum.len() - 1]
            }
        }
    }

    /// F⁻¹(u) for u in [0, 1): exact.
    pub fn quantile(&self, u: f64) -> f64 {
        match self {
            NumberDistribution::PowerLaw { d1, d2, m, l2 } => {
                let l = if *m == 0.0 { u * l2 } else { (u * (m * l2).exp_m1()).ln_1p() / m };
                (d1 * l.exp()).clamp(*d1, *d2)
            }
            NumberDistribution::Table { d, slope, cum } => {
                let target = u * cum[cum.len() - 1];
                // The interval holding `target`; flat intervals (no weight) are never chosen.
                let mut k = cum.partition_point(|&c| c <= target).clamp(1, slope.len()) - 1;
                while slope[k] == 0.0 && k + 1 < slope.len() {
                    k += 1;
                }
                let inv2 = d[k].powi(-2) - (target - cum[k]) * std::f64::consts::PI / (2.0 * slope[k]);
                inv2.powf(-0.5).clamp(d[k], d[k + 1])
            }
        }
    }

    /// max p on [D₁, D₂] (1/m): p decreases inside each table interval, so the maximum sits at
    /// an interval's left end; for the power law at D₁ (n < 3) or D₂ (n > 3).
    pub fn max_density(&self) -> f64 {
        match self {
            NumberDistribution::PowerLaw { d1, d2, .. } => self.density(*d1).max(self.density(*d2)),
            NumberDistribution::Table { d, slope, cum } => (0..slope.len())
                .map(|k| 4.0 * slope[k] / std::f64::consts::PI * d[k].powi(-3) / cum[cum.len() - 1])
                .fold(0.0, f64::max),
        }
    }
}

/// How diameters are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    /// von Neumann acceptance–rejection, as the study describes it.
    AcceptanceRejection,
    /// Exact inversion of the number CDF.
    InverseCdf,
}

impl SamplerKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            SamplerKind::AcceptanceRejection => "acceptance_rejection",
            SamplerKind::InverseCdf => "inverse_cdf",
        }
    }
}

/// Draws diameters from a number distribution and counts the draws it needed.
#[derive(Clone, Debug)]
pub struct Sampler {
    pub kind: SamplerKind,
    pub dist: NumberDistribution,
    /// λ with λ·max p = 1 (acceptance–rejection only).
    pub lambda_m: f64,
    pub trials: u64,
    pub accepted: u64,
}

impl Sampler {
    pub fn new(kind: SamplerKind, dist: NumberDistribution) -> Sampler {
        let lambda_m = 1.0 / dist.max_density();
        Sampler { kind, dist, lambda_m, trials: 0, accepted: 0 }
    }

    /// The acceptance rate acceptance–rejection has on average: ∫p / ((D₂ − D₁) max p).
    pub fn expected_acceptance(&self) -> f64 {
        1.0 / ((self.dist.d_max_m() - self.dist.d_min_m()) * self.dist.max_density())
    }

    /// The measured acceptance rate (1 for inverse-CDF sampling).
    pub fn acceptance_rate(&self) -> f64 {
        if self.trials == 0 {
            f64::NAN
        } else {
            self.accepted as f64 / self.trials as f64
        }
    }

    pub fn draw(&mut self, rng: &mut Rng) -> f64 {
        match self.kind {
            SamplerKind::InverseCdf => {
                self.trials += 1;
                self.accepted += 1;
                self.dist.quantile(rng.uniform())
            }
            SamplerKind::AcceptanceRejection => {
                let (d1, d2) = (self.dist.d_min_m(), self.dist.d_max_m());
                loop {
                    self.trials += 1;
                    let y = rng.range(d1, d2);
                    let r2 = rng.uniform();
                    if r2 <= self.lambda_m * self.dist.density(y) {
                        self.accepted += 1;
                        return y;
                    }
                }
            }
        }
    }
}

/// The exact mass PSD of a set of discs: diameters sorted ascending with the mass fraction at
/// or below each (mass ∝ D² per unit thickness).
pub fn mass_psd(diameters_m: &[f64]) -> Vec<(f64, f64)> {
    let masses: Vec<f64> = diameters_m.iter().map(|d| d * d).collect();
    mass_psd_of(diameters_m, &masses)
}

/// The exact mass PSD of particles with given diameters and masses (any densities): sorted
/// ascending, with the mass fraction at or below each.
pub fn mass_psd_of(diameters_m: &[f64], masses_kg: &[f64]) -> Vec<(f64, f64)> {
    let mut order: Vec<usize> = (0..diameters_m.len()).collect();
    order.sort_by(|&a, &b| diameters_m[a].total_cmp(&diameters_m[b]));
    let total: f64 = masses_kg.iter().sum();
    let mut acc = 0.0;
    order
        .into_iter()
        .map(|k| {
            acc += masses_kg[k];
            (diameters_m[k], acc / total)
        })
        .collect()
}

/// The diameter below which a fraction `q` of the mass lies, interpolated linearly in the
/// exact cumulative curve (between the previous particle's size and this one's).
pub fn mass_quantile(psd: &[(f64, f64)], q: f64) -> f64 {
    let mut prev = (0.0, 0.0);
    for &(d, at) in psd {
        if at >= q {
            return if at > prev.1 && prev.0 > 0.0 { prev.0 + (d - prev.0) * (q - prev.1) / (at - prev.1) } else { d };
        }
        prev = (d, at);
    }
    f64::NAN
}

/// Mass fraction of the set passing each sieve size (diameter ≤ size).
pub fn sieve(diameters_m: &[f64], sizes_m: &[f64]) -> Vec<f64> {
    let total: f64 = diameters_m.iter().map(|x| x * x).sum();
    // fold from +0.0: an empty f64 `sum` is −0.0, which prints as "-0.000".
    sizes_m.iter().map(|&s| diameters_m.iter().filter(|&&x| x <= s).fold(0.0, |a, x| a + x * x) / total).collect()
}

/// Diameter below which half the mass lies (2D: mass ∝ D²), interpolated in the cumulative curve.
pub fn mass_median(diameters_m: &[f64]) -> f64 {
    mass_quantile(&mass_psd(diameters_m), 0.5)
}

/// `n` sizes spaced evenly in log D from `d_min` to `d_max`, both included.
pub fn log_spaced(d_min_m: f64, d_max_m: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n).map(|k| d_min_m * (d_max_m / d_min_m).powf(k as f64 / (n - 1) as f64)).collect()
}

/// sup_D |Φ_set(D) − Φ(D)|, the mass-weighted Kolmogorov distance of a set from its grading.
pub fn mass_psd_deviation(diameters_m: &[f64], grading: &Grading) -> f64 {
    let psd = mass_psd(diameters_m);
    let mut below = 0.0;
    let mut worst = 0.0f64;
    for &(d, at) in &psd {
        let target = grading.mass_passing(d);
        worst = worst.max((target - below).abs()).max((at - target).abs());
        below = at;
    }
    worst
}

/// Hardin's (1985) lower size of the breakage potential: 0.074 mm (the No. 200 sieve).
pub const HARDIN_CUTOFF_M: f64 = 0.074e-3;

/// Hardin's breakage potential of a set of discs, exact from the particle list (docs/physics.md §6):
/// `B_p = Σ m_i max(0, log₁₀(D_i / 0.074 mm)) / Σ m_i`, with m ∝ D² for discs of one density.
pub fn hardin_potential(diameters_m: &[f64]) -> f64 {
    let masses: Vec<f64> = diameters_m.iter().map(|d| d * d).collect();
    hardin_potential_of(diameters_m, &masses)
}

/// Hardin's B_p with the particles' own masses (runs with several densities).
pub fn hardin_potential_of(diameters_m: &[f64], masses_kg: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (&d, &m) in diameters_m.iter().zip(masses_kg) {
        num += m * (d / HARDIN_CUTOFF_M).log10().max(0.0);
        den += m;
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// Hardin's relative breakage B_r = (B_p(initial) − B_p(current)) / B_p(initial).
pub fn hardin_relative_breakage(initial_m: &[f64], current_m: &[f64]) -> f64 {
    let b0 = hardin_potential(initial_m);
    if b0 > 0.0 {
        (b0 - hardin_potential(current_m)) / b0
    } else {
        0.0
    }
}

/// Kolmogorov–Smirnov statistic sup |F_n − F| of `samples` (any order) against `cdf`.
pub fn ks_statistic(samples: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len() as f64;
    s.iter()
        .enumerate()
        .map(|(i, &x)| {
            let f = cdf(x);
            (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_median_interpolates_the_cumulative_curve() {
        // Masses 1 and 3 (D² in 2D): 1/4 passes at D = 1, all at √3; half at 1 + (√3 − 1)/3.
        let d50 = mass_median(&[3f64.sqrt(), 1.0]);
        assert!((d50 - (1.0 + (3f64.sqrt() - 1.0) / 3.0)).abs() < 1e-12, "{d50}");
        assert!(mass_median(&[]).is_nan());
    }

    fn study() -> Grading {
        Grading::PowerLaw { d_min_m: 0.0025, d_max_m: 0.060, exponent: 0.35 }
    }

    /// ∫ f over [a, b] by composite Simpson in ln D (the densities span decades).
    fn integrate(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        let n = 20_000;
        let (la, lb) = (a.ln(), b.ln());
        let h = (lb - la) / n as f64;
        let g = |l: f64| {
            let x = l.exp().clamp(a, b);
            f(x) * x
        };
        let mut s = g(la) + g(lb);
        for k in 1..n {
            s += g(la + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn number_density_is_normalised_and_is_the_cdf_derivative() {
        let table = Grading::Table { diameters_m: vec![0.002, 0.004, 0.01, 0.03], passing: vec![0.0, 0.1, 0.1, 1.0] };
        for g in [study(), Grading::PowerLaw { d_min_m: 0.001, d_max_m: 0.01, exponent: 2.0 }, table] {
            let p = g.number_distribution();
            let (a, b) = (g.d_min_m(), g.d_max_m());
            // Piecewise between knots: p jumps there, and Simpson needs a smooth integrand.
            let knots = match &g {
                Grading::Table { diameters_m, .. } => diameters_m.clone(),
                _ => vec![a, b],
            };
            let total: f64 =
                knots.windows(2).map(|w| integrate(|x| p.density(x), w[0] * (1.0 + 1e-12), w[1] * (1.0 - 1e-12))).sum();
            assert!((total - 1.0).abs() < 1e-9, "{g:?}: ∫p = {total}");
            for u in [0.01, 0.3, 0.5, 0.77, 0.999] {
                let x = p.quantile(u);
                assert!((p.cdf(x) - u).abs() < 1e-12, "{g:?} u = {u}");
                let h = 1e-7 * x;
                let slope = (p.cdf(x + h) - p.cdf(x - h)) / (2.0 * h);
                // One-sided at table knots where p jumps: skip those.
                if p.density(x + h) > 0.0 && (p.density(x + h) / p.density(x - h) - 1.0).abs() < 1e-3 {
                    assert!((slope / p.density(x) - 1.0).abs() < 1e-5, "{g:?} at {x}");
                }
            }
            // p follows the definition: p ∝ (dΦ/dD) / D².
            let q = |x: f64| {
                let h = 1e-6 * x;
                (g.mass_passing(x + h) - g.mass_passing(x - h)) / (2.0 * h) / (x * x)
            };
            let (x1, x2) = (a * 1.1, b * 0.9);
            if p.density(x1) > 0.0 && p.density(x2) > 0.0 {
                assert!((p.density(x1) / p.density(x2) - q(x1) / q(x2)).abs() / (q(x1) / q(x2)) < 1e-5);
            }
        }
    }

    #[test]
    fn a_finely_tabulated_power_law_is_the_power_law() {
        let g = study();
        let d = log_spaced(0.0025, 0.060, 400);
        let phi: Vec<f64> = d.iter().map(|&x| g.mass_passing(x)).collect();
        let t = Grading::Table { diameters_m: d, passing: phi }.validated().unwrap();
        let (pg, pt) = (g.number_distribution(), t.number_distribution());
        for u in [0.1, 0.5, 0.9, 0.99] {
            assert!((pg.quantile(u) / pt.quantile(u) - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn expected_acceptance_of_the_study_grading() {
        // p ∝ D^−2.65 peaks at D₁, so the rate is 1 / ((D₂ − D₁) p(D₁)).
        let s = Sampler::new(SamplerKind::AcceptanceRejection, study().number_distribution());
        let p1 = 1.65 / (0.0025f64.powf(-1.65) - 0.060f64.powf(-1.65)) * 0.0025f64.powf(-2.65);
        assert!((s.expected_acceptance() - 1.0 / (0.0575 * p1)).abs() < 1e-12);
    }

    #[test]
    fn mass_psd_and_sieve_agree() {
        let d = [0.001, 0.002, 0.002, 0.004];
        let psd = mass_psd(&d);
        assert_eq!(psd.last().unwrap().1, 1.0);
        assert!((psd[0].1 - 1.0 / 25.0).abs() < 1e-15);
        assert_eq!(sieve(&d, &[0.0015, 0.002, 0.01]), vec![1.0 / 25.0, 9.0 / 25.0, 1.0]);
    }

    #[test]
    fn hardin_worked_example() {
        // docs/physics.md §6: all mass at 7.4 mm gives B_p = 2; half of it moved to 0.74 mm gives B_r = 0.25.
        let all = vec![7.4e-3; 10];
        assert!((hardin_potential(&all) - 2.0).abs() < 1e-12);
        // Equal mass at 0.74 mm: 100 discs of a tenth the diameter per disc of 7.4 mm.
        let mut half = vec![7.4e-3; 5];
        half.extend(std::iter::repeat_n(0.74e-3, 500));
        assert!((hardin_relative_breakage(&all, &half) - 0.25).abs() < 1e-12);
        // Below the cutoff nothing counts.
        assert_eq!(hardin_potential(&[0.05e-3]), 0.0);
    }

    #[test]
    fn bad_tables_name_the_field() {
        let t = |d: Vec<f64>, p: Vec<f64>| Grading::Table { diameters_m: d, passing: p }.validated().unwrap_err().field;
        assert_eq!(t(vec![0.001, 0.003, 0.002], vec![0.0, 0.5, 1.0]), "diameters_m[2]");
        assert_eq!(t(vec![0.001, 0.002, 0.003], vec![0.0, 0.6, 0.5]), "passing[2]");
        assert_eq!(t(vec![0.001, 0.002, 0.003], vec![0.0, 1.2, 1.0]), "passing[1]");
        assert_eq!(t(vec![0.001, 0.002], vec![0.1, 1.0]), "passing[0]");
        assert_eq!(t(vec![0.001, 0.002], vec![0.0, 0.9]), "passing[1]");
        let e = Grading::PowerLaw { d_min_m: 0.06, d_max_m: 0.0025, exponent: 0.35 }.validated().unwrap_err();
        assert_eq!(e.field, "d_max_m");
    }
}
