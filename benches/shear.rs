//! End to end: the small shear scene (`examples/shear_small.toml`: ≈ 320 discs, consolidation to
//! 200 kPa, shear to γ = 5 %), from the loaded scene to the last step, no log, under each dashpot
//! scheme — medians over `CRUSHDEM_BENCH_REPEATS` runs (default 5). The specimen is prepared once.
//!
//!     cargo bench --bench shear

#[allow(dead_code)] // only the median
mod common;

use std::path::Path;
use std::time::Instant;

use crushdem::engine::sink::NullSink;
use crushdem::io::scene::Scene;

fn main() {
    if std::env::args().skip(1).any(|a| !a.starts_with("--") && !"shear".contains(a.as_str())) {
        return;
    }
    let repeats: usize = std::env::var("CRUSHDEM_BENCH_REPEATS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let spec = Scene::from_file(&examples.join("shear_small_specimen.toml"), &[]).expect("specimen scene");
    let mut w = spec.world;
    let t = Instant::now();
    crushdem::engine::stages::run(&mut w, &spec.stages, &mut NullSink).expect("specimen");
    let prep_s = t.elapsed().as_secs_f64();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-shear");
    std::fs::create_dir_all(&dir).expect("target/bench-shear");
    let file = dir.join("specimen.parquet");
    let provenance = serde_json::json!({ "spec": spec.specimen.unwrap().spec.describe() });
    crushdem::io::specimen_file::write(&file, &w, &provenance).expect("write specimen");
    println!("specimen: {} discs in {prep_s:.2} s ({} threads)", w.particles.len(), rayon::current_num_threads());

    let mut medians = Vec::new();
    for dashpot in ["explicit", "semi_implicit"] {
        let o = [format!("particles.specimen = \"{}\"", file.display()), format!("time_step.dashpot = \"{dashpot}\"")];
        let scene = Scene::from_file(&examples.join("shear_small.toml"), &o).expect("shear scene");
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..repeats.max(1) {
            let mut w = scene.world.clone();
            let t = Instant::now();
            crushdem::engine::stages::run(&mut w, &scene.stages, &mut NullSink).expect("the small shear runs");
            times.push(t.elapsed().as_secs_f64());
            last = Some(w);
        }
        let w = last.unwrap();
        let s = crushdem::lab::shear::measure(&w, scene.shear_box.as_ref().expect("a shear box"));
        let m = common::median(times.clone());
        println!(
            "shear_small, {dashpot}: median {m:.3} s over {} runs (min {:.3}, max {:.3}); {} steps, Δt {:.3e} s, \
             {:.3e} particle-steps/s; γ = {:.4}, τ/σ_y = {:.3}",
            times.len(),
            times.iter().cloned().fold(f64::INFINITY, f64::min),
            times.iter().cloned().fold(0.0, f64::max),
            w.step,
            w.dt_s,
            w.particles.len() as f64 * w.step as f64 / m,
            s.shear_strain.unwrap_or(0.0),
            s.shear_stress_top_pa / s.vertical_stress_pa
        );
        medians.push(m);
    }
    println!("explicit / semi-implicit wall time: {:.1}×", medians[0] / medians[1]);
}
