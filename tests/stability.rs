//! The derived stable step and the instability guard.
//!
//! A disc squeezed between two walls and released slightly off centre: both contacts stay
//! closed, so the normal mode (stiffness 2k_n, damping 2η, mass m) oscillates for good. At
//! 0.9 × the derived limit the motion stays bounded by its initial energy; at 1.2 × the mode
//! grows by a fixed factor every step and the guard must stop the run, naming the step and
//! the particle. The same for both dashpot schemes; then the stress cases of a real run —
//! extreme size ratios, the largest disc breaking under load, discs that start overlapped, a
//! stiff servo, and a long undamped run whose energy must not drift.

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::integrate::Dashpot;
use crushdem::engine::math::Vec2;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stages::run;
use crushdem::engine::world::{EngineError, World};

fn pressed_pair(eta: f64, factor: f64, dashpot: Dashpot) -> (World, Result<(), EngineError>) {
    let (r, kn) = (0.003, 1e6);
    // Tension allowed keeps the contact law linear: with the no-tension clip an over-damped
    // contact cannot pull, which bounds the unstable mode nonlinearly and hides it.
    let mut w = world(law(kn, 0.0, Damping::Constant { normal_n_s_m: eta, tangential_n_s_m: 0.0 }, 0.0, true));
    // Deep pre-compression, small offset: the mode can grow thirtyfold with both contacts
    // closed (linear), so growth shows up as the overlap guard, not as a rattling disc.
    let delta0 = 0.3 * r;
    disc(&mut w, Vec2::new(0.01 * r, 0.0), r, Vec2::ZERO, 0.0);
    let x = r - delta0;
    fixed_wall(&mut w, "sides", &[(Vec2::new(-x, -1.0), Vec2::new(-x, 1.0)), (Vec2::new(x, -1.0), Vec2::new(x, 1.0))]);
    w.time_step.safety_factor = factor;
    w.time_step.allow_beyond_limit = factor > 1.0;
    w.time_step.dashpot = dashpot;
    let mut st = stage("oscillate", 1.0);
    st.max_steps = Some(2000);
    let res = run(&mut w, &[st], &mut NullSink).map(|_| ());
    // The semi-implicit update takes the dashpot out of the limit: stiffness alone bounds it.
    let limit_eta = if dashpot == Dashpot::Explicit { 2.0 * eta } else { 0.0 };
    let expect = crushdem::engine::integrate::mode_limit_s(2.0 * kn, limit_eta, mass(r));
    // (A run the guard stopped may have thrown the disc off a wall, which changes the limit.)
    if res.is_ok() {
        assert!((w.limit.dt_s / expect - 1.0).abs() < 1e-12, "derived {:e} vs closed form {expect:e}", w.limit.dt_s);
        assert!((w.dt_s / (factor * expect) - 1.0).abs() < 1e-12);
    }
    (w, res)
}

