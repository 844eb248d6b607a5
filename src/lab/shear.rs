//! The stacked-ring simple-shear apparatus (docs/physics.md §5): its walls, its two stages and what it
//! measures. The apparatus is ordinary wall groups and stages; this module only lays them out
//! and reads the shear quantities off the world.
//!
//! From the bottom: a fixed base ring (`base_floor` and the side walls `base_ring`); `ring_1` …
//! `ring_N`, each a left–right pair of vertical segments free along x (mass, damper) whose
//! heights are fixed shares of the gap to the top ring, so the stack follows the specimen; the
//! top ring's side walls (`top_ring`, attached to the cap) and the `cap`, driven along x at
//! constant speed and servo-controlled along y to hold σ_y. Every ring end that meets another ring
//! carries a horizontal flange reaching outward one specimen width: when neighbouring rings have
//! moved apart by Δx, the step between their inner faces is a gap of Δx in a bare outline, and
//! discs leave through it (seen at γ ≈ 30 %, where the top ring sits 50 mm off the base); the
//! flange closes it, as the overlapping ring faces of a real apparatus do.

use crate::engine::boundary::{Segment, WallGroup, WallMotion, Walls};
use crate::engine::math::{Vec2, THICKNESS_M};
use crate::engine::measure::love_weber_stress_of;
use crate::engine::stage::{Stage, StageActions, StopWhen};
use crate::engine::world::World;

/// Names of the groups, bottom to top (the rings are `ring_1` … `ring_N` between).
pub const BASE_FLOOR: &str = "base_floor";
pub const BASE_RING: &str = "base_ring";
pub const TOP_RING: &str = "top_ring";
pub const CAP: &str = "cap";

/// The consolidation stage: the servo brings the cap to σ_y, and the stage ends when the
/// stress is within `stress_tolerance` of it and the unbalanced-force ratio is below the threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct Consolidation {
    pub stress_tolerance: f64,
    pub unbalanced_force_ratio_below: f64,
    pub max_time_s: f64,
    pub check_interval_steps: u64,
    /// Discs may break while consolidating (when the scene has a crushing model).
    pub breakage: bool,
    /// (consolidation μ, working μ): consolidate at the first and shear at the second — a
    /// preparation control (a higher μ locks a looser packing in); `None`: the scene's μ throughout.
    pub friction: Option<(f64, f64)>,
}

/// Everything that defines the apparatus and its loading; docs/physics.md §5 defaults in `ShearBoxSpec::study`.
#[derive(Clone, Debug, PartialEq)]
pub struct ShearBoxSpec {
    /// The specimen's box (min, max corner); the apparatus encloses it exactly.
    pub box_min_m: Vec2,
    pub box_max_m: Vec2,
    pub base_ring_height_m: f64,
    pub top_ring_height_m: f64,
    pub ring_count: u32,
    pub ring_mass_kg: f64,
    pub ring_damping_n_s_m: f64,
    /// A 45° chamfer of this size at every ring end that meets another ring (0: square ends, the
    /// default): the inner corner a displaced ring presents to the specimen becomes two obtuse ones.
    pub ring_end_chamfer_m: f64,
    pub vertical_stress_pa: f64,
    /// α of `G = α / (K_c Δt)`.
    pub servo_gain: f64,
    pub servo_max_speed_m_s: f64,
    pub shear_speed_m_s: f64,
    pub target_shear_strain: f64,
    pub consolidation: Consolidation,
    /// Wall material index.
    pub material: u16,
}

