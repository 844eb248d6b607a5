//! Specimens from a grading (docs/physics.md §2): draw diameters until the solid area for e₀ is reached,
//! place them without overlap, compact with a reduced friction (radius growth, or a wall
//! servo to the target height), settle, restore the working friction and equilibrate; then
//! measure what was achieved. Files are not this module's business (see `specimen_file`).

use crate::engine::boundary::{Segment, WallGroup, WallMotion, Walls};
use crate::engine::math::{Rng, Vec2};
use crate::engine::measure;
use crate::engine::particles::NewParticle;
use crate::engine::stage::{Stage, StageActions, StopWhen};
use crate::engine::world::World;
use crate::lab::psd::{self, Grading, Sampler, SamplerKind};

/// Random streams of a specimen (one per purpose, see `Rng::stream`).
const DRAW_STREAM: u64 = 0x5EC1_D1A0;
const PLACE_STREAM: u64 = 0x5EC1_91AC;

/// Names of the four wall groups a specimen box is made of.
pub const BOX_GROUPS: [&str; 4] = ["box_bottom", "box_left", "box_right", "box_top"];

#[derive(Clone, Debug, PartialEq)]
pub enum Compaction {
    /// Place at `initial_radius_factor` × the drawn radii in the final box, then grow every
    /// radius back to its drawn size over `duration_s`.
    RadiusGrowth { initial_radius_factor: f64, duration_s: f64 },
    /// Place at full size in a box `initial_height_factor` × taller, then bring the top wall
    /// down to the height of e₀ at up to `speed_m_s`, slowed by a servo so the wall stress
    /// stays below `max_stress_pa`; the stage gives up after `max_time_s`.
    WallServo { initial_height_factor: f64, speed_m_s: f64, max_stress_pa: f64, gain: f64, max_time_s: f64 },
}

impl Compaction {
    pub fn method(&self) -> &'static str {
        match self {
            Compaction::RadiusGrowth { .. } => "radius_growth",
            Compaction::WallServo { .. } => "wall_servo",
        }
    }

    /// The setting that makes the placement looser, by its name in the method's table, and
    /// its value: a smaller radius factor, or a taller box.
    pub fn looseness(&self) -> (&'static str, f64) {
        match *self {
            Compaction::RadiusGrowth { initial_radius_factor, .. } => ("initial_radius_factor", initial_radius_factor),
            Compaction::WallServo { initial_height_factor, .. } => ("initial_height_factor", initial_height_factor),
        }
    }
}

/// A measured end criterion: unbalanced-force ratio below a threshold, within a time cap.
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibrium {
    pub unbalanced_force_ratio_below: f64,
    /// The settle stage's (looser) criterion, at the compaction friction.
    pub settle_unbalanced_force_ratio_below: f64,
    pub max_time_s: f64,
    pub check_interval_steps: u64,
}

/// A validated `[specimen]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecimenSpec {
    pub material: u16,
    pub box_min_m: Vec2,
    pub box_max_m: Vec2,
    pub void_ratio: f64,
    pub grading: Grading,
    pub sampler: SamplerKind,
    pub compaction: Compaction,
    pub compaction_friction: f64,
    pub working_friction: f64,
    pub equilibrium: Equilibrium,
    /// Acceptance: the largest overlap / radius of the prepared specimen.
    pub max_overlap_ratio: f64,
    /// Acceptance: |e − e₀| of the prepared specimen.
    pub void_ratio_tolerance: f64,
    pub placement_attempts: u32,
}

impl SpecimenSpec {
    pub fn box_size_m(&self) -> Vec2 {
        self.box_max_m - self.box_min_m
    }
    /// The solid area e₀ asks for: A_box / (1 + e₀).
    pub fn target_solid_area_m2(&self) -> f64 {
        let s = self.box_size_m();
        s.x * s.y / (1.0 + self.void_ratio)
    }
}

/// What the draw produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    /// Diameters in draw order.
    pub diameters_m: Vec<f64>,
    pub trials: u64,
    pub accepted: u64,
    pub expected_acceptance: f64,
    pub target_solid_area_m2: f64,
    pub solid_area_m2: f64,
    /// The last disc, sized to close the gap to the target (not a draw), if there is one.
    pub closing_diameter_m: Option<f64>,
}

