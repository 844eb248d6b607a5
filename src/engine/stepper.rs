//! One step: kick → walls → drift → (rebuild) → forces → guard. Positions, walls and
//! contact forces are consistent after every step; velocities lag by half a step.

use crate::engine::contacts::Advance;
use crate::engine::integrate::{Dashpot, Kick};
use crate::engine::world::{EngineError, World};

/// Evaluates forces at the current positions if they are stale (start of a run, or after
/// particles, laws or walls were changed by a stage).
pub fn ensure_forces(world: &mut World) -> Result<(), EngineError> {
    if world.forces_current {
        return Ok(());
    }
    if world.verlet.needs_rebuild(&world.particles.x, &world.particles.radius_m, &world.walls) {
        rebuild(world)?;
    }
    let dashpot = world.time_step.dashpot;
    let s = world.contacts.compute_forces(&mut world.particles, &mut world.walls, &world.laws, None, dashpot);
    // No dissipation is booked here: nothing moved since the last evaluation.
    world.max_overlap_ratio = s.max_overlap_ratio;
    world.max_overlap_particle = s.max_overlap_particle;
    world.forces_current = true;
    check_overlap(world)
}

fn rebuild(world: &mut World) -> Result<(), EngineError> {
    // The guard's length scale, and a particle that flew off (a rebuild follows every skin of
    // travel, so one is caught within a skin of the bound).
    let p = &world.particles;
    world.min_radius_m = p.radius_m.iter().copied().fold(f64::INFINITY, f64::min);
    let bound = crate::engine::world::DOMAIN_RADII * world.min_radius_m;
    if let Some(k) = p.x.iter().position(|x| x.x.abs() > bound || x.y.abs() > bound) {
        return Err(EngineError::LeftDomain {
            step: world.step,
            time_s: world.time_s,
            particle_id: p.id[k],
            x_m: p.x[k].x,
            y_m: p.x[k].y,
            bound_m: bound,
        });
    }
    let skin = world.verlet.skin_m;
    world.contacts.rebuild(&world.particles, &world.walls, skin);
    world.verlet.record(&world.particles.x, &world.particles.radius_m, &world.walls);
    // The candidate contacts changed: so may the stable step.
    world.refresh_time_step()
}

fn check_overlap(world: &World) -> Result<(), EngineError> {
    if world.max_overlap_ratio > world.guard.max_overlap_ratio {
        return Err(world.instability(
            world.max_overlap_particle,
            "overlap / radius",
            world.max_overlap_ratio,
            world.guard.max_overlap_ratio,
        ));
    }
    Ok(())
}

impl World {
    pub(crate) fn instability(&self, particle_id: u64, quantity: &'static str, value: f64, limit: f64) -> EngineError {
        EngineError::Instability {
            step: self.step,
            time_s: self.time_s,
            particle_id,
            quantity,
            value,
            limit,
            dt_s: self.dt_s,
            limit_dt_s: self.limit.dt_s,
        }
    }
}

