//! `simulate [SCENE.toml] [-o RUN_DIR] [--format mcap|hdf5|both] [--seed N] [--threads N] [--set key=value ...]`
//! `simulate --resume RUN_DIR` — continue a run from its newest checkpoint.
//!
//! Thin: parse arguments, load the scene, open the log, run the stages, print a summary.
//! SIGINT/SIGTERM stop the run cleanly (the log is finalised); a second SIGINT exits at once.

mod progress;
mod report;
mod setup;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use crushdem::engine::sink::Tee;
use crushdem::engine::stage::StageOutcome;
use crushdem::engine::world::EngineError;
use crushdem::io::specimen_file::{self, SPECIMEN_FILE};
use crushdem::lab::specimen::SpecimenCapture;

use progress::Progress;
use report::{print_specimen, summary, write_timing};
use setup::{fresh, lock_run_dir, resume, Setup, RESUMING};

/// The embedded default scene: a small gravity deposition that runs in seconds.
const DEFAULT_SCENE: &str = include_str!("../../../examples/deposition.toml");

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Format {
    Mcap,
    Hdf5,
    Both,
}

#[derive(Parser, Debug)]
#[command(version, about = "Run a crushdem scene and log everything it asks for")]
struct Args {
    /// Scene file (TOML). Without one, the embedded deposition example runs.
    scene: Option<PathBuf>,
    /// Run directory for the log (run.mcap / run.h5). Default: runs/<scene name>.
    #[arg(short, long, value_name = "RUN_DIR")]
    out: Option<PathBuf>,
    /// Log format.
    #[arg(long, value_enum, default_value = "mcap")]
    format: Format,
    /// Override any scene key, e.g. --set time_step.safety_factor=0.3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Random seed (overrides the scene's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Replace a log already in RUN_DIR.
    #[arg(long)]
    force: bool,
    /// No progress on stderr.
    #[arg(long, short)]
    quiet: bool,
    /// Continue the run in RUN_DIR from its newest checkpoint (`output.checkpoint_interval_steps`):
    /// the log is rebuilt up to the checkpoint and goes on exactly as the uninterrupted run's.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["scene", "out", "set", "seed", "force", "format"])]
    resume: Option<PathBuf>,
    /// Stop cleanly after step N (the log is finalised, exit code 75): a run split into jobs of a
    /// known length, each resumed by the next with `--resume`.
    #[arg(long, value_name = "N")]
    stop_at_step: Option<u64>,
}

fn main() {
    match real_main() {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            note(format!("error: {e:#}"));
            std::process::exit(1);
        }
    }
}

/// More worker threads than this only cost time (each is an OS thread with its own stack).
fn max_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |p| p.get())
}

/// A line on stdout; a closed stdout (`simulate | head`) is not an error of the run.
fn say(line: impl std::fmt::Display) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// A line on stderr, likewise.
fn note(line: impl std::fmt::Display) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

fn real_main() -> Result<i32> {
    let args = Args::parse();
    start_workers(args.threads)?;
    let mut setup = match &args.resume {
        Some(dir) if !dir.is_dir() => bail!("--resume {}: no such run directory", dir.display()),
        Some(dir) => resume(dir, lock_run_dir(dir)?)?,
        None => fresh(&args)?,
    };
    plan_checkpoints(&mut setup);
    let signals = Signals::install()?;
    let mut progress = progress(&args, &setup.scene, &signals);
    let mut capture = specimen_capture(&setup.scene);

    let (t0, step0) = (Instant::now(), setup.scene.world.step);
    let result = run(&mut setup, &mut progress, capture.as_mut());
    if setup.resume.is_some() {
        replace_resumed_log(&setup.run_dir, &result)?;
    }
    let wall = t0.elapsed().as_secs_f64();

    write_timing(&setup.run_dir, &setup.scene, (wall, step0));
    summary(&setup.scene, (wall, step0), &setup.run_dir, &setup.names, &setup.logger.stats);
    if let (Ok(_), Some(c)) = (&result, &capture) {
        if !save_specimen(&setup, c)? {
            return Ok(1);
        }
    }
    Ok(exit_code(result, &setup, &signals, capture.as_ref()))
}

