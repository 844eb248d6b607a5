//! Specimens from a grading: both samplers follow p (Kolmogorov–Smirnov), a large sample's
//! mass PSD follows Φ within its sampling error, preparation reaches e₀ by both compaction
//! methods, a saved specimen starts a later scene exactly, and bad input names its key.

mod common;

use std::path::Path;

use common::{run_bin as run, scratch};
use crushdem::engine::math::Rng;
use crushdem::engine::world::World;
use crushdem::io::scene::Scene;
use crushdem::lab::psd::{self, Grading, Sampler, SamplerKind};
use crushdem::lab::specimen::{self, SpecimenCapture, SpecimenReport};

fn study() -> Grading {
    Grading::PowerLaw { d_min_m: 0.0025, d_max_m: 0.060, exponent: 0.35 }
}

fn table() -> Grading {
    // A gap-graded table: nothing between 4 and 6 mm.
    Grading::Table { diameters_m: vec![0.002, 0.004, 0.006, 0.012, 0.03], passing: vec![0.0, 0.2, 0.2, 0.7, 1.0] }
        .validated()
        .unwrap()
}

fn sample(g: &Grading, kind: SamplerKind, n: usize, seed: u64) -> (Vec<f64>, Sampler) {
    let mut s = Sampler::new(kind, g.number_distribution());
    let mut rng = Rng::new(seed);
    ((0..n).map(|_| s.draw(&mut rng)).collect(), s)
}

/// Kolmogorov's asymptotic critical value at α = 0.001: √(−ln(α/2)/2) / √n.
fn ks_critical(n: usize) -> f64 {
    (-(0.0005f64).ln() / 2.0).sqrt() / (n as f64).sqrt()
}

#[test]
fn both_samplers_follow_the_number_density() {
    // 20 000 draws: the critical distance is 0.0138, well below the 0.03–0.1 distance between
    // the study's grading and its neighbour n = 0.5 (the negative control shows the test bites).
    let n = 20_000;
    let crit = ks_critical(n);
    let wrong = Grading::PowerLaw { d_min_m: 0.0025, d_max_m: 0.060, exponent: 0.5 }.number_distribution();
    for g in [study(), table()] {
        let p = g.number_distribution();
        for (kind, seed) in [(SamplerKind::InverseCdf, 1), (SamplerKind::AcceptanceRejection, 2)] {
            let (d, _) = sample(&g, kind, n, seed);
            assert!(d.iter().all(|&x| x >= g.d_min_m() && x <= g.d_max_m()));
            let ks = psd::ks_statistic(&d, |x| p.cdf(x));
            assert!(ks < crit, "{kind:?} on {g:?}: D = {ks:.4} ≥ {crit:.4}");
            if matches!(g, Grading::PowerLaw { .. }) {
                let against_wrong = psd::ks_statistic(&d, |x| wrong.cdf(x));
                assert!(against_wrong > 2.0 * crit, "{kind:?}: the wrong grading is not rejected ({against_wrong:.4})");
            }
            if let Grading::Table { .. } = g {
                // The gap of the table holds no draw.
                assert!(!d.iter().any(|&x| x > 0.004 && x < 0.006), "{kind:?} drew inside the gap");
            }
        }
    }
}

#[test]
fn acceptance_rate_is_the_expected_one() {
    // Accepting N of T trials with probability q: the rate's standard deviation is
    // q √((1 − q)/N) (negative binomial); 4.5 σ leaves a 7e-6 chance of a false alarm.
    let n = 20_000;
    let (_, s) = sample(&study(), SamplerKind::AcceptanceRejection, n, 3);
    let q = s.expected_acceptance();
    let sigma = q * ((1.0 - q) / n as f64).sqrt();
    assert!((s.acceptance_rate() - q).abs() < 4.5 * sigma, "rate {} vs {q} ± {sigma}", s.acceptance_rate());
    assert!((s.lambda_m * s.dist.max_density() - 1.0).abs() < 1e-12, "λ · max p = 1");
    // The study's grading accepts about 1 draw in 38.
    assert!((0.02..0.03).contains(&q), "{q}");
}

