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
#[allow(dead_code)] // not every bench uses it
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
#[allow(dead_code)] // not every bench uses it
pub fn packing(n: usize) -> World {
    packing_with(n, &Packing::default())
}

#[allow(dead_code)] // not every bench uses it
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

/// The peers' throughput case: `n` discs of diameters uniform in 2.5–10 mm, the study's law
/// (k_n 3.5e7, k_s 1.2e7 N/m, μ 0.5, 1900 kg/m³) with constant dashpots η_n = 696.35 N·s/m and
/// η_s = 0, explicit dashpots at a fixed Δt = 3e-6 s, gravity, in a box as wide as the bed is
/// deep. Settled: each disc is dropped at a random abscissa and rolls down on the discs below
/// (`Bed::drop`) until it rests on two of them, or on one and the floor or a side wall; then
/// `settle_steps` steps under gravity load the contacts.
#[allow(dead_code)] // not every bench uses it
pub fn peers(n: usize, settle_steps: u64) -> World {
    peers_with(n, settle_steps, 0.0)
}

/// `peers` with a tangential dashpot of `eta_s_n_s_m` (the study's is 1.6e3 N·s/m); a bed with
/// one settles under the semi-implicit dashpots, as the explicit ones are unstable there at this Δt.
#[allow(dead_code)] // not every bench uses it
pub fn peers_with(n: usize, settle_steps: u64, eta_s_n_s_m: f64) -> World {
    let law = ContactLaw {
        normal_stiffness_n_m: 3.5e7,
        tangential_stiffness_n_m: 1.2e7,
        damping: Damping::Constant { normal_n_s_m: 696.35, tangential_n_s_m: eta_s_n_s_m },
        friction: 0.5,
        allow_tension: false,
    };
    let mut w = World::new(vec![Material { name: "grain".into(), density_kg_m3: 1900.0, law }], 0.0005);
    w.time_step.dashpot = if eta_s_n_s_m > 0.0 { Dashpot::SemiImplicit } else { Dashpot::Explicit };
    w.time_step.fixed_dt_s = Some(3e-6);
    w.time_step.allow_beyond_limit = true;
    w.gravity_m_s2 = Vec2::new(0.0, -9.81);
    let (r_min, r_max): (f64, f64) = (1.25e-3, 5e-3);
    // Mean area π E[r²] per disc at a packing fraction near 0.8: the width of a square bed.
    let mean_r2 = (r_max.powi(3) - r_min.powi(3)) / (3.0 * (r_max - r_min));
    let width = (n as f64 * std::f64::consts::PI * mean_r2 / 0.8).sqrt();
    let mut bed = Bed::new(width, r_max);
    let mut rng = Rng::new(2017);
    for _ in 0..n {
        let r = 0.5 * rng.range(2.0 * r_min, 2.0 * r_max);
        let x = rng.range(r, width - r);
        let at = bed.drop(x, r, &mut rng);
        w.add_particle(NewParticle::at(at, r));
    }
    let height = 1.5 * bed.top;
    w.walls.groups.push(WallGroup::new("box", WallMotion::Fixed, 0));
    let c = [Vec2::new(0.0, 0.0), Vec2::new(width, 0.0), Vec2::new(width, height), Vec2::new(0.0, height)];
    for e in 0..4 {
        w.walls.segments.push(Segment { a: c[e], b: c[(e + 1) % 4], group: 0 });
    }
    let settle = Stage {
        name: "settle".into(),
        max_steps: Some(settle_steps),
        max_time_s: None,
        stop_when: StopWhen::default(),
        check_interval_steps: 1000,
        actions: StageActions::default(),
    };
    crushdem::engine::stages::run(&mut w, &[settle], &mut NullSink).expect("the peers' bed settles");
    w
}

/// A bed of discs dropped one by one into a box of width `width` with a floor at y = 0, in
/// columns two largest radii wide (a disc's neighbours are in its own column or the next two).
struct Bed {
    width: f64,
    bin: f64,
    columns: Vec<Vec<(Vec2, f64)>>,
    top: f64,
}

/// What a falling or rolling disc meets first.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Hit {
    Floor,
    Wall,
    Disc(Vec2, f64),
}

impl Bed {
    fn new(width: f64, r_max: f64) -> Bed {
        let bin = 2.0 * r_max;
        Bed { width, bin, columns: vec![Vec::new(); (width / bin).ceil() as usize], top: 0.0 }
    }

