//! Builders shared by the integration tests.
#![allow(dead_code)]

use crushdem::boundary::{Segment, WallGroup, WallMotion};
use crushdem::contact::{ContactLaw, Damping};
use crushdem::math::Vec2;
use crushdem::particles::NewParticle;
use crushdem::stages::{Stage, StageActions, StopWhen};
use crushdem::world::{Material, World};

pub const RHO: f64 = 1900.0;

pub fn law(kn: f64, ks: f64, damping: Damping, mu: f64, tension: bool) -> ContactLaw {
    ContactLaw { normal_stiffness_n_m: kn, tangential_stiffness_n_m: ks, damping, friction: mu, allow_tension: tension }
}

pub fn world(law: ContactLaw) -> World {
    World::new(vec![Material { name: "m".into(), density_kg_m3: RHO, law }], 1e-4)
}

pub fn disc(w: &mut World, x: Vec2, r: f64, v: Vec2, omega: f64) -> u64 {
    w.add_particle(NewParticle { v, omega, ..NewParticle::at(x, r) })
}

pub fn fixed_wall(w: &mut World, name: &str, segs: &[(Vec2, Vec2)]) {
    let g = w.walls.groups.len() as u16;
    w.walls.groups.push(WallGroup::new(name, WallMotion::Fixed, 0));
    for &(a, b) in segs {
        w.walls.segments.push(Segment { a, b, group: g });
    }
}

pub fn stage(name: &str, max_time_s: f64) -> Stage {
    Stage {
        name: name.into(),
        max_steps: None,
        max_time_s: Some(max_time_s),
        stop_when: StopWhen::default(),
        check_interval_steps: 100,
        actions: StageActions::default(),
    }
}

/// Mass of a disc of radius r at the test density.
pub fn mass(r: f64) -> f64 {
    RHO * std::f64::consts::PI * r * r
}
