//! Struct-of-arrays particle store with stable, never-reused ids.
//!
//! Indices are positions in the arrays and change on removal (swap-remove); ids never do.
//! Anything that must survive a removal (tangential history, logs) is keyed by id.

use crate::engine::math::{Vec2, THICKNESS_M};

/// `parent` of a particle that is not a fragment.
pub const NO_PARENT: u64 = u64::MAX;

/// Everything needed to add one disc.
#[derive(Clone, Copy, Debug)]
pub struct NewParticle {
    pub x: Vec2,
    pub v: Vec2,
    pub omega: f64,
    pub radius_m: f64,
    pub material: u16,
    pub parent: u64,
    pub generation: u32,
    /// Keep this id (a particle loaded from a saved specimen); `None` takes the next free one.
    pub id: Option<u64>,
    /// This mass instead of the material's density times the area (a fragment inserted smaller
    /// than its mass-conserving size keeps its share of the parent's mass).
    pub mass_kg: Option<f64>,
}

impl NewParticle {
    pub fn at(x: Vec2, radius_m: f64) -> Self {
        NewParticle {
            x,
            v: Vec2::ZERO,
            omega: 0.0,
            radius_m,
            material: 0,
            parent: NO_PARENT,
            generation: 0,
            id: None,
            mass_kg: None,
        }
    }
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u64>,
    pub parent: Vec<u64>,
    pub generation: Vec<u32>,
    pub material: Vec<u16>,
    /// Centre position at the current step.
    pub x: Vec<Vec2>,
    /// Leapfrog velocity, half a step behind `x`.
    pub v: Vec<Vec2>,
    /// Angular velocity (rad/s), half a step behind like `v`.
    pub omega: Vec<f64>,
    pub radius_m: Vec<f64>,
    pub mass_kg: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    /// Contact force and torque on each particle at the current positions.
    pub force: Vec<Vec2>,
    pub torque: Vec<f64>,
    next_id: u64,
}

/// Mass of a disc of thickness `THICKNESS_M`.
#[inline]
pub fn disc_mass(density_kg_m3: f64, radius_m: f64) -> f64 {
    density_kg_m3 * std::f64::consts::PI * radius_m * radius_m * THICKNESS_M
}

impl Particles {
    /// Translational + rotational kinetic energy (J), at the velocities stored (half a step
    /// behind the positions under leapfrog).
    pub fn kinetic_energy_j(&self) -> f64 {
        (0..self.len())
            .map(|k| {
                0.5 * self.mass_kg[k] * self.v[k].norm2() + 0.5 * self.omega[k] * self.omega[k] / self.inv_inertia[k]
            })
            .sum()
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    /// The id the next inserted particle will get.
    pub fn next_id(&self) -> u64 {
        self.next_id
    }

    /// Appends a disc and returns its id. A kept id must be new (the caller checks); later
    /// ids continue above the largest ever seen, so none is reused.
    pub fn push(&mut self, p: NewParticle, density_kg_m3: f64) -> u64 {
        let id = p.id.unwrap_or(self.next_id);
        self.next_id = self.next_id.max(id + 1);
        let m = p.mass_kg.unwrap_or_else(|| disc_mass(density_kg_m3, p.radius_m));
        let inertia = 0.5 * m * p.radius_m * p.radius_m;
        self.id.push(id);
        self.parent.push(p.parent);
        self.generation.push(p.generation);
        self.material.push(p.material);
        self.x.push(p.x);
        self.v.push(p.v);
        self.omega.push(p.omega);
        self.radius_m.push(p.radius_m);
        self.mass_kg.push(m);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / inertia);
        self.force.push(Vec2::ZERO);
        self.torque.push(0.0);
        id
    }

    /// Removes the particle at `index` by moving the last one into its place.
    /// Callers that hold indices (the contact store) must be rebuilt afterwards.
    pub fn swap_remove(&mut self, index: usize) {
        self.id.swap_remove(index);
        self.parent.swap_remove(index);
        self.generation.swap_remove(index);
        self.material.swap_remove(index);
        self.x.swap_remove(index);
        self.v.swap_remove(index);
        self.omega.swap_remove(index);
        self.radius_m.swap_remove(index);
        self.mass_kg.swap_remove(index);
        self.inv_mass.swap_remove(index);
        self.inv_inertia.swap_remove(index);
        self.force.swap_remove(index);
        self.torque.swap_remove(index);
    }

    /// Changes a radius (radius-growth compaction) and its mass and inertia with it.
    pub fn set_radius(&mut self, index: usize, radius_m: f64, density_kg_m3: f64) {
        let m = disc_mass(density_kg_m3, radius_m);
        self.radius_m[index] = radius_m;
        self.mass_kg[index] = m;
        self.inv_mass[index] = 1.0 / m;
        self.inv_inertia[index] = 2.0 / (m * radius_m * radius_m);
    }

    /// Changes a radius at constant mass (a fragment growing into its mass-conserving size):
    /// the inertia follows the radius, `m r² / 2`.
    pub fn set_radius_keep_mass(&mut self, index: usize, radius_m: f64) {
        self.radius_m[index] = radius_m;
        self.inv_inertia[index] = 2.0 / (self.mass_kg[index] * radius_m * radius_m);
    }

    /// Index of the particle with this id (linear scan: for tools and tests, not the hot loop).
    pub fn index_of(&self, id: u64) -> Option<usize> {
        self.id.iter().position(|&i| i == id)
    }

    pub fn inertia(&self, index: usize) -> f64 {
        1.0 / self.inv_inertia[index]
    }

    /// Total solid area Σ π r² (m² per metre of thickness).
    pub fn solid_area_m2(&self) -> f64 {
        self.radius_m.iter().map(|r| std::f64::consts::PI * r * r).sum()
    }
}
