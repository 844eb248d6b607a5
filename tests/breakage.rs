//! Grain crushing against its model: a disc between platens breaks at π t σ_max,1mm · 1 mm for
//! any radius and not below it, fragments break again, discs below d_min never break, area is
//! conserved through any number of replacements, Hardin's B_p drops by what one breakage
//! predicts, and crushing is bit-identical on one and two threads (here at 22 discs, which run serially on any thread count; tests/shear.rs compares a crushing shear large enough to split).

mod common;

use common::*;
use crushdem::engine::boundary::{WallGroup, WallMotion};
use crushdem::engine::breakage::{self, Candidate};
use crushdem::engine::criterion::{BreakageSettings, Insertion, FRAGMENT_SCALE};
use crushdem::engine::events::BreakageEvent;
use crushdem::engine::math::{Rng, Vec2};
use crushdem::engine::sink::{EventSink, SinkResult};
use crushdem::engine::stages::run;
use crushdem::engine::world::World;
use crushdem::lab::psd::hardin_potential;

/// π t σ_max,1mm · 1 mm: the study's breaking force for every radius (N).
const F_STUDY: f64 = std::f64::consts::PI * 5.0e6 * 1e-3;

/// Records breakage events and the top platen's force at every step.
#[derive(Default)]
struct Recorder {
    events: Vec<BreakageEvent>,
    platen_force_n: Vec<f64>,
    platen_y_m: Vec<f64>,
    warnings: Vec<String>,
}

impl EventSink for Recorder {
    fn step_done(&mut self, w: &World) -> SinkResult {
        self.platen_force_n.push(w.walls.groups[1].force_n.y);
        self.platen_y_m.push(w.walls.groups[1].displacement_m.y);
        Ok(())
    }
    fn breakage(&mut self, _w: &World, e: &BreakageEvent) -> SinkResult {
        self.events.push(e.clone());
        Ok(())
    }
    fn warning(&mut self, _w: &World, m: &str) -> SinkResult {
        self.warnings.push(m.to_string());
        Ok(())
    }
}

/// A disc of radius r on a fixed bottom platen under a top platen with `top` motion; with
/// `die`, side walls just touching it confine the fragments.
fn platens(r: f64, top: WallMotion, die: bool, settings: BreakageSettings) -> World {
    let mut w = world(study_law());
    disc(&mut w, Vec2::new(0.0, r), r, Vec2::ZERO, 0.0);
    let l = 5.0 * r;
    fixed_wall(&mut w, "bottom", &[(Vec2::new(-l, 0.0), Vec2::new(l, 0.0))]);
    fixed_wall(&mut w, "top", &[(Vec2::new(-l, 2.0 * r), Vec2::new(l, 2.0 * r))]);
    w.walls.groups[1] = WallGroup::new("top", top, 0);
    if die {
        fixed_wall(
            &mut w,
            "sides",
            &[(Vec2::new(-r, 0.0), Vec2::new(-r, 3.0 * r)), (Vec2::new(r, 0.0), Vec2::new(r, 3.0 * r))],
        );
    }
    w.verlet.skin_m = 0.2 * r;
    w.breakage = Some(settings);
    w
}

fn die_settings() -> BreakageSettings {
    BreakageSettings { d_min_break_m: 15e-3, ..BreakageSettings::study(1) }
}

fn pressing(speed_m_s: f64) -> WallMotion {
    WallMotion::Velocity { velocity_m_s: Vec2::new(0.0, -speed_m_s) }
}

