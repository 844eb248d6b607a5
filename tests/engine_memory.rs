//! The engine's memory per particle: a dense frictional packing of 20 000 discs (≈ 2 contacts
//! each, tangential history, the semi-implicit dashpot's per-particle matrices) must hold at most
//! 1 KiB of heap per particle, live between steps and at the peak of a neighbour rebuild (which
//! carries every contact's history over). A counting allocator measures it.

mod common;

#[path = "common/counting.rs"]
mod counting;

use std::sync::atomic::Ordering;

use counting::{NOW, PEAK};

use crushdem::engine::math::{Rng, Vec2};

#[test]
fn the_engine_holds_under_one_kibibyte_per_particle() {
    let before = NOW.load(Ordering::Relaxed);
    let law = common::study_law();
    let mut w = common::world(law);
    let (n_side, s) = (142usize, 0.0026);
    let mut rng = Rng::new(3);
    for k in 0..n_side * n_side {
        let (i, j) = (k % n_side, k / n_side);
        let x = Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s);
        common::disc(&mut w, x, rng.range(1.25e-3, 1.45e-3), Vec2::ZERO, rng.range(-1.0, 1.0));
    }
    let l = n_side as f64 * s;
    let c = [Vec2::new(0.0, 0.0), Vec2::new(l, 0.0), Vec2::new(l, l), Vec2::new(0.0, l)];
    common::fixed_wall(&mut w, "box", &[(c[0], c[1]), (c[1], c[2]), (c[2], c[3]), (c[3], c[0])]);
    w.verlet.skin_m = 0.3e-3;
    let mut st = common::stage("press", 1.0);
    st.max_steps = Some(200);
    crushdem::engine::stages::run(&mut w, std::slice::from_ref(&st), &mut crushdem::engine::sink::NullSink).unwrap();
    // A rebuild with every contact's history in flight, then steps again.
    PEAK.store(NOW.load(Ordering::Relaxed), Ordering::Relaxed);
    w.verlet.invalidate();
    for _ in 0..20 {
        crushdem::engine::stepper::step(&mut w).unwrap();
    }
    let n = w.particles.len();
    let active = w.contacts.record.iter().filter(|r| r.active).count();
    assert!(active as f64 > 1.5 * n as f64, "a dense packing: {active} contacts for {n} discs");
    let live = (NOW.load(Ordering::Relaxed) - before) as f64 / n as f64;
    let peak = (PEAK.load(Ordering::Relaxed) - before) as f64 / n as f64;
    eprintln!("{n} discs, {active} contacts: {live:.0} B/particle live, {peak:.0} B/particle at a rebuild's peak");
    assert!(live <= 1024.0, "{live:.0} B per particle between steps");
    assert!(peak <= 1024.0, "{peak:.0} B per particle at a rebuild's peak");
}
