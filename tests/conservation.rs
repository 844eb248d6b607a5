//! Energy balance, thread-count determinism, and particle insert/remove consistency.

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::math::{Rng, Vec2};
use crushdem::engine::measure::energy_balance;
use crushdem::engine::particles::NewParticle;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stages::run;
use crushdem::engine::world::World;

/// Polydisperse discs dropped into a box under gravity, with the study's contact law.
fn deposition(nx: usize, ny: usize, seed: u64, r_min: f64, r_max: f64) -> World {
    let mut w = world(study_law());
    w.gravity_m_s2 = Vec2::new(0.0, -9.81);
    let s = 0.01;
    let mut rng = Rng::new(seed);
    for j in 0..ny {
        for i in 0..nx {
            let jitter = Vec2::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)) * (0.05 * s);
            let v = Vec2::new(rng.range(-0.1, 0.1), 0.0);
            w.add_particle(NewParticle {
                v,
                omega: rng.range(-5.0, 5.0),
                ..NewParticle::at(
                    Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s) + jitter,
                    rng.range(r_min, r_max) * s,
                )
            });
        }
    }
    let (wx, wy) = (nx as f64 * s, 2.0 * ny as f64 * s);
    fixed_wall(
        &mut w,
        "box",
        &[
            (Vec2::new(0.0, 0.0), Vec2::new(wx, 0.0)),
            (Vec2::new(0.0, 0.0), Vec2::new(0.0, wy)),
            (Vec2::new(wx, 0.0), Vec2::new(wx, wy)),
        ],
    );
    w
}

#[test]
fn damped_deposition_energy_balance_converges_at_second_order() {
    // Kinetic + stored + dissipated = initial + work of gravity and walls. Every dashpot's and
    // the tangential force's work is booked with mid-step rates, the semi-implicit correction with
    // the mid-step velocity: the residual is second order in Δt. So halving Δt must divide it by
    // about four (at least three here), and at half the default factor it is under 0.5 % (the
    // semi-implicit Δt is ≈ 12× the explicit one at equal factor, hence its larger residual).
    for dashpot in [crushdem::engine::integrate::Dashpot::Explicit, crushdem::engine::integrate::Dashpot::SemiImplicit]
    {
        let err = |factor: f64| {
            let mut w = deposition(15, 10, 5, 0.25, 0.45);
            w.time_step.dashpot = dashpot;
            w.time_step.safety_factor = factor;
            run(&mut w, &[stage("deposit", 0.3)], &mut NullSink).unwrap();
            assert!(w.energy.dissipated_tangential_j > 0.01 * w.energy.dissipated_normal_j, "friction must take part");
            assert!(w.energy.gravity_work_j > 0.0);
            let (have, put_in) = energy_balance(&w);
            (have - put_in) / put_in
        };
        let (coarse, fine) = (err(0.7), err(0.35));
        assert!(fine.abs() < 5e-3, "{dashpot:?}: energy balance error {fine:e} at factor 0.35");
        assert!(fine.abs() * 3.0 <= coarse.abs(), "{dashpot:?}: error {coarse:e} → {fine:e} when Δt halves");
    }
}

fn bits(w: &World) -> Vec<u64> {
    let p = &w.particles;
    let mut out = Vec::new();
    for k in 0..p.len() {
        out.extend([
            p.id[k],
            p.x[k].x.to_bits(),
            p.x[k].y.to_bits(),
            p.v[k].x.to_bits(),
            p.v[k].y.to_bits(),
            p.omega[k].to_bits(),
        ]);
        out.extend([p.force[k].x.to_bits(), p.force[k].y.to_bits(), p.torque[k].to_bits()]);
    }
    out.extend(w.contacts.spring_n.iter().map(|s| s.to_bits()));
    out.extend([
        w.energy.dissipated_normal_j.to_bits(),
        w.energy.dissipated_tangential_j.to_bits(),
        w.energy.kinetic_j.to_bits(),
    ]);
    out
}

