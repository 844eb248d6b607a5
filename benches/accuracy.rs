//! Run time against error: what each numerical setting costs and what it changes.
//!
//! `cargo bench --bench accuracy` (about 10 minutes on 2 cores) writes under
//! `target/accuracy/`: `contacts.md` (single contacts), `shear.md` and `shear.csv` (the small
//! shear scene), `pareto.png` / `pareto.svg` (`-- pareto` redraws it from `shear.csv`).
//!
//! - **Single contacts**: the normal restitution of a pair and the oblique impact of a disc on a
//!   wall (normal restitution, rebound tangential velocity and spin), for a large under-damped and
//!   a small over-damped disc under the study's law, each scheme × Δt safety factor, against a
//!   fine reference (explicit, factor 0.005) and, for the pair, the analytic e of the unclipped law.
//! - **Collisions against steps per contact** (`-- collisions` prints them alone): e and the
//!   contact time of an under- and an over-damped pair against the closed forms, both schemes,
//!   for `time_step.steps_per_contact` from 3 to 200.
//! - **Small shear** (`examples/shear_small.toml`, crushable, γ to 6 %, five specimen seeds): τ/σ_y,
//!   ε_v and B_r against γ for each variant — dashpot scheme, safety factor, Verlet skin, shear
//!   speed — against the fine reference (explicit, factor 0.35) of the same seed, in units of the
//!   reference's seed-to-seed scatter, with the wall time of the five runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crushdem::analysis::plots::{Chart, Series};
use crushdem::engine::boundary::{Segment, WallGroup, WallMotion};
use crushdem::engine::contact::{ContactLaw, Damping};
use crushdem::engine::integrate::Dashpot;
use crushdem::engine::math::Vec2;
use crushdem::engine::particles::NewParticle;
use crushdem::engine::sink::{EventSink, NullSink, SinkResult};
use crushdem::engine::stage::Stage;
use crushdem::engine::world::{Material, TimeStepPolicy, TimeStepRule, World};
use crushdem::io::scene::Scene;

const RHO: f64 = 1900.0;
const FACTORS: [f64; 7] = [0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 0.9];
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

fn study_law() -> ContactLaw {
    ContactLaw {
        normal_stiffness_n_m: 3.5e7,
        tangential_stiffness_n_m: 1.2e7,
        damping: Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 },
        friction: 0.5,
        allow_tension: false,
    }
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---------------------------------------------------------------- single contacts

/// What one impact ends with: normal restitution, rebound tangential velocity and spin (both
/// over the incoming tangential speed; zero for a head-on pair), Δt and steps in contact.
#[derive(Clone, Copy, Debug)]
struct Impact {
    e_n: f64,
    v_t: f64,
    spin: f64,
    dt_s: f64,
    steps: u64,
}

fn world(dashpot: Dashpot, factor: f64, skin_m: f64) -> World {
    let mut w = World::new(vec![Material { name: "grain".into(), density_kg_m3: RHO, law: study_law() }], skin_m);
    w.time_step = TimeStepPolicy { safety_factor: factor, dashpot, ..TimeStepPolicy::stability_only() };
    w
}

/// Two equal discs approaching head-on at `speed` (each at half of it).
fn pair(r: f64, dashpot: Dashpot, factor: f64) -> Impact {
    let mut w = world(dashpot, factor, 0.5 * r);
    let gap = 0.02 * r;
    let v = 0.05;
    w.add_particle(NewParticle { v: Vec2::new(v, 0.0), ..NewParticle::at(Vec2::new(-r - gap, 0.0), r) });
    w.add_particle(NewParticle { v: Vec2::new(-v, 0.0), ..NewParticle::at(Vec2::new(r + gap, 0.0), r) });
    let steps = run_until_apart(&mut w, |w| w.particles.x[1].x - w.particles.x[0].x > 2.0 * r + 2.0 * gap);
    let rel = w.particles.v[1].x - w.particles.v[0].x;
    Impact { e_n: rel / (2.0 * v), v_t: 0.0, spin: 0.0, dt_s: w.dt_s, steps }
}

