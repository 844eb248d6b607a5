//! Frictional contacts against rigid-body results (docs/physics.md §7; Chung & Ooi 2011 with the 2D
//! factor `1/m + R²/I = 3/m` of a disc).
//!
//! The normal law is undamped here so the Coulomb cap `μ k_n δ` equals `μ F_n` and the
//! impulse ratios are exact; tolerances are the O(ω·Δt) step error plus the O(δ/r) change
//! of the lever arm `R = r − δ/2`: impacts run at v_z = 0.2 m/s, where δ_max/r = 1.5 %, so
//! the arm is within 0.4 % of r on average over the impulse.

mod common;
use common::*;
use crushdem::engine::contact::Damping;
use crushdem::engine::integrate::Dashpot;
use crushdem::engine::math::Vec2;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stepper::step;

const R: f64 = 0.005;
const KN: f64 = 1e6;

fn floor_world(ks: f64, mu: f64, eta_n: f64, eta_s: f64, dashpot: Dashpot) -> crushdem::engine::world::World {
    let mut w = world(law(KN, ks, Damping::Constant { normal_n_s_m: eta_n, tangential_n_s_m: eta_s }, mu, false));
    w.time_step.dashpot = dashpot;
    fixed_wall(&mut w, "floor", &[(Vec2::new(-10.0, 0.0), Vec2::new(10.0, 0.0))]);
    w
}

/// Runs one impact on the floor and returns (vx, vy, ω·r) after separation.
fn oblique(ks: f64, mu: f64, vx: f64, vz: f64, dashpot: Dashpot) -> (f64, f64, f64) {
    let mut w = floor_world(ks, mu, 0.0, 0.0, dashpot);
    disc(&mut w, Vec2::new(0.0, R + 1e-6), R, Vec2::new(vx, -vz), 0.0);
    let omega = (KN / mass(R)).sqrt();
    w.time_step.fixed_dt_s = Some(0.005 / omega);
    crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
    let mut touched = false;
    loop {
        step(&mut w).unwrap();
        let active = w.contacts.wrecord.iter().any(|c| c.active);
        touched |= active;
        if touched && !active {
            break;
        }
    }
    let p = &w.particles;
    (p.v[0].x, p.v[0].y, p.omega[0] * R)
}

#[test]
fn gross_sliding_impact() {
    for dashpot in SCHEMES {
        // The contact point slides throughout when vx > 6 μ vz (it loses 3·2μ·vz of slip).
        let (mu, vz, vx) = (0.3, 0.2, 0.6);
        let (ox, oy, wr) = oblique(KN / 3.0, mu, vx, vz, dashpot);
        assert!((oy - vz).abs() < 1e-2 * vz, "vy = {oy}");
        assert!((ox - (vx - 2.0 * mu * vz)).abs() < 1e-2 * vx, "vx = {ox}, expected {}", vx - 2.0 * mu * vz);
        // Friction at the bottom spins the disc backwards: ω r = −2 J_t r²/I·(1/r) = −4 μ vz.
        assert!((wr + 4.0 * mu * vz).abs() < 1e-2 * vx, "ω r = {wr}");
    }
}

#[test]
fn sticking_impact_reverses_the_slip() {
    for dashpot in SCHEMES {
        // With k_s = k_n/3 the tangential and normal periods match (ω_t² = 3k_s/m = ω_n²): a
        // contact that sticks throughout (slip u₀ < 3 μ v_z) leaves with u = −u₀, i.e.
        // vx = vx₀/3 and ω r = −4vx₀/3 for a disc arriving without spin.
        let (mu, vz, vx) = (0.5, 0.2, 0.1);
        let (ox, oy, wr) = oblique(KN / 3.0, mu, vx, vz, dashpot);
        assert!((oy - vz).abs() < 1e-2 * vz, "vy = {oy}");
        assert!((ox - vx / 3.0).abs() < 1e-2 * vx, "vx = {ox}, expected {}", vx / 3.0);
        assert!((wr + 4.0 * vx / 3.0).abs() < 1e-2 * vx, "ω r = {wr}");
    }
}

/// A disc on a floor with gravity tilted by θ: the same as a disc on an incline.
fn incline(theta_deg: f64, mu: f64, t_end: f64, dashpot: Dashpot) -> (f64, f64, f64) {
    let g = 9.81;
    let th = theta_deg.to_radians();
    let m = mass(R);
    let eta_n = 2.0 * 0.5 * (KN * m).sqrt();
    let mut w = floor_world(KN / 3.0, mu, eta_n, 0.0, dashpot);
    w.gravity_m_s2 = Vec2::new(g * th.sin(), -g * th.cos());
    // Start at static normal equilibrium so no bounce disturbs the start.
    disc(&mut w, Vec2::new(0.0, R - m * g * th.cos() / KN), R, Vec2::ZERO, 0.0);
    let omega = (KN / m).sqrt();
    w.time_step.fixed_dt_s = Some(0.02 / omega);
    crushdem::engine::stages::run(&mut w, &[common::stage("roll", t_end)], &mut NullSink).unwrap();
    let p = &w.particles;
    (p.x[0].x, p.v[0].x, p.omega[0])
}

