//! Normal impacts against the closed forms of the linear spring–dashpot oscillator.
//!
//! Tolerances: both dashpot schemes are first order in the step measured in the contact's
//! fastest time scale, `s = Δt·ω(ζ + √(1+ζ²))` (ω alone when undamped, the dashpot rate 2ζω when
//! over-damped): the lagged (or linearised) dashpot and the unresolved instant at which the
//! force vanishes each shift e by O(s) — measured, the relative error is 0.1–1.2 s at ω·Δt = 0.01
//! for every case below. So each case is run at ω·Δt = 0.008 … 0.0005 and must keep
//! |Δe/e| ≤ 2 s at every step (first-order convergence with that constant), and the contact time
//! within one step at each end (it is counted in whole steps) plus 2 s·t_c. At the finest step
//! 2 s is below 0.7 % for every ζ here, so a 1 % error in e or t_c fails (e = 0 at ζ = 3 too).

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::integrate::Dashpot;
use crushdem::engine::math::Vec2;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stepper::step;
use crushdem::engine::world::World;

struct Impact {
    restitution: f64,
    duration_s: f64,
}

/// Runs a disc into a wall (or into an equal disc) and measures the outcome.
fn run_impact(zeta: f64, clip: bool, disc_disc: bool, omega_dt: f64, dashpot: Dashpot) -> (Impact, f64) {
    let (r, kn, v0) = (0.005, 1e6, 0.5);
    let m_eff = if disc_disc { 0.5 * mass(r) } else { mass(r) };
    let omega = (kn / m_eff).sqrt();
    let eta = zeta * 2.0 * (kn * m_eff).sqrt();
    let mut w = world(law(kn, 0.0, Damping::Constant { normal_n_s_m: eta, tangential_n_s_m: 0.0 }, 0.0, !clip));
    // Start just out of contact, approaching head-on.
    let gap = 1e-5;
    if disc_disc {
        disc(&mut w, Vec2::new(-r - gap, 0.0), r, Vec2::new(v0, 0.0), 0.0);
        disc(&mut w, Vec2::new(r + gap, 0.0), r, Vec2::new(-v0, 0.0), 0.0);
    } else {
        disc(&mut w, Vec2::new(0.0, r + gap), r, Vec2::new(0.0, -v0), 0.0);
        fixed_wall(&mut w, "floor", &[(Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0))]);
    }
    w.time_step.fixed_dt_s = Some(omega_dt / omega);
    w.time_step.dashpot = dashpot;
    crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
    let (mut t_in, mut t_out) = (None, None);
    for _ in 0..2_000_000 {
        step(&mut w).unwrap();
        let touching = w.contacts.record.iter().chain(&w.contacts.wrecord).any(|c| c.active && c.normal_n != 0.0);
        if touching && t_in.is_none() {
            t_in = Some(w.time_s);
        }
        if !touching && t_in.is_some() {
            t_out = Some(w.time_s);
            break;
        }
    }
    let speed = |w: &World| if disc_disc { w.particles.v[1].x - w.particles.v[0].x } else { w.particles.v[0].y };
    let e = speed(&w) / (if disc_disc { 2.0 } else { 1.0 } * v0);
    (Impact { restitution: e, duration_s: t_out.unwrap() - t_in.unwrap() }, omega)
}

fn check(zeta: f64, clip: bool, disc_disc: bool) {
    for dashpot in [Dashpot::Explicit, Dashpot::SemiImplicit] {
        for wdt in [0.008, 0.004, 0.002, 0.001, 0.0005] {
            let (got, omega) = run_impact(zeta, clip, disc_disc, wdt, dashpot);
            let (e, tc) = impact_closed_form(omega, zeta, clip);
            let dt = wdt / omega;
            let s = wdt * (zeta + (1.0 + zeta * zeta).sqrt());
            let what = format!("ζ = {zeta}, clip = {clip}, disc-disc = {disc_disc}, {dashpot:?}, ω·Δt = {wdt}");
            assert!((got.restitution / e - 1.0).abs() <= 2.0 * s, "{what}: e = {} vs {e}", got.restitution);
            assert!((got.duration_s - tc).abs() <= 2.0 * dt + 2.0 * s * tc, "{what}: t_c = {} vs {tc}", got.duration_s);
        }
    }
}

#[test]
fn restitution_and_duration_with_tension_allowed() {
    for zeta in [0.0, 0.1, 0.3, 0.7] {
        check(zeta, false, false);
        check(zeta, false, true);
    }
}