#[test]
fn below_the_limit_stays_bounded_above_it_is_caught() {
    let (r, kn) = (0.003f64, 1e6f64);
    let eta_crit = 2.0 * (2.0 * kn * mass(r)).sqrt() / 2.0;
    // Initial elastic energy of the two springs (overlaps 0.31 r and 0.29 r).
    let e0 = 0.5 * kn * ((0.31 * r).powi(2) + (0.29 * r).powi(2));
    for dashpot in [Dashpot::Explicit, Dashpot::SemiImplicit] {
        for zeta in [0.0, 0.5, 3.0] {
            let eta = zeta * eta_crit;
            for factor in [0.25, 0.5, 0.75, 0.9, 0.99] {
                let (w, res) = pressed_pair(eta, factor, dashpot);
                res.unwrap_or_else(|e| panic!("{dashpot:?} ζ = {zeta}: {factor} × limit failed: {e}"));
                let ke = w.energy.kinetic_j;
                assert!(ke <= e0 * 1.0001, "{dashpot:?} ζ = {zeta}, {factor} × limit: kinetic {ke:e} > initial {e0:e}");
            }
            for factor in [1.2, 2.0, 4.0] {
                let (w, res) = pressed_pair(eta, factor, dashpot);
                match res {
                    // Caught by the overlap or energy guard, or, when the unstable step throws a
                    // disc its own radius at once, by the step-length guard.
                    Err(e @ (EngineError::Instability { .. } | EngineError::Tunnelling { .. })) => {
                        let msg = e.to_string();
                        assert!(msg.contains("at step") && msg.contains("particle"), "{msg}");
                    }
                    // Backward-Euler damping is stable beyond the stiffness limit while
                    // h²ω² ≤ 4 + 2hc (c = 2η/m here): survived, and bounded by its energy.
                    Ok(()) if dashpot == Dashpot::SemiImplicit && zeta > 0.0 => {
                        let (h, omega2, c) = (w.dt_s, 2.0 * kn / mass(r), 2.0 * eta / mass(r));
                        assert!(h * h * omega2 <= 4.0 + 2.0 * h * c, "survived outside the stable region");
                        assert!(w.energy.kinetic_j <= e0 * 1.0001);
                    }
                    other => panic!("{dashpot:?} ζ = {zeta}: {factor} × limit was not caught: {other:?}"),
                }
            }
        }
    }
}

#[test]
fn fixed_step_above_the_limit_is_refused() {
    let mut w = world(law(1e6, 0.0, Damping::Constant { normal_n_s_m: 0.0, tangential_n_s_m: 0.0 }, 0.0, false));
    disc(&mut w, Vec2::ZERO, 0.003, Vec2::ZERO, 0.0);
    disc(&mut w, Vec2::new(0.01, 0.0), 0.003, Vec2::ZERO, 0.0);
    w.time_step.fixed_dt_s = Some(1.0);
    let err = run(&mut w, &[], &mut NullSink).unwrap_err();
    assert!(matches!(err, EngineError::TimeStepTooLarge { .. }), "{err}");
}

#[test]
fn overlapping_start_is_survived_or_named() {
    // Discs that start deeply overlapped: the guard names the overlap instead of exploding.
    let mut w = world(law(1e6, 0.0, Damping::Constant { normal_n_s_m: 0.0, tangential_n_s_m: 0.0 }, 0.0, false));
    disc(&mut w, Vec2::ZERO, 0.003, Vec2::ZERO, 0.0);
    disc(&mut w, Vec2::new(0.001, 0.0), 0.003, Vec2::ZERO, 0.0);
    let err = run(&mut w, &[stage("s", 0.01)], &mut NullSink).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("overlap / radius") && msg.contains("at step 0"), "{msg}");
}

#[test]
fn frictional_packing_at_the_default_step_stays_bounded() {
    // Several frictional contacts per disc: collective rotation modes are stiffer than any
    // single contact; the coordination bound must keep the default step stable.
    let mut w = world(study_law());
    let s = 0.004;
    let mut rng = crushdem::engine::math::Rng::new(11);
    for j in 0..10 {
        for i in 0..10 {
            disc(
                &mut w,
                Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s),
                rng.range(0.5, 0.53) * s,
                Vec2::ZERO,
                0.0,
            );
        }
    }
    let (a, b, c, d) =
        (Vec2::new(0.0, 0.0), Vec2::new(10.0 * s, 0.0), Vec2::new(10.0 * s, 10.0 * s), Vec2::new(0.0, 10.0 * s));
    fixed_wall(&mut w, "box", &[(a, b), (b, c), (c, d), (d, a)]);
    let res = run(&mut w, &[stage("squeeze", 0.05)], &mut NullSink);
    assert!(res.is_ok(), "{res:?}");
    assert!(w.energy.kinetic_j <= w.energy.input_bound_j, "kinetic energy grew beyond the energy put in");
}

