//! Measurements any stage or sink may ask for: pure functions of the world at a step.

use crate::engine::contact::stored_energy_j;
use crate::engine::math::{Mat2, Vec2, THICKNESS_M};
use crate::engine::world::World;

/// Axis-aligned rectangle (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub min: Vec2,
    pub max: Vec2,
}

impl Region {
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
    pub fn area_m2(&self) -> f64 {
        (self.max.x - self.min.x) * (self.max.y - self.min.y)
    }
}

/// Elastic energy stored in all contact springs (J).
pub fn stored_energy(w: &World) -> f64 {
    let (c, p) = (&w.contacts, &w.particles);
    let mut e = 0.0;
    for k in 0..c.pair_count() {
        let rec = &c.record[k];
        if rec.active {
            let (a, b) = (c.i()[k] as usize, c.j()[k] as usize);
            let params = w.laws.pair(p.material[a], p.material[b]).resolve(1.0 / (p.inv_mass[a] + p.inv_mass[b]));
            e += stored_energy_j(&params, rec.overlap_m, c.spring_n[k]);
        }
    }
    for k in 0..c.wall_pair_count() {
        let rec = &c.wrecord[k];
        if rec.active {
            let a = c.wi()[k] as usize;
            let g = w.walls.segments[c.wseg[k] as usize].group as usize;
            let params = w.laws.wall(p.material[a], w.walls.groups[g].material).resolve(p.mass_kg[a]);
            e += stored_energy_j(&params, rec.overlap_m, c.wspring_n[k]);
        }
    }
    e
}

/// Unbalanced-force ratio: mean |net force| on the particles (contacts + gravity) over the
/// mean contact force magnitude; YADE's `unbalancedForce`. 0 in equilibrium and when nothing
/// feels a force. NaN when a net force has no contact force to compare with (free fall before
/// the first contact): the ratio is undefined, and NaN is what the MCAP log's JSON null reads
/// back as anyway. `ratio < r` is then false: a stop criterion waits for contacts.
pub fn unbalanced_force_ratio(w: &World) -> f64 {
    let p = &w.particles;
    if p.is_empty() {
        return 0.0;
    }
    let net: f64 =
        (0..p.len()).map(|k| (p.force[k] + w.gravity_m_s2 * p.mass_kg[k]).norm()).sum::<f64>() / p.len() as f64;
    let c = &w.contacts;
    let (mut sum, mut n) = (0.0, 0usize);
    for r in c.record.iter().chain(&c.wrecord) {
        if r.active {
            sum += r.on_j().norm();
            n += 1;
        }
    }
    if n == 0 || sum == 0.0 {
        return if net == 0.0 { 0.0 } else { f64::NAN };
    }
    net / (sum / n as f64)
}

/// Love–Weber stress of the particles whose centres lie in `region`, compression positive:
/// `σ = −(1/A) Σ_p Σ_c (x_c − x_p) ⊗ f_c`, with `f_c` the force on p at contact point `x_c`.
pub fn love_weber_stress(w: &World, region: &Region) -> Mat2 {
    love_weber_stress_of(w, |x| region.contains(x), region.area_m2())
}

/// The same over the particles whose centres satisfy `inside`, averaged over `area_m2`
/// (a band of a shear zone whose walls move).
pub fn love_weber_stress_of(w: &World, inside: impl Fn(Vec2) -> bool, area_m2: f64) -> Mat2 {
    let (c, p) = (&w.contacts, &w.particles);
    let mut s = Mat2::default();
    for k in 0..c.pair_count() {
        let rec = &c.record[k];
        if !rec.active {
            continue;
        }
        let (a, b) = (c.i()[k] as usize, c.j()[k] as usize);
        let f = rec.on_j();
        let xc = p.x[a] + rec.normal * rec.arm_m(p.radius_m[a]);
        if inside(p.x[a]) {
            s += Mat2::outer(xc - p.x[a], -f);
        }
        if inside(p.x[b]) {
            s += Mat2::outer(xc - p.x[b], f);
        }
    }
    for k in 0..c.wall_pair_count() {
        let rec = &c.wrecord[k];
        let a = c.wi()[k] as usize;
        if rec.active && inside(p.x[a]) {
            s += Mat2::outer(rec.normal * rec.arm_m(p.radius_m[a]), -rec.on_j());
        }
    }
    s.scale(-1.0 / (area_m2 * THICKNESS_M))
}

/// Stress on the packing from its boundary, compression positive:
/// `σ = −(1/A) Σ_wall contacts x_c ⊗ f_c`, `f_c` the force of the wall on the particle.
/// Equals the Love–Weber stress of the whole packing when it is in equilibrium without
/// body forces (docs/physics.md §7).
pub fn boundary_stress(w: &World, area_m2: f64) -> Mat2 {
    let (c, p) = (&w.contacts, &w.particles);
    let mut s = Mat2::default();
    for k in 0..c.wall_pair_count() {
        let rec = &c.wrecord[k];
        if rec.active {
            let a = c.wi()[k] as usize;
            let xc = p.x[a] + rec.normal * rec.arm_m(p.radius_m[a]);
            s += Mat2::outer(xc, -rec.on_j());
        }
    }
    s.scale(-1.0 / (area_m2 * THICKNESS_M))
}

/// Mean number of active contacts per particle (wall contacts count once, for the disc).
pub fn coordination_number(w: &World) -> f64 {
    let c = &w.contacts;
    let n = w.particles.len();
    if n == 0 {
        return 0.0;
    }
    let pairs = c.record.iter().filter(|r| r.active).count();
    let walls = c.wrecord.iter().filter(|r| r.active).count();
    (2 * pairs + walls) as f64 / n as f64
}

/// Per-group wall force (N per metre of thickness), in group order.
pub fn wall_forces(w: &World) -> Vec<(String, Vec2)> {
    w.walls.groups.iter().map(|g| (g.name.clone(), g.force_n)).collect()
}

/// The energy balance: (kinetic + stored + dissipated, initial energy + external work) (J).
pub fn energy_balance(w: &World) -> (f64, f64) {
    energy_balance_of(w, w.particles.kinetic_energy_j(), stored_energy(w))
}

/// The same with kinetic and stored energy already at hand (J).
pub fn energy_balance_of(w: &World, kinetic_j: f64, stored_j: f64) -> (f64, f64) {
    let e = &w.energy;
    let have = kinetic_j + stored_j + e.dissipated_normal_j + e.dissipated_tangential_j + e.removed_kinetic_j;
    let put_in = e.initial_kinetic_j
        + e.initial_stored_j
        + e.gravity_work_j
        + e.wall_work_j
        + e.growth_work_j
        + e.breakage_energy_j;
    (have, put_in)
}
