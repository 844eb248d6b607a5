//! Leapfrog (central difference) integration and the stable time step.
//!
//! Velocities live at half steps: `v ← v + Δt·a(x, v_lagged)`, then `x ← x + Δt·v`.
//! The dashpots read the lagged velocity, which makes the restitution error first order in
//! Δt (SPEC §3); the accuracy benchmark measures it.

use rayon::prelude::*;

use crate::contacts::{LawTable, CHUNK};
use crate::math::Vec2;
use crate::particles::Particles;

/// Stable step of one damped mode, `Δt ≤ (2/ω)(√(1+ζ²) − ζ)`, written in the form that
/// stays finite for `k = 0` or `η = 0`: `2 / (c/2 + √(ω² + c²/4))` with `ω² = k/m`, `c = η/m`.
pub fn mode_limit_s(stiffness_n_m: f64, damping_n_s_m: f64, mass_kg: f64) -> f64 {
    let omega2 = stiffness_n_m / mass_kg;
    let c = damping_n_s_m / mass_kg;
    let denom = 0.5 * c + (omega2 + 0.25 * c * c).sqrt();
    if denom > 0.0 {
        2.0 / denom
    } else {
        f64::INFINITY
    }
}

/// Which contact mode sets the limit, for reports.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitingMode {
    DiscDiscNormal,
    DiscDiscTangential,
    DiscWallNormal,
    DiscWallTangential,
    /// The summed stiffness and damping of one particle's candidate contacts (coordination).
    Coordination {
        particle_id: u64,
    },
    /// No contact can form (a single disc and no walls).
    None,
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct StepLimit {
    pub dt_s: f64,
    pub mode: LimitingMode,
}

/// The two-body stability limit over the current particle set (SPEC §3).
///
/// For every pair of materials the two smallest discs give the smallest effective masses:
/// normal `m* = m_i m_j/(m_i+m_j)` (wall: `m`), tangential `1/m_t = 3/m_i + 3/m_j` (wall: `m/3`).
/// The limit is increasing in the mass, so these pairs bound every contact that can form.
/// Tangential modes count only where friction is on. A particle touching several others has a
/// lower limit still: `ContactStore::coordination_limit` bounds that from the Verlet list.
pub fn stable_limit(p: &Particles, laws: &LawTable, wall_materials: &[u16]) -> StepLimit {
    let nm = laws.n_materials;
    // Two smallest masses per material.
    let mut small = vec![[f64::INFINITY; 2]; nm];
    for k in 0..p.len() {
        let s = &mut small[p.material[k] as usize];
        let m = p.mass_kg[k];
        if m < s[0] {
            s[1] = s[0];
            s[0] = m;
        } else if m < s[1] {
            s[1] = m;
        }
    }
    let mut best = StepLimit { dt_s: f64::INFINITY, mode: LimitingMode::None };
    let mut consider = |dt: f64, mode| {
        if dt < best.dt_s {
            best = StepLimit { dt_s: dt, mode };
        }
    };
    for a in 0..nm {
        for b in a..nm {
            let (ma, mb) = if a == b { (small[a][0], small[a][1]) } else { (small[a][0], small[b][0]) };
            if !ma.is_finite() || !mb.is_finite() {
                continue;
            }
            let law = laws.pair(a as u16, b as u16);
            let reduced = ma * mb / (ma + mb);
            let k = law.resolve(reduced);
            consider(mode_limit_s(k.kn, k.eta_n, reduced), LimitingMode::DiscDiscNormal);
            if k.mu > 0.0 {
                let mt = 1.0 / (3.0 / ma + 3.0 / mb);
                consider(mode_limit_s(k.ks, k.eta_s, mt), LimitingMode::DiscDiscTangential);
            }
        }
        for &wm in wall_materials {
            let m = small[a][0];
            if !m.is_finite() {
                continue;
            }
            let k = laws.wall(a as u16, wm).resolve(m);
            consider(mode_limit_s(k.kn, k.eta_n, m), LimitingMode::DiscWallNormal);
            if k.mu > 0.0 {
                consider(mode_limit_s(k.ks, k.eta_s, m / 3.0), LimitingMode::DiscWallTangential);
            }
        }
    }
    best
}

/// Sums over one integration step, reduced in a fixed order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepSummary {
    /// Kinetic energy (translation + rotation) at the new half-step velocities (J).
    pub kinetic_j: f64,
    /// Work of gravity over the step, `Σ m g·Δx` (J).
    pub gravity_work_j: f64,
    /// First particle (index) with a non-finite position or velocity.
    pub non_finite: Option<usize>,
}

/// One leapfrog step for every particle: kick with the current forces over `kick_s` (the
/// mean of the previous and the new Δt), then drift over `dt_s`.
pub fn leapfrog(p: &mut Particles, gravity: Vec2, kick_s: f64, dt_s: f64, rotation: bool) -> StepSummary {
    let (force, torque, inv_m, inv_i, mass) = (&p.force, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass_kg);
    let sums: Vec<StepSummary> =
        p.x.par_chunks_mut(CHUNK)
            .zip(p.v.par_chunks_mut(CHUNK))
            .zip(p.omega.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((x, v), w))| {
                let mut s = StepSummary::default();
                for q in 0..x.len() {
                    let k = c * CHUNK + q;
                    let vk = v[q] + (force[k] * inv_m[k] + gravity) * kick_s;
                    let step = vk * dt_s;
                    v[q] = vk;
                    x[q] += step;
                    let m = mass[k];
                    let mut ke = 0.5 * m * vk.norm2();
                    if rotation {
                        let wk = w[q] + torque[k] * inv_i[k] * kick_s;
                        w[q] = wk;
                        ke += 0.5 * wk * wk / inv_i[k];
                    }
                    s.kinetic_j += ke;
                    s.gravity_work_j += m * gravity.dot(step);
                    if s.non_finite.is_none() && !(x[q].is_finite() && vk.is_finite() && w[q].is_finite()) {
                        s.non_finite = Some(k);
                    }
                }
                s
            })
            .collect();
    sums.into_iter().fold(StepSummary::default(), |a, b| StepSummary {
        kinetic_j: a.kinetic_j + b.kinetic_j,
        gravity_work_j: a.gravity_work_j + b.gravity_work_j,
        non_finite: a.non_finite.or(b.non_finite),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_limit_matches_closed_form() {
        let (k, m) = (1e6f64, 0.01f64);
        let omega = (k / m).sqrt();
        assert!((mode_limit_s(k, 0.0, m) - 2.0 / omega).abs() < 1e-15);
        for zeta in [0.1, 1.0, 5.0] {
            let eta = zeta * 2.0 * (k * m).sqrt();
            let expect = 2.0 / omega * ((1.0 + zeta * zeta).sqrt() - zeta);
            assert!((mode_limit_s(k, eta, m) / expect - 1.0).abs() < 1e-12);
        }
        // Strongly over-damped: tends to 2m/η.
        assert!((mode_limit_s(1.0, 1e6, 1.0) / (2.0 / 1e6) - 1.0).abs() < 1e-6);
        assert_eq!(mode_limit_s(0.0, 0.0, 1.0), f64::INFINITY);
    }
}