/// Runs `st` on `w` with each dashpot scheme (the world is rebuilt by `make`).
fn both_schemes(
    make: impl Fn() -> World,
    st: crushdem::engine::stage::Stage,
) -> Vec<(Dashpot, World, Result<(), EngineError>)> {
    [Dashpot::Explicit, Dashpot::SemiImplicit]
        .into_iter()
        .map(|d| {
            let mut w = make();
            w.time_step.dashpot = d;
            let res = run(&mut w, std::slice::from_ref(&st), &mut NullSink).map(|_| ());
            (d, w, res)
        })
        .collect()
}

#[test]
fn a_size_ratio_of_one_to_one_hundred_stays_stable() {
    // A 50 mm disc ringed by 0.5 mm discs pressed onto it by 1 % of their radius (the study's law):
    // the small discs' contacts with the large one set the step through the coordination bound.
    let make = || {
        let mut w = world(study_law());
        let (big, small) = (0.05, 0.0005);
        disc(&mut w, Vec2::ZERO, big, Vec2::ZERO, 0.0);
        let n = (std::f64::consts::PI * (big + small) / small) as usize;
        for k in 0..n {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            disc(&mut w, Vec2::new(a.cos(), a.sin()) * (big + 0.99 * small), small, Vec2::ZERO, 0.0);
        }
        w
    };
    let mut st = stage("relax", 1.0);
    st.max_steps = Some(3000);
    for (d, w, res) in both_schemes(make, st) {
        res.unwrap_or_else(|e| panic!("{d:?}: {e}"));
        assert!(w.energy.kinetic_j <= w.energy.input_bound_j, "{d:?}: kinetic energy beyond what was put in");
        assert!(w.particles.x.iter().all(|x| x.is_finite() && x.norm() < 0.06), "{d:?}: a disc flew off");
    }
}

#[test]
fn the_largest_disc_breaking_in_a_die_is_survived_or_named() {
    // A 60 mm disc (the study's largest) crushed between platens inside side walls that touch it:
    // its eight fragments, enlarged to 1.05 r (docs/physics.md §4), are inserted against the walls and each
    // other — the largest insertion overlap a run can meet.
    let make = || {
        let mut w = world(study_law());
        let r = 0.03;
        disc(&mut w, Vec2::new(0.0, r), r, Vec2::ZERO, 0.0);
        let l = 5.0 * r;
        fixed_wall(&mut w, "bottom", &[(Vec2::new(-l, 0.0), Vec2::new(l, 0.0))]);
        fixed_wall(&mut w, "top", &[(Vec2::new(-l, 2.0 * r), Vec2::new(l, 2.0 * r))]);
        let down = crushdem::engine::boundary::WallMotion::Velocity { velocity_m_s: Vec2::new(0.0, -0.05) };
        w.walls.groups[1] = crushdem::engine::boundary::WallGroup::new("top", down, 0);
        fixed_wall(
            &mut w,
            "sides",
            &[(Vec2::new(-r, 0.0), Vec2::new(-r, 3.0 * r)), (Vec2::new(r, 0.0), Vec2::new(r, 3.0 * r))],
        );
        w.verlet.skin_m = 0.2 * r;
        w.breakage = Some(crushdem::engine::criterion::BreakageSettings {
            d_min_break_m: 0.05,
            ..crushdem::engine::criterion::BreakageSettings::study(1)
        });
        w
    };
    for (d, w, res) in both_schemes(make, stage("crush", 0.03)) {
        assert!(w.particles.len() > 1, "{d:?}: the disc did not break");
        match res {
            Ok(()) => assert!(w.energy.kinetic_j <= w.energy.input_bound_j, "{d:?}: kinetic beyond input"),
            Err(e @ EngineError::UnrelaxedBreakage { .. }) => {
                assert!(e.to_string().contains("fragment squeezed"), "{e}");
            }
            Err(e) => panic!("{d:?}: {e}"),
        }
    }
}