/// The worker pool: `--threads`, capped at what only costs time beyond (default: all cores).
fn start_workers(threads: Option<usize>) -> Result<()> {
    let threads = match threads {
        Some(n) if n > max_threads() => {
            note(format!(
                "warning: --threads {n}: this machine runs {} threads at once; using {} (results do not depend on it)",
                std::thread::available_parallelism().map_or(1, |p| p.get()),
                max_threads()
            ));
            max_threads()
        }
        n => n.unwrap_or(0),
    };
    // The stepping thread is one of the workers: with one thread every step runs inline, and
    // with more the main thread works instead of waiting for the pool.
    rayon::ThreadPoolBuilder::new().num_threads(threads).use_current_thread().build_global().context("--threads")?;
    if let Some(why) = &crushdem::engine::simd::selection().note {
        note(format!("warning: {why} (results do not depend on it)"));
    }
    Ok(())
}

/// Checkpoints every `output.checkpoint_interval_steps`, and the state at every stage's end
/// (`output.states`, into `RUN_DIR/states/`), if the scene asks for them.
fn plan_checkpoints(setup: &mut Setup) {
    let scene = &setup.scene;
    if scene.output.save_states {
        setup.logger.states_into(setup.run_dir.join("states"));
    }
    if let Some(n) = scene.output.checkpoint_interval_steps {
        setup.logger.checkpoint_into(crushdem::io::log::logger::CheckpointPlan {
            dir: crushdem::io::log::checkpoint::dir_of(&setup.run_dir),
            interval_steps: n,
            keep: scene.output.checkpoints_kept,
            scene_dir: setup.scene_dir.take(),
            last_step: None,
        });
    }
}

/// SIGINT and SIGTERM, raised by the handlers; the run stops cleanly at the next step.
struct Signals {
    sigint: Arc<AtomicBool>,
    sigterm: Arc<AtomicBool>,
}

impl Signals {
    fn install() -> Result<Self> {
        let sigint = Arc::new(AtomicBool::new(false));
        let sigterm = Arc::new(AtomicBool::new(false));
        // A second SIGINT while the first is being honoured exits at once.
        signal_hook::flag::register_conditional_shutdown(signal_hook::consts::SIGINT, 130, sigint.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGINT, sigint.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGTERM, sigterm.clone())?;
        Ok(Signals { sigint, sigterm })
    }

    /// The exit code of an interrupted run: 143 for SIGTERM, 130 for SIGINT, else 75 (`--stop-at-step`).
    fn exit_code(&self) -> i32 {
        if self.sigterm.load(Ordering::Relaxed) {
            143
        } else if self.sigint.load(Ordering::Relaxed) {
            130
        } else {
            75
        }
    }
}

/// Stage lines and status lines on stderr, and a progress bar below them when stderr is a terminal.
fn progress(args: &Args, scene: &crushdem::io::scene::Scene, signals: &Signals) -> Progress {
    Progress {
        lines: !args.quiet,
        bar: progress::bar(std::io::stderr().is_terminal(), args.quiet),
        clock: progress::StageClock::new(scene.stages.clone()),
        stage_started: Instant::now(),
        sigint: signals.sigint.clone(),
        sigterm: signals.sigterm.clone(),
        interval_steps: scene.output.progress_interval_steps,
        stop_at: args.stop_at_step,
        step: scene.world.step,
        shear_box: scene.shear_box.clone(),
    }
}

/// What catches the prepared specimen, when the scene prepares one.
fn specimen_capture(scene: &crushdem::io::scene::Scene) -> Option<SpecimenCapture> {
    scene.specimen.as_ref().map(|p| SpecimenCapture {
        spec: p.spec.clone(),
        draw: p.draw.clone(),
        first_box_group: p.first_box_group,
        last_stage: p.stage_count - 1,
        captured: None,
    })
}