#[test]
fn a_disc_between_platens_breaks_at_the_predicted_force_for_any_radius() {
    for r in [3e-3, 8e-3, 20e-3] {
        let mut w = platens(r, pressing(0.02), false, BreakageSettings::study(1));
        let mut rec = Recorder::default();
        // Long enough to load past the breaking force: two contacts in series, δ = F / k_n each.
        let travel = 2.0 * 1.2 * F_STUDY / 3.5e7;
        run(&mut w, &[stage("crush", travel / 0.02)], &mut rec).unwrap();
        let e = rec.events.first().unwrap_or_else(|| panic!("r = {r}: no breakage"));
        assert_eq!(e.parent_id, 0);
        assert_eq!(e.fragments.len(), 8);
        // It broke at the first step whose contact force reached F_STUDY: above it, by at most
        // one step's load increment (k_n v Δt ≤ 35 N here) plus the dashpot's η v = 54 N.
        let before = rec.platen_force_n[e.step as usize - 2];
        assert!(e.f_max_n >= F_STUDY && e.f_max_n < F_STUDY + 100.0, "r = {r}: F_max = {}", e.f_max_n);
        assert!(before < F_STUDY, "r = {r}: the platen carried {before} N one step earlier");
        assert!((e.strength_pa - 5.0e6 * 1e-3 / r).abs() < 1e-6 * e.strength_pa);
        assert!(e.tensile_stress_pa >= e.strength_pa);
        assert!((e.anisotropy - 0.5).abs() < 1e-12, "two opposite contacts: A_f = 1/2");
        assert_eq!(e.contacts.len(), 2);
        assert!(e.f_max_ny.abs() > 0.999, "the F_max contact is a platen");
    }
}

#[test]
fn a_disc_held_just_below_the_breaking_force_does_not_break() {
    let r = 8e-3;
    let servo = WallMotion::Servo {
        direction: Vec2::new(0.0, -1.0),
        target_force_n: 0.98 * F_STUDY,
        gain: 0.5,
        max_speed_m_s: 0.05,
        drive_m_s: Vec2::ZERO,
    };
    let mut w = platens(r, servo, false, BreakageSettings::study(1));
    let mut rec = Recorder::default();
    run(&mut w, &[stage("hold", 0.05)], &mut rec).unwrap();
    let f = *rec.platen_force_n.last().unwrap();
    assert!((f - 0.98 * F_STUDY).abs() < 0.01 * F_STUDY, "the servo holds {f} N");
    assert!(rec.events.is_empty(), "broke at {} N", rec.events[0].f_max_n);
    assert_eq!(w.particles.len(), 1);
}

#[test]
fn fragments_break_again_in_a_die() {
    // d_min = 15 mm: the parent (40 mm) and its halves (21.9 mm) may break, nothing smaller —
    // fragments of the study's 2.5 mm limit reach 0.46 mm, whose contacts at the kN forces of
    // a die need overlaps beyond any linear contact's range.
    let r = 20e-3;
    let mut w = platens(r, pressing(0.05), true, die_settings());
    let mut rec = Recorder::default();
    run(&mut w, &[stage("crush", 0.1 * r / 0.05)], &mut rec).unwrap();
    assert!(rec.events.len() >= 2, "{} events", rec.events.len());
    let secondary: Vec<_> = rec.events.iter().filter(|e| e.parent_generation >= 1).collect();
    assert!(!secondary.is_empty(), "no fragment broke");
    // Every event's parent was at least d_min and met both criteria.
    for e in &rec.events {
        assert!(2.0 * e.parent_radius_m >= 15e-3 && e.anisotropy > 0.33 && e.tensile_stress_pa >= e.strength_pa);
    }
    // Ids are new and never reused; generations count from the original grain.
    let p = &w.particles;
    let mut ids = p.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), p.len());
    assert!(!p.id.contains(&0), "the original grain is gone");
    assert!(p.generation.iter().any(|&g| g >= 2));
    assert!(rec.warnings.is_empty(), "{:?}", rec.warnings);
    // Area is conserved through every breakage.
    let area: f64 = p.radius_m.iter().map(|x| x * x).sum();
    assert!((area / (r * r) - 1.0).abs() < 1e-12, "{}", area / (r * r));
}

