//! The peers' throughput case (`common::peers`: settled discs of 2.5–10 mm, the study's law with
//! a constant dashpot η_n = 696.35 N·s/m, η_s = 0, Δt = 3e-6 s) stepped by every form of the pair
//! loop this processor runs (`engine::simd`), under explicit and semi-implicit dashpots:
//! particle-steps per second of the steps' loop; each series' ratio to the first form's, to the
//! first thread count's, and its cost per particle-step against the first dashpot's (the
//! semi-implicit step's against the explicit one's). Every (dashpot, thread count, form) series
//! is alternated round by round on copies of one settled bed; medians over the rounds.
//!
//! `RAYON_NUM_THREADS=1 cargo bench --bench peers -- [--sizes 2000,20000] [--steps 4000]
//! [--rounds 3] [--dashpot explicit|semi_implicit|both] [--forms scalar,avx2] [--settle 3000]
//! [--threads 1,2] [--eta-s 0]` (the defaults; `--forms` takes the names `CRUSHDEM_SIMD` takes,
//! the default every form this processor runs; `--settle`: the steps under gravity before
//! timing; `--threads`: thread counts, each on a pool of its own — by default the pool's,
//! `RAYON_NUM_THREADS`; `--eta-s`: a tangential dashpot in N·s/m, the study's 1.6e3 instead of
//! the peers' 0). The bench binary run by itself with `--settle 300 --steps 100 --rounds 1` is
//! the short run a profiler takes (`valgrind --tool=callgrind --toggle-collect=peers::timed`).

mod common;

use std::time::Instant;

use crushdem::engine::integrate::Dashpot;
use crushdem::engine::simd::{self, Path};

/// Seconds `steps` steps take (a function of its own: a profiler collects in it alone, e.g.
/// `valgrind --tool=callgrind --toggle-collect=peers::timed`).
#[inline(never)]
fn timed(w: &mut crushdem::engine::world::World, steps: u64) -> f64 {
    let t = Instant::now();
    for _ in 0..steps {
        crushdem::engine::stepper::step(w).expect("step");
    }
    t.elapsed().as_secs_f64()
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter().position(|a| a == name).and_then(|k| args.get(k + 1)).cloned()
}

fn main() {
    common::pool();
    let args: Vec<String> = std::env::args().collect();
    let sizes: Vec<usize> = arg(&args, "--sizes")
        .unwrap_or_else(|| "2000,20000".into())
        .split(',')
        .map(|s| s.trim().parse().expect("--sizes: numbers"))
        .collect();
    let steps: u64 = arg(&args, "--steps").map_or(4000, |s| s.parse().expect("--steps: a number"));
    let rounds: usize = arg(&args, "--rounds").map_or(3, |s| s.parse().expect("--rounds: a number")).max(1);
    let settle: u64 = arg(&args, "--settle").map_or(3000, |s| s.parse().expect("--settle: a number"));
    let eta_s: f64 = arg(&args, "--eta-s").map_or(0.0, |s| s.parse().expect("--eta-s: a number (N·s/m)"));
    let dashpots = match arg(&args, "--dashpot").as_deref() {
        None | Some("both") => vec![Dashpot::Explicit, Dashpot::SemiImplicit],
        Some("explicit") => vec![Dashpot::Explicit],
        Some("semi_implicit") => vec![Dashpot::SemiImplicit],
        Some(other) => panic!("--dashpot {other}: explicit, semi_implicit or both"),
    };
    let forms: Vec<Path> = match arg(&args, "--forms") {
        Some(list) => list
            .split(',')
            .map(|name| {
                Path::ALL.into_iter().find(|p| p.name() == name.trim()).expect("--forms: scalar, avx2, avx512, neon")
            })
            .filter(|p| p.runs_here())
            .collect(),
        None => Path::ALL.into_iter().filter(|p| p.runs_here()).collect(),
    };
    let threads: Vec<usize> = arg(&args, "--threads").map_or_else(
        || vec![rayon::current_num_threads()],
        |list| list.split(',').map(|t| t.trim().parse().expect("--threads: numbers")).collect(),
    );
    let pools: Vec<rayon::ThreadPool> =
        threads.iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("a pool")).collect();
    println!("{}", common::machine());
    println!("{steps} steps, {rounds} rounds, threads {threads:?}, tangential dashpot {eta_s} N·s/m");
    for &n in &sizes {
        let settled = common::peers_with(n, settle, eta_s);
        let active = settled.contacts.record.iter().filter(|r| r.active).count();
        println!(
            "\n{n} discs: {} candidate pairs, {active} contacts ({:.2} per disc), Δt {:.1e} s",
            settled.contacts.pair_count(),
            active as f64 / n as f64,
            settled.dt_s
        );
        // One series per (dashpot, thread count, form), alternated round by round.
        let mut series: Vec<(Dashpot, usize, Path)> = Vec::new();
        for &d in &dashpots {
            for t in 0..threads.len() {
                series.extend(forms.iter().map(|&f| (d, t, f)));
            }
        }
        let mut rates: Vec<Vec<f64>> = vec![Vec::new(); series.len()];
        for _ in 0..rounds {
            for (k, &(dashpot, t, form)) in series.iter().enumerate() {
                simd::set_path(form).expect("a form this processor runs");
                let mut w = settled.clone();
                w.time_step.dashpot = dashpot;
                let rate = pools[t].install(|| {
                    // One warm-up step, then the timed steps.
                    crushdem::engine::stepper::step(&mut w).expect("step");
                    n as f64 * steps as f64 / timed(&mut w, steps)
                });
                rates[k].push(rate);
            }
        }
        let medians: Vec<f64> = rates.iter().map(|r| common::median(r.clone())).collect();
        let per_dashpot = threads.len() * forms.len();
        for (k, &(dashpot, t, form)) in series.iter().enumerate() {
            let each: Vec<String> = rates[k].iter().map(|r| format!("{r:.3e}")).collect();
            // Against the first form on the same threads, the same form on the first count,
            // and (its cost per particle-step) the first dashpot's on the same threads and form.
            let (d, within) = (k / per_dashpot, k % per_dashpot);
            let first_form = medians[d * per_dashpot + t * forms.len()];
            let first_count = medians[d * per_dashpot + within % forms.len()];
            let first_dashpot = medians[within];
            println!(
                "  {:<13} {:>6} {:>2} threads: {:.3e} particle-steps/s (rounds {}), {:.2}× {}, {:.2}× {} threads, cost {:.2}× {}",
                dashpot.name(),
                form.name(),
                threads[t],
                medians[k],
                each.join(" "),
                medians[k] / first_form,
                forms[0],
                medians[k] / first_count,
                threads[0],
                first_dashpot / medians[k],
                dashpots[0].name(),
            );
        }
    }
}
