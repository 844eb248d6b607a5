//! Static equilibria: overlaps from the spring law, and the Love–Weber identity.

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::math::{Rng, Vec2};
use crushdem::engine::measure::{boundary_stress, love_weber_stress, unbalanced_force_ratio, Region};
use crushdem::engine::sink::NullSink;
use crushdem::engine::stage::StopWhen;

const KN: f64 = 1e6;
const G: f64 = 9.81;

fn settled_world(mu: f64, dashpot: crushdem::engine::integrate::Dashpot) -> crushdem::engine::world::World {
    // Damping ratio 0.7: settles in a few oscillation periods.
    let mut w = world(law(KN, KN / 3.0, Damping::Ratio { normal: 0.7, tangential: 0.7 }, mu, false));
    w.time_step.dashpot = dashpot;
    w.gravity_m_s2 = Vec2::new(0.0, -G);
    fixed_wall(&mut w, "floor", &[(Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0))]);
    w
}

#[test]
fn resting_disc_overlap_is_mg_over_kn() {
    for dashpot in SCHEMES {
        let r = 0.004;
        let mut w = settled_world(0.5, dashpot);
        disc(&mut w, Vec2::new(0.0, r), r, Vec2::ZERO, 0.0);
        crushdem::engine::stages::run(&mut w, &[stage("rest", 0.2)], &mut NullSink).unwrap();
        let delta = w.contacts.wrecord.iter().find(|c| c.active).unwrap().overlap_m;
        let expect = mass(r) * G / KN;
        // Settled to machine precision: the residual motion decays as exp(−ζωt) ≈ e^-300.
        assert!((delta / expect - 1.0).abs() < 1e-9, "δ = {delta:e}, mg/k = {expect:e}");
    }
}

#[test]
fn two_disc_stack_carries_the_weight_down() {
    for dashpot in SCHEMES {
        let (r1, r2) = (0.004, 0.003);
        let mut w = settled_world(0.5, dashpot);
        disc(&mut w, Vec2::new(0.0, r1), r1, Vec2::ZERO, 0.0);
        disc(&mut w, Vec2::new(0.0, 2.0 * r1 + r2), r2, Vec2::ZERO, 0.0);
        crushdem::engine::stages::run(&mut w, &[stage("rest", 0.3)], &mut NullSink).unwrap();
        let top = w.contacts.record.iter().find(|c| c.active).unwrap().overlap_m;
        let floor = w.contacts.wrecord.iter().find(|c| c.active).unwrap().overlap_m;
        assert!((top / (mass(r2) * G / KN) - 1.0).abs() < 1e-9, "top δ = {top:e}");
        assert!((floor / ((mass(r1) + mass(r2)) * G / KN) - 1.0).abs() < 1e-9, "floor δ = {floor:e}");
    }
}

#[test]
fn equilibrated_packing_love_weber_equals_boundary_stress() {
    // Discs that start overlapping in a closed box, no gravity: they push out against the
    // walls and settle. In equilibrium Σ_p Σ_c (x_c − x_p) ⊗ f_c = Σ_walls x_c ⊗ f_c exactly;
    // the residual is bounded by Σ_p |x_p|·|net force on p|, i.e. by the unbalanced-force ratio.
    for dashpot in SCHEMES {
        let mut w = world(law(KN, KN / 3.0, Damping::Ratio { normal: 0.5, tangential: 0.5 }, 0.3, false));
        w.time_step.dashpot = dashpot;
        let (nx, ny, s) = (12, 10, 0.01);
        let (wx, wy) = (nx as f64 * s, ny as f64 * s);
        let mut rng = Rng::new(3);
        for j in 0..ny {
            for i in 0..nx {
                let r = rng.range(0.45, 0.56) * s;
                disc(&mut w, Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s), r, Vec2::ZERO, 0.0);
            }
        }
        let (a, b, c, d) = (Vec2::new(0.0, 0.0), Vec2::new(wx, 0.0), Vec2::new(wx, wy), Vec2::new(0.0, wy));
        fixed_wall(&mut w, "box", &[(a, b), (b, c), (c, d), (d, a)]);
        let mut st = stage("settle", 5.0);
        st.stop_when = StopWhen { unbalanced_force_ratio_below: Some(1e-6), ..Default::default() };
        crushdem::engine::stages::run(&mut w, &[st], &mut NullSink).unwrap();
        assert!(unbalanced_force_ratio(&w) < 1e-6, "UFR {:e} at t = {}", unbalanced_force_ratio(&w), w.time_s);
        let region = Region { min: Vec2::new(-0.01, -0.01), max: Vec2::new(wx + 0.01, wy + 0.01) };
        let area = wx * wy;
        let internal = love_weber_stress(&w, &region).scale(region.area_m2() / area);
        let boundary = boundary_stress(&w, area);
        let scale = boundary.max_abs();
        assert!(boundary.xx > 0.0 && boundary.yy > 0.0, "compression is positive: {boundary:?}");
        assert!((internal - boundary).max_abs() < 1e-4 * scale, "internal {internal:?} vs boundary {boundary:?}");
        // Torque balance makes the stress symmetric.
        assert!((internal.xy - internal.yx).abs() < 1e-4 * scale);
    }
}