/// A disc hitting a fixed floor at `angle_deg` from the normal, 0.1 m/s, no spin.
fn oblique(r: f64, angle_deg: f64, dashpot: Dashpot, factor: f64) -> Impact {
    let mut w = world(dashpot, factor, 0.5 * r);
    w.walls.groups.push(WallGroup::new("floor", WallMotion::Fixed, 0));
    w.walls.segments.push(Segment { a: Vec2::new(-1.0, 0.0), b: Vec2::new(1.0, 0.0), group: 0 });
    let a = angle_deg.to_radians();
    let (vt, vn) = (0.1 * a.sin(), 0.1 * a.cos());
    let y0 = 1.02 * r;
    w.add_particle(NewParticle { v: Vec2::new(vt, -vn), ..NewParticle::at(Vec2::new(0.0, y0), r) });
    let steps = run_until_apart(&mut w, |w| w.particles.x[0].y > y0);
    let p = &w.particles;
    Impact { e_n: p.v[0].y / vn, v_t: p.v[0].x / vt, spin: p.omega[0] * r / vt, dt_s: w.dt_s, steps }
}

/// Steps until the bodies have touched and are `apart`; returns the steps spent in contact.
fn run_until_apart(w: &mut World, apart: impl Fn(&World) -> bool) -> u64 {
    // The ledger's start (what `stages::run` sets): the guard compares kinetic energy with it.
    let ke = w.particles.kinetic_energy_j();
    (w.energy.initial_kinetic_j, w.energy.kinetic_j, w.energy.input_bound_j) = (ke, ke, ke);
    let (mut touched, mut in_contact) = (false, 0u64);
    for _ in 0..50_000_000u64 {
        crushdem::engine::stepper::step(w).expect("a single contact is stable at these factors");
        let active = w.contacts.record.iter().chain(&w.contacts.wrecord).any(|r| r.active);
        touched |= active;
        in_contact += u64::from(active);
        if touched && !active && apart(w) {
            return in_contact;
        }
    }
    panic!("the impact did not end");
}

/// e of the no-tension linear spring–dashpot (the study's): minus the relative velocity per unit
/// approach speed at the contact time `contact_time_s`, where the force lets go.
fn clipped_e(k: f64, eta: f64, m: f64) -> f64 {
    let t = crushdem::engine::integrate::contact_time_s(k, eta, m, false);
    let (w0, beta) = ((k / m).sqrt(), 0.5 * eta / m);
    let e = (-beta * t).exp();
    -if beta < w0 {
        let wd = (w0 * w0 - beta * beta).sqrt();
        e * ((wd * t).cos() - beta / wd * (wd * t).sin())
    } else if beta == w0 {
        e * (1.0 - beta * t)
    } else {
        let wt = (beta * beta - w0 * w0).sqrt();
        e * ((wt * t).cosh() - beta / wt * (wt * t).sinh())
    }
}

/// A head-on pair (as `pair`) under the accuracy rule with `steps` steps per contact.
fn pair_resolved(r: f64, dashpot: Dashpot, steps: f64) -> (Impact, TimeStepRule) {
    let mut w = world(dashpot, 0.7, 0.5 * r);
    w.time_step.steps_per_contact = steps;
    let gap = 0.02 * r;
    let v = 0.05;
    w.add_particle(NewParticle { v: Vec2::new(v, 0.0), ..NewParticle::at(Vec2::new(-r - gap, 0.0), r) });
    w.add_particle(NewParticle { v: Vec2::new(-v, 0.0), ..NewParticle::at(Vec2::new(r + gap, 0.0), r) });
    w.refresh_time_step().expect("a pair's step");
    let ke = w.particles.kinetic_energy_j();
    (w.energy.initial_kinetic_j, w.energy.kinetic_j, w.energy.input_bound_j) = (ke, ke, ke);
    // The contact lasts while the force acts (without tension it lets go before the overlap
    // closes): count those steps, to compare with the closed form.
    let (mut touched, mut pushing) = (false, 0u64);
    for _ in 0..50_000_000u64 {
        crushdem::engine::stepper::step(&mut w).expect("a single contact is stable");
        let force = w.contacts.record.iter().any(|r| r.active && r.normal_n != 0.0);
        touched |= force;
        pushing += u64::from(force);
        if touched && !force {
            break;
        }
    }
    let rel = w.particles.v[1].x - w.particles.v[0].x;
    (Impact { e_n: rel / (2.0 * v), v_t: 0.0, spin: 0.0, dt_s: w.dt_s, steps: pushing }, w.dt_rule)
}

