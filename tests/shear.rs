//! Stacked-ring simple shear (docs/physics.md §5) on the small scene (`examples/shear_small.toml`): the
//! servo holds σ_y, the rings keep the width and follow the height, τ from the top ring equals τ
//! across the plane at its bottom, the shear stops at its γ, energy is accounted for, and an
//! uncrushable run never creates a particle (while a weak crushable one does, so that test can fail).

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crushdem::engine::boundary::{WallMotion, Walls};
use crushdem::engine::math::Vec2;
use crushdem::engine::sink::{EventSink, SinkResult};
use crushdem::engine::stage::Stage;
use crushdem::engine::stages::run;
use crushdem::engine::world::World;
use crushdem::io::scene::Scene;
use crushdem::lab::shear::{add_apparatus, measure, ShearBox, ShearBoxSpec, ShearState};

/// One recorded sample of a run: stage index, step and the shear state.
#[derive(Clone, Debug)]
struct Sample {
    stage: usize,
    state: ShearState,
    particles: usize,
}

#[derive(Default)]
struct Recorder {
    stage: usize,
    every: u64,
    samples: Vec<Sample>,
    stage_end: Vec<Sample>,
    /// Largest |width of a ring − specimen width| seen, and the largest stacking mismatch (m).
    width_error_m: f64,
    stack_error_m: f64,
    created: usize,
    /// Why each stage ended.
    reasons: Vec<crushdem::engine::stage::StopReason>,
    /// The scene's apparatus (what `measure` reads).
    sb: Option<ShearBox>,
}

impl Recorder {
    fn sample(&self, w: &World) -> Sample {
        Sample {
            stage: self.stage,
            state: measure(w, self.sb.as_ref().expect("a shear box")),
            particles: w.particles.len(),
        }
    }
    fn check_rings(&mut self, w: &World) {
        let sb = self.sb.clone().unwrap();
        let mut below = sb.base_top_y_m;
        for &g in &sb.rings {
            // The inner faces (the flanges are horizontal).
            let segs: Vec<_> = w.walls.segments.iter().filter(|s| s.group as usize == g && s.a.x == s.b.x).collect();
            let width = (segs[1].a.x - segs[0].a.x).abs();
            self.width_error_m = self.width_error_m.max((width - sb.width_m).abs());
            let (lo, hi) = (segs[0].a.y.min(segs[0].b.y), segs[0].a.y.max(segs[0].b.y));
            self.stack_error_m = self.stack_error_m.max((lo - below).abs());
            below = hi;
        }
        self.stack_error_m = self.stack_error_m.max((below - sb.plane_y_m(&w.walls)).abs());
    }
}

impl EventSink for Recorder {
    fn stage_started(&mut self, _w: &World, index: usize, _s: &Stage) -> SinkResult {
        self.stage = index;
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        if w.step.is_multiple_of(self.every) {
            let s = self.sample(w);
            self.samples.push(s);
            self.check_rings(w);
        }
        Ok(())
    }
    fn stage_ended(
        &mut self,
        w: &World,
        _i: usize,
        _s: &Stage,
        o: &crushdem::engine::stage::StageOutcome,
    ) -> SinkResult {
        self.reasons.push(o.reason.clone());
        let s = self.sample(w);
        self.stage_end.push(s);
        Ok(())
    }
    fn breakage(&mut self, _w: &World, e: &crushdem::engine::events::BreakageEvent) -> SinkResult {
        self.created += e.fragments.len();
        Ok(())
    }
}

/// A sink that records nothing (the specimen preparation).
struct Quiet;
impl EventSink for Quiet {}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
}

/// Runs the small shear scene with `overrides` (the specimen path is set here).
fn shear(overrides: &[&str]) -> (Scene, World, Recorder) {
    let mut o = vec![format!("particles.specimen = \"{}\"", common::small_specimen_file().display())];
    o.extend(overrides.iter().map(|s| s.to_string()));
    let scene = Scene::from_file(&examples().join("shear_small.toml"), &o).unwrap();
    let mut w = scene.world.clone();
    let mut rec = Recorder { every: 10, sb: scene.shear_box.clone(), ..Default::default() };
    run(&mut w, &scene.stages, &mut rec).unwrap();
    (scene, w, rec)
}