impl ShearBoxSpec {
    /// docs/physics.md §5's apparatus around a box, at `vertical_stress_pa`: base and top rings 0.07 m,
    /// eight rings in between, α = 0.5.
    pub fn study(box_min_m: Vec2, box_max_m: Vec2, vertical_stress_pa: f64, shear_speed_m_s: f64) -> Self {
        ShearBoxSpec {
            box_min_m,
            box_max_m,
            base_ring_height_m: 0.07,
            top_ring_height_m: 0.07,
            ring_count: 8,
            ring_mass_kg: 1.0,
            ring_damping_n_s_m: 50.0,
            ring_end_chamfer_m: 0.0,
            vertical_stress_pa,
            servo_gain: 0.5,
            servo_max_speed_m_s: 0.05,
            shear_speed_m_s,
            target_shear_strain: 0.35,
            consolidation: Consolidation {
                stress_tolerance: 0.01,
                unbalanced_force_ratio_below: 2e-3,
                // A loose specimen (e₀ = 0.20, no contacts) travels ≈ 14 mm at the servo's 0.05 m/s
                // cap before it carries σ_y: 0.3 s; the cap is a limit, reaching σ_y is required.
                max_time_s: 1.0,
                check_interval_steps: 200,
                breakage: true,
                friction: None,
            },
            material: 0,
        }
    }

    pub fn width_m(&self) -> f64 {
        self.box_max_m.x - self.box_min_m.x
    }

    /// Height of the shear zone at the start: H of γ = Δx_top / H (the study: 0.16 m).
    pub fn zone_height_m(&self) -> f64 {
        self.box_max_m.y - self.box_min_m.y - self.base_ring_height_m - self.top_ring_height_m
    }

    /// The cap's target force (N per metre of thickness).
    pub fn target_force_n(&self) -> f64 {
        self.vertical_stress_pa * self.width_m() * THICKNESS_M
    }

    /// The cap's motion: the servo, and with `drive` the constant shear speed across it.
    pub fn cap_motion(&self, drive: bool) -> WallMotion {
        WallMotion::Servo {
            direction: Vec2::new(0.0, -1.0),
            target_force_n: self.target_force_n(),
            gain: self.servo_gain,
            max_speed_m_s: self.servo_max_speed_m_s,
            drive_m_s: if drive { Vec2::new(self.shear_speed_m_s, 0.0) } else { Vec2::ZERO },
        }
    }
}

/// Where the apparatus's groups are and what the measurements count from.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct ShearBox {
    pub base_floor: usize,
    pub base_ring: usize,
    pub rings: Vec<usize>,
    pub top_ring: usize,
    pub cap: usize,
    pub width_m: f64,
    /// H of γ and ε_v (m), the zone's height when the apparatus was built.
    pub zone_height_m: f64,
    /// Top of the base ring (m).
    pub base_top_y_m: f64,
    /// Bottom of the top ring at zero cap displacement (m).
    pub top_bottom_y0_m: f64,
    /// Hardin's breakage potential of the particles the run started with.
    pub initial_breakage_potential: f64,
    /// The floor and the cap's starting height (m): the specimen's area for its void ratio.
    pub floor_y_m: f64,
    pub cap_y0_m: f64,
}

impl ShearBox {
    /// Bottom of the top ring now: the plane the study takes τ along (m).
    pub fn plane_y_m(&self, walls: &Walls) -> f64 {
        self.top_bottom_y0_m + walls.groups[self.cap].displacement_m.y
    }
}

