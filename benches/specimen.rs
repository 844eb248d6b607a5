//! The study's specimen (examples/specimen.toml, ≈ 1 600 discs, D 2.5–60 mm, e₀ = 0.20):
//! wall time of drawing + placing, and of the whole preparation, medians over
//! `CRUSHDEM_BENCH_REPEATS` runs (default 3; a preparation takes seconds, too long for
//! criterion's ten samples).
//!
//!     cargo bench --bench specimen

#[allow(dead_code)] // only the median
mod common;

use std::path::Path;
use std::time::Instant;

use crushdem::engine::sink::NullSink;
use crushdem::io::scene::Scene;

fn main() {
    // `cargo bench` passes `--bench`; a filter argument that is not ours means "not me".
    if std::env::args().skip(1).any(|a| !a.starts_with("--") && !"specimen".contains(a.as_str())) {
        return;
    }
    let repeats: usize = std::env::var("CRUSHDEM_BENCH_REPEATS").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/specimen.toml");
    let (mut layout_s, mut prep_s) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let mut scene = Scene::from_file(&path, &[]).expect("the example loads");
        layout_s.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut NullSink).expect("the preparation runs");
        prep_s.push(t.elapsed().as_secs_f64());
        last = Some(scene);
    }
    let scene = last.expect("one run");
    let w = &scene.world;
    let (l, p) = (common::median(layout_s), common::median(prep_s));
    println!("specimen/layout       {:>9.3} s  (draw + place {} discs, median of {repeats})", l, w.particles.len());
    println!(
        "specimen/preparation  {:>9.3} s  ({} steps, {:.3e} particle-steps/s, {} threads; {:.2} of the 60 s budget)",
        p,
        w.step,
        w.step as f64 * w.particles.len() as f64 / p,
        rayon::current_num_threads(),
        (l + p) / 60.0
    );
}