#[test]
fn state_is_bit_identical_for_one_and_two_threads() {
    // Enough discs and pairs to span several parallel chunks: under explicit dashpots several
    // threads then cut the pairs into segments, and the discs near a cut are gathered; a
    // segment's chunks far from its cuts take the path without owner bits (both are checked to
    // have run). The pair loop one pair at a time (`scalar_loop`) gives the bits of its
    // several-lane form where the processor runs one (AVX2, AVX-512F, NEON: the one
    // `CRUSHDEM_SIMD` picks); elsewhere both are the scalar loop and only the thread counts are
    // compared here (the lanes' own test then reports itself ignored). The semi-implicit kick
    // runs `CRUSHDEM_SIMD`'s form in both; its own unit test compares its lanes with one
    // particle at a time.
    let go = |threads: usize,
              dashpot: crushdem::engine::integrate::Dashpot,
              scalar_loop: bool,
              (nx, steps): (usize, u64)| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            // A jammed box: discs start overlapping their neighbours, so thousands of
            // frictional contacts stay closed through the run.
            let mut w = deposition(nx, 40, 9, 0.5, 0.56);
            w.contacts.scalar_loop = scalar_loop;
            w.time_step.dashpot = dashpot;
            w.gravity_m_s2 = Vec2::new(0.0, -9.81);
            let g = w.walls.segments[0].group;
            w.walls.segments.push(crushdem::engine::boundary::Segment {
                a: Vec2::new(0.0, 0.4),
                b: Vec2::new(0.6, 0.4),
                group: g,
            });
            let mut st = stage("deposit", 1.0);
            st.max_steps = Some(steps);
            run(&mut w, &[st], &mut NullSink).unwrap();
            assert!(w.contacts.pair_count() > 2 * crushdem::engine::team::CHUNK, "{} pairs", w.contacts.pair_count());
            if nx > 60 && threads > 1 {
                let whole = &w.contacts.segments().whole;
                assert!(whole.contains(&true) && whole.contains(&false), "chunks whole: {whole:?}");
            }
            bits(&w)
        })
    };
    // Both schemes long enough for many rebuilds; the explicit one again on a box twice as
    // wide, whose segments span several chunks, for fewer steps.
    let explicit = crushdem::engine::integrate::Dashpot::Explicit;
    let cases = [
        (explicit, (60, 3000)),
        (crushdem::engine::integrate::Dashpot::SemiImplicit, (60, 3000)),
        (explicit, (120, 600)),
    ];
    for (dashpot, size) in cases {
        let one = go(1, dashpot, true, size);
        for threads in [1, 2, 3] {
            assert!(
                one == go(threads, dashpot, false, size),
                "scalar loop on 1 thread, lanes on {threads} diverged ({dashpot:?}, {size:?})"
            );
        }
    }
}

#[test]
fn removal_keeps_contacts_and_history_consistent() {
    let mut w = deposition(8, 6, 2, 0.25, 0.45);
    run(&mut w, &[stage("deposit", 0.25)], &mut NullSink).unwrap();
    // Remember every sticking contact's history by ids.
    let before: Vec<((u64, u64), f64)> =
        w.contacts.ids.iter().zip(&w.contacts.spring_n).filter(|(_, &s)| s != 0.0).map(|(k, &s)| (*k, s)).collect();
    assert!(before.len() > 5);
    let victim = w.contacts.ids[w.contacts.spring_n.iter().position(|&s| s != 0.0).unwrap()].0;
    let n = w.particles.len();
    let idx = w.particles.index_of(victim).unwrap();
    w.remove_particle(idx);
    crushdem::engine::stepper::ensure_forces(&mut w).unwrap();
    assert_eq!(w.particles.len(), n - 1);
    assert!(w.particles.index_of(victim).is_none());
    // No contact refers to the removed id, every index is in range and matches its ids.
    for (k, &(a, b)) in w.contacts.ids.iter().enumerate() {
        assert!(a != victim && b != victim);
        assert_eq!(w.particles.id[w.contacts.i()[k] as usize], a);
        assert_eq!(w.particles.id[w.contacts.j()[k] as usize], b);
        assert!(a < b, "pairs are oriented by id");
    }
    // Surviving contacts kept their tangential history across the rebuild.
    let kept = |w: &crushdem::engine::world::World, before: Vec<((u64, u64), f64)>| {
        for ((a, b), s) in before.into_iter().filter(|((a, b), _)| *a != victim && *b != victim) {
            let k = w.contacts.ids.iter().position(|&key| key == (a, b)).expect("contact survived");
            assert_eq!(w.contacts.spring_n[k], s, "history of ({a}, {b})");
        }
    };
    kept(&w, before);
    // The disc moved into the gap has the largest id: the list is no longer in id order, and
    // the next rebuild finds the history by id pair all the same.
    assert!(!w.contacts.ids.is_sorted(), "the moved disc's pairs are out of id order");
    let before: Vec<((u64, u64), f64)> =
        w.contacts.ids.iter().zip(&w.contacts.spring_n).filter(|(_, &s)| s != 0.0).map(|(k, &s)| (*k, s)).collect();
    w.verlet.invalidate();
    w.forces_current = false;
    crushdem::engine::stepper::ensure_forces(&mut w).unwrap();
    kept(&w, before);
    // New ids are never reused.
    let id = w.add_particle(NewParticle::at(Vec2::new(0.04, 0.2), 0.003));
    assert!(id > victim && id >= n as u64);
}