/// Adds the apparatus's groups and segments around the spec's box (replacing nothing: the scene
/// has no other walls) and returns where they are. `ShearBox::initial_breakage_potential` is
/// left 0 for the caller, who knows the particles.
pub fn add_apparatus(walls: &mut Walls, spec: &ShearBoxSpec) -> ShearBox {
    let (lo, hi) = (spec.box_min_m, spec.box_max_m);
    let base_top = lo.y + spec.base_ring_height_m;
    let top_bottom = hi.y - spec.top_ring_height_m;
    let group = |walls: &mut Walls, name: &str, motion: WallMotion, segs: &[(Vec2, Vec2)]| {
        let g = walls.groups.len();
        walls.groups.push(WallGroup::new(name, motion, spec.material));
        for &(a, b) in segs {
            walls.segments.push(Segment { a, b, group: g as u16 });
        }
        g
    };
    let v = Vec2::new;
    let base_floor = group(walls, BASE_FLOOR, WallMotion::Fixed, &[(v(lo.x, lo.y), v(hi.x, lo.y))]);
    let f = spec.width_m();
    let c = spec.ring_end_chamfer_m;
    // A ring's side faces over [y0, y1]: the two inner faces, and at each end that meets another
    // ring (`ends`: bottom, top) a flange reaching outward from the face — through a 45° chamfer
    // of size c when c > 0 (the face then stops c short of that end).
    let sides = |y0: f64, y1: f64, ends: [bool; 2]| {
        let (f0, f1) = (y0 + if ends[0] { c } else { 0.0 }, y1 - if ends[1] { c } else { 0.0 });
        let mut segs = vec![(v(lo.x, f0), v(lo.x, f1)), (v(hi.x, f0), v(hi.x, f1))];
        for (on, y, face_y) in [(ends[0], y0, f0), (ends[1], y1, f1)] {
            if !on {
                continue;
            }
            if c > 0.0 {
                segs.extend([(v(lo.x - c, y), v(lo.x, face_y)), (v(hi.x, face_y), v(hi.x + c, y))]);
            }
            segs.extend([(v(lo.x - f, y), v(lo.x - c, y)), (v(hi.x + c, y), v(hi.x + f, y))]);
        }
        segs
    };
    let base_ring = group(walls, BASE_RING, WallMotion::Fixed, &sides(lo.y, base_top, [false, true]));
    // The cap leads the rings; its index is known before it is added (rings, top ring, cap).
    let n = spec.ring_count as usize;
    let cap_index = (walls.groups.len() + n + 1) as u16;
    let mut rings = Vec::with_capacity(n);
    for i in 0..n {
        let (f0, f1) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
        let (y0, y1) = (base_top + f0 * (top_bottom - base_top), base_top + f1 * (top_bottom - base_top));
        let motion = WallMotion::Ring {
            mass_kg: spec.ring_mass_kg,
            damping_n_s_m: spec.ring_damping_n_s_m,
            leader: cap_index,
            base_y_m: base_top,
            leader_bottom_y0_m: top_bottom,
            lo: f0,
            hi: f1,
            chamfer_m: spec.ring_end_chamfer_m,
        };
        rings.push(group(walls, &format!("ring_{}", i + 1), motion, &sides(y0, y1, [true, true])));
    }
    let top_ring =
        group(walls, TOP_RING, WallMotion::Follow { leader: cap_index }, &sides(top_bottom, hi.y, [true, false]));
    let cap = group(walls, CAP, spec.cap_motion(false), &[(v(lo.x, hi.y), v(hi.x, hi.y))]);
    debug_assert_eq!(cap, cap_index as usize);
    ShearBox {
        base_floor,
        base_ring,
        rings,
        top_ring,
        cap,
        width_m: spec.width_m(),
        zone_height_m: spec.zone_height_m(),
        base_top_y_m: base_top,
        top_bottom_y0_m: top_bottom,
        initial_breakage_potential: 0.0,
        floor_y_m: lo.y,
        cap_y0_m: hi.y,
    }
}

