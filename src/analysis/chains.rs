//! Force chains after Peters, Muthuswamy, Wibowo & Tordesillas (2005), "Characterization of force
//! chains in granular material", Phys. Rev. E 72, 041307: a chain is a quasi-linear path of three
//! or more particles whose major principal stress exceeds the mean over all particles, each link
//! a contact whose branch vector lies within α of the major principal direction of both particles.
//! As in their algorithm a particle continues a chain to at most one neighbour on each side (the
//! best aligned), so chains are paths; a link needs both ends to choose each other.

use super::forces::ParticleState;
use super::snapshot::Snapshot;
use crate::engine::math::Vec2;

/// One chain: member rows ordered along it (a closed loop starts at its smallest id).
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    pub members: Vec<usize>,
    pub length_m: f64,
    pub orientation_rad: f64,
    pub mean_major_stress_pa: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Chains {
    pub stressed_count: usize,
    pub chains: Vec<Chain>,
    /// Chain index of each particle row.
    pub chain_of: Vec<Option<u32>>,
    /// Disc–disc contacts that are chain links (contact row indices).
    pub links: Vec<usize>,
}

/// |cos| of the angle between a branch and an axial direction.
fn alignment(branch: Vec2, dir_rad: f64) -> f64 {
    let b = branch * (1.0 / branch.norm());
    (b.x * dir_rad.cos() + b.y * dir_rad.sin()).abs()
}

pub fn find(s: &Snapshot, states: &[ParticleState], angle_rad: f64) -> Chains {
    let n = s.len();
    let mean = states.iter().map(|p| p.major_stress_pa).sum::<f64>() / n.max(1) as f64;
    let stressed: Vec<bool> = states.iter().map(|p| p.major_stress_pa > mean && p.contact_count > 0).collect();
    let cos_tol = angle_rad.cos();
    // Each stressed particle's best-aligned partner on the + and − side of its direction.
    let mut choice = vec![[None::<(usize, usize, f64)>; 2]; n];
    for p in 0..n {
        if !stressed[p] {
            continue;
        }
        let d = Vec2::new(states[p].major_direction_rad.cos(), states[p].major_direction_rad.sin());
        for t in s.touches(p) {
            let Some(q) = t.other else { continue };
            if !stressed[q] || t.normal_n <= 0.0 {
                continue;
            }
            let branch = s.x_m[q] - s.x_m[p];
            if branch.norm() == 0.0 {
                continue;
            }
            let (ap, aq) =
                (alignment(branch, states[p].major_direction_rad), alignment(branch, states[q].major_direction_rad));
            if ap < cos_tol || aq < cos_tol {
                continue;
            }
            let side = usize::from(branch.dot(d) < 0.0);
            // Ties go to the smaller id: the choice must not depend on contact order.
            let better = match choice[p][side] {
                None => true,
                Some((_, other, a)) => ap > a || (ap == a && s.id[q] < s.id[other]),
            };
            if better {
                choice[p][side] = Some((t.contact, q, ap));
            }
        }
    }
    let mut adj = vec![Vec::<(usize, usize)>::new(); n];
    let mut links = Vec::new();
    for p in 0..n {
        for c in choice[p].iter().flatten() {
            let (contact, q, _) = *c;
            if p < q && choice[q].iter().flatten().any(|&(_, back, _)| back == p) {
                adj[p].push((q, contact));
                adj[q].push((p, contact));
                links.push(contact);
            }
        }
    }
    links.sort_unstable();
    // Components (paths or loops: degree ≤ 2), walked from an end (or the smallest id of a loop).
    let mut seen = vec![false; n];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&p| (adj[p].len() != 1, s.id[p]));
    let mut found: Vec<Vec<usize>> = Vec::new();
    for &start in &order {
        if seen[start] || adj[start].is_empty() {
            continue;
        }
        let mut path = vec![start];
        seen[start] = true;
        let mut at = start;
        while let Some(&(next, _)) = adj[at].iter().find(|(q, _)| !seen[*q]) {
            seen[next] = true;
            path.push(next);
            at = next;
        }
        if path.len() >= 3 {
            found.push(path);
        }
    }
    found.sort_by_key(|m| m.iter().map(|&p| s.id[p]).min());
    let mut chain_of = vec![None; n];
    let chains = found
        .into_iter()
        .enumerate()
        .map(|(k, members)| {
            for &p in &members {
                chain_of[p] = Some(k as u32);
            }
            let mut length = members.windows(2).map(|w| (s.x_m[w[1]] - s.x_m[w[0]]).norm()).sum::<f64>();
            if members.len() > 2 && adj[members[0]].iter().any(|&(q, _)| q == *members.last().unwrap()) {
                length += (s.x_m[members[0]] - s.x_m[*members.last().unwrap()]).norm();
            }
            Chain {
                length_m: length,
                orientation_rad: principal_axis(members.iter().map(|&p| s.x_m[p])),
                mean_major_stress_pa: members.iter().map(|&p| states[p].major_stress_pa).sum::<f64>()
                    / members.len() as f64,
                members,
            }
        })
        .collect();
    Chains { stressed_count: stressed.iter().filter(|&&b| b).count(), chains, chain_of, links }
}

/// Axial direction of the largest second moment of a point set, in [0, π).
fn principal_axis(points: impl Iterator<Item = Vec2> + Clone) -> f64 {
    let n = points.clone().count() as f64;
    let c = points.clone().fold(Vec2::ZERO, |a, p| a + p) * (1.0 / n);
    let (mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - c;
        xx += d.x * d.x;
        yy += d.y * d.y;
        xy += d.x * d.y;
    }
    (0.5 * (2.0 * xy).atan2(xx - yy)).rem_euclid(std::f64::consts::PI)
}

