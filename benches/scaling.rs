//! Two threads against one, measured in one run: the same packing stepped on a one-thread and a
//! two-thread pool in alternating blocks of steps, so both see the same minutes of a noisy
//! machine. Prints each thread count's median particle-steps per second and the median of the
//! blocks' ratios with their quartiles, at N = 2 000, 20 000 and 200 000.
//!
//! Criterion's `step/N` measures one thread count per process run; two runs minutes apart on a
//! shared machine differ by more than the effect a change to the parallel loops has, so their
//! ratio moves by ±10 %. Here both worlds start from one state and stay bit-identical (the same
//! rebuilds at the same steps), so each pair of blocks does the same work.
//!
//! `cargo bench --bench scaling` (`SCALING_REPS` pairs of blocks, default 20; `SCALING_THREADS`
//! the second pool's size, default 2).

mod common;

use std::time::Instant;

use common::packing;

/// Steps per block: ≈ 0.3 s of one thread. Shorter blocks see more nearly the load their pair
/// sees, but 100-step blocks at 20 000 discs gave two threads ≈ 7 % less than whole-process runs
/// minutes apart (5.07 against 5.48e7): the likely cause is the second core, idle through each
/// one-thread block, being slow to come back.
fn block_steps(n: usize) -> u64 {
    (1e7 / n as f64).round().max(10.0) as u64
}

fn quartiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (at(0.25), at(0.75))
}

fn main() {
    let env = |k: &str, d: usize| std::env::var(k).ok().and_then(|s| s.parse().ok()).unwrap_or(d);
    let reps = env("SCALING_REPS", 20).max(1);
    let threads = env("SCALING_THREADS", 2).max(2);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool");
    let many = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool");
    let cores = std::thread::available_parallelism().map_or(0, |c| c.get());
    println!("scaling: 1 thread against {threads}, {reps} pairs of blocks, {cores} cores available");
    for n in [2_000usize, 20_000, 200_000] {
        let mut w1 = one.install(|| packing(n));
        let mut w2 = w1.clone();
        let steps = block_steps(n);
        let block = |pool: &rayon::ThreadPool, w: &mut crushdem::engine::world::World| {
            pool.install(|| {
                let t = Instant::now();
                for _ in 0..steps {
                    crushdem::engine::stepper::step(w).expect("the bench packing steps");
                }
                (n as f64 * steps as f64) / t.elapsed().as_secs_f64()
            })
        };
        // One block each first: the teams start and the caches fill.
        block(&one, &mut w1);
        block(&many, &mut w2);
        let (mut r1, mut r2, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..reps {
            // Alternate which goes first, so neither always follows the other's cache state.
            let (a, b) = if k % 2 == 0 {
                let a = block(&one, &mut w1);
                (a, block(&many, &mut w2))
            } else {
                let b = block(&many, &mut w2);
                (block(&one, &mut w1), b)
            };
            r1.push(a);
            r2.push(b);
            ratio.push(b / a);
        }
        assert!(
            w1.particles.x == w2.particles.x && w1.particles.v == w2.particles.v,
            "the two worlds diverged: the thread count changed a result"
        );
        let (q1, q3) = quartiles(ratio.clone());
        println!(
            "scaling/{n}: {steps} steps a block; 1 thread {:.3e}, {threads} threads {:.3e} particle-steps/s (medians); \
             ratio median {:.3} (quartiles {q1:.3}–{q3:.3}), {} rebuilds",
            common::median(r1),
            common::median(r2),
            common::median(ratio),
            w1.verlet.rebuilds
        );
    }
}