/// The two stages: consolidate to σ_y (servo on, no drive) until the stress is within tolerance
/// and the packing is at rest; shear at constant speed until Δx_top = γ_target · H. Relaxation
/// after a breakage pauses the drive and is not counted, so the stage time is exactly the drive's.
pub fn stages(spec: &ShearBoxSpec, cap: usize, crushable: bool) -> Vec<Stage> {
    let c = &spec.consolidation;
    vec![
        Stage {
            name: "consolidate".into(),
            max_steps: None,
            max_time_s: Some(c.max_time_s),
            stop_when: StopWhen {
                unbalanced_force_ratio_below: Some(c.unbalanced_force_ratio_below),
                servo_within: Some(c.stress_tolerance),
                // A consolidation that has not reached σ_y is not sheared (docs/physics.md §5).
                required: true,
                ..Default::default()
            },
            check_interval_steps: c.check_interval_steps,
            actions: StageActions {
                wall_motions: vec![(cap, spec.cap_motion(false))],
                breakage: Some(crushable && c.breakage),
                friction: c.friction.map(|(consolidating, _)| consolidating),
                ..Default::default()
            },
        },
        Stage {
            name: "shear".into(),
            max_steps: None,
            max_time_s: Some(spec.target_shear_strain * spec.zone_height_m() / spec.shear_speed_m_s),
            stop_when: StopWhen::default(),
            check_interval_steps: 1000,
            actions: StageActions {
                wall_motions: vec![(cap, spec.cap_motion(true))],
                breakage: Some(crushable),
                friction: c.friction.map(|(_, working)| working),
                mark_loading_start: true,
                ..Default::default()
            },
        },
    ]
}

/// The shear quantities at one step (docs/physics.md §5). Stresses compression positive (Pa); strains
/// count from the start of shearing and are `None` before it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearState {
    /// γ = Δx_top / H.
    pub shear_strain: Option<f64>,
    /// ε_v = −Δy_top / H, contraction positive.
    pub volumetric_strain: Option<f64>,
    /// τ from the particles' horizontal force on the top ring and cap, over the width.
    pub shear_stress_top_pa: f64,
    /// τ from the contacts crossing the plane at the bottom of the top ring.
    pub shear_stress_plane_pa: f64,
    /// σ_y measured on the cap.
    pub vertical_stress_pa: f64,
    /// Love–Weber stress of the particles in the shear zone.
    pub zone_stress_xx_pa: f64,
    pub zone_stress_yy_pa: f64,
    pub zone_stress_xy_pa: f64,
    /// Hardin's B_r against the particles the run started with.
    pub relative_breakage: f64,
    /// Mass-median diameter now (m).
    pub d50_m: f64,
    /// I = γ̇ d₅₀ √(ρ / σ_y), γ̇ from the cap's drive speed (0 while not driven).
    pub inertial_number: f64,
    /// The specimen's void ratio e = (A − Σπr²) / Σπr², A the width times the floor-to-cap height.
    pub void_ratio: f64,
    /// What the relaxations after breakages have done to the volume so far, as a volumetric
    /// strain over H (contraction positive): the part of ε_v that is not the shear's (from the
    /// cap's `relaxation_moves_m`).
    pub relaxation_volumetric_strain: f64,
}