/// Advances the world by one Δt.
pub fn step(world: &mut World) -> Result<(), EngineError> {
    ensure_forces(world)?;
    let dt = world.dt_s;

    // Walls take their new velocities from the forces at this step, then move.
    let wall_work = world.walls.advance(dt);
    let moved_walls = world.walls.groups.iter().map(|g| g.velocity_m_s.norm() * dt).fold(0.0, f64::max);
    let n = world.particles.len();
    let implicit = world.time_step.dashpot == Dashpot::SemiImplicit && world.contacts.self_damping.len() == n;
    let kick = Kick {
        gravity: world.gravity_m_s2,
        kick_s: 0.5 * (world.dt_prev_s + dt),
        dt_s: dt,
        rotation: world.rotation,
        verlet_ref: world.verlet.reference(n),
        clear_forces: true,
    };
    let damping = implicit.then_some(&mut world.contacts.self_damping[..]);
    let s = crate::engine::integrate::leapfrog(&mut world.particles, &kick, damping);
    let (measured_drift, kick_s, forces_cleared) = (kick.verlet_ref.is_some(), kick.kick_s, kick.clear_forces);
    // The forces were used up (and maybe cleared): they no longer describe the positions.
    world.forces_current = false;
    world.dt_prev_s = dt;
    world.step += 1;
    world.time_s += dt;
    let growth_work = match world.growth.as_mut() {
        Some(g) => g.advance(&mut world.particles, &world.materials, (&world.laws, &world.walls), &world.contacts, dt),
        None => 0.0,
    };

    let e = &mut world.energy;
    e.dissipated_normal_j += s.implicit_normal_j;
    e.dissipated_tangential_j += s.implicit_tangential_j;
    e.gravity_work_j += s.gravity_work_j;
    e.wall_work_j += wall_work;
    e.growth_work_j += growth_work;
    let ke_before = e.kinetic_j;
    e.input_bound_j += s.gravity_work_j.abs() + wall_work.abs() + growth_work.abs();
    e.kinetic_j = s.kinetic_j;
    if world.kinetic_damping && s.kinetic_j < ke_before {
        world.zero_velocities();
    }

    if let Some(k) = s.non_finite {
        let id = world.particles.id[k];
        return Err(EngineError::NonFinite {
            step: world.step,
            time_s: world.time_s,
            particle_id: id,
            dt_s: world.dt_s,
            limit_dt_s: world.limit.dt_s,
        });
    }

    let reach = world.guard.max_step_ratio * world.min_radius_m;
    if s.max_step2_m2 > reach * reach || moved_walls > reach {
        return Err(tunnelling(world, moved_walls, reach));
    }

    let stale = if measured_drift {
        let grows = world.growth.is_some();
        world.verlet.needs_rebuild_moved(s.max_drift2_m2, &world.particles.radius_m, grows, &world.walls)
    } else {
        world.verlet.needs_rebuild(&world.particles.x, &world.particles.radius_m, &world.walls)
    };
    if stale {
        rebuild(world)?;
    }
    let dashpot = world.time_step.dashpot;
    let advance = Some(Advance { dt_s: dt, kick_s, forces_cleared });
    let f = world.contacts.compute_forces(&mut world.particles, &mut world.walls, &world.laws, advance, dashpot);
    world.energy.dissipated_normal_j += f.dissipated_normal_j;
    world.energy.dissipated_tangential_j += f.dissipated_tangential_j;
    world.max_overlap_ratio = f.max_overlap_ratio;
    world.max_overlap_particle = f.max_overlap_particle;
    world.forces_current = true;
    check_overlap(world)?;

    let bound = world.energy.input_bound_j;
    if s.kinetic_j > world.guard.energy_factor * bound && s.kinetic_j > 1e-300 {
        let k = fastest(world);
        return Err(world.instability(
            world.particles.id[k],
            "system kinetic energy (J; the particle named is the fastest)",
            s.kinetic_j,
            world.guard.energy_factor * bound,
        ));
    }
    Ok(())
}

/// The guard's report of the particle or wall that moved farthest in the step just taken.
fn tunnelling(world: &World, moved_walls: f64, reach: f64) -> EngineError {
    let (dt, p) = (world.dt_s, &world.particles);
    let k = (0..p.len()).max_by(|&a, &b| p.v[a].norm2().total_cmp(&p.v[b].norm2())).unwrap_or(0);
    let disc = p.v.get(k).map_or(0.0, |v| v.norm()) * dt;
    let (what, distance_m) = if disc > reach || moved_walls <= reach {
        (format!("particle {}", p.id[k]), disc)
    } else {
        let g = world.walls.groups.iter().max_by(|a, b| a.velocity_m_s.norm2().total_cmp(&b.velocity_m_s.norm2()));
        (format!("wall group `{}`", g.map_or("", |g| g.name.as_str())), moved_walls)
    };
    EngineError::Tunnelling {
        step: world.step,
        time_s: world.time_s,
        what,
        distance_m,
        speed_m_s: distance_m / dt,
        dt_s: dt,
        ratio: world.guard.max_step_ratio,
        min_radius_m: world.min_radius_m,
    }
}

/// Index of the particle with the largest kinetic energy (reported by the guard).
fn fastest(world: &World) -> usize {
    let p = &world.particles;
    (0..p.len())
        .max_by(|&a, &b| (p.mass_kg[a] * p.v[a].norm2()).total_cmp(&(p.mass_kg[b] * p.v[b].norm2())))
        .unwrap_or(0)
}