/// The uncrushable small run, shared by the tests that read it.
fn uncrushable() -> &'static (Scene, World, Recorder) {
    static RUN: OnceLock<(Scene, World, Recorder)> = OnceLock::new();
    RUN.get_or_init(|| shear(&[]))
}

#[test]
fn the_servo_holds_the_vertical_stress_after_consolidation() {
    let (scene, _, rec) = uncrushable();
    let target = scene.shear.as_ref().unwrap().vertical_stress_pa;
    // What can be wrong: the consolidation ended because its criteria held, not at its cap (its
    // criterion is σ_y within 1 %, so σ_y's value at the end is an invariant, not evidence).
    assert_eq!(rec.reasons[0], crushdem::engine::stage::StopReason::Settled, "consolidation ended at its cap");
    let end = &rec.stage_end[0];
    let dev = (end.state.vertical_stress_pa - target).abs() / target;
    assert!(dev <= 0.02, "σ_y = {:.1} kPa at the end of consolidation", end.state.vertical_stress_pa / 1e3);
    // While shearing the cap follows the specimen's contraction (≈ 6 mm/s here), and a proportional
    // servo lags a moving target by v / G = v (K_c Δt + C_c) / α: 1.5–2 % at α = 0.5 in this small,
    // fast-contracting box (measured; the study's runs report theirs). So the mean within 3 %, and
    // nine samples in ten within 5 % (a chain collapsing under the cap unloads it by up to ~12 % for a
    // few hundred steps before the servo, capped at 0.05 m/s, catches up).
    let shear: Vec<f64> = rec.samples.iter().filter(|s| s.stage == 1).map(|s| s.state.vertical_stress_pa).collect();
    let mean = shear.iter().sum::<f64>() / shear.len() as f64;
    assert!((mean - target).abs() <= 0.03 * target, "mean σ_y while shearing {:.1} kPa", mean / 1e3);
    let within = shear.iter().filter(|s| (*s - target).abs() <= 0.05 * target).count();
    assert!(within * 10 >= shear.len() * 9, "{within} of {} samples within 5 %", shear.len());
}

#[test]
fn the_rings_keep_the_width_and_stack_without_gaps() {
    let (scene, w, rec) = uncrushable();
    assert!(rec.width_error_m < 1e-12, "a ring's width changed by {:e} m", rec.width_error_m);
    // The rings are set from the cap's position every step: the stack tiles the zone exactly.
    assert!(rec.stack_error_m < 1e-12, "rings gap or overlap by {:e} m", rec.stack_error_m);
    // No particle left the box: each centre lies between the walls at its height.
    let sb = scene.shear_box.as_ref().unwrap();
    for (k, x) in w.particles.x.iter().enumerate() {
        let g = if x.y < sb.base_top_y_m {
            sb.base_ring
        } else if x.y >= sb.plane_y_m(&w.walls) {
            sb.top_ring
        } else {
            let f = (x.y - sb.base_top_y_m) / (sb.plane_y_m(&w.walls) - sb.base_top_y_m);
            sb.rings[((f * sb.rings.len() as f64) as usize).min(sb.rings.len() - 1)]
        };
        let xs: Vec<f64> =
            w.walls.segments.iter().filter(|s| s.group as usize == g && s.a.x == s.b.x).map(|s| s.a.x).collect();
        let (lo, hi) = (xs[0].min(xs[1]), xs[0].max(xs[1]));
        assert!(x.x > lo && x.x < hi, "particle {k} at {x:?} is outside its ring [{lo}, {hi}]");
    }
    // The rings moved: the shear reached into the zone (a profile, not a rigid block).
    let d: Vec<f64> = sb.rings.iter().map(|&g| w.walls.groups[g].displacement_m.x).collect();
    assert!(d.iter().all(|&x| x > 0.0), "ring displacements {d:?}");
    assert!(d.last().unwrap() > d.first().unwrap(), "ring displacements {d:?} should grow upward");
}

