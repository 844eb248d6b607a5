//! Shared bench fixtures.

use crushdem::engine::boundary::{Segment, WallGroup, WallMotion};
use crushdem::engine::contact::{ContactLaw, Damping};
use crushdem::engine::integrate::Dashpot;
use crushdem::engine::math::{Rng, Vec2};
use crushdem::engine::particles::NewParticle;
use crushdem::engine::sink::NullSink;
use crushdem::engine::stage::{Stage, StageActions, StopWhen};
use crushdem::engine::world::{Material, World};

/// Variations of the bench packing.
#[derive(Clone, Debug)]
pub struct Packing {
    pub friction: bool,
    pub dashpot: Dashpot,
    pub fixed_dt_s: Option<f64>,
}

impl Default for Packing {
    fn default() -> Self {
        Packing { friction: true, dashpot: Dashpot::Explicit, fixed_dt_s: None }
    }
}

/// A jammed box of `n` discs (radii 1.25–1.45 mm on a 2.6 mm lattice, so neighbours
/// overlap by ~4 % of r; the study's contact law, explicit dashpots), relaxed for a
/// few hundred steps so contacts, sliding and spin are all present.
pub fn packing(n: usize) -> World {
    packing_with(n, &Packing::default())
}

pub fn packing_with(n: usize, spec: &Packing) -> World {
    let law = ContactLaw {
        normal_stiffness_n_m: 3.5e7,
        tangential_stiffness_n_m: 1.2e7,
        damping: Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 },
        friction: if spec.friction { 0.5 } else { 0.0 },
        allow_tension: false,
    };
    let mut w = World::new(vec![Material { name: "grain".into(), density_kg_m3: 1900.0, law }], 0.0005);
    // The step's cost at the stability limit (the study's setting), not the accuracy rule's.
    w.time_step = crushdem::engine::world::TimeStepPolicy::stability_only();
    w.time_step.dashpot = spec.dashpot;
    w.time_step.fixed_dt_s = spec.fixed_dt_s;
    w.time_step.allow_beyond_limit = spec.fixed_dt_s.is_some();
    w.gravity_m_s2 = Vec2::new(0.0, -9.81);
    let nx = (n as f64).sqrt().ceil() as usize;
    let ny = n.div_ceil(nx);
    let s = 0.0026;
    let mut rng = Rng::new(42);
    for k in 0..n {
        let (i, j) = (k % nx, k / nx);
        let r = rng.range(1.25e-3, 1.45e-3);
        let spin = rng.range(-1.0, 1.0);
        w.add_particle(NewParticle {
            omega: if spec.friction { spin } else { 0.0 },
            ..NewParticle::at(Vec2::new((i as f64 + 0.5) * s, (j as f64 + 0.5) * s), r)
        });
    }
    let (wx, wy) = (nx as f64 * s, ny as f64 * s);
    w.walls.groups.push(WallGroup::new("box", WallMotion::Fixed, 0));
    let c = [Vec2::new(0.0, 0.0), Vec2::new(wx, 0.0), Vec2::new(wx, wy), Vec2::new(0.0, wy)];
    for e in 0..4 {
        w.walls.segments.push(Segment { a: c[e], b: c[(e + 1) % 4], group: 0 });
    }
    let settle = Stage {
        name: "settle".into(),
        max_steps: Some(300),
        max_time_s: None,
        stop_when: StopWhen::default(),
        check_interval_steps: 100,
        actions: StageActions::default(),
    };
    crushdem::engine::stages::run(&mut w, &[settle], &mut NullSink).expect("packing settles");
    w
}

/// The global pool as `simulate` builds it: the bench's own thread is one of the workers
/// (`RAYON_NUM_THREADS` sets how many), so one thread runs every step inline.
#[allow(dead_code)] // not every bench steps a world
pub fn pool() {
    // Already built (a second bench group in the same process): keep it.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(0).use_current_thread().build_global();
}

/// The median (the mean of the two middle values for an even count).
#[allow(dead_code)] // not every bench takes medians
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}
