//! `simulate [SCENE.toml] [-o RUN_DIR] [--format mcap|hdf5|both] [--seed N] [--threads N] [--set key=value ...]`
//! `simulate --resume RUN_DIR` — continue a run from its newest checkpoint.
//!
//! Thin: parse arguments, load the scene, open the log, run the stages, print a summary.
//! SIGINT/SIGTERM stop the run cleanly (the log is finalised); a second SIGINT exits at once.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use crushdem::engine::measure;
use crushdem::engine::sink::{EventSink, SinkResult, Tee};
use crushdem::engine::stage::{Stage, StageOutcome};
use crushdem::engine::world::{EngineError, World};
use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};
use crushdem::io::scene::Scene;
use crushdem::io::specimen_file::{self, SPECIMEN_FILE};
use crushdem::lab::shear::{describe, measure as measure_shear};
use crushdem::lab::specimen::{SpecimenCapture, SpecimenReport};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The embedded default scene: a small gravity deposition that runs in seconds.
const DEFAULT_SCENE: &str = include_str!("../../examples/deposition.toml");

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

/// A run ready to go: the scene (whose world may come from a checkpoint), its folder and log.
struct Setup {
    scene: Scene,
    run_dir: PathBuf,
    names: Vec<&'static str>,
    logger: Logger,
    run_id: String,
    scene_sha: String,
    scene_dir: Option<PathBuf>,
    resume: Option<crushdem::engine::stage::Cursor>,
    /// Held until the process ends.
    lock: RunLock,
}

/// Stage lines on stderr, and a progress bar when stderr is a terminal.
struct Progress {
    lines: bool,
    bar: ProgressBar,
    stage_started: Instant,
    stage_step0: u64,
    stage_t0: f64,
    stage: Option<Stage>,
    sigint: Arc<AtomicBool>,
    sigterm: Arc<AtomicBool>,
    /// Without a terminal, a status line every this many steps (`output.progress_interval_steps`).
    interval_steps: u64,
    /// `--stop-at-step`, and the last step seen.
    stop_at: Option<u64>,
    step: u64,
    /// The simple-shear apparatus whose state the status lines show.
    shear_box: Option<crushdem::lab::shear::ShearBox>,
}

impl Progress {
    fn fraction(&self, w: &World) -> f64 {
        let Some(s) = &self.stage else { return 0.0 };
        let by_steps = s.max_steps.map_or(0.0, |n| (w.step - self.stage_step0) as f64 / n.max(1) as f64);
        let by_time = s.max_time_s.map_or(0.0, |t| (w.time_s - self.stage_t0) / t);
        by_steps.max(by_time).clamp(0.0, 1.0)
    }
    fn say(&self, line: String) {
        if self.lines {
            self.bar.suspend(|| note(&line));
        }
    }
}