#[test]
fn disc_rolls_down_an_incline() {
    for dashpot in SCHEMES {
        // μ ≥ tanθ/3: rolling without slip, a = (2/3) g sinθ.
        let (th, t) = (20.0f64, 0.3);
        let a = 2.0 / 3.0 * 9.81 * th.to_radians().sin();
        let (x, v, omega) = incline(th, 0.5, t, dashpot);
        assert!((x / (0.5 * a * t * t) - 1.0).abs() < 1e-2, "x = {x}, expected {}", 0.5 * a * t * t);
        assert!((v / (a * t) - 1.0).abs() < 1e-2, "v = {v}");
        assert!((omega * R + v).abs() < 1e-2 * v, "no slip: ω r = {}, v = {v}", omega * R);
    }
}

#[test]
fn disc_slides_down_a_steep_incline() {
    for dashpot in SCHEMES {
        // μ < tanθ/3: slides with a = g (sinθ − μ cosθ) and spins up at α = 2 μ g cosθ / r.
        let (th, mu, t) = (40.0f64, 0.1, 0.2);
        let (s, c) = (th.to_radians().sin(), th.to_radians().cos());
        let a = 9.81 * (s - mu * c);
        let alpha = 2.0 * mu * 9.81 * c / R;
        let (x, v, omega) = incline(th, mu, t, dashpot);
        assert!((x / (0.5 * a * t * t) - 1.0).abs() < 1e-2, "x = {x}");
        assert!((v / (a * t) - 1.0).abs() < 1e-2, "v = {v}");
        assert!((-omega / (alpha * t) - 1.0).abs() < 1e-2, "ω = {omega}, expected {}", -alpha * t);
    }
}

#[test]
fn sliding_disc_settles_into_rolling() {
    for dashpot in SCHEMES {
        // Thrown flat without spin: slides until v = ω r, after t* = v₀/(3 μ g), at v = 2v₀/3.
        let (v0, mu, g) = (1.0, 0.4, 9.81);
        let m = mass(R);
        let eta_n = 2.0 * 0.5 * (KN * m).sqrt();
        let mut w = floor_world(KN / 3.0, mu, eta_n, 2.0 * 0.5 * (KN / 3.0 * m / 3.0).sqrt(), dashpot);
        w.gravity_m_s2 = Vec2::new(0.0, -g);
        disc(&mut w, Vec2::new(0.0, R - m * g / KN), R, Vec2::new(v0, 0.0), 0.0);
        w.time_step.fixed_dt_s = Some(0.02 / (KN / m).sqrt());
        let t_star = v0 / (3.0 * mu * g);
        crushdem::engine::stages::run(&mut w, &[common::stage("slide", 2.0 * t_star)], &mut NullSink).unwrap();
        let p = &w.particles;
        assert!((p.v[0].x / (2.0 * v0 / 3.0) - 1.0).abs() < 1e-2, "v = {}", p.v[0].x);
        assert!((p.omega[0] * R + p.v[0].x).abs() < 1e-2 * v0, "rolling: ω r = {}", p.omega[0] * R);
        // Energy lost to sliding friction: ½ m v₀² − (3/4) m v_f² = m v₀²/6 (v_f = 2v₀/3).
        let lost = w.energy.dissipated_tangential_j;
        assert!((lost / (m * v0 * v0 / 6.0) - 1.0).abs() < 2e-2, "friction dissipated {lost} J");
    }
}

/// A disc of radius R sliding at `v0` on the floor at its static overlap, under gravity, with
/// the study's dashpots (η_s = 1.6e3 N·s/m: at 1 m/s the dashpot alone is ≈ 2 000 μF_n).
fn sliding_on_the_floor(w: &mut crushdem::engine::world::World, x: f64, v0: f64) -> u64 {
    let m = mass(R);
    disc(w, Vec2::new(x, R - m * 9.81 / KN), R, Vec2::new(v0, 0.0), 0.0)
}