#[test]
fn a_rebuild_carries_every_contacts_history_on_any_team() {
    // Enough pairs for several blocks of the history merge; the list in id order, and out of
    // it after a removal (then the history is found through a sorted index).
    let mut w = deposition(100, 60, 3, 0.5, 0.56);
    let mut st = stage("deposit", 1.0);
    st.max_steps = Some(200);
    run(&mut w, &[st], &mut NullSink).unwrap();
    assert!(w.contacts.pair_count() > 2 * 4096, "{} pairs", w.contacts.pair_count());
    let rebuild = |w: &mut World| {
        let skin = w.verlet.skin_m;
        w.contacts.rebuild(&w.particles, &w.walls, skin);
    };
    // The last row's discs move into the gaps: the discs below them now have pairs out of id order.
    let mut moved = w.clone();
    for k in 0..10 {
        moved.remove_particle(10 * k + 10);
    }
    rebuild(&mut moved);
    assert!(!moved.contacts.ids.is_sorted(), "the discs moved into the gaps break the id order");
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            for w in [&w, &moved] {
                let c = &w.contacts;
                let before: std::collections::HashMap<(u64, u64), String> = (0..c.pair_count())
                    .filter(|&k| c.record[k].active)
                    .map(|k| (c.ids[k], format!("{:?} {:?}", c.spring_n[k], c.record[k])))
                    .collect();
                assert!(before.len() > 4096);
                let mut after = w.clone();
                rebuild(&mut after);
                let c = &after.contacts;
                let mut carried = 0;
                for k in 0..c.pair_count() {
                    let (a, b) = c.ids[k];
                    assert_eq!((after.particles.id[c.i()[k] as usize], after.particles.id[c.j()[k] as usize]), (a, b));
                    let got = format!("{:?} {:?}", c.spring_n[k], c.record[k]);
                    match before.get(&(a, b)) {
                        Some(was) => {
                            assert_eq!(&got, was, "history of ({a}, {b}) on {threads} threads");
                            carried += 1;
                        }
                        None => assert_eq!(
                            got,
                            format!("{:?} {:?}", 0.0, crushdem::engine::contacts::PairRecord::default())
                        ),
                    }
                }
                // Nothing moved: every contact is still a candidate and kept its history.
                assert_eq!(carried, before.len(), "{threads} threads");
            }
        });
    }
}

#[test]
fn wall_candidates_match_brute_force() {
    let w = deposition(20, 10, 4, 0.25, 0.45);
    let mut got = Vec::new();
    crushdem::engine::neighbor::wall_candidates(&w.particles.x, &w.particles.radius_m, &w.walls, 0.002, &mut got);
    let mut want = Vec::new();
    for k in 0..w.particles.len() {
        for (s, seg) in w.walls.segments.iter().enumerate() {
            if crushdem::engine::geometry::segment_distance(w.particles.x[k], seg.a, seg.b)
                < w.particles.radius_m[k] + 0.002
            {
                want.push((k as u32, s as u32));
            }
        }
    }
    assert!(!want.is_empty());
    assert_eq!(got, want);
}

#[test]
fn radius_growth_books_its_work_and_the_mass_follows_the_radius() {
    // A frictionless, undamped disc between two fixed walls it just touches grows by 1 %. By
    // symmetry it cannot move, so each wall overlap is exactly δ = r − r₀ and the stored energy
    // is 2 · ½ k δ². The ledger books the growth work first order (force before the step times
    // the step's growth), which undercounts ½ k Σ Δδ² per contact: a relative error of 1/N for
    // N equal steps. The balance must close to that, and the mass must be ρ π r².
    let r0 = 1e-3;
    let mut w = world(law(1e6, 0.0, Damping::Ratio { normal: 0.0, tangential: 0.0 }, 0.0, false));
    disc(&mut w, Vec2::new(r0, 0.0), r0, Vec2::ZERO, 0.0);
    fixed_wall(&mut w, "left", &[(Vec2::new(0.0, -0.01), Vec2::new(0.0, 0.01))]);
    fixed_wall(&mut w, "right", &[(Vec2::new(2.0 * r0, -0.01), Vec2::new(2.0 * r0, 0.01))]);
    let mut st = stage("grow", 2e-2);
    st.actions.radius_growth = Some((1.01, 2e-2));
    run(&mut w, &[st], &mut NullSink).unwrap();
    let n = w.step as f64;
    assert!(n > 100.0, "{n} steps");
    let r = w.particles.radius_m[0];
    assert!((r / (1.01 * r0) - 1.0).abs() < 1e-14, "the growth ends exactly at the factor");
    assert!((w.particles.mass_kg[0] / mass(r) - 1.0).abs() < 1e-14);
    assert_eq!(w.particles.x[0], Vec2::new(r0, 0.0), "symmetric: the disc does not move");
    let delta = r - r0;
    let stored = 1e6 * delta * delta;
    assert!((crushdem::engine::measure::stored_energy(&w) / stored - 1.0).abs() < 1e-9);
    let booked = w.energy.growth_work_j;
    assert!(booked < stored && (stored - booked) / stored < 2.0 / n, "booked {booked}, stored {stored}, {n} steps");
    let (have, put_in) = energy_balance(&w);
    assert!(((have - put_in) / put_in).abs() < 2.0 / n);
}
