//! Grading of one frame (docs/physics.md §6): the exact mass PSD, the sieve series, Hardin's B_p and the
//! characteristic sizes. B_t and B_r need the first frame's B_p, kept by the caller.

use crate::lab::psd;

/// The sieve series 2^(k/4) mm, k = −16…28 (0.0625 mm to 128 mm): fixed for every run and frame,
/// so sieve tables of different runs join on `sieve_m`.
pub fn sieve_sizes_m() -> Vec<f64> {
    (-16..=28).map(|k| 1e-3 * 2f64.powf(k as f64 / 4.0)).collect()
}

#[derive(Clone, Debug, PartialEq)]
pub struct Grading {
    /// (diameter, mass fraction at or below), ascending.
    pub curve: Vec<(f64, f64)>,
    pub sieves: Vec<(f64, f64)>,
    pub particle_count: usize,
    pub fragment_count: usize,
    pub total_mass_kg: f64,
    pub breakage_potential: f64,
    pub d10_m: f64,
    pub d50_m: f64,
    pub d60_m: f64,
}

impl Grading {
    pub fn of(diameters_m: &[f64], masses_kg: &[f64], generations: &[u32]) -> Grading {
        let curve = psd::mass_psd_of(diameters_m, masses_kg);
        let total: f64 = masses_kg.iter().sum();
        let sieves = sieve_sizes_m()
            .into_iter()
            .map(|s| {
                let passing = diameters_m.iter().zip(masses_kg).filter(|(d, _)| **d <= s).fold(0.0, |a, (_, m)| a + m);
                (s, if total > 0.0 { passing / total } else { 0.0 })
            })
            .collect();
        Grading {
            sieves,
            particle_count: diameters_m.len(),
            fragment_count: generations.iter().filter(|&&g| g > 0).count(),
            total_mass_kg: total,
            breakage_potential: psd::hardin_potential_of(diameters_m, masses_kg),
            d10_m: psd::mass_quantile(&curve, 0.1),
            d50_m: psd::mass_quantile(&curve, 0.5),
            d60_m: psd::mass_quantile(&curve, 0.6),
            curve,
        }
    }

    /// (B_t, B_r) against the initial potential `b_p0`.
    pub fn hardin(&self, b_p0: f64) -> (f64, f64) {
        let b_t = b_p0 - self.breakage_potential;
        (b_t, if b_p0 > 0.0 { b_t / b_p0 } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/physics.md §6's worked example: all mass at 7.4 mm gives B_p = 2; moving half of it to 0.74 mm
    /// gives B_r = 0.25.
    #[test]
    fn hardin_worked_example() {
        let g0 = Grading::of(&[7.4e-3, 7.4e-3], &[1.0, 1.0], &[0, 0]);
        assert!((g0.breakage_potential - 2.0).abs() < 1e-12);
        let g1 = Grading::of(&[7.4e-3, 0.74e-3, 0.74e-3], &[1.0, 0.5, 0.5], &[0, 1, 1]);
        assert!((g1.breakage_potential - 1.5).abs() < 1e-12);
        let (b_t, b_r) = g1.hardin(g0.breakage_potential);
        assert!((b_t - 0.5).abs() < 1e-12 && (b_r - 0.25).abs() < 1e-12, "{b_t} {b_r}");
        assert_eq!((g1.fragment_count, g1.particle_count), (2, 3));
        // Finer than the cutoff counts as no potential at all.
        let g2 = Grading::of(&[0.05e-3], &[1.0], &[0]);
        assert_eq!(g2.breakage_potential, 0.0);
    }

    /// Masses, not D², weight the curve: a heavy small disc dominates.
    #[test]
    fn curve_and_quantiles_are_mass_weighted() {
        let g = Grading::of(&[2e-3, 1e-3, 4e-3], &[1.0, 3.0, 4.0], &[0, 0, 0]);
        assert_eq!(g.curve, vec![(1e-3, 0.375), (2e-3, 0.5), (4e-3, 1.0)]);
        // d50 = 2 mm exactly; d60 one fifth of the way from 2 to 4 mm; d10 below the first
        // particle is its size.
        assert!((g.d50_m - 2e-3).abs() < 1e-15);
        assert!((g.d60_m - 2.4e-3).abs() < 1e-15, "{}", g.d60_m);
        assert_eq!(g.d10_m, 1e-3);
        let at = |s: f64| g.sieves.iter().find(|(x, _)| (x / s - 1.0).abs() < 1e-9).unwrap().1;
        assert_eq!(at(1e-3), 0.375);
        assert_eq!(at(2e-3), 0.5);
        assert_eq!(at(4e-3), 1.0);
        assert_eq!(at(0.5e-3), 0.0);
    }
}