/// Runs the stages (from the checkpoint's cursor when resuming), reporting to the progress
/// display, the logger and the specimen capture.
fn run(
    setup: &mut Setup,
    progress: &mut Progress,
    capture: Option<&mut SpecimenCapture>,
) -> Result<Vec<StageOutcome>, EngineError> {
    let mut sinks = Tee(vec![progress, &mut setup.logger]);
    if let Some(c) = capture {
        sinks.0.push(c);
    }
    crushdem::engine::stages::run_from(&mut setup.scene.world, &setup.scene.stages, &mut sinks, setup.resume)
}

/// The resumed log is finished: it replaces the one it was rebuilt from. A log that could not be
/// finished stays beside it, for the next resume to weigh.
fn replace_resumed_log(run_dir: &Path, result: &Result<Vec<StageOutcome>, EngineError>) -> Result<()> {
    if matches!(result, Err(EngineError::Sink { .. })) {
        note(format!("the resumed log stays in {RESUMING}; run.mcap is the log as it was before this resume"));
    } else {
        std::fs::rename(run_dir.join(RESUMING), run_dir.join("run.mcap"))
            .with_context(|| format!("cannot rename {RESUMING} to run.mcap in {}", run_dir.display()))?;
    }
    Ok(())
}

/// The specimen a preparation captured: printed, checked against its specification and saved
/// (`output.save_specimen`). False when it fails the check: then it is not saved.
fn save_specimen(setup: &Setup, capture: &SpecimenCapture) -> Result<bool> {
    let SpecimenCapture { captured: Some((report, world)), spec, .. } = capture else { return Ok(true) };
    let (scene, run_dir) = (&setup.scene, &setup.run_dir);
    print_specimen(report);
    if let Err(e) = report.check(spec) {
        note(format!("error: scene {}: {e}", scene.file));
        note(format!("the specimen was not saved; the log in {} holds the whole preparation", run_dir.display()));
        return Ok(false);
    }
    if !report.equilibrated {
        note(format!(
            "warning: the specimen did not reach specimen.equilibrium.unbalanced_force_ratio_below = {} within \
             max_time_s = {} s (it has {:.3e}); it is saved as it is",
            spec.equilibrium.unbalanced_force_ratio_below, spec.equilibrium.max_time_s, report.unbalanced_force_ratio
        ));
    }
    if scene.output.save_specimen {
        let path = run_dir.join(SPECIMEN_FILE);
        let provenance = specimen_file::provenance(setup.logger.info(), world, spec, report);
        specimen_file::write(&path, world, &provenance).map_err(|e| anyhow::anyhow!(e))?;
        say(format!("specimen        {}", path.display()));
    }
    Ok(true)
}

/// How the run ended, for whoever started it: 0; an interruption's code, with how to go on; or 1
/// with what failed, where, and a hint when a specimen's preparation failed.
fn exit_code(
    result: Result<Vec<StageOutcome>, EngineError>,
    setup: &Setup,
    signals: &Signals,
    capture: Option<&SpecimenCapture>,
) -> i32 {
    let (scene, run_dir) = (&setup.scene, &setup.run_dir);
    match result {
        Ok(_) => 0,
        Err(e @ EngineError::Interrupted { .. }) => {
            note(format!("{e}; the log is complete up to that step"));
            if scene.output.checkpoint_interval_steps.is_some() {
                note(format!("continue it with: simulate --resume {}", run_dir.display()));
            }
            signals.exit_code()
        }
        Err(e) => {
            note(format!("error: scene {} failed: {e}", scene.file));
            if let (Some(c), EngineError::Instability { .. }) = (capture, &e) {
                if c.captured.is_none() {
                    note(format!(
                        "hint: this happened while preparing the specimen: specimen.void_ratio = {} may be denser \
                         than this grading packs at specimen.compaction.friction = {} (ask for a looser e₀, a lower \
                         friction, or a slower compaction)",
                        c.spec.void_ratio, c.spec.compaction_friction
                    ));
                }
            }
            note(format!("the log in {} holds everything up to step {}", run_dir.display(), scene.world.step));
            1
        }
    }
}
