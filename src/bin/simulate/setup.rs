//! Setting a run up: a fresh one (scene, run directory, log) or one resumed from its newest
//! checkpoint, and the run directory's writer lock.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};
use crushdem::io::scene::Scene;

use crate::{note, Args, Format, DEFAULT_SCENE};

/// A run ready to go: the scene (whose world may come from a checkpoint), its folder and log.
pub struct Setup {
    pub scene: Scene,
    pub run_dir: PathBuf,
    pub names: Vec<&'static str>,
    pub logger: Logger,
    pub scene_dir: Option<PathBuf>,
    pub resume: Option<crushdem::engine::stage::Cursor>,
    /// Held until the process ends.
    pub _lock: RunLock,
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

pub fn fresh(args: &Args) -> Result<Setup> {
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
        let format = args.format.to_possible_value().map_or_else(String::new, |v| v.get_name().to_string());
        bail!("--format {format}: this build has no HDF5 support; rebuild with `cargo build --release --features hdf5` (needs libhdf5-dev)");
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
    Ok(Setup { scene, run_dir, names, logger, scene_dir, resume: None, _lock: lock })
}

/// Where a resume builds its log: `run.mcap` stays the only complete copy until this file,
/// rebuilt from it up to the checkpoint and continued, is finished and renamed over it.
pub const RESUMING: &str = "run.mcap.resuming";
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
pub fn resume(run_dir: &Path, lock: RunLock) -> Result<Setup> {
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
        state_source: None,
    };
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
        scene_dir: ck.scene_dir,
        resume: Some(ck.cursor),
        _lock: lock,
    })
}

/// A run directory's writer lock, held while this process lives (the OS drops it when the
/// process ends, however it ends): two writers on one log would interleave their bytes.
pub struct RunLock(#[allow(dead_code)] std::fs::File);

const LOCK_FILE: &str = ".crushdem.lock";

pub fn lock_run_dir(dir: &Path) -> Result<RunLock> {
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