#[test]
fn shear_stress_from_the_top_ring_equals_that_across_its_bottom_plane() {
    let (scene, _, rec) = uncrushable();
    let sigma = scene.shear.as_ref().unwrap().vertical_stress_pa;
    // Quasi-static: the two differ by the inertia of what lies above the plane, which is small except
    // for the moments a chain collapses. So every sample within 10 %, 95 % of them within 5 %, and
    // the means within 1 %.
    let (mut n, mut close, mut sum_top, mut sum_plane) = (0, 0, 0.0, 0.0);
    for s in rec.samples.iter().filter(|s| s.stage == 1 && s.state.shear_strain.unwrap() >= 0.01) {
        let (top, plane) = (s.state.shear_stress_top_pa, s.state.shear_stress_plane_pa);
        assert!(top > 0.05 * sigma, "τ = {top} Pa at γ = {:?}", s.state.shear_strain);
        assert!((top - plane).abs() <= 0.10 * top, "τ top {top:.0} Pa vs plane {plane:.0} Pa");
        close += usize::from((top - plane).abs() <= 0.05 * top);
        (sum_top, sum_plane) = (sum_top + top, sum_plane + plane);
        n += 1;
    }
    assert!(n > 50, "{n} samples");
    assert!(close as f64 >= 0.95 * n as f64, "{close} of {n} samples within 5 %");
    assert!((sum_top - sum_plane).abs() <= 0.01 * sum_top, "mean τ top {sum_top} vs plane {sum_plane} (sums)");
    // The Love–Weber stress of the zone is the same state seen from inside (compression positive,
    // so σ_xy ≈ −τ); it averages over a band the boundary cuts through, hence the looser 15 %.
    let last = rec.stage_end[1].state;
    assert!((last.zone_stress_xy_pa + last.shear_stress_top_pa).abs() <= 0.15 * last.shear_stress_top_pa);
    assert!((last.zone_stress_yy_pa - last.vertical_stress_pa).abs() <= 0.15 * last.vertical_stress_pa);
}

#[test]
fn the_shear_stops_at_its_strain_and_the_run_stays_quasi_static() {
    let (scene, w, rec) = uncrushable();
    let spec = scene.shear.as_ref().unwrap();
    let gamma = rec.stage_end[1].state.shear_strain.unwrap();
    // The drive moves v Δt per step; the stage ends within half a step of γ H / v.
    let tol = spec.shear_speed_m_s * w.dt_s / spec.zone_height_m();
    assert!((gamma - spec.target_shear_strain).abs() <= tol, "γ = {gamma}");
    for s in rec.samples.iter().filter(|s| s.stage == 1) {
        assert!(s.state.inertial_number <= 1e-3, "I = {}", s.state.inertial_number);
    }
    // Every joule the walls put in is stored, dissipated or kinetic (the rings' stretching is
    // booked at their middles: first order in one ring's share of the height).
    let (have, put_in) = crushdem::engine::measure::energy_balance(w);
    assert!((have - put_in).abs() <= 0.01 * put_in, "energy balance {have} J vs {put_in} J");
}

#[test]
fn an_uncrushable_run_never_creates_a_particle_and_a_weak_crushable_one_does() {
    let (_, w, rec) = uncrushable();
    assert_eq!(rec.created, 0);
    assert!(rec.samples.iter().all(|s| s.particles == 320));
    assert_eq!(w.particles.len(), 320);
    assert_eq!(rec.stage_end[1].state.relative_breakage, 0.0);
    // Grains a tenth as strong (π t σ 1 mm = 1.6 kN, about the mean contact force at 200 kPa), from
    // 10 mm up, crushing from the start of shearing: they break, their fragments are new particles,
    // and Hardin's B_r says so.
    let (_, w, rec) = shear(&[
        "breakage = { strength_1mm_pa = 5e5, d_min_break_m = 0.010 }",
        "simple_shear.consolidation.breakage = false",
        "simple_shear.target_shear_strain = 0.002",
    ]);
    assert!(rec.created > 0, "nothing broke");
    assert!(w.particles.len() > 320);
    assert!(rec.stage_end[1].state.relative_breakage > 0.0);
}

