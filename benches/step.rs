//! The engine's hot paths on dense polydisperse packings (friction, rotation, tangential
//! history), as particle-steps per second (criterion's element throughput):
//!
//! - `step/N` — one whole step (kick, drift, walls, forces, guard) at N = 2 000, 20 000, 200 000,
//!   and `step/scalar_loop/20000` with the pair loop one pair at a time instead of several
//!   (`engine::simd`: eight with AVX-512F, four with AVX2, two with NEON);
//! - `rebuild/20000` — a neighbour-list rebuild (grid, pairs, history carried over, CSR);
//! - `breakage_check/20000` — one pass of the breakage criterion over every disc;
//! - `skip/…` at 20 000, all at one Δt — what a scene that does not need some work saves:
//!   rotation (frictionless, nothing spinning), the semi-implicit gather (explicit dashpots), the
//!   breakage check (no `[breakage]`; the study checks every step).
//!
//! `cargo bench --bench step`; `RAYON_NUM_THREADS=1 cargo bench --bench step` for one core.

mod common;

use common::{packing, packing_with, pool, Packing};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use crushdem::engine::integrate::Dashpot;

fn report(label: &str, w: &crushdem::engine::world::World) {
    let n = w.particles.len();
    let active = w.contacts.record.iter().filter(|r| r.active).count();
    eprintln!(
        "{label}: N = {n}, {active} active contacts ({:.2} per disc), {} candidate pairs, Δt = {:.3e} s, {} threads",
        active as f64 / n as f64,
        w.contacts.pair_count(),
        w.dt_s,
        rayon::current_num_threads()
    );
}

fn step(c: &mut Criterion) {
    pool();
    let mut g = c.benchmark_group("step");
    g.sample_size(20);
    for n in [2_000usize, 20_000, 200_000] {
        let mut w = packing(n);
        report("step", &w);
        g.throughput(Throughput::Elements(n as u64));
        if n >= 200_000 {
            g.sample_size(10);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| crushdem::engine::stepper::step(&mut w).unwrap())
        });
    }
    // The same packing one pair at a time: what the pair loop's lanes save (none where the
    // processor runs no form of them, or `CRUSHDEM_SIMD=scalar`: both then run the scalar loop).
    let n = 20_000;
    let mut w = packing(n);
    w.contacts.scalar_loop = true;
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_with_input(BenchmarkId::new("scalar_loop", n), &n, |b, _| {
        b.iter(|| crushdem::engine::stepper::step(&mut w).unwrap())
    });
    g.finish();
}

fn rebuild_and_check(c: &mut Criterion) {
    pool();
    let n = 20_000;
    let w = packing(n);
    let mut g = c.benchmark_group("rebuild");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    let mut store = w.contacts.clone();
    g.bench_function(BenchmarkId::from_parameter(n), |b| {
        b.iter(|| store.rebuild(&w.particles, &w.walls, w.verlet.skin_m))
    });
    g.finish();

    // Every disc a candidate by size (d_min 0), so the check reads every disc's contacts.
    let settings = crushdem::engine::criterion::BreakageSettings {
        d_min_break_m: 0.0,
        ..crushdem::engine::criterion::BreakageSettings::study(1)
    };
    let mut g = c.benchmark_group("breakage_check");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(BenchmarkId::from_parameter(n), |b| b.iter(|| crushdem::engine::breakage::find(&w, &settings)));
    g.finish();
}

fn skip(c: &mut Criterion) {
    pool();
    let n = 20_000;
    let mut g = c.benchmark_group("skip");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    let base = packing(n);
    // One Δt for every case (the explicit one), so only the work per step differs.
    let dt = Some(base.dt_s);
    let cases: [(&str, Packing, bool); 4] = [
        ("baseline: explicit dashpots, friction", Packing { fixed_dt_s: dt, ..Packing::default() }, false),
        (
            "frictionless, nothing spinning: no rotation work",
            Packing { friction: false, fixed_dt_s: dt, ..Packing::default() },
            false,
        ),
        (
            "semi-implicit dashpots: the self-damping gather and 3x3 solves",
            Packing { dashpot: Dashpot::SemiImplicit, fixed_dt_s: dt, ..Packing::default() },
            false,
        ),
        (
            "with the breakage check every step (the study's interval)",
            Packing { fixed_dt_s: dt, ..Packing::default() },
            true,
        ),
    ];
    let settings = crushdem::engine::criterion::BreakageSettings::study(1);
    for (name, spec, check) in cases {
        let mut w = packing_with(n, &spec);
        report(name, &w);
        let (steps0, rebuilds0) = (w.step, w.verlet.rebuilds);
        g.bench_function(name, |b| {
            b.iter(|| {
                crushdem::engine::stepper::step(&mut w).unwrap();
                if check {
                    criterion::black_box(crushdem::engine::breakage::find(&w, &settings));
                }
            })
        });
        // A case whose discs move more rebuilds more often, and a packing that rearranges (the
        // frictionless one packs denser) has more pairs to evaluate: say so next to its figure.
        let per_1000 = 1000.0 * (w.verlet.rebuilds - rebuilds0) as f64 / (w.step - steps0).max(1) as f64;
        let active = w.contacts.record.iter().filter(|r| r.active).count();
        eprintln!(
            "{name}: {per_1000:.1} neighbour rebuilds per 1000 steps while measured; at the end {:.2} candidate \
             pairs and {:.2} contacts per disc",
            w.contacts.pair_count() as f64 / n as f64,
            active as f64 / n as f64
        );
    }
    g.finish();
}

criterion_group!(benches, step, rebuild_and_check, skip);
criterion_main!(benches);
