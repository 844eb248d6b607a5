//! The peers' throughput case (`common::peers`: 20 000 settled discs of 2.5–10 mm, the study's law
//! with a constant dashpot η_n = 696.35 N·s/m, η_s = 0, explicit dashpots, Δt = 3e-6 s) stepped
//! 4 000 times by crushdem in every form of its pair loop this processor runs (`engine::simd`),
//! and, when `lmp` (Debian: `apt install lammps`) is on PATH, by LAMMPS in its two styles for
//! this law, one after the other in the same run:
//!
//! - `pair_style gran/hooke/history` (the faster, the one users pick): k_n, k_t, γ_n, γ_t = 0,
//!   μ; its dashpot is m_eff γ_n, so γ_n = η_n / m_eff of two discs of the mean mass (the same
//!   dashpot for that pair, not for every pair: the same work per contact);
//! - `pair_style granular` with `hooke` (k_n, η_n), `damping velocity` (a constant dashpot, the
//!   study's exactly) and `tangential linear_history` (k_t, η_t/η_n = 0, μ);
//!
//! each with `set density/disc`, `fix nve/sphere disc`, `enforce2d`, the box as `fix wall/gran`
//! planes of the same model, the same Δt and skin, one process. Prints the processor, each rate
//! and the ratios; crushdem's time is its steps' loop, LAMMPS's its `Loop time`.
//!
//! `RAYON_NUM_THREADS=1 cargo bench --bench lammps` for the one-core comparison (LAMMPS runs on
//! one MPI rank, `OMP_NUM_THREADS=1`). `LAMMPS_BENCH_ROUNDS=3` repeats every run three times,
//! alternating, and reports medians. Files go to `target/lammps/`.

mod common;

use std::fmt::Write as _;
use std::process::Command;
use std::time::Instant;

use crushdem::engine::simd::{self, Path};

const N: usize = 20_000;
const STEPS: u64 = 4000;
/// Steps under gravity after the bed is dropped into place (`common::peers`).
const SETTLE_STEPS: u64 = 3000;

/// The two LAMMPS styles: name, input file.
const STYLES: [(&str, &str); 2] = [("gran/hooke/history", "in.hooke_history"), ("granular hooke", "in.granular")];