/// Collisions against steps per contact (`time_step.steps_per_contact`): e and the contact time
/// against the closed forms, under- and over-damped, both schemes.
fn collisions() -> String {
    let mut md = String::from(
        "## Collisions against steps per contact\n\n\
         Head-on pairs of the study's law (no tension), 0.1 m/s, with `time_step.steps_per_contact` = N \
         (safety factor 0.7: where N is small the stability limit sets Δt instead), against the closed \
         forms of the no-tension spring–dashpot (`integrate::contact_time_s`).\n\n\
         | pair | ζ | scheme | N | Δt set by | steps with force | e | error e / e | t_c error / t_c |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in [0.03, 0.00125] {
        let m = 0.5 * RHO * std::f64::consts::PI * r * r * crushdem::engine::math::THICKNESS_M;
        let (k, eta) = (3.5e7, 2.7e3);
        let zeta = eta / (2.0 * (k * m).sqrt());
        let (e, tc) = (clipped_e(k, eta, m), crushdem::engine::integrate::contact_time_s(k, eta, m, false));
        for dashpot in [Dashpot::Explicit, Dashpot::SemiImplicit] {
            for n in [3.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0] {
                let (i, rule) = pair_resolved(r, dashpot, n);
                let _ = writeln!(
                    md,
                    "| r = {} mm | {zeta:.3} | {} | {n} | {} | {} | {:.5} | {:+.2e} | {:+.2e} |",
                    r * 1e3,
                    dashpot.name(),
                    rule.name(),
                    i.steps,
                    i.e_n,
                    i.e_n / e - 1.0,
                    i.steps as f64 * i.dt_s / tc - 1.0
                );
            }
        }
    }
    md
}