/// Mean axial orientation and its order |⟨exp(2iθ)⟩| of angles in [0, π).
pub fn axial_mean(angles: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut c, mut s, mut n) = (0.0, 0.0, 0usize);
    for a in angles {
        c += (2.0 * a).cos();
        s += (2.0 * a).sin();
        n += 1;
    }
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (c, s) = (c / n as f64, s / n as f64);
    ((0.5 * s.atan2(c)).rem_euclid(std::f64::consts::PI), (c * c + s * s).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::forces::particle_states;
    use crate::analysis::snapshot::ContactRow;
    use std::f64::consts::PI;

    const R: f64 = 0.01;

    fn disc_contact(s: &[(u64, u32, Vec2, f64, f64)], i: usize, j: usize, f: f64) -> ContactRow {
        let n = (s[j].2 - s[i].2).normalized().unwrap();
        ContactRow {
            i,
            j: Some(j),
            wall_group: None,
            normal_n: f,
            tangential_n: 0.0,
            normal: n,
            point_m: s[i].2 + n * R,
        }
    }

    fn wall(i: usize, at: Vec2, n: Vec2, f: f64) -> ContactRow {
        ContactRow { i, j: None, wall_group: Some(0), normal_n: f, tangential_n: 0.0, normal: n, point_m: at + n * R }
    }

    /// A column of five discs between two walls carrying F, beside four unloaded discs: every
    /// column disc has σ1 = 2FR/(πR²) > the mean, vertical: one chain of five, length 8R, at 90°.
    #[test]
    fn a_loaded_column_is_one_chain() {
        let mut p: Vec<_> = (0..5).map(|k| (k as u64, 0, Vec2::new(0.0, 2.0 * R * k as f64), R, 1.0)).collect();
        p.extend((0..4).map(|k| (10 + k as u64, 0, Vec2::new(1.0, 2.0 * R * k as f64), R, 1.0)));
        let f = 50.0;
        let mut c: Vec<_> = (0..4).map(|k| disc_contact(&p, k, k + 1, f)).collect();
        c.push(wall(0, p[0].2, Vec2::new(0.0, -1.0), f));
        c.push(wall(4, p[4].2, Vec2::new(0.0, 1.0), f));
        let s = Snapshot::new(0, p, Some(c));
        let st = particle_states(&s);
        let expect = 2.0 * f * R / (PI * R * R);
        for q in &st[..5] {
            assert!((q.major_stress_pa / expect - 1.0).abs() < 1e-12);
        }
        let ch = find(&s, &st, PI / 4.0);
        assert_eq!(ch.stressed_count, 5);
        assert_eq!(ch.chains.len(), 1);
        let c0 = &ch.chains[0];
        assert_eq!(c0.members, vec![0, 1, 2, 3, 4]);
        assert!((c0.length_m - 8.0 * R).abs() < 1e-15);
        assert!((c0.orientation_rad - PI / 2.0).abs() < 1e-12);
        assert_eq!(ch.links, vec![0, 1, 2, 3]);
        assert_eq!(ch.chain_of[5..], [None; 4]);
    }

    /// A column that bends by 90° (loaded through the corner) is two chains or none: the corner
    /// disc's principal direction cannot be within 45° of both branches. And a chain of two is
    /// not a chain.
    #[test]
    fn a_right_angle_breaks_the_chain_and_pairs_are_not_chains() {
        // Three vertical, the corner, three horizontal.
        let mut p: Vec<_> = (0..4).map(|k| (k as u64, 0, Vec2::new(0.0, 2.0 * R * (3 - k) as f64), R, 1.0)).collect();
        p.extend((1..4).map(|k| (3 + k as u64, 0, Vec2::new(2.0 * R * k as f64, 0.0), R, 1.0)));
        p.extend((0..6).map(|k| (20 + k as u64, 0, Vec2::new(5.0, 2.0 * R * k as f64), R, 1.0)));
        let f = 50.0;
        let mut c: Vec<_> = (0..3).map(|k| disc_contact(&p, k, k + 1, f)).collect();
        c.extend((3..6).map(|k| disc_contact(&p, k, k + 1, f)));
        c.push(wall(0, p[0].2, Vec2::new(0.0, 1.0), f));
        c.push(wall(6, p[6].2, Vec2::new(1.0, 0.0), f));
        // The corner also bears on a wall below-left so it is in equilibrium (diagonal).
        c.push(wall(3, p[3].2, Vec2::new(-1.0, -1.0).normalized().unwrap(), f * 2f64.sqrt()));
        let s = Snapshot::new(0, p, Some(c));
        let st = particle_states(&s);
        let ch = find(&s, &st, PI / 4.0 - 1e-3);
        // Each arm has three discs (0,1,2 and 4,5,6) and the corner joins neither.
        assert_eq!(ch.chains.len(), 2, "{:?}", ch.chains);
        assert_eq!(ch.chains[0].members, vec![0, 1, 2]);
        assert_eq!(ch.chains[1].members, vec![4, 5, 6]);
        assert!((ch.chains[1].orientation_rad).abs() < 1e-12);
        assert_eq!(ch.chain_of[3], None);
    }

    #[test]
    fn axial_mean_of_orientations() {
        let (m, order) = axial_mean([0.1, PI - 0.1].into_iter());
        assert!(m.min(PI - m) < 1e-12 && (order - (0.2f64).cos()).abs() < 1e-12);
        let (_, iso) = axial_mean([0.0, PI / 4.0, PI / 2.0, 3.0 * PI / 4.0].into_iter());
        assert!(iso < 1e-12);
    }
}