#[test]
fn a_disc_below_d_min_never_breaks() {
    // D = 10 mm < d_min = 12 mm, pressed to 1.5 × the breaking force.
    let r = 5e-3;
    let settings = BreakageSettings { d_min_break_m: 12e-3, ..BreakageSettings::study(1) };
    let servo = WallMotion::Servo {
        direction: Vec2::new(0.0, -1.0),
        target_force_n: 1.5 * F_STUDY,
        gain: 0.5,
        max_speed_m_s: 0.05,
        drive_m_s: Vec2::ZERO,
    };
    let mut w = platens(r, servo, false, settings);
    let mut rec = Recorder::default();
    run(&mut w, &[stage("hold", 0.05)], &mut rec).unwrap();
    assert!(*rec.platen_force_n.last().unwrap() > 1.4 * F_STUDY);
    assert!(rec.events.is_empty());
}

/// A loose cloud of discs of assorted sizes (no contacts needed for replacement tests).
fn cloud(n: usize, seed: u64) -> World {
    let mut w = world(study_law());
    let mut rng = Rng::new(seed);
    for k in 0..n {
        let r = rng.range(2e-3, 20e-3);
        disc(&mut w, Vec2::new(0.1 * k as f64, 0.0), r, Vec2::new(rng.range(-1.0, 1.0), 0.0), rng.range(-5.0, 5.0));
    }
    w
}

fn breaks(w: &World, index: usize, angle: f64) -> Candidate {
    Candidate {
        index,
        f_max_n: 1.0,
        e_f: Vec2::new(angle.cos(), angle.sin()),
        anisotropy: 1.0,
        tensile_pa: 1.0,
        strength_pa: w.particles.radius_m[index],
    }
}

#[test]
fn area_and_momentum_are_conserved_through_many_breakages() {
    let mut w = cloud(20, 3);
    let area = |w: &World| w.particles.radius_m.iter().map(|x| x * x).sum::<f64>();
    let momentum = |w: &World| {
        let p = &w.particles;
        (0..p.len()).fold(Vec2::ZERO, |a, k| a + p.v[k] * p.mass_kg[k])
    };
    let (a0, m0) = (area(&w), momentum(&w));
    let mut rng = Rng::new(4);
    for _ in 0..300 {
        let k = (rng.uniform() * w.particles.len() as f64) as usize;
        let c = breaks(&w, k, rng.range(0.0, std::f64::consts::TAU));
        let events = breakage::replace(&mut w, &[c], Insertion::Enlarged);
        assert_eq!(events[0].fragments.len(), 8);
    }
    assert_eq!(w.particles.len(), 20 + 300 * 7);
    assert!((area(&w) / a0 - 1.0).abs() < 1e-12, "area drifted by {:e}", area(&w) / a0 - 1.0);
    // Rigid-body velocities about the parent centre, symmetric pattern: momentum is kept.
    let dm = momentum(&w) - m0;
    assert!(dm.norm() < 1e-12 * m0.norm().max(1.0), "{dm:?}");
}

#[test]
fn hardin_potential_drops_by_what_one_breakage_predicts() {
    let mut w = cloud(30, 5);
    let diameters = |w: &World| w.particles.radius_m.iter().map(|r| 2.0 * r).collect::<Vec<f64>>();
    let total: f64 = w.particles.radius_m.iter().map(|r| r * r).sum();
    let k = 7;
    let rk = w.particles.radius_m[k];
    let before = hardin_potential(&diameters(&w));
    let c = breaks(&w, k, 0.3);
    breakage::replace(&mut w, &[c], Insertion::Enlarged);
    let after = hardin_potential(&diameters(&w));
    // Fragment mass fractions s²(r_f/r)²: 0.6 at D/2, 4/15 at D/3, 2/15 at D/6 (each × s):
    // B_p falls by (m_p/M) Σ w_f log₁₀(1 / (s k_f)), whatever the parent's size (above 0.074 mm).
    let s = FRAGMENT_SCALE;
    let drop = -(0.6 * (s / 2.0).log10() + 4.0 / 15.0 * (s / 3.0).log10() + 2.0 / 15.0 * (s / 6.0).log10());
    let predicted = rk * rk / total * drop;
    assert!(((before - after) - predicted).abs() < 1e-12, "{} vs {predicted}", before - after);
}