impl EventSink for Progress {
    fn stage_started(&mut self, w: &World, i: usize, s: &Stage) -> SinkResult {
        self.stage_started = Instant::now();
        self.stage_step0 = w.step;
        self.stage_t0 = w.time_s;
        self.stage = Some(s.clone());
        self.bar.reset();
        self.bar.set_position(0);
        self.say(format!(
            "stage {i} `{}`: {} particles, Δt = {:.3e} s ({:.2} × the limit {:.3e} s set by {})",
            s.name,
            w.particles.len(),
            w.dt_s,
            w.dt_s / w.limit.dt_s,
            w.limit.dt_s,
            w.limit.mode
        ));
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        self.step = w.step;
        if !self.bar.is_hidden() && w.step.is_multiple_of(128) {
            let name = self.stage.as_ref().map_or("", |s| s.name.as_str());
            let rate = (w.step - self.stage_step0) as f64 / self.stage_started.elapsed().as_secs_f64().max(1e-9);
            self.bar.set_position((self.fraction(w) * 1000.0) as u64);
            self.bar.set_message(format!("{name} step {} t={:.3e}s {:.0} steps/s", w.step, w.time_s, rate));
        } else if self.lines && self.bar.is_hidden() && w.step.is_multiple_of(self.interval_steps.max(1)) {
            // A log file or a cluster job's output: where the run is, and the shear state if any.
            let name = self.stage.as_ref().map_or("", |s| s.name.as_str());
            let rate = (w.step - self.stage_step0) as f64 / self.stage_started.elapsed().as_secs_f64().max(1e-9);
            let shear =
                self.shear_box.as_ref().map_or(String::new(), |sb| format!("; {}", describe(&measure_shear(w, sb))));
            self.say(format!(
                "  step {} t = {:.4e} s, `{name}` {:.1} %, {} particles, Δt = {:.3e} s, {:.3e} particle-steps/s{shear}",
                w.step,
                w.time_s,
                100.0 * self.fraction(w),
                w.particles.len(),
                w.dt_s,
                rate * w.particles.len() as f64
            ));
        }
        Ok(())
    }
    fn stage_ended(&mut self, w: &World, i: usize, s: &Stage, o: &StageOutcome) -> SinkResult {
        self.say(format!(
            "stage {i} `{}` ended ({}) after {} steps, {:.4e} s simulated, {:.2} s wall, UFR {:.2e}",
            s.name,
            o.reason.as_str(),
            o.steps,
            o.time_s,
            self.stage_started.elapsed().as_secs_f64(),
            measure::unbalanced_force_ratio(w)
        ));
        if let Some(sb) = &self.shear_box {
            self.say(format!("    {}", describe(&measure_shear(w, sb))));
        }
        Ok(())
    }
    fn warning(&mut self, _w: &World, message: &str) -> SinkResult {
        // Warnings show even with --quiet.
        self.bar.suspend(|| note(format!("warning: {message}")));
        Ok(())
    }
    fn run_ended(&mut self, _w: &World, _r: Result<(), &EngineError>) -> SinkResult {
        self.bar.finish_and_clear();
        Ok(())
    }
    fn interrupted(&self) -> bool {
        self.sigint.load(Ordering::Relaxed)
            || self.sigterm.load(Ordering::Relaxed)
            || self.stop_at.is_some_and(|s| self.step >= s)
    }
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

/// Creates the run directory and refuses to overwrite a log unless asked to.
fn prepare_run_dir(dir: &Path, names: &[&str], force: bool) -> Result<RunLock> {
    // Locked before anything in it is looked at or replaced.
    let lock = lock_run_dir(dir)?;
    for n in names {
        let p = dir.join(n);
        if p.exists() && !force {
            bail!("{} already holds a log; choose another -o or pass --force to replace it", p.display());
        }
    }
    // Writability is checked by creating the log itself, before the first step.
    if let Some(free) = free_bytes(dir) {
        if free < 1 << 20 {
            bail!("the run directory {} has only {free} bytes free", dir.display());
        }
    }
    Ok(lock)
}

#[cfg(not(unix))]
fn free_bytes(_dir: &Path) -> Option<u64> {
    None
}

#[cfg(unix)]
fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a valid NUL-terminated path and `s` a properly sized out-parameter.
    let rc = unsafe { libc::statvfs(c.as_ptr(), &mut s) };
    (rc == 0).then(|| s.f_bavail as u64 * s.f_frsize as u64)
}

