//! The step bench's 20 000-disc packing run by crushdem and, when `lmp` (Debian: `apt install
//! lammps`) is on PATH, by LAMMPS with the same law: `pair granular` with `hooke` (k_n, η_n),
//! `damping velocity` (a constant dashpot, the study's), `tangential linear_history` (k_t,
//! η_t/η_n, μ), `set density/disc`, `fix nve/sphere disc`, `enforce2d`, the box as
//! `fix wall/gran` planes, the same Δt and skin, one process. Prints both rates and their ratio.
//!
//! `cargo bench --bench lammps` (set `RAYON_NUM_THREADS=1` for the one-core comparison; LAMMPS
//! runs on one MPI rank). Files go to `target/lammps/`.

mod common;

use std::fmt::Write as _;
use std::process::Command;
use std::time::Instant;

const STEPS: u64 = 2000;

fn main() {
    common::pool();
    let n = 20_000;
    let mut w = common::packing(n);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/lammps");
    std::fs::create_dir_all(&dir).expect("target/lammps");
    write_lammps(&w, &dir);

    // One warm-up step, then the timed steps.
    crushdem::engine::stepper::step(&mut w).expect("step");
    let t = Instant::now();
    for _ in 0..STEPS {
        crushdem::engine::stepper::step(&mut w).expect("step");
    }
    let ours = (n as f64 * STEPS as f64) / t.elapsed().as_secs_f64();
    println!(
        "crushdem: {n} discs, {STEPS} steps, {} threads: {ours:.3e} particle-steps/s",
        rayon::current_num_threads()
    );

    let lmp = ["lmp", "lmp_serial", "lmp_stable"].into_iter().find(|b| Command::new(b).arg("-h").output().is_ok());
    let Some(lmp) = lmp else {
        println!("LAMMPS not found (Debian: sudo apt install lammps); its input is in {}", dir.display());
        return;
    };
    let out = Command::new(lmp)
        .args(["-in", "in.packing", "-log", "log.lammps", "-screen", "none"])
        .current_dir(&dir)
        .env("OMP_NUM_THREADS", "1")
        .output()
        .expect("run LAMMPS");
    let log = std::fs::read_to_string(dir.join("log.lammps")).unwrap_or_default();
    // "Loop time of 12.3 on 1 procs for 2000 steps with 20000 atoms"
    let Some(line) = log.lines().rfind(|l| l.starts_with("Loop time of")) else {
        println!("LAMMPS did not finish; see {}/log.lammps\n{}", dir.display(), String::from_utf8_lossy(&out.stderr));
        return;
    };
    let words: Vec<&str> = line.split_whitespace().collect();
    let secs: f64 = words[3].parse().expect("loop time");
    let theirs = (n as f64 * STEPS as f64) / secs;
    println!("LAMMPS ({lmp}): {line}\n  → {theirs:.3e} particle-steps/s; crushdem / LAMMPS = {:.2}", ours / theirs);
}

/// `packing.data` (atom_style sphere, with velocities and spins) and `in.packing`.
fn write_lammps(w: &crushdem::engine::world::World, dir: &std::path::Path) {
    let p = &w.particles;
    let (mut lo, mut hi) =
        (crushdem::engine::math::Vec2::new(f64::MAX, f64::MAX), crushdem::engine::math::Vec2::new(f64::MIN, f64::MIN));
    for s in &w.walls.segments {
        for q in [s.a, s.b] {
            lo = crushdem::engine::math::Vec2::new(lo.x.min(q.x), lo.y.min(q.y));
            hi = crushdem::engine::math::Vec2::new(hi.x.max(q.x), hi.y.max(q.y));
        }
    }
    let mut d = String::new();
    let _ = writeln!(d, "crushdem bench packing\n\n{} atoms\n1 atom types\n", p.len());
    let _ = writeln!(d, "{:e} {:e} xlo xhi\n{:e} {:e} ylo yhi\n-0.5 0.5 zlo zhi\n", lo.x, hi.x, lo.y, hi.y);
    let _ = writeln!(d, "Atoms # sphere\n");
    for k in 0..p.len() {
        // The density column is overridden by `set density/disc` (mass = ρ π r² per unit thickness).
        let _ = writeln!(d, "{} 1 {:e} 1900 {:e} {:e} 0", k + 1, 2.0 * p.radius_m[k], p.x[k].x, p.x[k].y);
    }
    let _ = writeln!(d, "\nVelocities\n");
    for k in 0..p.len() {
        let _ = writeln!(d, "{} {:e} {:e} 0 0 0 {:e}", k + 1, p.v[k].x, p.v[k].y, p.omega[k]);
    }
    std::fs::write(dir.join("packing.data"), d).expect("packing.data");

    let m = &w.materials[0];
    let law = &m.law;
    let (eta_n, eta_t) = match law.damping {
        crushdem::engine::contact::Damping::Constant { normal_n_s_m, tangential_n_s_m } => {
            (normal_n_s_m, tangential_n_s_m)
        }
        crushdem::engine::contact::Damping::Ratio { .. } => panic!("the bench packing uses constant dashpots"),
    };
    let model = format!(
        "hooke {:e} {:e} tangential linear_history {:e} {} {} damping velocity",
        law.normal_stiffness_n_m,
        eta_n,
        law.tangential_stiffness_n_m,
        eta_t / eta_n,
        law.friction
    );
    let g = w.gravity_m_s2;
    let input = format!(
        "# The crushdem bench packing under crushdem's law and step (written by benches/lammps.rs).
dimension 2
units si
atom_style sphere
boundary f f p
newton off
comm_modify vel yes
read_data packing.data
set group all density/disc {rho}
pair_style granular
pair_coeff * * {model}
neighbor {skin:e} bin
neigh_modify delay 0 every 1 check yes
fix walls_x all wall/gran granular {model} xplane {x0:e} {x1:e}
fix walls_y all wall/gran granular {model} yplane {y0:e} {y1:e}
fix gravity all gravity {gm:e} vector {gx:e} {gy:e} 0
fix integrate all nve/sphere disc
fix plane all enforce2d
timestep {dt:e}
thermo 1000
run {STEPS}
",
        rho = m.density_kg_m3,
        skin = w.verlet.skin_m,
        x0 = lo.x,
        x1 = hi.x,
        y0 = lo.y,
        y1 = hi.y,
        gm = g.norm(),
        gx = g.x / g.norm().max(1e-300),
        gy = g.y / g.norm().max(1e-300),
        dt = w.dt_s,
    );
    std::fs::write(dir.join("in.packing"), input).expect("in.packing");
}