#[test]
fn discs_that_start_overlapped_are_pushed_apart_within_their_stored_energy() {
    // Overlapped by 20 % of the radius (below the guard's 50 %): the springs push the discs apart;
    // kinetic energy never exceeds the elastic energy they started with.
    let make = || {
        let mut w = world(study_law());
        let r = 0.003;
        disc(&mut w, Vec2::ZERO, r, Vec2::ZERO, 0.0);
        disc(&mut w, Vec2::new(1.8 * r, 0.0), r, Vec2::ZERO, 0.0);
        w
    };
    let stored = 0.5 * 3.5e7 * (0.2f64 * 0.003).powi(2);
    let mut st = stage("release", 1.0);
    st.max_steps = Some(5000);
    for (d, w, res) in both_schemes(make, st) {
        res.unwrap_or_else(|e| panic!("{d:?}: {e}"));
        assert!(w.energy.kinetic_j <= stored * 1.0001, "{d:?}: kinetic {} J > stored {stored} J", w.energy.kinetic_j);
        assert!(w.particles.x[1].x - w.particles.x[0].x > 2.0 * 0.003, "{d:?}: still overlapping");
    }
}

/// Swing (largest |E/E₀ − 1|) and drift (mean of the last tenth over the first, − 1) of the
/// total energy of 64 frictionless, undamped discs in a box over 5 s at `factor` × the limit.
fn gas(factor: f64) -> (f64, f64) {
    let mut w = world(law(1e6, 0.0, Damping::Constant { normal_n_s_m: 0.0, tangential_n_s_m: 0.0 }, 0.0, false));
    let mut rng = crushdem::engine::math::Rng::new(5);
    let s = 0.01;
    for j in 0..8 {
        for i in 0..8 {
            let v = Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            disc(&mut w, Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s), 0.003, v, 0.0);
        }
    }
    let (a, b, c, d) =
        (Vec2::new(0.0, 0.0), Vec2::new(8.0 * s, 0.0), Vec2::new(8.0 * s, 8.0 * s), Vec2::new(0.0, 8.0 * s));
    fixed_wall(&mut w, "box", &[(a, b), (b, c), (c, d), (d, a)]);
    w.time_step.safety_factor = factor;
    struct Energy(Vec<f64>);
    impl crushdem::engine::sink::EventSink for Energy {
        fn step_done(&mut self, w: &World) -> crushdem::engine::sink::SinkResult {
            if w.step.is_multiple_of(50) {
                self.0.push(w.particles.kinetic_energy_j() + crushdem::engine::measure::stored_energy(w));
            }
            Ok(())
        }
    }
    let mut e = Energy(Vec::new());
    run(&mut w, &[stage("gas", 5.0)], &mut e).unwrap();
    let e0 = e.0[0];
    let tenth = e.0.len() / 10;
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (first, last) = (mean(&e.0[..tenth]), mean(&e.0[e.0.len() - tenth..]));
    let swing = e.0.iter().map(|x| (x / e0 - 1.0).abs()).fold(0.0, f64::max);
    (swing, last / first - 1.0)
}

#[test]
fn an_undamped_gas_keeps_its_energy_over_a_long_run() {
    // Thousands of collisions over ≈ 2·10⁵ steps. Leapfrog is symplectic while contacts stay
    // closed; what remains is the error each collision makes by starting and ending between two
    // steps: of either sign, O((ωΔt)²) of the collision's energy, so it wanders instead of
    // drifting. The measured energy itself swings while contacts are closed: v lags x by half a
    // step, so a closed contact's share is off by up to ωΔt/2 of it, and less than half the
    // energy is ever in contacts — a swing below ωΔt/4 = factor/2 (ωΔt ≈ 2 × factor). The last
    // tenth of the run stays within 0.5 % of the first (measured 0.19 % and −0.002 % at 0.05 and
    // 0.1 ×; no trend with Δt at this size, as expected of a sum of signed errors). Without
    // dashpots both schemes are the same update.
    for factor in [0.05, 0.1] {
        let (swing, drift) = gas(factor);
        assert!(swing < 0.5 * factor, "{factor} × limit: energy swings by {swing:.3e} of its start");
        assert!(drift.abs() < 5e-3, "{factor} × limit: energy drifts by {drift:.3e}");
    }
}