fn fresh(args: &Args) -> Result<Setup> {
    let mut overrides = args.set.clone();
    if let Some(seed) = args.seed {
        overrides.insert(0, format!("seed={seed}"));
    }
    let scene = match &args.scene {
        Some(p) => Scene::from_file(p, &overrides)?,
        None => Scene::from_str(DEFAULT_SCENE, "<embedded deposition.toml>", None, &overrides)?,
    };
    let run_dir = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&scene.name));
    let want_mcap = matches!(args.format, Format::Mcap | Format::Both);
    let want_hdf5 = matches!(args.format, Format::Hdf5 | Format::Both);
    if want_hdf5 && !cfg!(feature = "hdf5") {
        bail!("--format {:?}: this build has no HDF5 support; rebuild with `cargo build --release --features hdf5` (needs libhdf5-dev)", args.format);
    }
    let mut names = Vec::new();
    if want_mcap {
        names.push("run.mcap");
    }
    if want_hdf5 {
        names.push("run.h5");
    }
    let lock = prepare_run_dir(&run_dir, &names, args.force)?;
    // Checkpoints of an earlier run here must not be resumed into this one.
    let ck_dir = crushdem::io::log::checkpoint::dir_of(&run_dir);
    if ck_dir.exists() {
        if !args.force {
            bail!(
                "{} holds checkpoints of an earlier run; --resume it, or pass --force to start over",
                ck_dir.display()
            );
        }
        std::fs::remove_dir_all(&ck_dir).with_context(|| format!("cannot remove {}", ck_dir.display()))?;
    }

    let info = RunInfo::of_scene(&scene, &overrides);
    let (info_run_id, info_scene_sha) = (info.run_id(), info.scene_sha256());
    let log_settings = scene.output.log.clone();
    let sink_err = |e: crushdem::engine::sink::SinkError| anyhow::anyhow!("{e}");
    let mut backends: Vec<Box<dyn Backend>> = Vec::new();
    if want_mcap {
        backends.push(Box::new(McapLog::create(&run_dir.join("run.mcap"), &log_settings).map_err(sink_err)?));
    }
    #[cfg(feature = "hdf5")]
    if want_hdf5 {
        let h5 =
            crushdem::io::log::hdf5_log::Hdf5Log::create(&run_dir.join("run.h5"), &log_settings).map_err(sink_err)?;
        backends.push(Box::new(h5));
    }
    let logger = Logger::new(backends, log_settings, info).with_shear_box(scene.shear_box.clone());
    let scene_dir =
        args.scene.as_ref().and_then(|p| p.canonicalize().ok()).and_then(|p| p.parent().map(Path::to_path_buf));
    Ok(Setup {
        scene,
        run_dir,
        names,
        logger,
        run_id: info_run_id,
        scene_sha: info_scene_sha,
        scene_dir,
        resume: None,
        lock,
    })
}

/// Where a resume builds its log: `run.mcap` stays the only complete copy until this file,
/// rebuilt from it up to the checkpoint and continued, is finished and renamed over it.
const RESUMING: &str = "run.mcap.resuming";
/// The name older builds moved the log aside to while resuming.
const LEGACY_PARTIAL: &str = "run.mcap.partial";

/// Makes `run.mcap` the longest copy of the run an interrupted resume left: a resume's copy
/// that holds more messages than `run.mcap` replaces it (a run is deterministic, so the longer
/// copy of the same run holds the shorter one); one that holds no more is removed.
fn settle_leftovers(run_dir: &Path) -> Result<()> {
    use crushdem::io::log::mcap_log::probe;
    let log = run_dir.join("run.mcap");
    for name in [RESUMING, LEGACY_PARTIAL] {
        let copy = run_dir.join(name);
        if !copy.exists() {
            continue;
        }
        let (c, l) = (probe(&copy), probe(&log));
        if let (Some(a), Some(b)) = (&c.run_id, &l.run_id) {
            if a != b {
                bail!("{} is a log of run {a}, not of this run {b}: move it away before resuming", copy.display());
            }
        }
        if c.messages > l.messages {
            std::fs::rename(&copy, &log).with_context(|| format!("cannot rename {} to run.mcap", copy.display()))?;
            note(format!(
                "note: kept {name}, left by an interrupted resume: it holds {} messages of the run, run.mcap {}",
                c.messages, l.messages
            ));
        } else {
            std::fs::remove_file(&copy).with_context(|| format!("cannot remove {}", copy.display()))?;
            note(format!(
                "note: removed {name}, left by an interrupted resume: its {} messages are all in run.mcap",
                c.messages
            ));
        }
    }
    Ok(())
}

