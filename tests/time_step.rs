//! The accuracy rule of the time step: Δt no larger than the shortest binary contact time present
//! over `time_step.steps_per_contact` steps. The contact time is checked against the oscillator
//! itself, and the default against the collision it was chosen for.

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::integrate::{contact_time_s, Dashpot};
use crushdem::engine::math::Vec2;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stepper::step;
use crushdem::engine::world::{TimeStepPolicy, TimeStepRule, World, DEFAULT_STEPS_PER_CONTACT};

#[test]
fn the_contact_time_is_the_oscillators_in_every_regime() {
    let (k, m): (f64, f64) = (3.5e7, 0.07);
    let omega = (k / m).sqrt();
    for zeta in [0.0, 0.1, 0.2155, 0.5, 0.6, std::f64::consts::FRAC_1_SQRT_2, 0.8, 0.95, 1.0, 1.2, 1.5, 3.0, 10.0] {
        let eta = zeta * 2.0 * (k * m).sqrt();
        for tension in [false, true] {
            let got = contact_time_s(k, eta, m, tension);
            if tension && zeta >= 1.0 {
                assert_eq!(got, f64::INFINITY, "ζ = {zeta}: the overlap only decays");
                continue;
            }
            let (_, want) = impact_closed_form(omega, zeta, !tension);
            assert!((got / want - 1.0).abs() < 1e-9, "ζ = {zeta}, tension = {tension}: t_c = {got:e} vs {want:e}");
        }
    }
}

/// The collision the default is chosen for: two D = 10 mm discs of the study's law (η_n =
/// 696.35 N·s/m, no tension, no friction) meeting at 0.5 m/s, the step's phase at first touch
/// set by `phase` ∈ [0, 1). Returns the restitution, the contact's duration and the world.
fn collide(dashpot: Dashpot, phase: f64) -> (f64, f64, World) {
    let (r, v0) = (0.005, 0.5);
    let law = law(3.5e7, 1.2e7, Damping::Constant { normal_n_s_m: 696.35, tangential_n_s_m: 0.0 }, 0.0, false);
    let mut w = world(law);
    w.time_step = TimeStepPolicy { dashpot, ..Default::default() };
    let m_eff = 0.5 * mass(r);
    let dt = contact_time_s(3.5e7, 696.35, m_eff, false) / DEFAULT_STEPS_PER_CONTACT;
    let gap = 1e-6 + phase * v0 * dt;
    disc(&mut w, Vec2::new(-r - 0.5 * gap, 0.0), r, Vec2::new(0.5 * v0, 0.0), 0.0);
    disc(&mut w, Vec2::new(r + 0.5 * gap, 0.0), r, Vec2::new(-0.5 * v0, 0.0), 0.0);
    crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
    let (mut t_in, mut t_out) = (None, None);
    for _ in 0..100_000 {
        step(&mut w).unwrap();
        let touching = w.contacts.record.iter().any(|c| c.active && c.normal_n != 0.0);
        if touching && t_in.is_none() {
            t_in = Some(w.time_s);
        }
        if !touching && t_in.is_some() {
            t_out = Some(w.time_s);
            break;
        }
    }
    let e = (w.particles.v[1].x - w.particles.v[0].x) / v0;
    (e, t_out.unwrap() - t_in.unwrap(), w)
}

#[test]
fn the_default_resolves_the_study_collision_to_one_percent_in_either_scheme() {
    let m_eff = 0.5 * mass(0.005);
    let omega = (3.5e7 / m_eff).sqrt();
    let zeta = 696.35 / (2.0 * (3.5e7 * m_eff).sqrt());
    let (e, tc) = impact_closed_form(omega, zeta, true);
    assert!((e - 0.550).abs() < 1e-3, "the collision's restitution is {e}");
    for dashpot in [Dashpot::Explicit, Dashpot::SemiImplicit] {
        for k in 0..8 {
            let (got, duration, w) = collide(dashpot, k as f64 / 8.0);
            // Δt is the rule's, exactly, and the summary can say so.
            let TimeStepRule::StepsPerContact { steps, contact_time_s: t } = w.dt_rule else {
                panic!("{dashpot:?}: Δt set by {:?}", w.dt_rule)
            };
            assert_eq!(steps, DEFAULT_STEPS_PER_CONTACT);
            assert_eq!(w.dt_s, t / steps);
            assert!((t / tc - 1.0).abs() < 1e-9, "contact time {t:e} vs {tc:e}");
            let what = format!("{dashpot:?}, phase {k}/8");
            assert!((got / e - 1.0).abs() < 0.01, "{what}: e = {got} vs {e}");
            assert!((duration - tc).abs() <= 2.0 * w.dt_s, "{what}: t_c = {duration:e} vs {tc:e}");
        }
    }
}

#[test]
fn lighter_discs_shorten_the_step_and_zero_steps_turn_the_rule_off() {
    let k = 3.5e7;
    let law = law(k, 1.2e7, Damping::Constant { normal_n_s_m: 696.35, tangential_n_s_m: 0.0 }, 0.5, false);
    let mut w = world(law);
    w.time_step = TimeStepPolicy::default();
    disc(&mut w, Vec2::new(0.0, 0.0), 0.005, Vec2::ZERO, 0.0);
    disc(&mut w, Vec2::new(0.1, 0.0), 0.005, Vec2::ZERO, 0.0);
    w.refresh_time_step().unwrap();
    let rule = |r: f64| contact_time_s(k, 696.35, 0.5 * mass(r), false) / DEFAULT_STEPS_PER_CONTACT;
    assert_eq!(w.dt_s, rule(0.005));
    // Fragments: two small discs enter (as a breakage adds them); the step follows them at once.
    disc(&mut w, Vec2::new(0.2, 0.0), 0.001, Vec2::ZERO, 0.0);
    disc(&mut w, Vec2::new(0.3, 0.0), 0.001, Vec2::ZERO, 0.0);
    w.refresh_time_step().unwrap();
    assert_eq!(w.dt_s, rule(0.001));
    assert!(matches!(w.dt_rule, TimeStepRule::StepsPerContact { .. }));
    // Off: the safety factor on the stability limit, as before the rule.
    w.time_step.steps_per_contact = 0.0;
    w.dt_s = 0.0;
    w.refresh_time_step().unwrap();
    assert_eq!(w.dt_s, 0.7 * w.limit.dt_s);
    assert_eq!(w.dt_rule, TimeStepRule::Stability);
    assert!(w.dt_rule.to_string().contains("stability limit"));
}