#[test]
fn crushing_is_bit_identical_on_one_and_two_threads() {
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut w = platens(20e-3, pressing(0.05), true, die_settings());
            let mut rec = Recorder::default();
            run(&mut w, &[stage("crush", 0.1 * 20e-3 / 0.05)], &mut rec).unwrap();
            let p = &w.particles;
            let state: Vec<(u64, u64, u64)> =
                (0..p.len()).map(|k| (p.id[k], p.x[k].x.to_bits(), p.x[k].y.to_bits())).collect();
            (rec.events, state)
        })
    };
    let (a, b) = (on(1), on(2));
    assert!(!a.0.is_empty());
    assert_eq!(a, b);
}

#[test]
fn the_single_grain_example_logs_its_breakage_and_force_displacement_curve() {
    use arrow_array::{Array, Float64Array, StringArray};
    use crushdem::io::replay::{self, Entry, Frame};
    let dir = scratch("single-grain");
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/single_grain.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args([scene.to_str().unwrap(), "-o", dir.to_str().unwrap(), "--quiet", "--force"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (mut events, mut curve) = (Vec::new(), Vec::new());
    for e in replay::open(&dir).unwrap() {
        match e.unwrap() {
            Entry::Frame { frame: Frame::Breakage(b), .. } => events.push(*b),
            Entry::Frame { step, frame: Frame::Walls(b), .. } => {
                let col = |n: &str| b.column_by_name(n).unwrap().clone();
                let name = col("name");
                let name = name.as_any().downcast_ref::<StringArray>().unwrap();
                let (fy, dy) = (col("force_y_n"), col("displacement_y_m"));
                let fy = fy.as_any().downcast_ref::<Float64Array>().unwrap();
                let dy = dy.as_any().downcast_ref::<Float64Array>().unwrap();
                for k in 0..b.num_rows() {
                    if name.value(k) == "top" {
                        curve.push((step, -dy.value(k), fy.value(k)));
                    }
                }
            }
            _ => {}
        }
    }
    assert!(!events.is_empty());
    let first = &events[0];
    assert_eq!((first.parent_id, first.fragments.len(), first.contacts.len()), (0, 8, 2));
    // Up to the breaking step the logged curve rises with the platen's travel to the breaking
    // force: the walls channel's last sample before the break lies within one sample's load
    // increment of it (the increment is k_n/2 · v · 10 Δt, whatever the scheme's Δt).
    // After it, the fragments' insertion overlaps push on the platen, then they scatter.
    let loading: Vec<(f64, f64)> = curve.iter().filter(|c| c.0 < first.step).map(|c| (c.1, c.2)).collect();
    let (d2, f2) = *loading.last().unwrap();
    let increment = f2 - loading[loading.len() - 2].1;
    assert!(
        f2 > F_STUDY - 1.01 * increment && f2 < F_STUDY,
        "last force before breaking {f2} N (increment {increment} N)"
    );
    assert!(loading.windows(2).all(|w| w[1].0 >= w[0].0 && w[1].1 >= w[0].1), "a monotone loading branch");
    assert!(curve.last().unwrap().2 < 0.5 * f2, "the force drops after the breakage");
    // Stiffness of the loading branch: two contacts in series, k_n / 2.
    let (d1, f1) = loading[loading.len() / 2];
    let k = (f2 - f1) / (d2 - d1);
    assert!((k / (3.5e7 / 2.0) - 1.0).abs() < 0.02, "loading stiffness {k}");
}

#[test]
fn relaxation_pauses_the_loading_and_its_cap_warns() {
    // The die, pressed at 0.05 m/s for a stage of 0.04 s of loading. Relaxation steps hold the
    // platen still and do not count: the platen travels v × 0.04 s whatever the relaxation took.
    let (r, v, t) = (20e-3, 0.05, 0.04);
    let mut w = platens(r, pressing(v), true, die_settings());
    let mut rec = Recorder::default();
    run(&mut w, &[stage("crush", t)], &mut rec).unwrap();
    assert!(!rec.events.is_empty());
    let travel = -w.walls.groups[1].displacement_m.y;
    assert!((travel - v * t).abs() < v * w.dt_s.max(3.1e-5), "travel {travel} vs {}", v * t);
    // Right after the first breakage the platen stands still for the relaxation's steps.
    let k = rec.events[0].step as usize;
    assert!(rec.platen_y_m[k] == rec.platen_y_m[k + 50], "the platen moved while relaxing");
    assert!(rec.warnings.is_empty());

    // A criterion no relaxation meets: the cap of 2 000 steps ends each one, with a warning.
    let capped = BreakageSettings {
        relaxation_unbalanced_force_ratio_below: 1e-15,
        relaxation_max_steps: 2000,
        ..die_settings()
    };
    let mut w = platens(r, pressing(v), true, capped);
    let mut rec = Recorder::default();
    run(&mut w, &[stage("crush", t)], &mut rec).unwrap();
    assert!(!rec.warnings.is_empty());
    assert!(rec.warnings[0].contains("stopped by its cap of 2000 steps"), "{}", rec.warnings[0]);
}

#[test]
fn a_fragment_left_squeezed_after_relaxing_is_named_as_such() {
    // The study's d_min (2.5 mm) in a die: fragments of 0.46 mm carry kN contacts and stay
    // overlapped beyond the guard's limit once the relaxation is over. The run stops with an
    // error that says so and names the keys, not with "reduce the time step".
    let mut w = platens(20e-3, pressing(0.05), true, BreakageSettings::study(1));
    let mut rec = Recorder::default();
    let e = run(&mut w, &[stage("crush", 0.1 * 20e-3 / 0.05)], &mut rec).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, crushdem::engine::world::EngineError::UnrelaxedBreakage { .. }), "{text}");
    assert!(text.contains("breakage.d_min_break_m"), "{text}");
}

