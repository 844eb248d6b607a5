//! The derived stable step and the instability guard.
//!
//! A disc squeezed between two walls and released slightly off centre: both contacts stay
//! closed, so the normal mode (stiffness 2k_n, damping 2η, mass m) oscillates for good. At
//! 0.9 × the derived limit the motion stays bounded by its initial energy; at 1.2 × the mode
//! grows by a fixed factor every step and the guard must stop the run, naming the step and
//! the particle.

mod common;
use common::*;
use crushdem::contact::Damping;
use crushdem::math::Vec2;
use crushdem::sink::NullSink;
use crushdem::stages::run;
use crushdem::world::{EngineError, World};

fn pressed_pair(eta: f64, factor: f64) -> (World, Result<(), EngineError>) {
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
    let mut st = stage("oscillate", 1.0);
    st.max_steps = Some(2000);
    let res = run(&mut w, &[st], &mut NullSink).map(|_| ());
    let expect = crushdem::integrate::mode_limit_s(2.0 * kn, 2.0 * eta, mass(r));
    assert!((w.limit.dt_s / expect - 1.0).abs() < 1e-12, "derived {:e} vs closed form {expect:e}", w.limit.dt_s);
    assert!((w.dt_s / (factor * expect) - 1.0).abs() < 1e-12);
    (w, res)
}

#[test]
fn below_the_limit_stays_bounded_above_it_is_caught() {
    let (r, kn) = (0.003f64, 1e6f64);
    let eta_crit = 2.0 * (2.0 * kn * mass(r)).sqrt() / 2.0;
    for zeta in [0.0, 0.5, 3.0] {
        let eta = zeta * eta_crit;
        let (w, res) = pressed_pair(eta, 0.9);
        res.unwrap_or_else(|e| panic!("ζ = {zeta}: 0.9 × limit failed: {e}"));
        // Initial elastic energy of the two springs (overlaps 0.31 r and 0.29 r).
        let e0 = 0.5 * kn * ((0.31 * r).powi(2) + (0.29 * r).powi(2));
        assert!(w.energy.kinetic_j <= e0 * 1.0001, "ζ = {zeta}: kinetic {:e} > initial {e0:e}", w.energy.kinetic_j);

        let (_, res) = pressed_pair(eta, 1.2);
        match res {
            Err(e @ EngineError::Instability { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("at step") && msg.contains("particle"), "{msg}");
            }
            other => panic!("ζ = {zeta}: 1.2 × limit was not caught: {other:?}"),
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
    let mut w =
        world(law(3.5e7, 1.2e7, Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 }, 0.5, false));
    let s = 0.004;
    let mut rng = crushdem::math::Rng::new(11);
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
