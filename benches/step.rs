//! One engine step on dense polydisperse packings (friction, rotation, tangential history),
//! reported as particle-steps per second (criterion's element throughput).
//!
//! `cargo bench --bench step` — add `-- --threads` style filtering with criterion's own
//! arguments; set RAYON_NUM_THREADS=1 for the one-core figure.

mod common;

use common::packing;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    g.sample_size(20);
    for n in [2_000usize, 20_000] {
        let mut w = packing(n);
        let active = w.contacts.record.iter().filter(|r| r.active).count();
        eprintln!(
            "N = {n}: {active} active contacts ({:.2} per disc), Δt = {:.3e} s",
            active as f64 / n as f64,
            w.dt_s
        );
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| crushdem::stepper::step(&mut w).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