/// The rings tile the zone between the base ring and the top ring exactly while the cap moves,
/// with no particles at all (pure kinematics).
#[test]
fn ring_stack_follows_the_cap() {
    let mut walls = Walls::default();
    let spec = ShearBoxSpec::study(Vec2::ZERO, Vec2::new(0.3, 0.3), 2e5, 0.05);
    let sb = add_apparatus(&mut walls, &spec);
    walls.groups[sb.cap].set_motion(WallMotion::Velocity { velocity_m_s: Vec2::new(0.05, -0.2) });
    for _ in 0..1000 {
        walls.advance(1e-4);
    }
    let top = sb.plane_y_m(&walls);
    assert!((top - (0.23 - 0.02)).abs() < 1e-12, "top ring bottom at {top}");
    let h = (top - 0.07) / 8.0;
    for (i, &g) in sb.rings.iter().enumerate() {
        let (y0, y1) = (0.07 + i as f64 * h, 0.07 + (i + 1) as f64 * h);
        for s in walls.segments.iter().filter(|s| s.group as usize == g) {
            if s.a.x == s.b.x {
                let (lo, hi) = (s.a.y.min(s.b.y), s.a.y.max(s.b.y));
                assert!((lo - y0).abs() < 1e-12 && (hi - y1).abs() < 1e-12, "ring {i} face {lo}–{hi}");
            } else {
                // Flanges stay at the ring's ends.
                assert!((s.a.y - y0).abs() < 1e-12 || (s.a.y - y1).abs() < 1e-12, "ring {i} flange at {}", s.a.y);
                assert_eq!(s.a.y, s.b.y);
            }
        }
        // No particle forces: the free rings stay where they are.
        assert_eq!(walls.groups[g].displacement_m.x, 0.0);
    }
    // The top ring follows the cap in both directions.
    assert_eq!(walls.groups[sb.top_ring].displacement_m, walls.groups[sb.cap].displacement_m);
    // The Verlet bound covers the ends of a stretching ring: stretch ≥ the end's extra travel.
    let last = *sb.rings.last().unwrap();
    let g = &walls.groups[last];
    let end_travel = 0.02; // the top end moves with the cap
    assert!(g.displacement_m.norm() + g.stretch_m >= end_travel * (1.0 - 1e-12));
}

/// Every shear example in `examples/` loads against a prepared specimen (in a fresh clone the
/// study's specimen is not there yet, so the small one stands in: this checks keys, not the box),
/// and the study's four ask for what docs/physics.md §5 says.
#[test]
fn the_shear_examples_load() {
    let set = format!("particles.specimen = \"{}\"", common::small_specimen_file().display());
    let mut study = 0;
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !(name.starts_with("shear_") || name == "tutorial.toml") || name.ends_with("_specimen.toml") {
            continue;
        }
        let mut o = vec![set.clone()];
        if name.contains("kpa") {
            // The small specimen in a study-height box, so the 0.07 m rings leave the study's 0.16 m zone.
            o.push("simple_shear.box_m = [0.0, 0.0, 0.12, 0.30]".into());
        }
        let scene = Scene::from_file(&path, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
        let spec = scene.shear.as_ref().unwrap_or_else(|| panic!("{name}: no [simple_shear]"));
        assert_eq!(scene.stages.len(), 2, "{name}");
        if name.contains("kpa") {
            study += 1;
            let kpa: f64 = name[6..9].parse().unwrap();
            assert_eq!(spec.vertical_stress_pa, kpa * 1e3, "{name}");
            assert_eq!(spec.target_shear_strain, 0.35, "{name}");
            assert!((spec.zone_height_m() - 0.16).abs() < 1e-12, "{name}");
            assert_eq!((spec.ring_count, spec.base_ring_height_m, spec.top_ring_height_m), (8, 0.07, 0.07), "{name}");
            assert_eq!(scene.world.breakage.is_some(), !name.contains("uncrushable"), "{name}");
        }
    }
    assert_eq!(study, 4);
}

