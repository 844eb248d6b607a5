//! What the scene's start must satisfy before a step is taken: every coordinate where positions
//! still resolve the contacts, and no disc placed (nearly) on another or centred on a wall.

use super::particles::Sources;
use super::{Ctx, SceneError};
use crate::engine::boundary::Walls;
use crate::engine::math::Vec2;
use crate::engine::particles::NewParticle;

/// Every disc and wall within `DOMAIN_RADII` smallest radii (`min_radius`) of the origin.
pub(super) fn domain(
    c: &Ctx,
    particles: &[NewParticle],
    walls: &Walls,
    min_radius: f64,
    sources: &Sources,
) -> Result<(), SceneError> {
    if !min_radius.is_finite() {
        return Ok(());
    }
    let bound = crate::engine::world::DOMAIN_RADII * min_radius;
    let expected = format!(
        "coordinates within ±{bound:.3e} m ({:e} × the smallest radius {min_radius:.3e} m), where \
         positions still resolve the contacts: move the scene nearer the origin",
        crate::engine::world::DOMAIN_RADII
    );
    if let Some(k) = particles.iter().position(|p| p.x.x.abs() > bound || p.x.y.abs() > bound) {
        let p = &particles[k];
        return Err(c.invalid(&sources.of(k), format!("a disc at ({:.4e}, {:.4e}) m", p.x.x, p.x.y), &expected));
    }
    if let Some(s) = walls.segments.iter().find(|s| [s.a.x, s.a.y, s.b.x, s.b.y].iter().any(|v| v.abs() > bound)) {
        let name = &walls.groups[s.group as usize].name;
        let seg = format!("[{:.4e}, {:.4e}, {:.4e}, {:.4e}]", s.a.x, s.a.y, s.b.x, s.b.y);
        return Err(c.invalid(&format!("walls.{name}.segments"), seg, &expected));
    }
    Ok(())
}

/// Discs placed (nearly) on top of each other, or centred on a wall, would fail at step 0 as a
/// "numerical instability": it is the input, so it is refused here, naming both.
pub(super) fn initial_overlaps(
    c: &Ctx,
    particles: &[NewParticle],
    walls: &Walls,
    max_ratio: f64,
    sources: &Sources,
) -> Result<(), SceneError> {
    let x: Vec<Vec2> = particles.iter().map(|p| p.x).collect();
    let r: Vec<f64> = particles.iter().map(|p| p.radius_m).collect();
    let (mut grid, mut pairs) = (crate::engine::neighbor::Grid::default(), Vec::new());
    crate::engine::neighbor::candidate_pairs(&x, &r, 0.0, &mut grid, &mut pairs);
    for &(i, j) in &pairs {
        let (i, j) = (i as usize, j as usize);
        let ratio = (r[i] + r[j] - (x[j] - x[i]).norm()) / r[i].min(r[j]);
        if ratio > max_ratio {
            return Err(c.invalid(
                &sources.of(j),
                format!("a disc at ({:.4e}, {:.4e}) m of radius {:.3e} m", x[j].x, x[j].y, r[j]),
                &format!(
                    "a place clear of {} (at ({:.4e}, {:.4e}) m, radius {:.3e} m): they overlap {:.0} % of the \
                     smaller radius at the start, more than guard.max_overlap_ratio = {max_ratio}",
                    sources.of(i),
                    x[i].x,
                    x[i].y,
                    r[i],
                    100.0 * ratio
                ),
            ));
        }
    }
    crate::engine::neighbor::wall_candidates(&x, &r, walls, 0.0, &mut pairs);
    for &(k, s) in &pairs {
        let (k, seg) = (k as usize, &walls.segments[s as usize]);
        let ratio = (r[k] - crate::engine::geometry::segment_distance(x[k], seg.a, seg.b)) / r[k];
        if ratio > max_ratio {
            return Err(c.invalid(
                &sources.of(k),
                format!("a disc at ({:.4e}, {:.4e}) m of radius {:.3e} m", x[k].x, x[k].y, r[k]),
                &format!(
                    "a place clear of wall `{}`: it overlaps the wall by {:.0} % of its radius at the start, more \
                     than guard.max_overlap_ratio = {max_ratio}",
                    walls.groups[seg.group as usize].name,
                    100.0 * ratio
                ),
            ));
        }
    }
    Ok(())
}