/// Measures the shear quantities of the world inside `sb`. γ and ε_v count from the cap's
/// displacement when shearing started (`WallGroup::loading_start_m`); `None` before.
pub fn measure(w: &World, sb: &ShearBox) -> ShearState {
    let g = &w.walls.groups;
    let width = sb.width_m * THICKNESS_M;
    let cap = &g[sb.cap];
    let top_force = cap.force_n + g[sb.top_ring].force_n;
    let plane = sb.plane_y_m(&w.walls);
    let strains = cap.loading_start_m.map(|d0| {
        let d = cap.displacement_m - d0;
        (d.x / sb.zone_height_m, -d.y / sb.zone_height_m)
    });
    let zone_h = plane - sb.base_top_y_m;
    let lw = love_weber_stress_of(w, |x| x.y >= sb.base_top_y_m && x.y < plane, sb.width_m * zone_h);
    let sigma_y = cap.force_n.y / width;
    let p = &w.particles;
    let diameters: Vec<f64> = p.radius_m.iter().map(|r| 2.0 * r).collect();
    // By the particles' masses: an inscribed fragment is denser than its material.
    let d50 = crate::lab::psd::mass_quantile(&crate::lab::psd::mass_psd_of(&diameters, &p.mass_kg), 0.5);
    let area: f64 = p.radius_m.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let specimen_area = sb.width_m * (sb.cap_y0_m + cap.displacement_m.y - sb.floor_y_m);
    let density = p.mass_kg.iter().sum::<f64>() / (area * THICKNESS_M);
    let rate = match cap.motion {
        WallMotion::Servo { drive_m_s, .. } => drive_m_s.norm() / sb.zone_height_m,
        _ => 0.0,
    };
    let b0 = sb.initial_breakage_potential;
    // Contraction positive, as ε_v; summed in the order the relaxations happened.
    let relaxation_volumetric_strain = cap.relaxation_moves_m.iter().fold(0.0, |e, d| e - d.y / sb.zone_height_m);
    ShearState {
        shear_strain: strains.map(|s| s.0),
        volumetric_strain: strains.map(|s| s.1),
        shear_stress_top_pa: -top_force.x / width,
        shear_stress_plane_pa: -shear_force_across(w, sb, plane) / width,
        vertical_stress_pa: sigma_y,
        zone_stress_xx_pa: lw.xx,
        zone_stress_yy_pa: lw.yy,
        zone_stress_xy_pa: 0.5 * (lw.xy + lw.yx),
        relative_breakage: if b0 > 0.0 {
            (b0 - crate::lab::psd::hardin_potential_of(&diameters, &p.mass_kg)) / b0
        } else {
            0.0
        },
        d50_m: d50,
        inertial_number: if sigma_y > 0.0 { rate * d50 * (density / sigma_y).sqrt() } else { f64::NAN },
        void_ratio: (specimen_area - area) / area,
        relaxation_volumetric_strain,
    }
}

/// Horizontal force on everything above the plane (the particles whose centres are above it,
/// the top ring and the cap) from everything below it (N): the shear force the study reads
/// "along the bottom of the top ring".
pub fn shear_force_across(w: &World, sb: &ShearBox, plane_y_m: f64) -> f64 {
    let (c, p) = (&w.contacts, &w.particles);
    let above = |x: Vec2| x.y >= plane_y_m;
    let mut fx = 0.0;
    for k in 0..c.pair_count() {
        if !c.record[k].active {
            continue;
        }
        let (a, b) = (c.i()[k] as usize, c.j()[k] as usize);
        // `on_j` acts on b, its opposite on a.
        match (above(p.x[a]), above(p.x[b])) {
            (false, true) => fx += c.record[k].on_j().x,
            (true, false) => fx -= c.record[k].on_j().x,
            _ => {}
        }
    }
    let upper_walls = |g: usize| g == sb.top_ring || g == sb.cap;
    for k in 0..c.wall_pair_count() {
        if !c.wrecord[k].active {
            continue;
        }
        let a = c.wi()[k] as usize;
        let g = w.walls.segments[c.wseg[k] as usize].group as usize;
        // `on_j` acts on the wall, its opposite on the particle.
        match (above(p.x[a]), upper_walls(g)) {
            (false, true) => fx += c.wrecord[k].on_j().x,
            (true, false) => fx -= c.wrecord[k].on_j().x,
            _ => {}
        }
    }
    fx
}

/// One line for the console when a stage ends.
pub fn describe(s: &ShearState) -> String {
    format!(
        "γ = {}, ε_v = {}, σ_y = {:.1} kPa, τ/σ_y = {:.3} (top ring) / {:.3} (plane), B_r = {:.4}, I = {:.2e}",
        s.shear_strain.map_or("–".into(), |g| format!("{:.4}", g)),
        s.volumetric_strain.map_or("–".into(), |e| format!("{:.4}", e)),
        s.vertical_stress_pa / 1e3,
        s.shear_stress_top_pa / s.vertical_stress_pa,
        s.shear_stress_plane_pa / s.vertical_stress_pa,
        s.relative_breakage,
        s.inertial_number,
    )
}