/// e of the unclipped linear spring–dashpot: exp(−ζπ/√(1−ζ²)), zero when over-damped.
fn analytic_e(r: f64) -> (f64, f64) {
    let m = RHO * std::f64::consts::PI * r * r * crushdem::engine::math::THICKNESS_M;
    let reduced = 0.5 * m;
    let zeta = 2.7e3 / (2.0 * (3.5e7 * reduced).sqrt());
    let e = if zeta < 1.0 { (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp() } else { 0.0 };
    (zeta, e)
}

fn contacts(out: &Path) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Single contacts: error against a fine reference (explicit, Δt factor 0.005)\n\n\
         The study's law (k_n 3.5e7, k_s 1.2e7 N/m, η_n 2.7e3, η_s 1.6e3 N·s/m, μ 0.5). e_n: normal \
         restitution; v_t, ωr: rebound tangential velocity and rim speed over the incoming tangential \
         speed. Errors are absolute differences from the reference.\n"
    );
    type Case = (&'static str, Box<dyn Fn(Dashpot, f64) -> Impact>);
    let cases: Vec<Case> = vec![
        ("pair head-on, r = 30 mm", Box::new(|d, f| pair(0.03, d, f))),
        ("pair head-on, r = 1.25 mm", Box::new(|d, f| pair(0.00125, d, f))),
        ("wall at 30°, r = 30 mm", Box::new(|d, f| oblique(0.03, 30.0, d, f))),
        ("wall at 30°, r = 1.25 mm", Box::new(|d, f| oblique(0.00125, 30.0, d, f))),
        ("wall at 70°, r = 30 mm (sliding)", Box::new(|d, f| oblique(0.03, 70.0, d, f))),
    ];
    for (name, run) in &cases {
        let reference = run(Dashpot::Explicit, 0.005);
        let _ = writeln!(md, "## {name}\n");
        if name.starts_with("pair") {
            let r = if name.contains("30 mm") { 0.03 } else { 0.00125 };
            let (zeta, e) = analytic_e(r);
            let _ = writeln!(
                md,
                "ζ = {zeta:.3}; analytic e of the unclipped law {e:.5}; reference e_n = {:.5} ({} steps in contact)\n",
                reference.e_n, reference.steps
            );
        } else {
            let _ = writeln!(
                md,
                "reference e_n = {:.5}, v_t = {:.5}, ωr = {:.5} ({} steps in contact)\n",
                reference.e_n, reference.v_t, reference.spin, reference.steps
            );
        }
        let _ =
            writeln!(md, "| scheme | factor | Δt (s) | steps in contact | e_n | error e_n | error v_t | error ωr |");
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
        for dashpot in [Dashpot::Explicit, Dashpot::SemiImplicit] {
            for f in FACTORS {
                let i = run(dashpot, f);
                let _ = writeln!(
                    md,
                    "| {} | {f} | {:.3e} | {} | {:.5} | {:.2e} | {:.2e} | {:.2e} |",
                    dashpot.name(),
                    i.dt_s,
                    i.steps,
                    i.e_n,
                    (i.e_n - reference.e_n).abs(),
                    (i.v_t - reference.v_t).abs(),
                    (i.spin - reference.spin).abs()
                );
            }
        }
        md.push('\n');
    }
    md.push_str(&collisions());
    std::fs::write(out.join("contacts.md"), &md).expect("write contacts.md");
    md
}

// ---------------------------------------------------------------- small shear

/// τ/σ_y, ε_v and B_r against γ while shearing, sampled about every 20 µs of simulated time.
#[derive(Default)]
struct Curves {
    shearing: bool,
    every: u64,
    gamma: Vec<f64>,
    values: [Vec<f64>; 3],
    breakages: usize,
    shear_box: Option<crushdem::lab::shear::ShearBox>,
}

impl EventSink for Curves {
    fn stage_started(&mut self, w: &World, _index: usize, s: &Stage) -> SinkResult {
        self.shearing = s.name == "shear";
        self.every = ((2e-5 / w.dt_s) as u64).max(1);
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        if self.shearing && w.step.is_multiple_of(self.every) {
            let s = crushdem::lab::shear::measure(w, self.shear_box.as_ref().expect("a shear box"));
            self.gamma.push(s.shear_strain.unwrap_or(0.0));
            self.values[0].push(s.shear_stress_top_pa / s.vertical_stress_pa);
            self.values[1].push(s.volumetric_strain.unwrap_or(0.0));
            self.values[2].push(s.relative_breakage);
        }
        Ok(())
    }
    fn breakage(&mut self, _w: &World, _e: &crushdem::engine::events::BreakageEvent) -> SinkResult {
        self.breakages += 1;
        Ok(())
    }
}

const GAMMA_MAX: f64 = 0.06;

fn grid() -> Vec<f64> {
    (0..=116).map(|k| 0.002 + (GAMMA_MAX - 0.002) * k as f64 / 116.0).collect()
}

/// Linear interpolation of (γ, y) samples (γ non-decreasing) at `g`.
fn at(gamma: &[f64], y: &[f64], g: f64) -> f64 {
    let k = gamma.partition_point(|&x| x < g);
    if k == 0 {
        return y[0];
    }
    if k >= gamma.len() {
        return *y.last().unwrap();
    }
    let (g0, g1) = (gamma[k - 1], gamma[k]);
    let t = if g1 > g0 { (g - g0) / (g1 - g0) } else { 1.0 };
    y[k - 1] + t * (y[k] - y[k - 1])
}

