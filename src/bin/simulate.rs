//! `simulate [SCENE.toml] [--set key=value ...] [--seed N] [--threads N]`
//!
//! Thin: parse arguments, load the scene, run the stages, print a summary.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use crushdem::measure;
use crushdem::scene::Scene;
use crushdem::sink::{EventSink, SinkResult};
use crushdem::stages::{Stage, StageOutcome};
use crushdem::world::{EngineError, World};

/// The embedded default scene: a small gravity deposition that runs in seconds.
const DEFAULT_SCENE: &str = include_str!("../../examples/deposition.toml");

#[derive(Parser, Debug)]
#[command(version, about = "Run a crushdem scene")]
struct Args {
    /// Scene file (TOML). Without one, the embedded deposition example runs.
    scene: Option<PathBuf>,
    /// Override any scene key, e.g. --set time_step.safety_factor=0.3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Random seed (overrides the scene's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// No progress lines on stderr.
    #[arg(long, short)]
    quiet: bool,
}

struct Progress {
    every: u64,
    verbose: bool,
    started: Instant,
    stage_started: Instant,
    stage_name: String,
}

impl EventSink for Progress {
    fn stage_started(&mut self, w: &World, i: usize, s: &Stage) -> SinkResult {
        self.stage_started = Instant::now();
        self.stage_name = s.name.clone();
        if self.verbose {
            eprintln!(
                "stage {i} `{}`: {} particles, Δt = {:.3e} s ({:.2} × limit {:.3e} s, {:?})",
                s.name,
                w.particles.len(),
                w.dt_s,
                w.dt_s / w.limit.dt_s,
                w.limit.dt_s,
                w.limit.mode
            );
        }
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        if self.verbose && w.step % self.every == 0 {
            let rate = w.step as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            eprintln!(
                "  [{}] step {} t = {:.4e} s  KE = {:.3e} J  contacts {}  {:.0} steps/s",
                self.stage_name,
                w.step,
                w.time_s,
                w.energy.kinetic_j,
                w.contacts.record.iter().filter(|r| r.active).count(),
                rate
            );
        }
        Ok(())
    }
    fn stage_ended(&mut self, w: &World, i: usize, s: &Stage, o: &StageOutcome) -> SinkResult {
        if self.verbose {
            eprintln!(
                "stage {i} `{}` ended ({:?}) after {} steps, {:.4e} s simulated, {:.2} s wall, UFR {:.2e}",
                s.name,
                o.reason,
                o.steps,
                o.time_s,
                self.stage_started.elapsed().as_secs_f64(),
                measure::unbalanced_force_ratio(w)
            );
        }
        Ok(())
    }
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn real_main() -> Result<()> {
    let args = Args::parse();
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    let mut overrides = args.set.clone();
    if let Some(seed) = args.seed {
        overrides.insert(0, format!("seed={seed}"));
    }
    let mut scene = match &args.scene {
        Some(p) => Scene::from_file(p, &overrides)?,
        None => Scene::from_str(DEFAULT_SCENE, "<embedded deposition.toml>", None, &overrides)?,
    };
    let verbose = !args.quiet;
    let mut progress = Progress {
        every: scene.output.progress_interval_steps,
        verbose,
        started: Instant::now(),
        stage_started: Instant::now(),
        stage_name: String::new(),
    };
    let t0 = Instant::now();
    let result = crushdem::stages::run(&mut scene.world, &scene.stages, &mut progress);
    let wall = t0.elapsed().as_secs_f64();
    summary(&scene, wall);
    match result {
        Ok(_) => Ok(()),
        Err(e @ EngineError::Interrupted { .. }) => Err(e.into()),
        Err(e) => Err(anyhow::Error::new(e).context(format!("scene {} failed", scene.file))),
    }
}

fn summary(scene: &Scene, wall_s: f64) {
    let w = &scene.world;
    let e = &w.energy;
    let (have, put_in) = measure::energy_balance(w);
    println!("scene           {} ({})", scene.name, scene.file);
    println!(
        "particles       {}   contacts {} (+{} wall)   coordination {:.2}",
        w.particles.len(),
        w.contacts.record.iter().filter(|r| r.active).count(),
        w.contacts.wrecord.iter().filter(|r| r.active).count(),
        measure::coordination_number(w)
    );
    println!(
        "steps           {}   simulated {:.4e} s   Δt {:.3e} s (limit {:.3e} s, {:?})",
        w.step, w.time_s, w.dt_s, w.limit.dt_s, w.limit.mode
    );
    println!(
        "wall time       {:.2} s   {:.3e} particle-steps/s   {} neighbour rebuilds",
        wall_s,
        w.step as f64 * w.particles.len() as f64 / wall_s.max(1e-9),
        w.verlet.rebuilds
    );
    println!(
        "energy (J)      kinetic {:.4e}  stored {:.4e}  dissipated {:.4e} (normal {:.4e}, tangential {:.4e})",
        e.kinetic_j,
        measure::stored_energy(w),
        e.dissipated_normal_j + e.dissipated_tangential_j,
        e.dissipated_normal_j,
        e.dissipated_tangential_j
    );
    println!(
        "                work of gravity {:.4e}  work of walls {:.4e}  balance error {:.3e}",
        e.gravity_work_j,
        e.wall_work_j,
        if put_in.abs() > 0.0 { (have - put_in) / put_in.abs() } else { 0.0 }
    );
    println!(
        "max overlap     {:.3e} of the smaller radius   unbalanced force ratio {:.3e}",
        w.max_overlap_ratio,
        measure::unbalanced_force_ratio(w)
    );
    for (name, f) in measure::wall_forces(w) {
        println!("wall `{name}`      force ({:.4e}, {:.4e}) N/m", f.x, f.y);
    }
}
