//! The breakage criterion's inputs per particle, recomputed from the logged contacts exactly as
//! the engine computes them (`criterion::anisotropy` on the same contacts in the same order),
//! and the study's Figure 13: the mean normal contact force of all particles and of the
//! breakage candidates (A_f above the threshold).

use super::snapshot::Snapshot;
use crate::engine::criterion;
use crate::engine::math::THICKNESS_M;

/// One particle of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleState {
    pub contact_count: usize,
    pub anisotropy: f64,
    pub f_max_n: f64,
    pub tensile_stress_pa: f64,
    /// Major principal stress of the particle (Love), compression positive, and its axial
    /// direction in [0, π).
    pub major_stress_pa: f64,
    pub major_direction_rad: f64,
}

pub fn particle_states(s: &Snapshot) -> Vec<ParticleState> {
    (0..s.len())
        .map(|p| {
            let f_max = s.touches(p).fold(0.0f64, |a, t| a.max(t.normal_n));
            let (major, _, dir) = s.particle_stress_pa(p).principal();
            ParticleState {
                contact_count: s.contact_count(p),
                anisotropy: criterion::anisotropy(s.touches(p).map(|t| (t.direction, t.normal_n))),
                f_max_n: f_max,
                tensile_stress_pa: f_max / (std::f64::consts::PI * s.radius_m[p] * THICKNESS_M),
                major_stress_pa: major,
                major_direction_rad: dir,
            }
        })
        .collect()
}

/// A frame's contact forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSummary {
    pub contact_count: usize,
    pub wall_contact_count: usize,
    pub candidate_count: usize,
    pub loaded_count: usize,
    /// Means over (particle, contact) incidences of the set: a disc–disc contact counts once for
    /// each of its particles in the set, a wall contact once.
    pub mean_normal_force_n: f64,
    pub mean_normal_force_candidates_n: f64,
    pub mean_normal_force_others_n: f64,
    pub max_normal_force_n: f64,
    pub mean_anisotropy: f64,
}

fn mean(sum: f64, n: usize) -> f64 {
    if n > 0 {
        sum / n as f64
    } else {
        f64::NAN
    }
}

pub fn summarize(s: &Snapshot, states: &[ParticleState], threshold: f64) -> ForceSummary {
    let rows = s.contacts.as_deref().unwrap_or(&[]);
    let (mut all, mut cand, mut other) = ((0.0, 0usize), (0.0, 0usize), (0.0, 0usize));
    let (mut candidates, mut loaded, mut af_sum) = (0, 0, 0.0);
    for (p, st) in states.iter().enumerate() {
        if st.contact_count == 0 {
            continue;
        }
        loaded += 1;
        af_sum += st.anisotropy;
        let is_candidate = st.anisotropy > threshold;
        candidates += usize::from(is_candidate);
        for t in s.touches(p) {
            all.0 += t.normal_n;
            all.1 += 1;
            let set = if is_candidate { &mut cand } else { &mut other };
            set.0 += t.normal_n;
            set.1 += 1;
        }
    }
    ForceSummary {
        contact_count: rows.iter().filter(|c| c.j.is_some()).count(),
        wall_contact_count: rows.iter().filter(|c| c.j.is_none()).count(),
        candidate_count: candidates,
        loaded_count: loaded,
        mean_normal_force_n: mean(all.0, all.1),
        mean_normal_force_candidates_n: mean(cand.0, cand.1),
        mean_normal_force_others_n: mean(other.0, other.1),
        max_normal_force_n: rows.iter().fold(0.0f64, |a, c| a.max(c.normal_n)),
        mean_anisotropy: mean(af_sum, loaded),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::snapshot::ContactRow;
    use crate::engine::math::Vec2;

    fn contact(i: usize, j: Option<usize>, n: Vec2, f: f64, at: Vec2) -> ContactRow {
        ContactRow {
            i,
            j,
            wall_group: j.is_none().then_some(0),
            normal_n: f,
            tangential_n: 0.0,
            normal: n,
            point_m: at,
        }
    }

    /// A disc squeezed between two walls along y: A_f = 1/2 (two opposite bins), σ_yy of the
    /// disc = 2 F r / (π r²) — the Love average of a diametral load — and zero σ_xx.
    #[test]
    fn diametral_load_known_answers() {
        let r = 0.01;
        let s = Snapshot::new(
            0,
            vec![(7, 0, Vec2::ZERO, r, 1.0)],
            Some(vec![
                contact(0, None, Vec2::new(0.0, 1.0), 100.0, Vec2::new(0.0, r)),
                contact(0, None, Vec2::new(0.0, -1.0), 100.0, Vec2::new(0.0, -r)),
            ]),
        );
        let st = particle_states(&s)[0];
        assert_eq!(st.contact_count, 2);
        assert!((st.anisotropy - 0.5).abs() < 1e-15);
        assert_eq!(st.f_max_n, 100.0);
        let expect = 2.0 * 100.0 * r / (std::f64::consts::PI * r * r);
        assert!((st.major_stress_pa / expect - 1.0).abs() < 1e-12, "{}", st.major_stress_pa);
        assert!((st.major_direction_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((st.tensile_stress_pa - 100.0 / (std::f64::consts::PI * r)).abs() < 1e-9);
    }

    /// Three discs in a row, the middle one loaded by both neighbours (force 10 N) and a third
    /// contact of 40 N from below: its A_f is 40/60; the ends have A_f = 1. Means by incidence.
    #[test]
    fn candidate_means_by_incidence() {
        let r = 0.01;
        let ex = Vec2::new(1.0, 0.0);
        let s = Snapshot::new(
            0,
            vec![
                (1, 0, Vec2::new(-2.0 * r, 0.0), r, 1.0),
                (2, 0, Vec2::ZERO, r, 1.0),
                (3, 0, Vec2::new(2.0 * r, 0.0), r, 1.0),
                (4, 0, Vec2::new(0.0, 5.0), r, 1.0),
            ],
            Some(vec![
                contact(0, Some(1), ex, 10.0, Vec2::new(-r, 0.0)),
                contact(1, Some(2), ex, 10.0, Vec2::new(r, 0.0)),
                contact(1, None, Vec2::new(0.0, -1.0), 40.0, Vec2::new(0.0, -r)),
            ]),
        );
        let st = particle_states(&s);
        assert!((st[1].anisotropy - 40.0 / 60.0).abs() < 1e-15);
        assert_eq!((st[0].anisotropy, st[2].anisotropy, st[3].anisotropy), (1.0, 1.0, 0.0));
        let sum = summarize(&s, &st, 0.7);
        assert_eq!((sum.contact_count, sum.wall_contact_count, sum.loaded_count), (2, 1, 3));
        assert_eq!(sum.candidate_count, 2);
        // Incidences: disc 1: 10; disc 2: 10, 10, 40; disc 3: 10 → mean 80 / 5.
        assert_eq!(sum.mean_normal_force_n, 16.0);
        assert_eq!(sum.mean_normal_force_candidates_n, 10.0);
        assert_eq!(sum.mean_normal_force_others_n, 20.0);
        assert_eq!(sum.max_normal_force_n, 40.0);
        assert!((sum.mean_anisotropy - (2.0 + 40.0 / 60.0) / 3.0).abs() < 1e-15);
        let none = summarize(&s, &st, 1.0);
        assert_eq!(none.candidate_count, 0);
        assert!(none.mean_normal_force_candidates_n.is_nan());
    }
}
