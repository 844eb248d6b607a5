//! Contact geometry, one function per shape pair. Pure: positions in, geometry out.
//!
//! Convention: the normal points from the first body (always a disc) to the second, and
//! the contact point sits in the middle of the overlap, so the lever arm of a disc is
//! `R = r − δ/2` (docs/physics.md §3 lets us choose; this keeps the point symmetric for both discs).

use crate::engine::math::Vec2;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGeometry {
    /// Unit normal from body 1 to body 2.
    pub normal: Vec2,
    /// Overlap δ > 0 (m).
    pub overlap_m: f64,
    /// Lever arm of body 1 (m): centre to contact point along `normal`.
    pub arm1_m: f64,
    /// Lever arm of body 2 (0 for a wall).
    pub arm2_m: f64,
}

/// Disc–disc contact, `None` when the discs do not overlap.
#[inline(always)]
pub fn disc_disc(x1: Vec2, r1: f64, x2: Vec2, r2: f64) -> Option<ContactGeometry> {
    let d = x2 - x1;
    let dist2 = d.norm2();
    let rsum = r1 + r2;
    if dist2 >= rsum * rsum {
        return None;
    }
    if dist2 <= 0.0 || dist2.is_nan() {
        return Some(coincident(r1, r2));
    }
    let dist = dist2.sqrt();
    let normal = d * (1.0 / dist);
    let overlap = rsum - dist;
    Some(ContactGeometry { normal, overlap_m: overlap, arm1_m: r1 - 0.5 * overlap, arm2_m: r2 - 0.5 * overlap })
}

/// Coincident centres have no defined normal; pick +x so the discs are pushed apart. Apart
/// from the hot path (a select there cost eight instructions per pair).
#[cold]
#[inline(never)]
fn coincident(r1: f64, r2: f64) -> ContactGeometry {
    let overlap = r1 + r2;
    ContactGeometry {
        normal: Vec2::new(1.0, 0.0),
        overlap_m: overlap,
        arm1_m: r1 - 0.5 * overlap,
        arm2_m: r2 - 0.5 * overlap,
    }
}

/// Closest point of segment `a`–`b` to `p`.
#[inline(always)]
pub fn closest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    let ab = b - a;
    let len2 = ab.norm2();
    if len2 == 0.0 {
        return a;
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// Distance from `p` to segment `a`–`b`.
pub fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    (closest_on_segment(p, a, b) - p).norm()
}

/// Disc–segment contact (segments are two-sided, end points included): the wall plays
/// body 2 with a zero lever arm.
#[inline(always)]
pub fn disc_segment(x: Vec2, r: f64, a: Vec2, b: Vec2) -> Option<ContactGeometry> {
    let c = closest_on_segment(x, a, b);
    let d = c - x;
    let dist2 = d.norm2();
    if dist2 >= r * r {
        return None;
    }
    let dist = dist2.sqrt();
    let normal = if dist > 0.0 {
        d * (1.0 / dist)
    } else {
        // Centre on the segment: push along the segment's left normal.
        (b - a).perp().normalized().unwrap_or(Vec2::new(0.0, -1.0)) * -1.0
    };
    let overlap = r - dist;
    Some(ContactGeometry { normal, overlap_m: overlap, arm1_m: r - 0.5 * overlap, arm2_m: 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_disc_overlap_and_arms() {
        let g = disc_disc(Vec2::new(0.0, 0.0), 1.0, Vec2::new(1.5, 0.0), 1.0).unwrap();
        assert_eq!(g.normal, Vec2::new(1.0, 0.0));
        assert!((g.overlap_m - 0.5).abs() < 1e-15);
        assert!((g.arm1_m - 0.75).abs() < 1e-15);
        assert!(disc_disc(Vec2::ZERO, 1.0, Vec2::new(2.0, 0.0), 1.0).is_none());
    }

    #[test]
    fn disc_segment_face_and_end_point() {
        let a = Vec2::new(-1.0, 0.0);
        let b = Vec2::new(1.0, 0.0);
        let g = disc_segment(Vec2::new(0.3, 0.4), 0.5, a, b).unwrap();
        assert!((g.normal - Vec2::new(0.0, -1.0)).norm() < 1e-15);
        assert!((g.overlap_m - 0.1).abs() < 1e-15);
        // Beyond the end point the contact is with the corner, along the diagonal.
        let g = disc_segment(Vec2::new(1.3, 0.4), 0.6, a, b).unwrap();
        assert!((g.normal - Vec2::new(-0.6, -0.8)).norm() < 1e-15);
        assert!((g.overlap_m - 0.1).abs() < 1e-15);
        assert!(disc_segment(Vec2::new(1.3, 0.4), 0.5, a, b).is_none());
    }
}