/// The newest checkpoint of `run_dir` that belongs to its log, its scene re-read, and the log
/// rebuilt up to it in `run.mcap.resuming`.
fn resume(run_dir: &Path, lock: RunLock) -> Result<Setup> {
    use crushdem::io::log::checkpoint;
    if run_dir.join("run.h5").exists() {
        bail!("{}: the run has an HDF5 log; --resume continues MCAP logs only", run_dir.display());
    }
    settle_leftovers(run_dir)?;
    let log = run_dir.join("run.mcap");
    let ck_dir = checkpoint::dir_of(run_dir);
    if !log.exists() {
        // What is wrong with the checkpoints, if anything, is the first thing to say.
        checkpoint::newest(&ck_dir, |_| Ok(()))?;
        bail!("{}: no log to resume (no run.mcap)", run_dir.display());
    }
    let held = crushdem::io::log::mcap_log::probe(&log);
    let Some(run_id) = held.run_id.clone() else {
        bail!("{}: not a crushdem log (it has no `crushdem.run` record), so it cannot be resumed", log.display());
    };
    // Only this run's checkpoints, and only one whose log prefix is there.
    let (path, ck, skipped) = checkpoint::newest(&ck_dir, |ck| {
        let theirs = crushdem::io::log::run_id_of(&ck.scene_toml);
        if theirs != run_id {
            Err(format!(
                "it belongs to another run ({theirs}, seed {}, scene {}), not to this log's run {run_id}",
                ck.seed, ck.scene_file
            ))
        } else if ck.logger.stats.messages > held.messages {
            Err(format!(
                "it needs the log's first {} messages and run.mcap holds {} readable ones",
                ck.logger.stats.messages, held.messages
            ))
        } else {
            Ok(())
        }
    })
    .map_err(|e| anyhow::anyhow!("cannot resume {}: {e}", run_dir.display()))?;
    for s in skipped {
        note(format!("warning: skipped a newer checkpoint: {s}"));
    }
    let mut scene = Scene::from_str(&ck.scene_toml, &ck.scene_file, ck.scene_dir.as_deref(), &[])
        .context("re-reading the checkpoint's scene")?;
    scene.world = ck.world;
    let info = RunInfo {
        scene_name: scene.name.clone(),
        scene_file: ck.scene_file.clone(),
        scene_toml: ck.scene_toml.clone(),
        overrides: ck.overrides.clone(),
        seed: ck.seed,
        threads: rayon::current_num_threads() as u32,
        specimen_source: None,
    };
    let (run_id, scene_sha) = (info.run_id(), info.scene_sha256());
    let next = run_dir.join(RESUMING);
    let settings = scene.output.log.clone();
    let sink_err = |e: crushdem::engine::sink::SinkError| anyhow::anyhow!("{e}");
    let mut mcap = McapLog::create(&next, &settings).map_err(sink_err)?;
    mcap.copy_prefix(&log, ck.logger.stats.messages).map_err(sink_err)?;
    let mut logger = Logger::new(vec![Box::new(mcap)], settings, info).with_shear_box(scene.shear_box.clone());
    logger.restore(ck.logger);
    note(format!(
        "resuming {} from {} (step {}, stage {}), log rebuilt up to it",
        run_dir.display(),
        path.display(),
        scene.world.step,
        ck.cursor.stage
    ));
    Ok(Setup {
        scene,
        run_dir: run_dir.to_path_buf(),
        names: vec!["run.mcap"],
        logger,
        run_id,
        scene_sha,
        scene_dir: ck.scene_dir,
        resume: Some(ck.cursor),
        lock,
    })
}