/// A disc in the step between two rings that have moved 30 mm apart cannot leave the box: the
/// upper ring's flange closes the step. (Without flanges it rises out through the gap.)
#[test]
fn a_disc_cannot_leave_through_the_step_between_rings() {
    let mut w = common::world(common::law(
        3.5e7,
        1.2e7,
        crushdem::engine::contact::Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 },
        0.5,
        false,
    ));
    let spec = ShearBoxSpec::study(Vec2::ZERO, Vec2::new(0.3, 0.3), 2e5, 0.05);
    let sb = add_apparatus(&mut w.walls, &spec);
    // Shift the top ring 30 mm right of ring 8 (no particles yet, so the rings stay put).
    w.walls.groups[sb.cap].set_motion(WallMotion::Velocity { velocity_m_s: Vec2::new(0.03, 0.0) });
    for _ in 0..1000 {
        w.walls.advance(1e-3);
    }
    w.walls.groups[sb.cap].set_motion(WallMotion::Fixed);
    w.walls.groups[sb.cap].velocity_m_s = Vec2::ZERO;
    let junction = sb.plane_y_m(&w.walls);
    // Inside ring 8, left of the top ring's inner face, heading up at 1 m/s.
    let r = 0.004;
    common::disc(&mut w, Vec2::new(0.015, junction - 0.006), r, Vec2::new(0.0, 1.0), 0.0);
    w.verlet.skin_m = 0.5 * r;
    run(&mut w, &[common::stage("rise", 0.02)], &mut Quiet).unwrap();
    let x = w.particles.x[0];
    assert!(x.y < junction - 0.5 * r, "the disc left through the step: {x:?}, junction at {junction}");
    assert!(x.x > 0.0 && x.x < 0.03, "{x:?}");
}

/// The stiffest servo the scene accepts (α = 0.9; at α = 1 the loop would close the force gap in
/// one step), under either dashpot scheme, still settles at σ_y: the gain counts the dashpots, so
/// it is not the loop gain of ≈ 75 α that the stiffness alone would give. Above it the scene is
/// refused with the reason.
#[test]
fn the_largest_servo_gain_still_holds_the_vertical_stress() {
    for dashpot in ["semi_implicit", "explicit"] {
        let (scene, _, rec) = shear(&[
            "simple_shear.servo.gain = 0.9",
            "simple_shear.target_shear_strain = 0.005",
            &format!("time_step.dashpot = \"{dashpot}\""),
        ]);
        let target = scene.shear.as_ref().unwrap().vertical_stress_pa;
        let end = &rec.stage_end[0];
        let dev = (end.state.vertical_stress_pa - target).abs() / target;
        assert!(dev <= 0.02, "{dashpot}: σ_y = {:.1} kPa after consolidation", end.state.vertical_stress_pa / 1e3);
    }
    let o = [
        format!("particles.specimen = \"{}\"", common::small_specimen_file().display()),
        "simple_shear.servo.gain = 1.0".into(),
    ];
    let err = Scene::from_file(&examples().join("shear_small.toml"), &o).unwrap_err().to_string();
    assert!(err.contains("simple_shear.servo.gain") && err.contains("0.9"), "{err}");
}

#[test]
fn a_consolidation_that_cannot_reach_its_stress_in_time_stops_the_run_before_any_shear() {
    // 2 ms is far too short for the cap (at most 0.05 m/s) to bring the small box to 200 kPa.
    let mut o = vec![format!("particles.specimen = \"{}\"", common::small_specimen_file().display())];
    o.push("simple_shear.consolidation.max_time_s = 0.002".into());
    let scene = Scene::from_file(&examples().join("shear_small.toml"), &o).unwrap();
    let mut w = scene.world.clone();
    let mut rec = Recorder { every: 10, sb: scene.shear_box.clone(), ..Default::default() };
    let e = run(&mut w, &scene.stages, &mut rec).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, crushdem::engine::world::EngineError::Unsettled { .. }), "{text}");
    assert!(text.contains("consolidate") && text.contains("servo cap"), "{text}");
    // Not one sample of the shear stage: the drive never started.
    assert!(rec.samples.iter().all(|s| s.stage == 0), "the run sheared an unconsolidated specimen");
    let cap = scene.shear_box.as_ref().unwrap().cap;
    assert!(w.walls.groups[cap].loading_start_m.is_none());
}