/// Draws diameters until the next one would overshoot the target solid area; then one
/// closing disc of exactly the missing area is added if that fits the grading (it is never
/// larger than the disc that overshot, so it stays within [D₁, D₂]; below D₁ the gap is left,
/// less than one smallest disc). Every other diameter is a draw from p.
pub fn draw(spec: &SpecimenSpec, seed: u64) -> Draw {
    let mut sampler = Sampler::new(spec.sampler, spec.grading.number_distribution());
    let mut rng = Rng::stream(seed, DRAW_STREAM);
    let target = spec.target_solid_area_m2();
    let area_of = |x: f64| std::f64::consts::PI * x * x / 4.0;
    let (mut d, mut area) = (Vec::new(), 0.0);
    let mut closing_diameter_m = None;
    loop {
        let x = sampler.draw(&mut rng);
        if area + area_of(x) <= target {
            d.push(x);
            area += area_of(x);
            continue;
        }
        let gap = (4.0 * (target - area) / std::f64::consts::PI).sqrt();
        if gap >= spec.grading.d_min_m() {
            d.push(gap);
            area += area_of(gap);
            closing_diameter_m = Some(gap);
        }
        break;
    }
    Draw {
        diameters_m: d,
        trials: sampler.trials,
        accepted: sampler.accepted,
        expected_acceptance: sampler.expected_acceptance(),
        target_solid_area_m2: target,
        solid_area_m2: area,
        closing_diameter_m,
    }
}

/// A disc that found no free place.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacementError {
    pub index: usize,
    pub count: usize,
    pub radius_m: f64,
    pub attempts: u32,
    pub solid_fraction: f64,
}

/// Random sequential placement without overlap, largest first, in [min, max]: `radii` must
/// be sorted descending. A grid of cells about two median radii wide holds every placed disc
/// in each cell its bounding box touches, so a candidate checks only the cells of its own box
/// — cheap at any size ratio (the big discs are placed first, when space is plenty).
pub fn place(radii: &[f64], min: Vec2, max: Vec2, rng: &mut Rng, attempts: u32) -> Result<Vec<Vec2>, PlacementError> {
    let size = max - min;
    let mut sorted = radii.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(1.0);
    let h = (2.0 * median).max(size.x.max(size.y) / 4096.0);
    let (nx, ny) = ((size.x / h).ceil().max(1.0) as usize, (size.y / h).ceil().max(1.0) as usize);
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
    let cell_range = |lo: f64, hi: f64, n: usize| {
        let a = ((lo / h).floor().max(0.0) as usize).min(n - 1);
        let b = ((hi / h).floor().max(0.0) as usize).min(n - 1);
        (a, b)
    };
    let mut x: Vec<Vec2> = Vec::with_capacity(radii.len());
    let mut placed_area = 0.0;
    for (k, &r) in radii.iter().enumerate() {
        let free = size - Vec2::new(2.0 * r, 2.0 * r);
        let mut found = None;
        if free.x >= 0.0 && free.y >= 0.0 {
            'try_: for _ in 0..attempts {
                let c = Vec2::new(rng.uniform() * free.x + r, rng.uniform() * free.y + r);
                let (i0, i1) = cell_range(c.x - r, c.x + r, nx);
                let (j0, j1) = cell_range(c.y - r, c.y + r, ny);
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        for &o in &cells[j * nx + i] {
                            let o = o as usize;
                            let reach = r + radii[o];
                            if (x[o] - c).norm2() < reach * reach {
                                continue 'try_;
                            }
                        }
                    }
                }
                found = Some(c);
                break;
            }
        }
        let Some(c) = found else {
            return Err(PlacementError {
                index: k,
                count: radii.len(),
                radius_m: r,
                attempts,
                solid_fraction: placed_area / (size.x * size.y),
            });
        };
        let (i0, i1) = cell_range(c.x - r, c.x + r, nx);
        let (j0, j1) = cell_range(c.y - r, c.y + r, ny);
        for j in j0..=j1 {
            for i in i0..=i1 {
                cells[j * nx + i].push(k as u32);
            }
        }
        x.push(c);
        placed_area += std::f64::consts::PI * r * r;
    }
    Ok(x.into_iter().map(|c| c + min).collect())
}