/// A run directory's writer lock, held while this process lives (the OS drops it when the
/// process ends, however it ends): two writers on one log would interleave their bytes.
struct RunLock(#[allow(dead_code)] std::fs::File);

const LOCK_FILE: &str = ".crushdem.lock";

fn lock_run_dir(dir: &Path) -> Result<RunLock> {
    use std::io::Write;
    if dir.exists() && !dir.is_dir() {
        bail!("output {} exists and is not a directory", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the run directory {}", dir.display()))?;
    let path = dir.join(LOCK_FILE);
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open the run directory's lock {}", path.display()))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            bail!(
                "{} is in use: another simulate ({}) is writing this run; wait for it to end, or choose another -o",
                dir.display(),
                holder.trim()
            );
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("cannot lock the run directory {}", dir.display()))
        }
    }
    let _ = f.set_len(0);
    let _ = write!(f, "process {}", std::process::id());
    Ok(RunLock(f))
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
    let threads = match args.threads {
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
    let setup = match &args.resume {
        Some(dir) if !dir.is_dir() => bail!("--resume {}: no such run directory", dir.display()),
        Some(dir) => resume(dir, lock_run_dir(dir)?)?,
        None => fresh(&args)?,
    };
    let Setup {
        mut scene,
        run_dir,
        names,
        mut logger,
        run_id: info_run_id,
        scene_sha: info_scene_sha,
        scene_dir,
        resume,
        lock: _lock,
    } = setup;
    let resumed = resume.is_some();
    if let Some(n) = scene.output.checkpoint_interval_steps {
        logger.checkpoint_into(crushdem::io::log::logger::CheckpointPlan {
            dir: crushdem::io::log::checkpoint::dir_of(&run_dir),
            interval_steps: n,
            keep: scene.output.checkpoints_kept,
            scene_dir,
            last_step: None,
        });
    }

    let sigint = Arc::new(AtomicBool::new(false));
    let sigterm = Arc::new(AtomicBool::new(false));
    // A second SIGINT while the first is being honoured exits at once.
    signal_hook::flag::register_conditional_shutdown(signal_hook::consts::SIGINT, 130, sigint.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, sigint.clone())?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, sigterm.clone())?;

    let terminal = std::io::stderr().is_terminal();
    let bar = if terminal && !args.quiet {
        let b = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr_with_hz(5));
        b.set_style(
            ProgressStyle::with_template("{spinner} [{bar:16}] {percent:>3}% {wide_msg} ETA {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let mut progress = Progress {
        lines: !args.quiet,
        bar,
        stage_started: Instant::now(),
        stage_step0: 0,
        stage_t0: 0.0,
        stage: None,
        sigint: sigint.clone(),
        sigterm: sigterm.clone(),
        interval_steps: scene.output.progress_interval_steps,
        stop_at: args.stop_at_step,
        step: scene.world.step,
        shear_box: scene.shear_box.clone(),
    };

    let mut capture = scene.specimen.as_ref().map(|p| SpecimenCapture {
        spec: p.spec.clone(),
        draw: p.draw.clone(),
        first_box_group: p.first_box_group,
        last_stage: p.stage_count - 1,
        captured: None,
    });
    let (t0, step0) = (Instant::now(), scene.world.step);
    let result = {
        let mut sinks = Tee(vec![&mut progress, &mut logger]);
        if let Some(c) = capture.as_mut() {
            sinks.0.push(c);
        }
        crushdem::engine::stages::run_from(&mut scene.world, &scene.stages, &mut sinks, resume)
    };
    if resumed {
        // The resumed log is finished: it replaces the one it was rebuilt from. A log that could
        // not be finished stays beside it, for the next resume to weigh.
        if matches!(result, Err(EngineError::Sink { .. })) {
            note(format!("the resumed log stays in {RESUMING}; run.mcap is the log as it was before this resume"));
        } else {
            std::fs::rename(run_dir.join(RESUMING), run_dir.join("run.mcap"))
                .with_context(|| format!("cannot rename {RESUMING} to run.mcap in {}", run_dir.display()))?;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    write_timing(&run_dir, &scene, (wall, step0));
    summary(&scene, (wall, step0), &run_dir, &names, &logger.stats);
    if let (Ok(_), Some(SpecimenCapture { captured: Some((report, world)), spec, .. })) = (&result, &capture) {
        print_specimen(report);
        if let Err(e) = report.check(spec) {
            note(format!("error: scene {}: {e}", scene.file));
            note(format!("the specimen was not saved; the log in {} holds the whole preparation", run_dir.display()));
            return Ok(1);
        }
        if !report.equilibrated {
            note(format!(
                "warning: the specimen did not reach specimen.equilibrium.unbalanced_force_ratio_below = {} within \
                 max_time_s = {} s (it has {:.3e}); it is saved as it is",
                spec.equilibrium.unbalanced_force_ratio_below,
                spec.equilibrium.max_time_s,
                report.unbalanced_force_ratio
            ));
        }
        if scene.output.save_specimen {
            let path = run_dir.join(SPECIMEN_FILE);
            let provenance = serde_json::json!({
                "run_id": info_run_id,
                "scene_name": scene.name,
                "scene_file": scene.file,
                "scene_sha256": info_scene_sha,
                "seed": scene.seed,
                "crate_version": env!("CARGO_PKG_VERSION"),
                "git_revision": crushdem::io::log::git_revision(),
                "step": world.step,
                "sim_time_s": world.time_s,
                "spec": spec.describe(),
                "report": report,
            });
            specimen_file::write(&path, world, &provenance).map_err(|e| anyhow::anyhow!(e))?;
            say(format!("specimen        {}", path.display()));
        }
    }
    match result {
        Ok(_) => Ok(0),
        Err(e @ EngineError::Interrupted { .. }) => {
            note(format!("{e}; the log is complete up to that step"));
            if scene.output.checkpoint_interval_steps.is_some() {
                note(format!("continue it with: simulate --resume {}", run_dir.display()));
            }
            Ok(if sigterm.load(Ordering::Relaxed) {
                143
            } else if sigint.load(Ordering::Relaxed) {
                130
            } else {
                75
            })
        }
        Err(e) => {
            note(format!("error: scene {} failed: {e}", scene.file));
            if let (Some(c), EngineError::Instability { .. }) = (&capture, &e) {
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
            Ok(1)
        }
    }
}

fn print_specimen(r: &SpecimenReport) {
    say(format!(
        "specimen        {} discs, D {:.3e}–{:.3e} m, {} sampler ({} draws, acceptance {:.4} vs {:.4} expected)",
        r.particle_count, r.d_min_m, r.d_max_m, r.sampler, r.draws, r.acceptance_rate, r.expected_acceptance_rate
    ));
    say(format!(
        "                e₀ {:.5} (target {})   box {:.4} × {:.4} m   {} compaction",
        r.void_ratio, r.target_void_ratio, r.box_width_m, r.box_height_m, r.compaction
    ));
    say(format!(
        "                overlap max {:.3e} mean {:.3e} of a radius   coordination {:.3} (mechanical {:.3}, rattlers {:.1} %)",
        r.max_overlap_ratio,
        r.mean_overlap_ratio,
        r.coordination_number,
        r.mechanical_coordination_number,
        100.0 * r.rattler_fraction
    ));
    say(format!(
        "                σ_xx {:.4e} Pa  σ_yy {:.4e} Pa   UFR {:.3e}   mass PSD vs grading: max |ΔΦ| {:.4}",
        r.stress_xx_pa, r.stress_yy_pa, r.unbalanced_force_ratio, r.mass_psd_deviation
    ));
    let sieve: Vec<String> =
        r.sieve.iter().map(|s| format!("{:.1}mm {:.3}/{:.3}", 1e3 * s.size_m, s.passing, s.target_passing)).collect();
    say(format!("                passing (specimen/target): {}", sieve.join("  ")));
}

/// Wall-clock facts of the run, kept beside (not in) the log so the log stays bit-identical:
/// this process's wall time and the steps it took (a resumed run's from its checkpoint's step,
/// `first_step`), so the rate is this process's.
fn write_timing(dir: &Path, scene: &Scene, (wall_s, first_step): (f64, u64)) {
    let w = &scene.world;
    let t = serde_json::json!({
        "wall_s": wall_s,
        "threads": rayon::current_num_threads(),
        "simd": crushdem::engine::simd::path().name(),
        "first_step": first_step,
        "steps": w.step.saturating_sub(first_step),
        "particles": w.particles.len(),
        "particle_steps_per_s": w.step.saturating_sub(first_step) as f64 * w.particles.len() as f64 / wall_s.max(1e-9),
    });
    if let Err(e) = std::fs::write(dir.join("timing.json"), format!("{t:#}\n")) {
        note(format!("warning: cannot write timing.json: {e}"));
    }
}

fn summary(
    scene: &Scene,
    (wall_s, first_step): (f64, u64),
    run_dir: &Path,
    logs: &[&str],
    stats: &crushdem::io::log::logger::LogStats,
) {
    let w = &scene.world;
    let e = &w.energy;
    let (have, put_in) = measure::energy_balance(w);
    say(format!("scene           {} ({})", scene.name, scene.file));
    say(format!(
        "particles       {}   contacts {} (+{} wall)   coordination {:.2}",
        w.particles.len(),
        w.contacts.record.iter().filter(|r| r.active).count(),
        w.contacts.wrecord.iter().filter(|r| r.active).count(),
        measure::coordination_number(w)
    ));
    say(format!(
        "steps           {}   simulated {:.4e} s   Δt {:.3e} s (limit {:.3e} s, set by {})",
        w.step, w.time_s, w.dt_s, w.limit.dt_s, w.limit.mode
    ));
    let resumed = if first_step > 0 { format!("   (this process: from step {first_step})") } else { String::new() };
    say(format!(
        "wall time       {:.2} s   {:.3e} particle-steps/s   {} neighbour rebuilds{resumed}",
        wall_s,
        w.step.saturating_sub(first_step) as f64 * w.particles.len() as f64 / wall_s.max(1e-9),
        w.verlet.rebuilds
    ));
    say(format!(
        "energy (J)      kinetic {:.4e}  stored {:.4e}  dissipated {:.4e} (normal {:.4e}, tangential {:.4e})",
        e.kinetic_j,
        measure::stored_energy(w),
        e.dissipated_normal_j + e.dissipated_tangential_j,
        e.dissipated_normal_j,
        e.dissipated_tangential_j
    ));
    say(format!(
        "                work of gravity {:.4e}  work of walls {:.4e}  balance error {:.3e}",
        e.gravity_work_j,
        e.wall_work_j,
        if put_in.abs() > 0.0 { (have - put_in) / put_in.abs() } else { 0.0 }
    ));
    say(format!(
        "max overlap     {:.3e} of the smaller radius   unbalanced force ratio {:.3e}",
        w.max_overlap_ratio,
        measure::unbalanced_force_ratio(w)
    ));
    for (name, f) in measure::wall_forces(w) {
        say(format!("wall `{name}`      force ({:.4e}, {:.4e}) N", f.x, f.y));
    }
    if let Some(sb) = &scene.shear_box {
        say(format!("simple shear    {}", describe(&measure_shear(w, sb))));
    }
    for n in logs {
        let p = run_dir.join(n);
        let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        say(format!("log             {}  {:.2} MB", p.display(), size as f64 / 1e6));
    }
    say(format!(
        "                {} messages: {} particle / {} contact frames, {} breakage events",
        stats.messages, stats.particle_frames, stats.contact_frames, stats.breakage_events
    ));
}