#[test]
fn chamfered_ring_ends_stay_closed_outlines_as_the_stack_follows_the_cap() {
    let c = 1e-3;
    let (scene, w, _) = shear(&["simple_shear.ring_end_chamfer_m = 0.001", "simple_shear.target_shear_strain = 0.02"]);
    let sb = scene.shear_box.as_ref().unwrap();
    let tol = 1e-12;
    let mut ends_of = Vec::new();
    for &g in &sb.rings {
        let segs: Vec<_> = w.walls.segments.iter().filter(|s| s.group as usize == g).collect();
        let flanges: Vec<_> = segs.iter().filter(|s| s.a.y == s.b.y).collect();
        let faces: Vec<_> = segs.iter().filter(|s| s.a.x == s.b.x).collect();
        let chamfers: Vec<_> = segs.iter().filter(|s| s.a.x != s.b.x && s.a.y != s.b.y).collect();
        assert_eq!((faces.len(), flanges.len(), chamfers.len()), (2, 4, 4), "ring {g}");
        let (lo, hi) = flanges.iter().fold((f64::MAX, f64::MIN), |(l, h), s| (l.min(s.a.y), h.max(s.a.y)));
        ends_of.push((lo, hi));
        for f in &faces {
            let (fl, fh) = (f.a.y.min(f.b.y), f.a.y.max(f.b.y));
            assert!((fl - (lo + c)).abs() < tol && (fh - (hi - c)).abs() < tol, "face [{fl}, {fh}] in [{lo}, {hi}]");
        }
        // Each chamfer joins a face's end to a flange's inner end: the outline has no gap.
        for ch in &chamfers {
            for p in [ch.a, ch.b] {
                let on_face = faces.iter().any(|f| (f.a - p).norm() < tol || (f.b - p).norm() < tol);
                let on_flange = flanges.iter().any(|f| (f.a - p).norm() < tol || (f.b - p).norm() < tol);
                assert!(on_face != on_flange, "chamfer end {p:?} of ring {g} joins nothing (or both)");
            }
            assert!(
                ((ch.a.x - ch.b.x).abs() - c).abs() < tol && ((ch.a.y - ch.b.y).abs() - c).abs() < tol,
                "45°, size c"
            );
        }
    }
    // The stack still tiles the zone: each ring starts where the one below ends.
    for k in 1..ends_of.len() {
        assert!((ends_of[k].0 - ends_of[k - 1].1).abs() < tol, "rings {} and {k}: {:?}", k - 1, ends_of);
    }
    // Nothing left the box (the chamfers reach only outward).
    for x in &w.particles.x {
        assert!(x.x > sb_left(&w, sb) - 0.05 && x.x < sb_left(&w, sb) + sb.width_m + 0.05, "a particle at {x:?} left");
    }
}

fn sb_left(w: &World, sb: &ShearBox) -> f64 {
    w.walls.groups[sb.cap].displacement_m.x.min(0.0)
        + w.walls
            .segments
            .iter()
            .filter(|s| s.group as usize == sb.base_ring && s.a.x == s.b.x)
            .map(|s| s.a.x)
            .fold(f64::MAX, f64::min)
}