struct RunResult {
    curves: [Vec<f64>; 3],
    wall_s: f64,
    dt_s: f64,
    steps: u64,
    breakages: usize,
    balance: f64,
}

fn specimen(seed: u64, dir: &Path) -> PathBuf {
    let o = [format!("seed={seed}")];
    let scene = Scene::from_file(&repo().join("examples/shear_small_specimen.toml"), &o).expect("specimen scene");
    let mut w = scene.world;
    crushdem::engine::stages::run(&mut w, &scene.stages, &mut NullSink).expect("specimen");
    let path = dir.join(format!("specimen_seed{seed}.parquet"));
    let provenance = serde_json::json!({ "spec": scene.specimen.unwrap().spec.describe() });
    crushdem::io::specimen_file::write(&path, &w, &provenance).expect("write specimen");
    path
}

fn shear(specimen: &Path, seed: u64, overrides: &[String]) -> RunResult {
    let mut o = vec![
        format!("seed={seed}"),
        format!("particles.specimen = \"{}\"", specimen.display()),
        "breakage = { strength_1mm_pa = 1e6, d_min_break_m = 0.010 }".into(),
        "simple_shear.consolidation.breakage = false".into(),
        format!("simple_shear.target_shear_strain = {GAMMA_MAX}"),
    ];
    o.extend(overrides.iter().cloned());
    let scene = Scene::from_file(&repo().join("examples/shear_small.toml"), &o).expect("shear scene");
    let mut w = scene.world.clone();
    let mut c = Curves { shear_box: scene.shear_box.clone(), ..Default::default() };
    let t = Instant::now();
    crushdem::engine::stages::run(&mut w, &scene.stages, &mut c).expect("the small shear runs");
    let wall_s = t.elapsed().as_secs_f64();
    let g = grid();
    let curves = [0, 1, 2].map(|q| g.iter().map(|&x| at(&c.gamma, &c.values[q], x)).collect());
    let (have, put_in) = crushdem::engine::measure::energy_balance(&w);
    RunResult { curves, wall_s, dt_s: w.dt_s, steps: w.step, breakages: c.breakages, balance: (have - put_in) / put_in }
}