/// Particles and the box of a specimen before preparation.
#[derive(Clone, Debug)]
pub struct Layout {
    pub particles: Vec<NewParticle>,
    /// (group name, segments (a, b)): bottom, left, right, top.
    pub walls: Vec<(&'static str, Vec<(Vec2, Vec2)>)>,
    /// Height of the box at placement (taller than the final box for the wall servo).
    pub placement_height_m: f64,
    pub draw: Draw,
}

/// Draws and places a specimen (deterministic in `seed`).
pub fn layout(spec: &SpecimenSpec, seed: u64) -> Result<Layout, PlacementError> {
    let draw = draw(spec, seed);
    let size = spec.box_size_m();
    let (factor, height) = match spec.compaction {
        Compaction::RadiusGrowth { initial_radius_factor, .. } => (initial_radius_factor, size.y),
        Compaction::WallServo { initial_height_factor, .. } => (1.0, size.y * initial_height_factor),
    };
    let mut radii: Vec<f64> = draw.diameters_m.iter().map(|d| 0.5 * d * factor).collect();
    radii.sort_by(|a, b| b.total_cmp(a));
    let mut rng = Rng::stream(seed, PLACE_STREAM);
    let lo = spec.box_min_m;
    let hi = Vec2::new(spec.box_max_m.x, lo.y + height);
    let x = place(&radii, lo, hi, &mut rng, spec.placement_attempts)?;
    let particles =
        x.iter().zip(&radii).map(|(&c, &r)| NewParticle { material: spec.material, ..NewParticle::at(c, r) }).collect();
    let (x0, y0, x1, y1) = (lo.x, lo.y, hi.x, hi.y);
    let walls = vec![
        (BOX_GROUPS[0], vec![(Vec2::new(x0, y0), Vec2::new(x1, y0))]),
        (BOX_GROUPS[1], vec![(Vec2::new(x0, y0), Vec2::new(x0, y1))]),
        (BOX_GROUPS[2], vec![(Vec2::new(x1, y0), Vec2::new(x1, y1))]),
        (BOX_GROUPS[3], vec![(Vec2::new(x0, y1), Vec2::new(x1, y1))]),
    ];
    Ok(Layout { particles, walls, placement_height_m: height, draw })
}

/// Adds the box of a layout to `walls`; returns the index of its first group.
pub fn add_box(walls: &mut Walls, layout: &Layout, material: u16) -> usize {
    let first = walls.groups.len();
    for (name, segs) in &layout.walls {
        let g = walls.groups.len() as u16;
        for &(a, b) in segs {
            walls.segments.push(Segment { a, b, group: g });
        }
        walls.groups.push(WallGroup::new(name, WallMotion::Fixed, material));
    }
    first
}

/// The preparation stages: compact (reduced friction); settle at that friction to a looser
/// unbalanced-force ratio (releases the compaction's stresses: raising the friction first
/// would lock them in); equilibrate at the working friction until the criterion holds. Both
/// settling stages start from rest and use kinetic damping; a packing that carries no load
/// at all (unjammed at e₀) counts as settled.
/// `top_group` is the index of the box's top wall group.
pub fn stages(spec: &SpecimenSpec, layout: &Layout, top_group: usize) -> Vec<Stage> {
    let eq = &spec.equilibrium;
    // From rest, with kinetic damping, to an unbalanced-force ratio (or no load at all).
    let settle = |name: &str, friction: f64, ufr: f64, walls: Vec<(usize, WallMotion)>| Stage {
        name: name.to_string(),
        max_steps: None,
        max_time_s: Some(eq.max_time_s),
        stop_when: StopWhen { unbalanced_force_ratio_below: Some(ufr), load_free_settles: true, ..Default::default() },
        check_interval_steps: eq.check_interval_steps,
        actions: StageActions {
            friction: Some(friction),
            wall_motions: walls,
            zero_velocities: true,
            kinetic_damping: true,
            breakage: Some(false),
            ..Default::default()
        },
    };
    let compact = match spec.compaction {
        Compaction::RadiusGrowth { initial_radius_factor, duration_s } => Stage {
            name: "compact".into(),
            max_steps: None,
            max_time_s: Some(duration_s),
            stop_when: StopWhen::default(),
            check_interval_steps: eq.check_interval_steps,
            actions: StageActions {
                friction: Some(spec.compaction_friction),
                radius_growth: Some((1.0 / initial_radius_factor, duration_s)),
                breakage: Some(false),
                ..Default::default()
            },
        },
        Compaction::WallServo { speed_m_s, max_stress_pa, gain, max_time_s, .. } => {
            let width = spec.box_size_m().x;
            // The height at which the drawn solid area has the void ratio e₀.
            let target_height = layout.draw.solid_area_m2 * (1.0 + spec.void_ratio) / width;
            let travel = WallMotion::Travel {
                direction: Vec2::new(0.0, -1.0),
                distance_m: layout.placement_height_m - target_height,
                target_m: f64::NAN,
                max_speed_m_s: speed_m_s,
                max_force_n: Some(max_stress_pa * width * crate::engine::math::THICKNESS_M),
                gain,
            };
            Stage {
                name: "compact".into(),
                max_steps: None,
                max_time_s: Some(max_time_s),
                stop_when: StopWhen { walls_arrived: true, ..Default::default() },
                check_interval_steps: eq.check_interval_steps,
                actions: StageActions {
                    friction: Some(spec.compaction_friction),
                    wall_motions: vec![(top_group, travel)],
                    breakage: Some(false),
                    ..Default::default()
                },
            }
        }
    };
    vec![
        compact,
        settle(
            "settle",
            spec.compaction_friction,
            eq.settle_unbalanced_force_ratio_below,
            vec![(top_group, WallMotion::Fixed)],
        ),
        settle("equilibrate", spec.working_friction, eq.unbalanced_force_ratio_below, Vec::new()),
    ]
}

/// One row of the PSD comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SieveRow {
    pub size_m: f64,
    pub target_passing: f64,
    pub passing: f64,
}