    fn near(&self, x: f64, reach: f64) -> impl Iterator<Item = (Vec2, f64)> + '_ {
        let lo = ((x - reach) / self.bin).floor().max(0.0) as usize;
        let hi = (((x + reach) / self.bin).floor() as usize).min(self.columns.len() - 1);
        self.columns[lo..=hi].iter().flatten().copied()
    }

    /// Where a disc of radius `r` dropped at `x` comes to rest (rolling without friction on the
    /// discs below), placed a hair off its supports so that nothing overlaps.
    fn drop(&mut self, x: f64, r: f64, rng: &mut Rng) -> Vec2 {
        let mut p = Vec2::new(x, f64::INFINITY);
        // The disc it rolls on next, if it does not fall first.
        let mut on: Option<(Vec2, f64)> = None;
        for _ in 0..1000 {
            let (a, ra) = match on.take() {
                Some(a) => a,
                None => {
                    // Fall straight down onto the highest disc below, or the floor.
                    let mut support = Hit::Floor;
                    let mut y = r;
                    for (q, rq) in self.near(p.x, r + self.bin) {
                        let (dx, reach) = (p.x - q.x, r + rq);
                        if dx.abs() < reach {
                            let at = q.y + (reach * reach - dx * dx).sqrt();
                            if at > y && at <= p.y + 1e-12 {
                                (y, support) = (at, Hit::Disc(q, rq));
                            }
                        }
                    }
                    p.y = y;
                    let Hit::Disc(a, ra) = support else { break };
                    (a, ra)
                }
            };
            // Roll on `a`, downhill, until something stops the disc or it falls off a's side.
            let side = if p.x != a.x {
                (p.x - a.x).signum()
            } else if rng.uniform() < 0.5 {
                -1.0
            } else {
                1.0
            };
            let big = r + ra;
            let theta0 = (side * (p.x - a.x)).atan2(p.y - a.y);
            let at = |theta: f64| Vec2::new(a.x + side * big * theta.sin(), a.y + big * theta.cos());
            let mut first = (std::f64::consts::FRAC_PI_2, None);
            for (q, rq) in self.near(a.x, big + r + self.bin) {
                if q == a {
                    continue;
                }
                let d = q - a;
                let rho = d.norm();
                let c = (big * big + rho * rho - (r + rq) * (r + rq)) / (2.0 * big);
                if rho == 0.0 || c.abs() > rho {
                    continue;
                }
                let (phi, alpha) = ((side * d.x).atan2(d.y), (c / rho).acos());
                let entry = phi - alpha;
                if entry > theta0 && entry < first.0 {
                    first = (entry, Some(Hit::Disc(q, rq)));
                }
            }
            // The floor and the side walls.
            let floor = ((r - a.y) / big).clamp(-1.0, 1.0).acos();
            if floor > theta0 && floor < first.0 {
                first = (floor, Some(Hit::Floor));
            }
            let wall_x = if side > 0.0 { self.width - r } else { r };
            let s = side * (wall_x - a.x) / big;
            if s.abs() <= 1.0 {
                let wall = s.asin();
                if wall > theta0 && wall < first.0 {
                    first = (wall, Some(Hit::Wall));
                }
            }
            p = at(first.0);
            match first.1 {
                // Off a's side: fall again from there.
                None => p.x += side * 1e-9,
                // On b's far slope: roll on it.
                Some(Hit::Disc(b, rb)) if (p.x - a.x) * (p.x - b.x) > 0.0 => on = Some((b, rb)),
                Some(_) => break,
            }
        }
        // A hair off every support (relative), so that no pair starts overlapping.
        let at = Vec2::new(p.x, p.y * (1.0 + 1e-9) + 1e-12);
        let b = ((at.x / self.bin) as usize).min(self.columns.len() - 1);
        self.columns[b].push((at, r));
        self.top = self.top.max(at.y + r);
        at
    }
}

/// One line naming the processor (`/proc/cpuinfo`'s model name, or the architecture) and the
/// form of the pair loop this process runs.
#[allow(dead_code)] // not every bench prints it
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let lanes: Vec<&str> =
        crushdem::engine::simd::Path::ALL.iter().filter(|p| p.runs_here()).map(|p| p.name()).collect();
    format!(
        "processor: {model} ({cores} logical cores); pair loop forms it runs: {}; selected: {}",
        lanes.join(", "),
        crushdem::engine::simd::path()
    )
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