#[test]
fn breakage_finds_what_asking_every_disc_finds_whatever_the_size_law() {
    // The consolidated and sheared small specimen carries a spread of contact forces; with the
    // strength set near them, many discs are at the margin. `find` screens by the least
    // breaking force and must name exactly the discs the criterion passes when asked of each.
    let (_, w, _) = uncrushable();
    let forces: Vec<f64> = w.contacts.record.iter().filter(|r| r.active).map(|r| r.normal_n).collect();
    let f_mean = forces.iter().sum::<f64>() / forces.len() as f64;
    let mut tried = 0;
    for k in [0.5, 1.0, 2.0] {
        for d_min in [0.0, 0.006, 0.009] {
            for scale in [0.5, 1.0, 2.0] {
                // σ_1mm such that a 5 mm disc breaks at `scale` × the mean contact force.
                let r = 5e-3;
                let sigma = scale * f_mean
                    / (std::f64::consts::PI * r * crushdem::engine::math::THICKNESS_M)
                    / (1e-3 / r).powf(k);
                let s = crushdem::engine::criterion::BreakageSettings {
                    strength_1mm_pa: sigma,
                    size_exponent: k,
                    d_min_break_m: d_min,
                    anisotropy_threshold: 0.2,
                    ..crushdem::engine::criterion::BreakageSettings::study(1)
                };
                let every: Vec<usize> = (0..w.particles.len())
                    .filter_map(|i| crushdem::engine::breakage::check_one(w, &s, i))
                    .map(|c| c.index)
                    .collect();
                let mut found: Vec<usize> =
                    crushdem::engine::breakage::find(w, &s).into_iter().map(|c| c.index).collect();
                found.sort_unstable();
                assert_eq!(found, every, "k = {k}, d_min = {d_min}, scale = {scale}");
                tried += usize::from(!every.is_empty());
            }
        }
    }
    assert!(tried >= 10, "only {tried} settings broke anything: the comparison says little");
}

#[test]
fn a_higher_consolidation_friction_leaves_a_looser_specimen_and_shearing_restores_the_working_one() {
    let consolidated_e = |o: &[&str]| {
        let (_, w, rec) = shear(o);
        let mu: Vec<f64> = w.materials.iter().map(|m| m.law.friction).collect();
        (rec.stage_end[0].state.void_ratio, mu)
    };
    let (e_working, mu_working) = consolidated_e(&["simple_shear.target_shear_strain = 0.002"]);
    let (e_rough, mu_after) =
        consolidated_e(&["simple_shear.consolidation.friction = 1.5", "simple_shear.target_shear_strain = 0.002"]);
    // Friction resists the rearrangements that densify: a measurably looser packing (the small
    // box's e moves by a few thousandths; its consolidation scatter at one seed is nil).
    assert!(e_rough > e_working + 1e-3, "e = {e_rough} at μ 1.5 vs {e_working} at the working μ");
    assert_eq!(mu_after, mu_working, "shearing runs at the material's μ");
}

/// The study's shear with breakage at a size where the pair loop splits over the team
/// (counted): one and two threads give the same particles, bit for bit, through the breakages.
#[test]
fn a_crushing_shear_is_bit_identical_on_one_and_two_threads() {
    let sets = ["specimen.box_m=[0.0, 0.0, 0.21, 0.21]".to_string()];
    let prep = Scene::from_file(&examples().join("shear_small_specimen.toml"), &sets).unwrap();
    let mut w = prep.world.clone();
    run(&mut w, &prep.stages, &mut Quiet).unwrap();
    let dir = common::scratch("shear-threads-specimen");
    let path = dir.join("specimen.parquet");
    let provenance = serde_json::json!({ "spec": prep.specimen.unwrap().spec.describe() });
    crushdem::io::specimen_file::write(&path, &w, &provenance).unwrap();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let before = crushdem::engine::team::split_runs();
            let o = [
                format!("particles.specimen = \"{}\"", path.display()),
                "breakage = { strength_1mm_pa = 5e5, d_min_break_m = 0.010 }".to_string(),
                "simple_shear.consolidation.breakage = false".to_string(),
                "simple_shear.target_shear_strain = 0.002".to_string(),
            ];
            let scene = Scene::from_file(&examples().join("shear_small.toml"), &o).unwrap();
            let mut w = scene.world.clone();
            let mut rec = Recorder { every: 10, sb: scene.shear_box.clone(), ..Default::default() };
            run(&mut w, &scene.stages, &mut rec).unwrap();
            let split = crushdem::engine::team::split_runs() - before;
            // More discs than a chunk: the pair loop runs in segments on two threads.
            assert!(w.particles.len() > crushdem::engine::team::CHUNK, "{} discs", w.particles.len());
            assert_eq!(split > 0, threads > 1, "{threads} threads: {split} runs split");
            assert!(rec.created > 0, "nothing broke");
            let p = &w.particles;
            (0..p.len())
                .map(|k| (p.id[k], p.x[k].x.to_bits(), p.x[k].y.to_bits(), p.omega[k].to_bits()))
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(on(1), on(2));
}