/// What a preparation achieved, measured on the world at its end.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpecimenReport {
    pub particle_count: usize,
    pub sampler: String,
    pub draws: u64,
    pub acceptance_rate: f64,
    pub expected_acceptance_rate: f64,
    pub compaction: String,
    pub target_void_ratio: f64,
    pub void_ratio: f64,
    pub box_width_m: f64,
    pub box_height_m: f64,
    pub max_overlap_ratio: f64,
    pub mean_overlap_ratio: f64,
    pub coordination_number: f64,
    /// Particles with fewer than two contacts (carry no load in 2D).
    pub rattler_fraction: f64,
    /// Coordination of the load-bearing particles only.
    pub mechanical_coordination_number: f64,
    pub unbalanced_force_ratio: f64,
    pub equilibrated: bool,
    /// Mean wall stresses (compression positive): sides σ_xx, top and bottom σ_yy (Pa).
    pub stress_xx_pa: f64,
    pub stress_yy_pa: f64,
    pub d_min_m: f64,
    pub d_max_m: f64,
    /// sup_D |Φ_specimen(D) − Φ(D)|.
    pub mass_psd_deviation: f64,
    pub sieve: Vec<SieveRow>,
}

/// Measures a prepared specimen. `first_box_group` is where `add_box` put the box.
pub fn report(w: &World, spec: &SpecimenSpec, draw: &Draw, first_box_group: usize) -> SpecimenReport {
    let p = &w.particles;
    let walls = &w.walls;
    let seg_of = |g: usize| walls.segments.iter().find(|s| s.group as usize == g).copied();
    let (bottom, left, right, top) = (
        seg_of(first_box_group),
        seg_of(first_box_group + 1),
        seg_of(first_box_group + 2),
        seg_of(first_box_group + 3),
    );
    let (width, height) = match (bottom, left, right, top) {
        (Some(b), Some(l), Some(r), Some(t)) => (r.a.x - l.a.x, t.a.y - b.a.y),
        _ => (spec.box_size_m().x, spec.box_size_m().y),
    };
    let solid = p.solid_area_m2();
    let c = &w.contacts;
    let mut contacts_of = vec![0u32; p.len()];
    let (mut overlap_sum, mut overlap_n) = (0.0, 0usize);
    for (k, rec) in c.record.iter().enumerate() {
        if rec.active {
            let (a, b) = (c.i()[k] as usize, c.j()[k] as usize);
            contacts_of[a] += 1;
            contacts_of[b] += 1;
            overlap_sum += rec.overlap_m / p.radius_m[a].min(p.radius_m[b]);
            overlap_n += 1;
        }
    }
    for (k, rec) in c.wrecord.iter().enumerate() {
        if rec.active {
            let a = c.wi()[k] as usize;
            contacts_of[a] += 1;
            overlap_sum += rec.overlap_m / p.radius_m[a];
            overlap_n += 1;
        }
    }
    let rattlers = contacts_of.iter().filter(|&&n| n < 2).count();
    let loaded: Vec<u32> = contacts_of.iter().copied().filter(|&n| n >= 2).collect();
    let force_of = |g: usize| walls.groups.get(g).map_or(Vec2::ZERO, |g| g.force_n);
    let t = crate::engine::math::THICKNESS_M;
    let stress_xx =
        0.5 * (force_of(first_box_group + 1).x.abs() + force_of(first_box_group + 2).x.abs()) / (height * t);
    let stress_yy = 0.5 * (force_of(first_box_group).y.abs() + force_of(first_box_group + 3).y.abs()) / (width * t);
    let d: Vec<f64> = p.radius_m.iter().map(|r| 2.0 * r).collect();
    let sizes = psd::log_spaced(spec.grading.d_min_m(), spec.grading.d_max_m(), 13);
    let passing = psd::sieve(&d, &sizes);
    let ufr = measure::unbalanced_force_ratio(w);
    SpecimenReport {
        particle_count: p.len(),
        sampler: spec.sampler.as_str().into(),
        draws: draw.trials,
        acceptance_rate: draw.accepted as f64 / draw.trials.max(1) as f64,
        expected_acceptance_rate: match spec.sampler {
            SamplerKind::AcceptanceRejection => draw.expected_acceptance,
            SamplerKind::InverseCdf => 1.0,
        },
        compaction: spec.compaction.method().into(),
        target_void_ratio: spec.void_ratio,
        void_ratio: (width * height - solid) / solid,
        box_width_m: width,
        box_height_m: height,
        max_overlap_ratio: w.max_overlap_ratio,
        mean_overlap_ratio: if overlap_n > 0 { overlap_sum / overlap_n as f64 } else { 0.0 },
        coordination_number: measure::coordination_number(w),
        rattler_fraction: rattlers as f64 / p.len().max(1) as f64,
        mechanical_coordination_number: if loaded.is_empty() {
            0.0
        } else {
            loaded.iter().map(|&n| n as f64).sum::<f64>() / loaded.len() as f64
        },
        unbalanced_force_ratio: ufr,
        equilibrated: ufr < spec.equilibrium.unbalanced_force_ratio_below
            || w.max_overlap_ratio < crate::engine::stage::LOAD_FREE_OVERLAP_RATIO,
        stress_xx_pa: stress_xx,
        stress_yy_pa: stress_yy,
        d_min_m: d.iter().copied().fold(f64::INFINITY, f64::min),
        d_max_m: d.iter().copied().fold(0.0, f64::max),
        mass_psd_deviation: psd::mass_psd_deviation(&d, &spec.grading),
        sieve: sizes
            .iter()
            .zip(&passing)
            .map(|(&s, &f)| SieveRow { size_m: s, target_passing: spec.grading.mass_passing(s), passing: f })
            .collect(),
    }
}