/// ∫ f over [a, b] by composite Simpson in ln D.
fn integrate(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let n = 4000;
    let (la, lb) = (a.ln(), b.ln());
    let h = (lb - la) / n as f64;
    let g = |l: f64| {
        let x = l.exp().clamp(a, b);
        f(x) * x
    };
    let mut s = g(la) + g(lb);
    for k in 1..n {
        s += g(la + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

#[test]
fn mass_psd_of_a_large_sample_matches_the_grading() {
    // Φ̂(D) = Σ w 1{X ≤ D} / Σ w with w = X² (mass per unit thickness ∝ D²). By the delta
    // method its variance is E[w² (1{X≤D} − Φ(D))²] / (N E[w]²), computed here by quadrature of
    // p; every sieve must lie within 4.5 σ. The few largest grains carry most of the variance,
    // which is why mass PSDs of small specimens scatter (σ ≈ 0.056 for the study's 1 650 discs).
    let g = study();
    let p = g.number_distribution();
    let n = 1_000_000;
    let (d, _) = sample(&g, SamplerKind::InverseCdf, n, 4);
    let (a, b) = (g.d_min_m(), g.d_max_m());
    let ew = integrate(|x| x * x * p.density(x), a, b);
    let sizes = psd::log_spaced(a * 1.2, b * 0.9, 12);
    let got = psd::sieve(&d, &sizes);
    let mut worst_sigma = 0.0f64;
    for (&s, &phi_hat) in sizes.iter().zip(&got) {
        let phi = g.mass_passing(s);
        let var = integrate(|x| x.powi(4) * (if x <= s { 1.0 - phi } else { -phi }).powi(2) * p.density(x), a, b)
            / (n as f64 * ew * ew);
        let sigma = var.sqrt();
        worst_sigma = worst_sigma.max(sigma);
        assert!((phi_hat - phi).abs() < 4.5 * sigma, "D = {s}: Φ̂ = {phi_hat}, Φ = {phi} ± {sigma}");
    }
    // With 10⁶ draws σ ≤ 2.3e-3: the stated tolerance is 4.5 σ ≈ 1 % of the mass.
    assert!(worst_sigma < 2.5e-3, "the tolerance is tight: 4.5 σ ≤ {}", 4.5 * worst_sigma);
    let dev = psd::mass_psd_deviation(&d, &g);
    assert!(dev < 0.01, "sup |Φ̂ − Φ| = {dev}");
}

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good").join(name)
}

/// Runs a specimen scene's stages and returns the report and world at the end of preparation.
fn prepare(scene: &mut Scene) -> (SpecimenReport, Box<World>) {
    let plan = scene.specimen.clone().expect("a specimen scene");
    let mut capture = SpecimenCapture {
        spec: plan.spec.clone(),
        draw: plan.draw.clone(),
        first_box_group: plan.first_box_group,
        last_stage: plan.stage_count - 1,
        captured: None,
    };
    crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut capture).expect("preparation runs");
    capture.captured.expect("captured at the end of preparation")
}

#[test]
fn radius_growth_reaches_e0_exactly_and_restores_the_friction() {
    let mut scene = Scene::from_file(&fixture("specimen_small.toml"), &[]).unwrap();
    let plan = scene.specimen.clone().unwrap();
    let drawn: Vec<f64> = plan.draw.diameters_m.clone();
    let (r, w) = prepare(&mut scene);
    // The closing disc makes the drawn solid area the target: e₀ to rounding.
    assert!((r.void_ratio - 0.25).abs() < 1e-9, "e = {}", r.void_ratio);
    r.check(&plan.spec).unwrap();
    assert!(r.equilibrated, "{r:?}");
    assert!(r.max_overlap_ratio < plan.spec.max_overlap_ratio);
    // Radii grew back to the drawn sizes exactly (to rounding): the PSD is the draw's.
    let mut got: Vec<f64> = w.particles.radius_m.iter().map(|x| 2.0 * x).collect();
    let mut want = drawn.clone();
    got.sort_by(f64::total_cmp);
    want.sort_by(f64::total_cmp);
    assert_eq!(got.len(), want.len());
    for (a, b) in got.iter().zip(&want) {
        assert!((a / b - 1.0).abs() < 1e-12);
    }
    assert!(w.materials.iter().all(|m| m.law.friction == 0.5), "working friction restored");
    assert!(r.coordination_number > 0.0 && r.d_max_m <= 0.010 && r.d_min_m >= 0.0025);
    assert_eq!(r.sieve.first().unwrap().size_m, 0.0025);
}

#[test]
fn preparation_is_bit_identical_on_one_and_two_threads() {
    // A box of more discs than a chunk: on two threads the pair loop is split over the team
    // (counted), so a parallel preparation is compared with a serial one.
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let before = crushdem::engine::team::split_runs();
            let sets = ["specimen.box_m=[0.0, 0.0, 0.18, 0.18]".to_string()];
            let mut scene = Scene::from_file(&fixture("specimen_small.toml"), &sets).unwrap();
            let (_, w) = prepare(&mut scene);
            let split = crushdem::engine::team::split_runs() - before;
            assert!(w.particles.len() > crushdem::engine::team::CHUNK, "{} discs", w.particles.len());
            assert_eq!(split > 0, threads > 1, "{threads} threads: {split} runs split");
            let p = &w.particles;
            (0..p.len())
                .map(|k| (p.id[k], p.x[k].x.to_bits(), p.x[k].y.to_bits(), p.v[k].x.to_bits(), p.omega[k].to_bits()))
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(on(1), on(2));
}

#[test]
fn wall_servo_reaches_the_height_of_e0() {
    let text = std::fs::read_to_string(fixture("specimen_small.toml")).unwrap();
    let text = text
        .replace("method = \"radius_growth\"", "method = \"wall_servo\"\nspeed_m_s = 2.0")
        .replace("initial_radius_factor = 0.7\n", "")
        .replace("duration_s = 0.005\n", "");
    let mut scene = Scene::from_str(&text, "servo.toml", None, &[]).unwrap();
    let plan = scene.specimen.clone().unwrap();
    let (r, w) = prepare(&mut scene);
    r.check(&plan.spec).unwrap();
    assert!((r.void_ratio - 0.25).abs() < 1e-6, "e = {}", r.void_ratio);
    // The top wall came down from 1.8 × the box height.
    let top = &w.walls.groups[plan.first_box_group + 3];
    assert_eq!(top.name, "box_top");
    assert!((top.displacement_m.y + (0.8 * 0.08 - (r.box_height_m - 0.08))).abs() < 1e-9, "{:?}", top.displacement_m);
}

#[test]
fn a_specimen_is_a_function_of_its_seed() {
    let load = |seed: u64| Scene::from_file(&fixture("specimen_small.toml"), &[format!("seed={seed}")]).unwrap();
    let (a, b, c) = (load(5), load(5), load(6));
    let xs = |s: &Scene| s.world.particles.x.iter().map(|v| (v.x.to_bits(), v.y.to_bits())).collect::<Vec<_>>();
    assert_eq!(xs(&a), xs(&b));
    assert_ne!(xs(&a), xs(&c));
    // Acceptance–rejection and inverse CDF draw different diameters from the same seed.
    let ar = Scene::from_file(&fixture("specimen_small.toml"), &["specimen.sampler=acceptance_rejection".into()]);
    let ar = ar.unwrap();
    assert_ne!(ar.specimen.unwrap().draw.diameters_m, load(11).specimen.unwrap().draw.diameters_m);
}

#[test]
fn placement_at_the_study_size_ratio_scales() {
    // The study's grading at 45 % solid fraction in a box 3× wider: 1:24 sizes, thousands
    // of discs, no overlap (checked by brute force, not by the grid that placed them).
    let g = study();
    let mut s = Sampler::new(SamplerKind::InverseCdf, g.number_distribution());
    let mut rng = Rng::new(9);
    let mut radii = Vec::new();
    let mut area = 0.0;
    while area < 0.45 * 0.81 {
        let r = 0.5 * s.draw(&mut rng);
        area += std::f64::consts::PI * r * r;
        radii.push(r);
    }
    radii.sort_by(|a, b| b.total_cmp(a));
    let (lo, hi) = (crushdem::engine::math::Vec2::ZERO, crushdem::engine::math::Vec2::new(0.9, 0.9));
    let x = specimen::place(&radii, lo, hi, &mut rng, 20_000).unwrap();
    let pairs = crushdem::engine::neighbor::brute_force_pairs(&x, &radii, 0.0);
    let overlapping = pairs.iter().filter(|&&(a, b)| {
        let (a, b) = (a as usize, b as usize);
        (x[a] - x[b]).norm() < radii[a] + radii[b]
    });
    assert_eq!(overlapping.count(), 0);
    assert!(radii.len() > 5_000, "{}", radii.len());
}

#[test]
fn a_saved_specimen_starts_a_later_scene_exactly() {
    let dir = scratch("specimen-roundtrip");
    let prep = dir.join("prep");
    let fixture = fixture("specimen_small.toml");
    let (ok, stdout, stderr) = run(
        env!("CARGO_BIN_EXE_simulate"),
        &[fixture.to_str().unwrap(), "-o", prep.to_str().unwrap(), "--quiet", "--force"],
    );
    assert!(ok, "{stderr}");
    assert!(stdout.contains("e₀ 0.25000 (target 0.25)"), "{stdout}");
    let file = prep.join(crushdem::io::specimen_file::SPECIMEN_FILE);
    let saved = crushdem::io::specimen_file::read(&file).unwrap();
    assert_eq!(saved.provenance["report"]["particle_count"].as_u64().unwrap() as usize, saved.particles.len());
    assert_eq!(saved.provenance["seed"], 11);
    assert_eq!(saved.provenance["spec"]["grading"]["exponent"], 0.5);

    // A later scene: the specimen in its box, a few steps.
    let later = format!(
        r#"format_version = 1
name = "later"
[materials.grain]
density_kg_m3 = 1900.0
normal_stiffness_n_m = 3.5e7
tangential_stiffness_n_m = 1.2e7
friction = 0.5
damping = {{ model = "constant", normal_n_s_m = 2.7e3, tangential_n_s_m = 1.6e3 }}
[particles]
specimen = "{}"
[walls.box]
segments = [[0.0, 0.0, 0.08, 0.0], [0.0, 0.0, 0.0, 0.08], [0.08, 0.0, 0.08, 0.08], [0.0, 0.08, 0.08, 0.08]]
[[stages]]
name = "hold"
max_steps = 50
[output]
particles = {{ interval_steps = 1000 }}
"#,
        file.display()
    );
    let scene = Scene::from_str(&later, "later.toml", None, &[]).unwrap();
    let p = &scene.world.particles;
    assert_eq!(p.len(), saved.particles.len());
    for (k, (q, _)) in saved.particles.iter().enumerate() {
        assert_eq!(Some(p.id[k]), q.id);
        assert_eq!((p.x[k].x.to_bits(), p.x[k].y.to_bits()), (q.x.x.to_bits(), q.x.y.to_bits()));
        assert_eq!(p.radius_m[k].to_bits(), q.radius_m.to_bits());
    }
    assert!(p.next_id() > *p.id.iter().max().unwrap(), "new ids continue above the specimen's");
    let src = scene.source_specimen.clone().unwrap();
    assert_eq!(src.sha256, saved.sha256);

    // The later run's log names the specimen it started from.
    let scene_file = dir.join("later.toml");
    std::fs::write(&scene_file, &later).unwrap();
    let out = dir.join("later");
    let (ok, _, stderr) =
        run(env!("CARGO_BIN_EXE_simulate"), &[scene_file.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{stderr}");
    let ins = crushdem::io::replay::inspect(&out.join("run.mcap")).unwrap();
    let record =
        ins.metadata[crushdem::io::format::META_RUN].get("specimen_source").expect("specimen_source in crushdem.run");
    assert!(record.contains(&saved.sha256), "{record}");
}

#[test]
fn a_damaged_or_foreign_specimen_file_is_a_clear_error() {
    let dir = scratch("specimen-bad-file");
    let junk = dir.join("junk.parquet");
    std::fs::write(&junk, b"PAR1 not really").unwrap();
    let text = |path: &Path| {
        format!(
            "format_version = 1\n[materials.grain]\ndensity_kg_m3 = 1900.0\nnormal_stiffness_n_m = 1e7\n\
             tangential_stiffness_n_m = 1e6\nfriction = 0.5\ndamping = {{ model = \"ratio\", normal = 0.1, tangential = 0.1 }}\n\
             [particles]\nspecimen = \"{}\"\n[[stages]]\nname = \"s\"\nmax_steps = 1\n",
            path.display()
        )
    };
    for path in [junk.clone(), dir.join("missing.parquet")] {
        let e = Scene::from_str(&text(&path), "later.toml", None, &[]).unwrap_err().to_string();
        assert!(e.contains("particles.specimen") && e.contains("expected a specimen file"), "{e}");
    }
}

#[test]
fn a_cut_or_corrupted_specimen_file_is_an_error_not_a_panic() {
    let dir = scratch("specimen-damaged");
    let f = fixture("specimen_small.toml");
    let (ok, _, stderr) =
        run(env!("CARGO_BIN_EXE_simulate"), &[f.to_str().unwrap(), "-o", dir.to_str().unwrap(), "--quiet", "--force"]);
    assert!(ok, "{stderr}");
    let good = std::fs::read(dir.join(crushdem::io::specimen_file::SPECIMEN_FILE)).unwrap();
    let path = dir.join("damaged.parquet");
    let mut rng = Rng::new(77);
    for k in 0..200 {
        let mut bytes = good.clone();
        if k % 2 == 0 {
            bytes.truncate((rng.uniform() * good.len() as f64) as usize);
        } else {
            for _ in 0..4 {
                let at = (rng.uniform() * good.len() as f64) as usize;
                bytes[at] ^= 1 << (rng.next_u64() % 8);
            }
        }
        std::fs::write(&path, &bytes).unwrap();
        // A cut file has no footer: always an error. A flipped bit is an error or (in a value) a
        // specimen that passes validation. Never a panic.
        let r = crushdem::io::specimen_file::read(&path);
        if k % 2 == 0 {
            assert!(r.is_err(), "a file cut to {} of {} bytes was read", bytes.len(), good.len());
        }
    }
}

#[test]
fn an_unreachable_void_ratio_names_the_key() {
    let dir = scratch("specimen-unreachable");
    let f = fixture("specimen_small.toml");
    let (ok, _, stderr) = run(
        env!("CARGO_BIN_EXE_simulate"),
        &[f.to_str().unwrap(), "-o", dir.to_str().unwrap(), "--quiet", "--force", "--set", "specimen.void_ratio=0.05"],
    );
    assert!(!ok);
    assert!(stderr.contains("specimen.void_ratio = 0.05"), "{stderr}");
    assert!(!dir.join(crushdem::io::specimen_file::SPECIMEN_FILE).exists(), "no specimen is saved");
}