#[test]
fn restitution_and_duration_with_no_tension_clip() {
    for zeta in [0.1, 0.5, 1.0, 1.5, 3.0] {
        check(zeta, true, false);
        check(zeta, true, true);
    }
}

#[test]
fn undamped_impact_is_elastic() {
    let (got, omega) = run_impact(0.0, true, false, 0.01, Dashpot::SemiImplicit);
    assert!((got.restitution - 1.0).abs() < 1e-3, "e = {}", got.restitution);
    assert!((got.duration_s - std::f64::consts::PI / omega).abs() < 2.0 * 0.01 / omega);
}

#[test]
fn undamped_bouncing_conserves_energy_over_many_impacts() {
    let (r, kn) = (0.005, 1e6);
    let mut w = world(law(kn, 0.0, Damping::Constant { normal_n_s_m: 0.0, tangential_n_s_m: 0.0 }, 0.0, false));
    disc(&mut w, Vec2::new(0.02, 0.013), r, Vec2::new(0.7, -0.3), 0.0);
    let (a, b, c, d) = (Vec2::new(0.0, 0.0), Vec2::new(0.04, 0.0), Vec2::new(0.04, 0.03), Vec2::new(0.0, 0.03));
    fixed_wall(&mut w, "box", &[(a, b), (b, c), (c, d), (d, a)]);
    let omega = (kn / mass(r)).sqrt();
    let wdt = 0.05;
    w.time_step.fixed_dt_s = Some(wdt / omega);
    crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
    let e0 = w.particles.kinetic_energy_j();
    let mut impacts = 0;
    let mut touching = false;
    let mut worst: f64 = 0.0;
    while impacts < 200 {
        step(&mut w).unwrap();
        let now = w.contacts.wrecord.iter().any(|c| c.active);
        if now && !touching {
            impacts += 1;
        }
        touching = now;
        if !now {
            worst = worst.max((w.particles.kinetic_energy_j() / e0 - 1.0).abs());
        }
    }
    // Leapfrog is symplectic: the energy error between impacts is O((ωΔt)²) and does not grow.
    assert!(worst < wdt * wdt, "energy error {worst:e} after {impacts} impacts");
}

/// The semi-implicit update scales each side's share of a contact's dashpot so that the contact's
/// own relative normal rate takes the backward-Euler step `u' = u / (1 + k η G)` over a kick of
/// span k, G the sum of the sides' inverse masses (a wall's is zero): a dashpot far too stiff for
/// the step (h η G = 40) stops the pair instead of reversing it (unscaled, the rate would come
/// out ≈ −0.9 u on two discs). Two steps from contact, unequal discs: the first kick spans half a
/// step (the leapfrog's start), the second a whole one. The spring (1e-3 N/m over 1 µm) moves the
/// second rate by ≈ 1e-10 of itself (k G k_n δ / (1 + k η G) against the rate), so the relative
/// error allowed (1e-8) is rounding and the spring; the unscaled dashpot misses by far more.
#[test]
fn a_stiff_dashpot_takes_the_backward_euler_step() {
    let (ri, rj, u0, h) = (0.004, 0.0025, 0.1, 1e-5);
    for disc_disc in [true, false] {
        let g = 1.0 / mass(ri) + if disc_disc { 1.0 / mass(rj) } else { 0.0 };
        let eta = 40.0 / (h * g);
        let damping = Damping::Constant { normal_n_s_m: eta, tangential_n_s_m: 0.0 };
        let mut w = world(law(1e-3, 0.0, damping, 0.0, true));
        // Disc i moves at u0 into disc j (or the wall) it overlaps by 1 µm.
        disc(&mut w, Vec2::new(0.0, 0.0), ri, Vec2::new(u0, 0.0), 0.0);
        if disc_disc {
            disc(&mut w, Vec2::new(ri + rj - 1e-6, 0.0), rj, Vec2::ZERO, 0.0);
        } else {
            fixed_wall(&mut w, "wall", &[(Vec2::new(ri - 1e-6, -1.0), Vec2::new(ri - 1e-6, 1.0))]);
        }
        w.time_step.fixed_dt_s = Some(h);
        w.time_step.dashpot = Dashpot::SemiImplicit;
        crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
        let mut expected = u0;
        for kick_s in [0.5 * h, h] {
            step(&mut w).unwrap();
            let v = &w.particles.v;
            let approach = if disc_disc { v[0].x - v[1].x } else { v[0].x };
            expected /= 1.0 + kick_s * eta * g;
            assert!(
                (approach - expected).abs() < 1e-8 * expected,
                "disc–disc {disc_disc}, step {}: approach speed {approach} m/s, backward Euler {expected}",
                w.step
            );
        }
    }
}
