//! Contact fabric (Satake 1982): F = ⟨n ⊗ n⟩ over the disc–disc contacts, its anisotropy
//! a = 2(λ1 − λ2)/(λ1 + λ2) — the a of Rothenburg & Bathurst's (1989) E(θ) = (1 + a cos 2(θ − θ_a))/2π
//! — and the same for the force-weighted fabric and for the strong and weak networks of Radjai et
//! al. (1998): contacts with f_n above and below the mean.

use super::snapshot::Snapshot;
use crate::engine::math::{Mat2, Vec2};

/// A second-order tensor of directions and its anisotropy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fabric {
    pub tensor: Mat2,
    pub anisotropy: f64,
    /// Major direction, axial, in [0, π).
    pub direction_rad: f64,
}

impl Fabric {
    /// Σ w n ⊗ n / Σ w over weighted directions; NaN without weight.
    pub fn of(items: impl IntoIterator<Item = (Vec2, f64)>) -> Fabric {
        let (mut t, mut total) = (Mat2::default(), 0.0);
        for (n, w) in items {
            t += Mat2::outer(n, n).scale(w);
            total += w;
        }
        if total <= 0.0 {
            return Fabric { tensor: Mat2::default(), anisotropy: f64::NAN, direction_rad: f64::NAN };
        }
        let t = t.scale(1.0 / total);
        let (l1, l2, dir) = t.principal();
        Fabric { tensor: t, anisotropy: 2.0 * (l1 - l2) / (l1 + l2), direction_rad: dir }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Networks {
    pub contacts: Fabric,
    pub forces: Fabric,
    pub strong: Fabric,
    pub weak: Fabric,
    pub strong_fraction: f64,
    /// Share of Σ f_n l (l the branch length: the trace of the Love sum) in the strong network.
    pub strong_stress_share: f64,
    pub coordination_number: f64,
}

/// Fabric and network split of a frame's disc–disc contacts (walls carry no branch vector).
pub fn networks(s: &Snapshot) -> Networks {
    let rows: Vec<_> = s.contacts.as_deref().unwrap_or(&[]).iter().filter(|c| c.j.is_some()).collect();
    let n = rows.len();
    let mean = rows.iter().map(|c| c.normal_n).sum::<f64>() / n.max(1) as f64;
    let strong = |c: &&&super::snapshot::ContactRow| c.normal_n > mean;
    let branch = |c: &super::snapshot::ContactRow| (s.x_m[c.j.unwrap_or(c.i)] - s.x_m[c.i]).norm();
    let (mut total, mut strong_sum) = (0.0, 0.0);
    for c in &rows {
        let w = c.normal_n * branch(c);
        total += w;
        if c.normal_n > mean {
            strong_sum += w;
        }
    }
    Networks {
        contacts: Fabric::of(rows.iter().map(|c| (c.normal, 1.0))),
        forces: Fabric::of(rows.iter().map(|c| (c.normal, c.normal_n.max(0.0)))),
        strong: Fabric::of(rows.iter().filter(strong).map(|c| (c.normal, 1.0))),
        weak: Fabric::of(rows.iter().filter(|c| !strong(c)).map(|c| (c.normal, 1.0))),
        strong_fraction: rows.iter().filter(strong).count() as f64 / n.max(1) as f64,
        strong_stress_share: if total > 0.0 { strong_sum / total } else { f64::NAN },
        coordination_number: 2.0 * n as f64 / s.len().max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn at(theta: f64) -> Vec2 {
        Vec2::new(theta.cos(), theta.sin())
    }

    /// E(θ) ∝ 1 + a cos 2(θ − θ_a) sampled on M equal angles (M ≥ 3 integrates cos 2θ, cos 4θ
    /// exactly) gives back a and θ_a.
    #[test]
    fn fourier_density_gives_back_a_and_direction() {
        for &(a, theta_a) in &[(0.0, 0.0), (0.3, 0.4), (0.8, 2.5), (1.6, 1.0)] {
            let m = 36;
            let f = Fabric::of((0..m).map(|k| {
                let th = 2.0 * PI * k as f64 / m as f64;
                (at(th), 1.0 + a * (2.0 * (th - theta_a)).cos())
            }));
            assert!((f.anisotropy - a).abs() < 1e-12, "{a}: {}", f.anisotropy);
            if a > 0.0 {
                assert!((f.direction_rad - theta_a).abs() < 1e-9, "{theta_a}: {}", f.direction_rad);
            }
            assert!((f.tensor.xx + f.tensor.yy - 1.0).abs() < 1e-12);
        }
        // All contacts along one axis: the largest anisotropy, 2; a square lattice: 0.
        assert!((Fabric::of([(at(0.3), 1.0), (at(0.3 + PI), 2.0)]).anisotropy - 2.0).abs() < 1e-12);
        let square = Fabric::of((0..4).map(|k| (at(k as f64 * PI / 2.0), 1.0)));
        assert!(square.anisotropy.abs() < 1e-15);
    }

    /// Four contacts, two strong vertical ones (f > mean) and two weak horizontal ones.
    #[test]
    fn strong_and_weak_networks_split_at_the_mean() {
        use crate::analysis::snapshot::ContactRow;
        let r = 0.5;
        let p = |id: u64, x: f64, y: f64| (id, 0, Vec2::new(x, y), r, 1.0);
        let c = |i: usize, j: usize, n: Vec2, f: f64| ContactRow {
            i,
            j: Some(j),
            wall_group: None,
            normal_n: f,
            tangential_n: 0.0,
            normal: n,
            point_m: Vec2::ZERO,
        };
        let s = Snapshot::new(
            0,
            vec![p(0, 0.0, 0.0), p(1, 0.0, 1.0), p(2, 1.0, 0.0), p(3, 0.0, -1.0), p(4, -1.0, 0.0)],
            Some(vec![
                c(0, 1, at(PI / 2.0), 30.0),
                c(0, 3, at(-PI / 2.0), 30.0),
                c(0, 2, at(0.0), 10.0),
                c(0, 4, at(PI), 10.0),
            ]),
        );
        let n = networks(&s);
        assert_eq!(n.strong_fraction, 0.5);
        assert!((n.strong_stress_share - 0.75).abs() < 1e-15);
        assert!((n.strong.anisotropy - 2.0).abs() < 1e-12 && (n.strong.direction_rad - PI / 2.0).abs() < 1e-12);
        // Axial: 0 and π are the same direction (rounding may give either).
        let d = n.weak.direction_rad;
        assert!((n.weak.anisotropy - 2.0).abs() < 1e-12 && d.min(PI - d) < 1e-12, "{d}");
        assert!(n.contacts.anisotropy.abs() < 1e-12);
        // Force-weighted: (30·2 − 10·2)/80 · 2 = 1.
        assert!((n.forces.anisotropy - 1.0).abs() < 1e-12);
        assert!((n.coordination_number - 8.0 / 5.0).abs() < 1e-15);
    }
}