const INSERTIONS: [Insertion; 3] = [Insertion::Enlarged, Insertion::Inscribed, Insertion::Growing];

#[test]
fn every_insertion_conserves_mass_and_momentum_exactly_through_many_breakages() {
    // Secondary breakage included: a fragment of an inscribed (denser) fragment still splits its
    // own mass. Area: all of it enlarged, 5/6 of every parent's inscribed (before any growth).
    for insertion in INSERTIONS {
        let mut w = cloud(20, 3);
        let mass = |w: &World| w.particles.mass_kg.iter().sum::<f64>();
        let momentum = |w: &World| {
            let p = &w.particles;
            (0..p.len()).fold(Vec2::ZERO, |a, k| a + p.v[k] * p.mass_kg[k])
        };
        let (m0, p0) = (mass(&w), momentum(&w));
        let mut rng = Rng::new(4);
        for _ in 0..300 {
            let k = (rng.uniform() * w.particles.len() as f64) as usize;
            let (mk, rk) = (w.particles.mass_kg[k], w.particles.radius_m[k]);
            let c = breaks(&w, k, rng.range(0.0, std::f64::consts::TAU));
            let events = breakage::replace(&mut w, &[c], insertion);
            let ids: Vec<u64> = events[0].fragments.iter().map(|f| f.id).collect();
            let frag = |id: u64| w.particles.index_of(id).unwrap();
            let fm: f64 = ids.iter().map(|&id| w.particles.mass_kg[frag(id)]).sum();
            // Eight additions of shares summing to one: a few ulps of the parent's mass.
            assert!((fm / mk - 1.0).abs() < 4.0 * f64::EPSILON, "{insertion:?}: fragments hold {fm} of {mk} kg");
            let fa: f64 = ids.iter().map(|&id| w.particles.radius_m[frag(id)].powi(2)).sum();
            let area_share = if insertion == Insertion::Enlarged { 1.0 } else { 5.0 / 6.0 };
            assert!((fa / (rk * rk) / area_share - 1.0).abs() < 1e-14, "{insertion:?}: area {}", fa / (rk * rk));
        }
        assert!((mass(&w) / m0 - 1.0).abs() < 1e-13, "{insertion:?}: mass drifted by {:e}", mass(&w) / m0 - 1.0);
        let dp = momentum(&w) - p0;
        assert!(dp.norm() < 1e-12 * p0.norm().max(1.0), "{insertion:?}: {dp:?}");
    }
}