fn rms(a: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = a.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

struct Variant {
    name: &'static str,
    overrides: Vec<String>,
}

fn variants() -> Vec<Variant> {
    let v = |name, o: &[&str]| Variant { name, overrides: o.iter().map(|s| s.to_string()).collect() };
    let ex = "time_step.dashpot = \"explicit\"";
    let si = "time_step.dashpot = \"semi_implicit\"";
    // Every variant names its skin (in m; the small specimen's smallest radius is 2 mm), so the
    // table does not depend on the defaults it is used to choose.
    let (half, quarter, one) =
        ("contact.verlet_skin_m = 0.001", "contact.verlet_skin_m = 0.0005", "contact.verlet_skin_m = 0.002");
    let fast = "simple_shear.shear_speed_m_s = 0.135";
    vec![
        v("reference: explicit, factor 0.35", &[ex, "time_step.safety_factor = 0.35", half]),
        v("explicit, factor 0.7", &[ex, "time_step.safety_factor = 0.7", half]),
        v("explicit, factor 0.7, skin 0.25 r_min", &[ex, "time_step.safety_factor = 0.7", quarter]),
        v("explicit, factor 0.7, 2× speed", &[ex, "time_step.safety_factor = 0.7", half, fast]),
        v("semi-implicit, factor 0.35", &[si, "time_step.safety_factor = 0.35", half]),
        v("semi-implicit, factor 0.5", &[si, "time_step.safety_factor = 0.5", half]),
        v("semi-implicit, factor 0.7", &[si, "time_step.safety_factor = 0.7", half]),
        v("semi-implicit, factor 0.9", &[si, "time_step.safety_factor = 0.9", half]),
        v("semi-implicit, 0.7, skin 0.25 r_min (the defaults)", &[si, "time_step.safety_factor = 0.7", quarter]),
        v("semi-implicit, 0.7, skin 1.0 r_min", &[si, "time_step.safety_factor = 0.7", one]),
        v("semi-implicit, 0.7, skin 0.25 r_min, 2× speed", &[si, "time_step.safety_factor = 0.7", quarter, fast]),
        v(
            "semi-implicit, 0.7, skin 0.25 r_min, 20 steps per contact",
            &[si, "time_step.safety_factor = 0.7", quarter, "time_step.steps_per_contact = 20"],
        ),
    ]
}

fn shear_study(out: &Path) -> String {
    let specimens: Vec<PathBuf> = SEEDS.iter().map(|&s| specimen(s, out)).collect();
    let variants = variants();
    let mut results: Vec<Vec<RunResult>> = Vec::new();
    for v in &variants {
        eprintln!("accuracy: {}", v.name);
        results.push(SEEDS.iter().zip(&specimens).map(|(&s, p)| shear(p, s, &v.overrides)).collect());
    }
    let reference = &results[0];
    let n = SEEDS.len() as f64;
    let gn = grid().len();
    // Seed-to-seed scatter of the reference: RMS over γ of the standard deviation across seeds.
    let scatter: [f64; 3] = [0, 1, 2].map(|q| {
        rms((0..gn).map(|g| {
            let mean = reference.iter().map(|r| r.curves[q][g]).sum::<f64>() / n;
            (reference.iter().map(|r| (r.curves[q][g] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        }))
    });
    let ref_wall: f64 = reference.iter().map(|r| r.wall_s).sum();
    let mut md = String::new();
    let mut csv = String::from("variant,dt_s,wall_s,speedup,steps,breakages,max_balance_error");
    for q in ["stress_ratio", "volumetric_strain", "relative_breakage"] {
        let _ = write!(csv, ",{q}_paired_over_scatter,{q}_mean_change_over_scatter");
    }
    csv.push('\n');
    let _ = writeln!(
        md,
        "# Small shear: run time against error\n\n\
         `examples/shear_small.toml` (≈ 320 discs, 200 kPa), crushable (σ_max,1mm 1 MPa, d ≥ 10 mm), γ to {GAMMA_MAX}, \
         seeds {SEEDS:?} (specimen and breakage draws), {} threads. Errors are RMS over γ ∈ [0.002, {GAMMA_MAX}] in units \
         of the reference's seed-to-seed scatter σ (RMS over γ of the standard deviation across seeds): \
         σ(τ/σ_y) = {:.4}, σ(ε_v) = {:.2e}, σ(B_r) = {:.2e}. *paired*: the difference from the reference run of the \
         same seed, mean over seeds; *mean*: the change of the seed-mean curve (its standard error alone is \
         √(2/n) = {:.2}). Wall time: the five runs, one after another.\n",
        rayon::current_num_threads(),
        scatter[0],
        scatter[1],
        scatter[2],
        (2.0 / n).sqrt()
    );
    let _ = writeln!(
        md,
        "| variant | Δt (s) | wall (s) | speed-up | breakages | τ/σ_y paired / mean | ε_v paired / mean | B_r paired / mean | worst energy balance |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let mut points = Vec::new();
    for (v, rs) in variants.iter().zip(&results) {
        let wall: f64 = rs.iter().map(|r| r.wall_s).sum();
        let mut dts: Vec<f64> = rs.iter().map(|r| r.dt_s).collect();
        dts.sort_by(f64::total_cmp);
        let errs: Vec<(f64, f64)> = (0..3)
            .map(|q| {
                let paired = rs
                    .iter()
                    .zip(reference)
                    .map(|(a, b)| rms((0..gn).map(|g| a.curves[q][g] - b.curves[q][g])))
                    .sum::<f64>()
                    / n;
                let mean = rms((0..gn).map(|g| {
                    rs.iter().map(|r| r.curves[q][g]).sum::<f64>() / n
                        - reference.iter().map(|r| r.curves[q][g]).sum::<f64>() / n
                }));
                (paired / scatter[q], mean / scatter[q])
            })
            .collect();
        let breakages: usize = rs.iter().map(|r| r.breakages).sum();
        let balance = rs.iter().map(|r| r.balance.abs()).fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "| {} | {:.2e} | {wall:.1} | {:.1}× | {breakages} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} | {balance:.1e} |",
            v.name,
            dts[dts.len() / 2],
            ref_wall / wall,
            errs[0].0,
            errs[0].1,
            errs[1].0,
            errs[1].1,
            errs[2].0,
            errs[2].1
        );
        let steps: u64 = rs.iter().map(|r| r.steps).sum();
        let _ = write!(
            csv,
            "\"{}\",{:e},{wall},{},{steps},{breakages},{balance:e}",
            v.name,
            dts[dts.len() / 2],
            ref_wall / wall
        );
        for (p, m) in &errs {
            let _ = write!(csv, ",{p},{m}");
        }
        csv.push('\n');
        let worst = errs.iter().map(|e| e.1).fold(0.0, f64::max);
        points.push((v.name.to_string(), wall, worst));
    }
    std::fs::write(out.join("shear.md"), &md).expect("write shear.md");
    std::fs::write(out.join("shear.csv"), &csv).expect("write shear.csv");
    pareto(&points, n, out);
    md
}

/// The Pareto plot of (variant, wall time, worst mean-curve change / σ), with the standard error
/// of a seed-mean difference as a line.
fn pareto(points: &[(String, f64, f64)], seeds: f64, out: &Path) {
    let mut series: Vec<Series> = points
        .iter()
        .enumerate()
        .map(|(i, (name, wall, worst))| Series {
            name: name.clone(),
            points: vec![(*wall, *worst)],
            light: false,
            marker: true,
            group: i,
        })
        .collect();
    let (lo, hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    series.push(Series {
        name: "standard error of a seed-mean difference, √(2/n) σ".into(),
        points: vec![(lo, (2.0 / seeds).sqrt()), (hi, (2.0 / seeds).sqrt())],
        light: true,
        marker: false,
        group: points.len(),
    });
    let chart = Chart {
        title: "Small shear: wall time against the largest change of a seed-mean curve".into(),
        x_label: "wall time of five runs (s, log scale)".into(),
        y_label: "largest mean-curve change / seed scatter σ".into(),
        log_x: true,
        series,
    };
    crushdem::analysis::plots::write(&chart, &out.join("pareto")).expect("write the Pareto plot");
}

/// Redraws the Pareto plot from `shear.csv` (a restyle without rerunning the study).
fn pareto_from_csv(out: &Path) {
    let text =
        std::fs::read_to_string(out.join("shear.csv")).expect("target/accuracy/shear.csv (run the shear part first)");
    let mut points = Vec::new();
    for line in text.lines().skip(1) {
        // "name",dt,wall,speedup,steps,breakages,balance,(paired,mean)×3
        let (name, rest) = line[1..].split_once("\",").expect("a quoted variant name");
        let v: Vec<f64> = rest.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        let worst = [v[7], v[9], v[11]].into_iter().fold(0.0, f64::max);
        points.push((name.to_string(), v[1], worst));
    }
    pareto(&points, SEEDS.len() as f64, out);
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument picks one part.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let out = repo().join("target/accuracy");
    std::fs::create_dir_all(&out).expect("target/accuracy");
    let want = |part: &str| filter.as_deref().is_none_or(|f| part.contains(f));
    if want("contacts") {
        println!("{}", contacts(&out));
    } else if filter.as_deref() == Some("collisions") {
        // The collisions alone (a part of contacts.md), printed.
        println!("{}", collisions());
    }
    if want("shear") {
        println!("{}", shear_study(&out));
    } else if filter.as_deref() == Some("pareto") {
        pareto_from_csv(&out);
    }
    println!("written under {}", out.display());
}