impl SpecimenReport {
    /// The acceptance checks: e₀ within tolerance and overlaps small. The message names the
    /// key to change.
    pub fn check(&self, spec: &SpecimenSpec) -> Result<(), String> {
        if (self.void_ratio - spec.void_ratio).abs() > spec.void_ratio_tolerance {
            return Err(format!(
                "specimen.void_ratio = {}: not reached: the compacted specimen has e = {:.4} (tolerance ± {}); \
                 the {} compaction stopped short (raise specimen.compaction.max_stress_pa or max_time_s, \
                 lower specimen.compaction.friction, or ask for a looser e₀)",
                spec.void_ratio, self.void_ratio, spec.void_ratio_tolerance, self.compaction
            ));
        }
        if self.max_overlap_ratio > spec.max_overlap_ratio {
            return Err(format!(
                "specimen.void_ratio = {}: this grading does not reach it without overlaps: the largest overlap is \
                 {:.2} % of a radius (allowed: specimen.max_overlap_ratio = {} %); ask for a looser e₀ or lower \
                 specimen.compaction.friction",
                spec.void_ratio,
                100.0 * self.max_overlap_ratio,
                100.0 * spec.max_overlap_ratio
            ));
        }
        Ok(())
    }
}

/// Takes the report and a copy of the world when the last preparation stage ends (a scene may
/// go on with stages of its own; the specimen is the state the preparation left).
pub struct SpecimenCapture {
    pub spec: SpecimenSpec,
    pub draw: Draw,
    pub first_box_group: usize,
    pub last_stage: usize,
    pub captured: Option<(SpecimenReport, Box<World>)>,
}

