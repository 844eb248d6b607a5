//! The command lines: `simulate` runs and logs, failures exit non-zero and say why and leave a
//! finalised log; signals stop a run cleanly; `kill -9` leaves a log `analyze` reads.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{run_bin as run, scratch};
use crushdem::io::replay;

/// Runs a binary to its end: (success, stdout, stderr).
fn simulate(args: &[&str]) -> (bool, String, String) {
    run(env!("CARGO_BIN_EXE_simulate"), args)
}

fn analyze(args: &[&str]) -> (bool, String, String) {
    run(env!("CARGO_BIN_EXE_analyze"), args)
}

#[test]
fn default_scene_runs_and_summarises() {
    // Shortened so the test stays quick; the full default runs in about a second.
    let dir = scratch("cli-default");
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    let (ok, stdout, stderr) = simulate(&["--quiet", "-o", o, "--set", "stages.0.max_time_s=0.05", "--threads", "2"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("particles       580"), "{stdout}");
    assert!(stdout.contains("balance error"), "{stdout}");
    assert!(stdout.contains("run.mcap"), "{stdout}");
    // The same directory again needs --force; then analyze turns it into tables.
    let (ok, _, stderr) = simulate(&["--quiet", "-o", o, "--set", "stages.0.max_time_s=0.01"]);
    assert!(!ok && stderr.contains("--force"), "{stderr}");
    let (ok, _, stderr) = simulate(&["--quiet", "-o", o, "--force", "--set", "stages.0.max_time_s=0.01"]);
    assert!(ok, "{stderr}");
    let (ok, stdout, stderr) = analyze(&[o]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("log complete; run completed"), "{stdout}");
    for t in crushdem::io::format::schema::TABLES {
        assert!(out.join(format!("analysis/{t}.parquet")).is_file(), "{t}");
    }
    let (ok, stdout, _) = analyze(&["inspect", o]);
    assert!(ok, "{stdout}");
    assert!(stdout.contains("state      complete") && stdout.contains("/frame/particles"), "{stdout}");
    // The analysis tables and figures of a run without shear or breakage: snapshots of its
    // first and last frames; bad options and absent breakages are clear errors.
    let (ok, stdout, stderr) = analyze(&[o, "--plots"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("breakage_index") && stdout.contains("figures in"), "{stdout}");
    let snapshots = std::fs::read_dir(out.join("analysis/figures"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("snapshot_step_"))
        .count();
    assert_eq!(snapshots, 4, "first and last frame, PNG and SVG");
    let (ok, _, stderr) = analyze(&["events", o, "--event", "0"]);
    assert!(!ok && stderr.contains("the log has 0 breakage events"), "{stderr}");
    let (ok, _, stderr) = analyze(&["events", o]);
    assert!(!ok && stderr.contains("--event"), "{stderr}");
    let (ok, _, stderr) = analyze(&[o, "--chain-angle-deg", "120"]);
    assert!(!ok && stderr.contains("--chain-angle-deg 120"), "{stderr}");
}

#[test]
fn bad_scene_exits_nonzero_naming_the_key() {
    let bad = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/bad/negative_density.toml");
    let dir = scratch("cli-bad");
    let (ok, _, stderr) = simulate(&[bad, "-o", dir.to_str().unwrap()]);
    assert!(!ok);
    assert!(stderr.contains("materials.grain.density_kg_m3 = -1900"), "{stderr}");
    let (ok, _, stderr) = simulate(&["-o", dir.to_str().unwrap(), "--set", "stages.0.max_time_s=-1"]);
    assert!(!ok);
    assert!(stderr.contains("stages[0].max_time_s = -1"), "{stderr}");
}

#[test]
fn instability_exits_nonzero_naming_step_and_particle() {
    let dir = scratch("cli-unstable");
    let (ok, stdout, stderr) = simulate(&[
        "--quiet",
        "-o",
        dir.to_str().unwrap(),
        "--set",
        "time_step.allow_beyond_limit=true",
        "--set",
        "time_step.safety_factor=10",
        "--set",
        "stages.0.max_time_s=0.3",
    ]);
    assert!(!ok);
    assert!(stderr.contains("numerical instability at step") && stderr.contains("particle"), "{stderr}");
    // The summary still reports where the run stopped, and the log is finalised up to there.
    assert!(stdout.contains("steps"), "{stdout}");
    let ins = replay::inspect(&dir).unwrap();
    assert!(ins.is_complete(), "{ins:?}");
    let end = &ins.metadata["crushdem.run_end"];
    assert_eq!(end["status"], "failed");
    assert!(end["message"].contains("numerical instability"), "{end:?}");
    let failed_at: u64 = end["final_step"].parse().unwrap();
    assert_eq!(ins.channels["/frame/particles"].last_step, failed_at, "the state at the failure is logged");
}

#[test]
fn unusable_output_is_refused_before_the_run() {
    let dir = scratch("cli-unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let under = file.join("run");
    let t0 = Instant::now();
    let (ok, _, stderr) = simulate(&["--quiet", "-o", under.to_str().unwrap()]);
    assert!(!ok);
    assert!(stderr.contains("cannot create the run directory"), "{stderr}");
    assert!(t0.elapsed() < Duration::from_secs(5), "refused before running");
    let (ok, _, stderr) = simulate(&["--quiet", "-o", file.to_str().unwrap()]);
    assert!(!ok && stderr.contains("not a directory"), "{stderr}");
    // A full device: the log is linked to /dev/full, where every write fails with ENOSPC.
    let full = dir.join("full");
    std::fs::create_dir_all(&full).unwrap();
    std::os::unix::fs::symlink("/dev/full", full.join("run.mcap")).unwrap();
    let t0 = Instant::now();
    let (ok, _, stderr) = simulate(&["--quiet", "-o", full.to_str().unwrap(), "--force"]);
    assert!(!ok && stderr.contains("No space left on device") && stderr.contains("run.mcap"), "{stderr}");
    assert!(t0.elapsed() < Duration::from_secs(5), "refused before running");
    #[cfg(not(feature = "hdf5"))]
    {
        let (ok, _, stderr) = simulate(&["--quiet", "-o", dir.join("h").to_str().unwrap(), "--format", "hdf5"]);
        assert!(!ok && stderr.contains("--format hdf5: ") && stderr.contains("--features hdf5"), "{stderr}");
    }
}

/// Starts a long default run and waits until its log holds a few flushed chunks.
/// The long run the signal and kill tests interrupt (the embedded deposition, held for 100 s).
const LONG_RUN: [&str; 5] =
    ["--quiet", "--set", "stages.0.max_time_s=100", "--set", "stages.0.stop_when.min_time_s=100"];

fn start_long_run(dir: &Path) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args(LONG_RUN)
        .args(["-o", dir.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("simulate starts");
    let log = dir.join("run.mcap");
    let t0 = Instant::now();
    while std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0) < 200_000 {
        assert!(t0.elapsed() < Duration::from_secs(60), "the log never grew");
        std::thread::sleep(Duration::from_millis(50));
    }
    child
}

#[test]
fn sigint_and_sigterm_finalise_the_log() {
    for (sig, code, name) in [(libc::SIGINT, 130, "int"), (libc::SIGTERM, 143, "term")] {
        let dir = scratch(&format!("cli-sig{name}"));
        let mut child = start_long_run(&dir);
        // SAFETY: plain kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "signal {name}");
        let ins = replay::inspect(&dir).unwrap();
        assert!(ins.is_complete(), "{name}: {ins:?}");
        assert_eq!(ins.metadata["crushdem.run_end"]["status"], "interrupted");
    }
}

#[test]
fn kill_9_leaves_a_log_that_analyze_reads_to_its_last_chunk() {
    let dir = scratch("cli-kill9");
    let mut child = start_long_run(&dir);
    child.kill().unwrap();
    child.wait().unwrap();
    let (ok, stdout, stderr) = analyze(&[dir.to_str().unwrap()]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stderr.contains("truncated at byte") && stderr.contains("the tables end at step"), "{stderr}");
    let p = common::read_parquet(&dir.join("analysis/particles.parquet"));
    assert!(p.num_rows() >= 580 && p.num_rows().is_multiple_of(580), "{}", p.num_rows());
    // Exactly the frames of the chunks that lie whole in the killed file (an independent walk
    // of its records) ...
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert_eq!(p.num_rows() / 580, common::particle_frames_in_whole_chunks(&bytes, bytes.len()));
    // ... and the uninterrupted run's: the same run stopped cleanly after the last step logged
    // holds these frames first, bit for bit.
    use arrow_array::cast::AsArray;
    let steps = p.column_by_name("step").unwrap().as_primitive::<arrow_array::types::UInt64Type>();
    let last = steps.value(p.num_rows() - 1).to_string();
    let whole = scratch("cli-kill9-whole");
    let w = whole.to_str().unwrap();
    let (_, _, err) = simulate(&[&LONG_RUN[..], &["-o", w, "--stop-at-step", &last]].concat());
    assert!(whole.join("run.mcap").exists(), "{err}");
    assert!(analyze(&[w]).0);
    let q = common::read_parquet(&whole.join("analysis/particles.parquet"));
    assert!(q.slice(0, p.num_rows()) == p, "the killed run's frames differ from the uninterrupted run's");
    let (ok, stdout, _) = analyze(&["inspect", dir.to_str().unwrap()]);
    assert!(!ok, "an incomplete log is reported as such");
    assert!(stdout.contains("truncated") && stdout.contains("run end    (missing"), "{stdout}");
}