/// The die at the study's force law, broken once and relaxed, with `insertion`: the recorder and
/// the world after a loading stage of `t` s.
fn die_once(insertion: Insertion, t: f64) -> (World, Recorder) {
    // d_min above every fragment's diameter: only the parent breaks, however the fragments load.
    let settings = BreakageSettings { insertion, growth_steps: 3000, d_min_break_m: 30e-3, ..die_settings() };
    let mut w = platens(20e-3, pressing(0.05), true, settings);
    let mut rec = Recorder::default();
    run(&mut w, &[stage("crush", t)], &mut rec).unwrap();
    (w, rec)
}

#[test]
fn growing_fragments_reach_their_mass_conserving_size_at_fixed_mass() {
    // Loaded just past the first breakage (the platen needs ≈ 2 × 15.7 kN / k_n of travel).
    let t = 1.05 * 2.0 * F_STUDY / 3.5e7 / 0.05;
    let (w, rec) = die_once(Insertion::Growing, t);
    assert_eq!(rec.events.len(), 1, "one breakage");
    let e = &rec.events[0];
    let parent_mass = 1900.0 * std::f64::consts::PI * e.parent_radius_m.powi(2);
    let mut mass = 0.0;
    for f in &e.fragments {
        let k = w.particles.index_of(f.id).expect("every fragment is there");
        // Logged at insertion: the inscribed radius. Now: × √(6/5), its mass unchanged.
        let grown = w.particles.radius_m[k];
        assert!((grown / (f.radius_m * FRAGMENT_SCALE) - 1.0).abs() < 1e-14, "{grown} vs {}", f.radius_m);
        let m = w.particles.mass_kg[k];
        assert!(
            (m / (1900.0 * std::f64::consts::PI * grown * grown) - 1.0).abs() < 1e-14,
            "the material's density again"
        );
        // I = m r²/2 at the grown radius.
        assert!((w.particles.inertia(k) / (0.5 * m * grown * grown) - 1.0).abs() < 1e-14);
        mass += m;
    }
    assert!((mass / parent_mass - 1.0).abs() < 1e-14);
    // The relaxation lasted at least the growth: the platen stood still for 3 000 steps.
    let k = e.step as usize;
    assert_eq!(rec.platen_y_m[k], rec.platen_y_m[k + 2999], "the platen moved while the fragments grew");
}

#[test]
fn inscribed_fragments_start_without_overlap_and_stay_denser() {
    let t = 1.05 * 2.0 * F_STUDY / 3.5e7 / 0.05;
    let (w, rec) = die_once(Insertion::Inscribed, t);
    let e = &rec.events[0];
    for f in &e.fragments {
        let k = w.particles.index_of(f.id).unwrap();
        assert_eq!(w.particles.radius_m[k], f.radius_m, "no growth");
        let rho = w.particles.mass_kg[k] / (std::f64::consts::PI * f.radius_m * f.radius_m);
        assert!((rho / (1.2 * 1900.0) - 1.0).abs() < 1e-14, "density {rho}");
    }
    // The pattern is tangent inside the parent: at insertion no two fragments overlap.
    for (a, fa) in e.fragments.iter().enumerate() {
        for fb in &e.fragments[..a] {
            let d = ((fa.x_m - fb.x_m).powi(2) + (fa.y_m - fb.y_m).powi(2)).sqrt();
            assert!(d >= fa.radius_m + fb.radius_m - 1e-15, "fragments overlap at insertion");
        }
    }
}