#[test]
fn a_disc_sliding_at_a_runs_start_feels_only_coulomb_friction() {
    for (eta_n, dashpot) in [0.0, 2.7e3].into_iter().flat_map(|e| SCHEMES.map(|d| (e, d))) {
        let mut w = floor_world(KN / 3.0, 0.4, eta_n, 1.6e3, dashpot);
        w.gravity_m_s2 = Vec2::new(0.0, -9.81);
        sliding_on_the_floor(&mut w, 0.0, 1.0);
        // The forces a run starts from (no step yet): the tangential force is μ k_n δ against the slip.
        crushdem::engine::stages::run(&mut w, &[], &mut NullSink).unwrap();
        let c = w.contacts.wrecord[0];
        assert!(c.active && c.sliding, "the disc slides on the floor");
        let cap = 0.4 * KN * c.overlap_m;
        assert!(
            (c.tangential_n.abs() - cap).abs() <= 1e-12 * cap,
            "|F_t| = {} against μk_nδ = {cap}",
            c.tangential_n.abs()
        );
        // Against the slip: the floor pushes the disc back (the force on the wall is along +x).
        assert!(c.on_j().x > 0.0);
        // The first step decelerates it by μ g over the first half-step kick, within one step's
        // change of the overlap (δ moves by less than v_y Δt = 0 here).
        let v0 = w.particles.v[0].x;
        step(&mut w).unwrap();
        let dv = v0 - w.particles.v[0].x;
        let expected = 0.4 * 9.81 * 0.5 * w.dt_s;
        assert!((dv / expected - 1.0).abs() < 1e-6, "Δv = {dv}, expected μ g Δt/2 = {expected}");
    }
}

/// Records the sliding disc's velocity at every step, and the steps of breakages.
struct Track(u64, Vec<(u64, f64)>, Vec<u64>);

impl crushdem::engine::sink::EventSink for Track {
    fn step_done(&mut self, w: &crushdem::engine::world::World) -> crushdem::engine::sink::SinkResult {
        let k = w.particles.id.iter().position(|&id| id == self.0).expect("the sliding disc");
        self.1.push((w.step, w.particles.v[k].x));
        Ok(())
    }
    fn breakage(
        &mut self,
        w: &crushdem::engine::world::World,
        _e: &crushdem::engine::events::BreakageEvent,
    ) -> crushdem::engine::sink::SinkResult {
        self.2.push(w.step);
        Ok(())
    }
}

#[test]
fn a_breakage_elsewhere_leaves_a_sliding_disc_alone() {
    // A disc slides on the floor while, 0.5 m away, a grain is crushed between the floor and a
    // platen. The breakage re-evaluates every force at an unchanged state; the sliding disc
    // touches nothing but the floor, so its velocity must be, step for step, that of the same run
    // without crushing — to rounding: the breakage brings every velocity to the breaking instant
    // (half a kick, μ g Δt/2 = 4.9e-6 m/s here, seen at that one step) and the next kick is the
    // other half. The uncapped dashpot the re-evaluation used to add, η_s v_t ≈ 2 800 N on a
    // 0.15 kg disc, would change it by ≈ 0.04 m/s in that kick.
    let run = |crushing: bool| {
        let study = study_law();
        let mut w = world(study);
        fixed_wall(&mut w, "floor", &[(Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0))]);
        let rg = 8e-3;
        fixed_wall(&mut w, "platen", &[(Vec2::new(0.45, 2.0 * rg), Vec2::new(0.55, 2.0 * rg))]);
        w.walls.groups[1] = crushdem::engine::boundary::WallGroup::new(
            "platen",
            crushdem::engine::boundary::WallMotion::Velocity { velocity_m_s: Vec2::new(0.0, -0.02) },
            0,
        );
        w.gravity_m_s2 = Vec2::new(0.0, -9.81);
        let m = mass(R);
        let id = disc(&mut w, Vec2::new(0.0, R - m * 9.81 / 3.5e7), R, Vec2::new(2.0, 0.0), 0.0);
        disc(&mut w, Vec2::new(0.5, rg), rg, Vec2::ZERO, 0.0);
        // One Δt throughout: the fragments would otherwise lower it, and the runs would part there.
        w.time_step.fixed_dt_s = Some(2e-6);
        if crushing {
            w.breakage = Some(crushdem::engine::criterion::BreakageSettings::study(1));
        }
        let mut track = Track(id, Vec::new(), Vec::new());
        let travel = 2.0 * 1.2 * std::f64::consts::PI * 5.0e6 * 1e-3 / 3.5e7;
        crushdem::engine::stages::run(&mut w, &[common::stage("crush", travel / 0.02)], &mut track).unwrap();
        (track.1, track.2)
    };
    let (with, breakages) = run(true);
    let (without, none) = run(false);
    assert_eq!((breakages.len(), none.len()), (1, 0), "the grain breaks once, and only in the crushing run");
    let shared = with.len().min(without.len());
    assert!(shared > 1000 && breakages[0] + 100 < shared as u64, "the run goes on after the breakage");
    for (a, b) in with[..shared].iter().zip(&without[..shared]) {
        assert_eq!(a.0, b.0);
        let tolerance = if a.0 == breakages[0] { 0.6 * 0.5 * 9.81 * 2e-6 } else { 1e-12 };
        assert!((a.1 - b.1).abs() <= tolerance, "the sliding disc's velocity at step {}: {} against {}", a.0, a.1, b.1);
    }
    // Still sliding at the end (v − ω r > 0 throughout): the test covers a sliding contact.
    assert!(with[shared - 1].1 > 1.5);
}