fn main() {
    common::pool();
    println!("{}", common::machine());
    let settled = common::peers(N, SETTLE_STEPS);
    let active = settled.contacts.record.iter().filter(|r| r.active).count();
    println!(
        "case: {N} discs, {} candidate pairs, {active} contacts ({:.2} per disc), Δt {:.1e} s, {STEPS} steps, {} threads",
        settled.contacts.pair_count(),
        active as f64 / N as f64,
        settled.dt_s,
        rayon::current_num_threads()
    );
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/lammps");
    std::fs::create_dir_all(&dir).expect("target/lammps");
    write_lammps(&settled, &dir);

    let rounds: usize = std::env::var("LAMMPS_BENCH_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let paths: Vec<Path> = Path::ALL.into_iter().filter(|p| p.runs_here()).collect();
    let lmp = ["lmp", "lmp_serial", "lmp_stable"].into_iter().find(|b| Command::new(b).arg("-h").output().is_ok());
    if lmp.is_none() {
        println!("LAMMPS not found (Debian: sudo apt install lammps); its inputs are in {}", dir.display());
    }
    let mut ours: Vec<Vec<f64>> = vec![Vec::new(); paths.len()];
    let mut theirs: Vec<Vec<f64>> = vec![Vec::new(); STYLES.len()];
    for _ in 0..rounds {
        for (k, &path) in paths.iter().enumerate() {
            simd::set_path(path).expect("a form this processor runs");
            let mut w = settled.clone();
            // One warm-up step, then the timed steps.
            crushdem::engine::stepper::step(&mut w).expect("step");
            let t = Instant::now();
            for _ in 0..STEPS {
                crushdem::engine::stepper::step(&mut w).expect("step");
            }
            let rate = (N as f64 * STEPS as f64) / t.elapsed().as_secs_f64();
            println!("crushdem ({path}): {rate:.3e} particle-steps/s");
            ours[k].push(rate);
        }
        let Some(lmp) = lmp else { continue };
        for (k, (style, input)) in STYLES.iter().enumerate() {
            match run_lammps(lmp, &dir, input) {
                Ok(secs) => {
                    let rate = (N as f64 * STEPS as f64) / secs;
                    println!("LAMMPS {style} ({lmp}): loop {secs:.2} s, {rate:.3e} particle-steps/s");
                    theirs[k].push(rate);
                }
                Err(e) => println!("LAMMPS {style}: {e}"),
            }
        }
    }
    let ours: Vec<f64> = ours.into_iter().map(common::median).collect();
    let scalar = ours[0];
    println!("\nmedians of {rounds} round(s), {} threads:", rayon::current_num_threads());
    for (path, rate) in paths.iter().zip(&ours) {
        let mut line = format!("  crushdem {path:>7}: {rate:.3e} particle-steps/s, {:.2}× scalar", rate / scalar);
        for ((style, _), t) in STYLES.iter().zip(&theirs) {
            if !t.is_empty() {
                let _ = write!(line, ", {:.2}× LAMMPS {style}", rate / common::median(t.clone()));
            }
        }
        println!("{line}");
    }
    for ((style, _), t) in STYLES.iter().zip(&theirs) {
        if !t.is_empty() {
            println!("  LAMMPS {style}: {:.3e} particle-steps/s", common::median(t.clone()));
        }
    }
}

/// LAMMPS's loop time in seconds for `input` (in `dir`, one rank, one OpenMP thread).
fn run_lammps(lmp: &str, dir: &std::path::Path, input: &str) -> Result<f64, String> {
    let log = format!("log.{input}");
    let out = Command::new(lmp)
        .args(["-in", input, "-log", &log, "-screen", "none"])
        .current_dir(dir)
        .env("OMP_NUM_THREADS", "1")
        .output()
        .map_err(|e| format!("cannot run: {e}"))?;
    let text = std::fs::read_to_string(dir.join(&log)).unwrap_or_default();
    // "Loop time of 12.3 on 1 procs for 4000 steps with 20000 atoms"
    let line = text.lines().rfind(|l| l.starts_with("Loop time of")).ok_or_else(|| {
        format!("did not finish; see {}/{log}\n{}", dir.display(), String::from_utf8_lossy(&out.stderr))
    })?;
    line.split_whitespace().nth(3).and_then(|s| s.parse().ok()).ok_or_else(|| format!("cannot read `{line}`"))
}

/// `packing.data` (atom_style sphere, with velocities and spins) and the two styles' inputs.
fn write_lammps(w: &crushdem::engine::world::World, dir: &std::path::Path) {
    use crushdem::engine::math::Vec2;
    let p = &w.particles;
    let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
    for s in &w.walls.segments {
        for q in [s.a, s.b] {
            lo = Vec2::new(lo.x.min(q.x), lo.y.min(q.y));
            hi = Vec2::new(hi.x.max(q.x), hi.y.max(q.y));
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
    let granular = format!(
        "hooke {:e} {:e} tangential linear_history {:e} {} {} damping velocity",
        law.normal_stiffness_n_m,
        eta_n,
        law.tangential_stiffness_n_m,
        eta_t / eta_n,
        law.friction
    );
    // gran/hooke/history's dashpot is m_eff γ: γ from the mean disc's m_eff (m/2).
    let mean_mass = p.mass_kg.iter().sum::<f64>() / p.len() as f64;
    let m_eff = 0.5 * mean_mass;
    let hooke_history = format!(
        "{:e} {:e} {:e} {:e} {} 1",
        law.normal_stiffness_n_m,
        law.tangential_stiffness_n_m,
        eta_n / m_eff,
        eta_t / m_eff,
        law.friction
    );
    let g = w.gravity_m_s2;
    let common = |pair: &str, wall: &str| {
        format!(
            "# The crushdem bench packing under crushdem's law and step (written by benches/lammps.rs).
dimension 2
units si
atom_style sphere
boundary f f p
newton off
comm_modify vel yes
read_data packing.data
set group all density/disc {rho}
{pair}
neighbor {skin:e} bin
neigh_modify delay 0 every 1 check yes
fix walls_x all wall/gran {wall} xplane {x0:e} {x1:e}
fix walls_y all wall/gran {wall} yplane {y0:e} {y1:e}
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
        )
    };
    let files = [
        (
            STYLES[0].1,
            common(
                &format!("pair_style gran/hooke/history {hooke_history}\npair_coeff * *"),
                &format!("hooke/history {hooke_history}"),
            ),
        ),
        (
            STYLES[1].1,
            common(&format!("pair_style granular\npair_coeff * * {granular}"), &format!("granular {granular}")),
        ),
    ];
    for (name, text) in files {
        std::fs::write(dir.join(name), text).expect("LAMMPS input");
    }
}