impl crate::engine::sink::EventSink for SpecimenCapture {
    fn stage_ended(
        &mut self,
        w: &World,
        index: usize,
        _stage: &Stage,
        _outcome: &crate::engine::stage::StageOutcome,
    ) -> crate::engine::sink::SinkResult {
        if index == self.last_stage {
            let r = report(w, &self.spec, &self.draw, self.first_box_group);
            self.captured = Some((r, Box::new(w.clone())));
        }
        Ok(())
    }
}

impl SpecimenSpec {
    /// The spec as JSON, for provenance records.
    pub fn describe(&self) -> serde_json::Value {
        let grading = match &self.grading {
            Grading::PowerLaw { d_min_m, d_max_m, exponent } => {
                serde_json::json!({ "kind": "power_law", "d_min_m": d_min_m, "d_max_m": d_max_m, "exponent": exponent })
            }
            Grading::Table { diameters_m, passing } => {
                serde_json::json!({ "kind": "table", "diameters_m": diameters_m, "passing": passing })
            }
        };
        let compaction = match self.compaction {
            Compaction::RadiusGrowth { initial_radius_factor, duration_s } => serde_json::json!({
                "method": "radius_growth", "initial_radius_factor": initial_radius_factor, "duration_s": duration_s,
                "friction": self.compaction_friction,
            }),
            Compaction::WallServo { initial_height_factor, speed_m_s, max_stress_pa, gain, max_time_s } => {
                serde_json::json!({
                    "method": "wall_servo", "initial_height_factor": initial_height_factor, "speed_m_s": speed_m_s,
                    "max_stress_pa": max_stress_pa, "gain": gain, "max_time_s": max_time_s,
                    "friction": self.compaction_friction,
                })
            }
        };
        serde_json::json!({
            "box_m": [self.box_min_m.x, self.box_min_m.y, self.box_max_m.x, self.box_max_m.y],
            "void_ratio": self.void_ratio,
            "grading": grading,
            "sampler": self.sampler.as_str(),
            "compaction": compaction,
            "working_friction": self.working_friction,
            "equilibrium": {
                "unbalanced_force_ratio_below": self.equilibrium.unbalanced_force_ratio_below,
                "settle_unbalanced_force_ratio_below": self.equilibrium.settle_unbalanced_force_ratio_below,
                "max_time_s": self.equilibrium.max_time_s,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placement_at_a_1_to_24_size_ratio_has_no_overlap() {
        let mut rng = Rng::new(3);
        // Power-law radii 1.25–30 mm, 40 % of a 0.3 m box.
        let g = Grading::PowerLaw { d_min_m: 0.0025, d_max_m: 0.060, exponent: 0.35 };
        let mut s = Sampler::new(SamplerKind::InverseCdf, g.number_distribution());
        let mut radii = Vec::new();
        let mut area = 0.0;
        while area < 0.4 * 0.09 {
            let r = 0.5 * s.draw(&mut rng);
            area += std::f64::consts::PI * r * r;
            radii.push(r);
        }
        radii.sort_by(|a, b| b.total_cmp(a));
        assert!(radii[0] / radii[radii.len() - 1] > 15.0);
        let (lo, hi) = (Vec2::new(0.0, 0.0), Vec2::new(0.3, 0.3));
        let x = place(&radii, lo, hi, &mut rng, 10_000).unwrap();
        for a in 0..x.len() {
            assert!(x[a].x - radii[a] >= 0.0 && x[a].x + radii[a] <= 0.3);
            assert!(x[a].y - radii[a] >= 0.0 && x[a].y + radii[a] <= 0.3);
            for b in 0..a {
                assert!((x[a] - x[b]).norm() >= radii[a] + radii[b], "{a} overlaps {b}");
            }
        }
    }

    #[test]
    fn a_full_box_is_a_placement_error() {
        let radii = vec![0.01; 200];
        let e = place(&radii, Vec2::ZERO, Vec2::new(0.1, 0.1), &mut Rng::new(1), 200).unwrap_err();
        assert!(e.index > 0 && e.index < 200 && e.solid_fraction > 0.3);
    }
}
