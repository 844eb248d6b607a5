//! Rigid walls: line segments in named groups, each group with one motion law.
//!
//! A wall acts like a disc of infinite mass moving with its group's velocity. Groups
//! translate only (no rotation), which keeps the Verlet-skin test a simple displacement bound.

use crate::engine::math::Vec2;

#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum WallMotion {
    Fixed,
    /// Prescribed constant velocity.
    Velocity {
        velocity_m_s: Vec2,
    },
    /// Free translation along `axis` (unit) under the particle forces, with mass and a
    /// viscous damper to ground.
    Free {
        axis: Vec2,
        mass_kg: f64,
        damping_n_s_m: f64,
    },
    /// Stress servo along `direction` (unit, pointing into the specimen):
    /// `v = G (F_target − F_measured)`, |v| ≤ `max_speed_m_s`, with docs/physics.md §5's `G = α / (K_c Δt)`
    /// extended by the contacts' dashpots to `G = α / (K_c Δt + C_c)`: within one step the force
    /// answers a wall speed v by (K_c Δt + C_c) v, and with the study's constant η, C_c is ~150 ×
    /// K_c Δt, so the study's gain alone makes the loop gain ~75 α and the servo chatters at its cap;
    /// plus a prescribed `drive_m_s` across it (the top ring of a simple-shear box: driven
    /// horizontally, servo-controlled vertically). The drive pauses while a breakage relaxes.
    Servo {
        direction: Vec2,
        target_force_n: f64,
        gain: f64,
        max_speed_m_s: f64,
        drive_m_s: Vec2,
    },
    /// Moves with group `leader` (walls attached to another, e.g. a top ring to its cap).
    Follow {
        leader: u16,
    },
    /// One ring of a stacked-ring shear box (docs/physics.md §5): free along x under the particle forces
    /// (mass, damper to ground); vertically it spans the share [`lo`, `hi`] of the gap between
    /// `base_y_m` and the bottom of group `leader` (`leader_bottom_y0_m` + its displacement), so
    /// the stack follows the specimen height and never jams or opens. Its segments are vertical
    /// (the inner faces, stopping `chamfer_m` short of each end), horizontal (flanges at its two
    /// ends, which close the step to a neighbouring ring that has moved relative to it), or the
    /// 45° chamfers between the two.
    Ring {
        mass_kg: f64,
        damping_n_s_m: f64,
        leader: u16,
        base_y_m: f64,
        leader_bottom_y0_m: f64,
        lo: f64,
        hi: f64,
        #[serde(default)]
        chamfer_m: f64,
    },
    /// Travel `distance_m` along `direction` (unit) at up to `max_speed_m_s`, arriving exactly,
    /// never backing off; with `max_force_n`, a servo slows the wall so the particles' force on
    /// it stays below that cap (compaction to a height without crushing a jammed packing).
    /// `target_m` is the displacement along `direction` where it stops, set when the motion starts.
    Travel {
        direction: Vec2,
        distance_m: f64,
        target_m: f64,
        max_speed_m_s: f64,
        max_force_n: Option<f64>,
        gain: f64,
    },
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct WallGroup {
    pub name: String,
    pub motion: WallMotion,
    pub material: u16,
    /// Velocity over the current half step.
    pub velocity_m_s: Vec2,
    /// Total displacement since the start of the run.
    pub displacement_m: Vec2,
    /// Force the particles exert on the group at the current step.
    pub force_n: Vec2,
    /// Summed normal stiffness of the group's active contacts (for the servo gain).
    pub contact_stiffness_n_m: f64,
    /// Summed normal dashpot coefficients of the group's active contacts (for the servo gain).
    pub contact_damping_n_s_m: f64,
    pub contact_count: u32,
    /// Largest distance any point of a segment moved beyond the group displacement, summed
    /// over steps (stretching rings): the Verlet test adds it, so it stays a bound.
    pub stretch_m: f64,
    /// Displacement when the loading started (a stage's `mark_loading_start`): an apparatus's
    /// strains count from here.
    pub loading_start_m: Option<Vec2>,
    /// What each relaxation after a breakage moved the group, in order: the part of its travel
    /// that is not the loading's.
    pub relaxation_moves_m: Vec<Vec2>,
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub a: Vec2,
    pub b: Vec2,
    pub group: u16,
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct Walls {
    pub groups: Vec<WallGroup>,
    pub segments: Vec<Segment>,
}

impl WallGroup {
    /// A servo's measured force along its direction and its target (N); `None` for other motions.
    pub fn servo_force_and_target_n(&self) -> Option<(f64, f64)> {
        match self.motion {
            WallMotion::Servo { direction, target_force_n, .. } => Some((-self.force_n.dot(direction), target_force_n)),
            _ => None,
        }
    }

    pub fn new(name: &str, motion: WallMotion, material: u16) -> Self {
        let mut g = WallGroup {
            name: name.to_string(),
            motion: WallMotion::Fixed,
            material,
            velocity_m_s: Vec2::ZERO,
            displacement_m: Vec2::ZERO,
            force_n: Vec2::ZERO,
            contact_stiffness_n_m: 0.0,
            contact_damping_n_s_m: 0.0,
            contact_count: 0,
            stretch_m: 0.0,
            loading_start_m: None,
            relaxation_moves_m: Vec::new(),
        };
        g.set_motion(motion);
        g
    }

    /// Puts a motion law in force from the current state (a travel counts from here).
    pub fn set_motion(&mut self, mut motion: WallMotion) {
        match &mut motion {
            WallMotion::Velocity { velocity_m_s } => self.velocity_m_s = *velocity_m_s,
            WallMotion::Travel { direction, distance_m, target_m, .. } => {
                *target_m = self.displacement_m.dot(*direction) + *distance_m;
            }
            _ => {}
        }
        self.motion = motion;
    }

    /// Distance left to travel (m); 0 for every other motion, and once within rounding
    /// (1e-12 of the distance) of the target, so arrival is exact and final.
    pub fn travel_remaining_m(&self) -> f64 {
        match self.motion {
            WallMotion::Travel { direction, target_m, distance_m, .. } => {
                let left = target_m - self.displacement_m.dot(direction);
                if left <= 1e-12 * distance_m {
                    0.0
                } else {
                    left
                }
            }
            _ => 0.0,
        }
    }

    /// How much the particles' force on the group changes per unit wall speed within one step:
    /// `K_c Δt + C_c` (N·s/m), the servo's plant.
    pub fn response_n_s_m(&self, dt_s: f64) -> f64 {
        self.contact_stiffness_n_m * dt_s + self.contact_damping_n_s_m
    }

    /// The velocity for the next half step from the forces at the current step. A `Follow` or
    /// `Ring` group also needs its leader's new velocity (`leader_m_s`).
    pub fn next_velocity(&self, dt_s: f64) -> Vec2 {
        self.next_velocity_with(dt_s, Vec2::ZERO)
    }

    fn next_velocity_with(&self, dt_s: f64, leader_m_s: Vec2) -> Vec2 {
        match self.motion {
            WallMotion::Fixed => Vec2::ZERO,
            WallMotion::Follow { .. } => leader_m_s,
            WallMotion::Ring { mass_kg, damping_n_s_m, lo, hi, .. } => {
                let v = self.velocity_m_s.x;
                let f = self.force_n.x - damping_n_s_m * v;
                // The middle of the ring moves with the middle of its share of the gap.
                Vec2::new(v + dt_s * f / mass_kg, 0.5 * (lo + hi) * leader_m_s.y)
            }
            WallMotion::Velocity { velocity_m_s } => velocity_m_s,
            WallMotion::Free { axis, mass_kg, damping_n_s_m } => {
                let v = self.velocity_m_s.dot(axis);
                let f = self.force_n.dot(axis) - damping_n_s_m * v;
                axis * (v + dt_s * f / mass_kg)
            }
            WallMotion::Servo { direction, target_force_n, gain, max_speed_m_s, drive_m_s } => {
                // Particles push the wall back against `direction`.
                let measured = -self.force_n.dot(direction);
                let speed = if self.contact_stiffness_n_m > 0.0 {
                    gain / self.response_n_s_m(dt_s) * (target_force_n - measured)
                } else {
                    max_speed_m_s
                };
                direction * speed.clamp(-max_speed_m_s, max_speed_m_s) + drive_m_s
            }
            WallMotion::Travel { direction, max_speed_m_s, max_force_n, gain, .. } => {
                let mut speed = max_speed_m_s.min(self.travel_remaining_m() / dt_s);
                if let Some(cap) = max_force_n {
                    if self.contact_stiffness_n_m > 0.0 {
                        let measured = -self.force_n.dot(direction);
                        speed = speed.min(gain / self.response_n_s_m(dt_s) * (cap - measured));
                    }
                }
                direction * speed.max(0.0)
            }
        }
    }
}

impl Walls {
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    pub fn group_index(&self, name: &str) -> Option<usize> {
        self.groups.iter().position(|g| g.name == name)
    }

    /// Advances every group by one step: new velocities from the current forces (leaders
    /// first, then the groups that follow them), then positions. Returns the work done on the
    /// particles by the moving walls (J); for a stretching ring it is taken at the ring's middle,
    /// which is first order in the ring's share of the gap.
    pub fn advance(&mut self, dt_s: f64) -> f64 {
        let mut work_j = 0.0;
        for pass in 0..2 {
            for k in 0..self.groups.len() {
                let leader = match self.groups[k].motion {
                    WallMotion::Follow { leader } | WallMotion::Ring { leader, .. } => Some(leader as usize),
                    _ => None,
                };
                if leader.is_some() != (pass == 1) {
                    continue;
                }
                let leader_v = leader.map_or(Vec2::ZERO, |l| self.groups[l].velocity_m_s);
                let g = &mut self.groups[k];
                g.velocity_m_s = g.next_velocity_with(dt_s, leader_v);
                let step = g.velocity_m_s * dt_s;
                g.displacement_m += step;
                // The particles feel −force_n; the wall moves by `step`.
                work_j -= g.force_n.dot(step);
                if let WallMotion::Ring { lo, hi, .. } = g.motion {
                    g.stretch_m += 0.5 * (hi - lo) * (leader_v.y * dt_s).abs();
                }
            }
        }
        for s in &mut self.segments {
            let g = &self.groups[s.group as usize];
            let step = g.velocity_m_s * dt_s;
            match g.motion {
                WallMotion::Ring { base_y_m, leader_bottom_y0_m, leader, lo, hi, chamfer_m, .. } => {
                    // Set from the leader's position, not accumulated: the stack stays exact.
                    let l = &self.groups[leader as usize];
                    let ends = |top: f64| (base_y_m + lo * (top - base_y_m), base_y_m + hi * (top - base_y_m));
                    let (y_lo, y_hi) = ends(leader_bottom_y0_m + l.displacement_m.y);
                    s.a.x += step.x;
                    s.b.x += step.x;
                    if s.a.y == s.b.y || s.a.x != s.b.x {
                        // A flange or a chamfer: each end stays at the ring end it was nearer
                        // before this step, on it or `chamfer_m` inside it.
                        let (lo0, hi0) = ends(leader_bottom_y0_m + l.displacement_m.y - l.velocity_m_s.y * dt_s);
                        for p in [&mut s.a, &mut s.b] {
                            let at_hi = (p.y - hi0).abs() < (p.y - lo0).abs();
                            let (end0, end, inward) = if at_hi { (hi0, y_hi, -1.0) } else { (lo0, y_lo, 1.0) };
                            let inset = (p.y - end0).abs() > 0.5 * chamfer_m && chamfer_m > 0.0;
                            p.y = if inset { end + inward * chamfer_m } else { end };
                        }
                    } else {
                        let (low, high) = if s.a.y < s.b.y { (&mut s.a, &mut s.b) } else { (&mut s.b, &mut s.a) };
                        low.y = y_lo + chamfer_m;
                        high.y = y_hi - chamfer_m;
                    }
                }
                _ => {
                    s.a += step;
                    s.b += step;
                }
            }
        }
        work_j
    }

    /// Pauses every prescribed motion (a velocity or travel stops, a servo's drive stops, the
    /// servo itself keeps acting) and returns what to hand back to `resume`.
    pub fn pause_prescribed(&mut self) -> Vec<(WallMotion, Vec2)> {
        let saved = self.groups.iter().map(|g| (g.motion, g.velocity_m_s)).collect();
        for g in &mut self.groups {
            match &mut g.motion {
                WallMotion::Velocity { .. } | WallMotion::Travel { .. } => g.motion = WallMotion::Fixed,
                WallMotion::Servo { drive_m_s, .. } => *drive_m_s = Vec2::ZERO,
                _ => {}
            }
        }
        saved
    }

    /// Restores what `pause_prescribed` paused: a travel keeps its target, a velocity its speed.
    pub fn resume(&mut self, saved: Vec<(WallMotion, Vec2)>) {
        for (g, (motion, velocity)) in self.groups.iter_mut().zip(saved) {
            g.motion = motion;
            if matches!(motion, WallMotion::Velocity { .. }) {
                g.velocity_m_s = velocity;
            }
        }
    }

    /// True when every servo's measured force is within `tolerance` of its target (a stage's
    /// `servo_within` criterion: the consolidation of a shear box).
    pub fn servos_within(&self, tolerance: f64) -> bool {
        self.groups.iter().all(|g| {
            g.servo_force_and_target_n()
                .is_none_or(|(measured, target)| (measured - target).abs() <= tolerance * target)
        })
    }

    /// True when any group may move (so the neighbour list must watch wall displacement).
    pub fn any_moving(&self) -> bool {
        self.groups.iter().any(|g| !matches!(g.motion, WallMotion::Fixed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_moves_toward_target_and_is_capped() {
        let mut g = WallGroup::new(
            "cap",
            WallMotion::Servo {
                direction: Vec2::new(0.0, -1.0),
                target_force_n: 1000.0,
                gain: 0.5,
                max_speed_m_s: 0.1,
                drive_m_s: Vec2::ZERO,
            },
            0,
        );
        // No contacts: approach at the cap speed.
        assert_eq!(g.next_velocity(1e-5), Vec2::new(0.0, -0.1));
        // Particles push up with 990 N through 1e6 N/m: close the 10 N gap at half gain.
        g.force_n = Vec2::new(0.0, 990.0);
        g.contact_stiffness_n_m = 1e6;
        let v = g.next_velocity(1e-3);
        assert!((v.y - (-0.5 / (1e6 * 1e-3) * 10.0)).abs() < 1e-15);
        // Too much force: back off.
        g.force_n = Vec2::new(0.0, 5000.0);
        assert!(g.next_velocity(1e-3).y > 0.0);
    }

    #[test]
    fn travel_arrives_exactly_and_respects_the_force_cap() {
        let motion = WallMotion::Travel {
            direction: Vec2::new(0.0, -1.0),
            distance_m: 0.01,
            target_m: f64::NAN,
            max_speed_m_s: 1.0,
            max_force_n: Some(1000.0),
            gain: 0.5,
        };
        let mut g = WallGroup::new("top", motion, 0);
        g.displacement_m = Vec2::new(0.0, -0.0095);
        // Free space: the last 0.5 mm in one step of 1 ms, not at the 1 m/s cap.
        assert!((g.next_velocity(1e-3).y + 0.5).abs() < 1e-12);
        // Pushed back harder than the cap: stop, never back off.
        g.force_n = Vec2::new(0.0, 2000.0);
        g.contact_stiffness_n_m = 1e6;
        assert_eq!(g.next_velocity(1e-3), Vec2::ZERO);
        // A travel set later counts from where the wall is.
        g.set_motion(motion);
        assert!((g.travel_remaining_m() - 0.01).abs() < 1e-15);
    }

    #[test]
    fn free_wall_accelerates_under_force() {
        let mut g =
            WallGroup::new("ring", WallMotion::Free { axis: Vec2::new(1.0, 0.0), mass_kg: 2.0, damping_n_s_m: 0.0 }, 0);
        g.force_n = Vec2::new(4.0, 100.0);
        let v = g.next_velocity(0.5);
        assert_eq!(v, Vec2::new(1.0, 0.0));
    }
}
