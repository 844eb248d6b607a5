//! Checkpoint and resume through the real binary: a run stopped (once or twice) and resumed
//! logs exactly the messages — topic, time, sequence number and bytes — of the same run left
//! alone, through a breakage and its relaxation; checkpoints are atomic, the newest two are kept,
//! a damaged one is skipped for the one before; misuse is a clear error.

mod common;

use std::path::Path;
use std::process::Command;

use common::{scratch, simulate};

/// A message as stored: topic, log time, sequence number, bytes.
type Message = (String, u64, u32, Vec<u8>);
/// A metadata record: name and entries.
type Record = (String, Vec<(String, String)>);

/// Every message of a log, and its metadata records.
fn log(dir: &Path) -> (Vec<Message>, Vec<Record>) {
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let msgs = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.sequence, m.data.into_owned())
        })
        .collect();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a finished log has a summary");
    let mut meta = Vec::new();
    for idx in &summary.metadata_indexes {
        let m = mcap::read::metadata(&bytes, idx).unwrap();
        meta.push((m.name, m.metadata.into_iter().collect()));
    }
    (msgs, meta)
}

fn example(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/").to_string() + name
}

fn check(scene: &str, sets: &[&str], stops: &[u64]) {
    let mut args: Vec<String> = vec![example(scene), "--quiet".into()];
    for s in sets {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let whole = scratch(&format!("resume-whole-{scene}"));
    let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
    a.extend(["-o", whole.to_str().unwrap(), "--force"]);
    let (code, err) = simulate(&a);
    assert_eq!(code, 0, "{err}");
    let split = scratch(&format!("resume-split-{scene}"));
    let first = stops[0].to_string();
    let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
    a.extend(["-o", split.to_str().unwrap(), "--force", "--stop-at-step", &first]);
    let (code, err) = simulate(&a);
    assert_eq!(code, 75, "a run stopped at a step exits 75: {err}");
    assert!(err.contains("simulate --resume"), "{err}");
    for stop in &stops[1..] {
        let s = stop.to_string();
        let (code, err) = simulate(&["--quiet", "--resume", split.to_str().unwrap(), "--stop-at-step", &s]);
        assert_eq!(code, 75, "{err}");
    }
    let (code, err) = simulate(&["--quiet", "--resume", split.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("resuming"), "{err}");
    let (m1, meta1) = log(&whole);
    let (m2, meta2) = log(&split);
    assert!(m1.len() > 100);
    assert_eq!(m1.len(), m2.len(), "{scene}: message counts");
    for (k, (x, y)) in m1.iter().zip(&m2).enumerate() {
        assert!(x == y, "{scene}: message {k} differs ({} at {} vs {} at {})", x.0, x.1, y.0, y.1);
    }
    // The run record and the end record are the uninterrupted run's too.
    assert_eq!(meta1.len(), meta2.len());
    for (x, y) in meta1.iter().zip(&meta2) {
        assert_eq!(x.0, y.0);
        if x.0 != "crushdem.environment" {
            assert_eq!(x, y, "{}", x.0);
        }
    }
    assert!(!split.join("run.mcap.partial").exists());
    // Each process's timing counts its own steps: the last one's from the checkpoint it resumed.
    let timing = |d: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("timing.json")).unwrap()).unwrap()
    };
    let (tw, ts) = (timing(&whole), timing(&split));
    let (first, last_stop) = (ts["first_step"].as_u64().unwrap(), *stops.last().unwrap());
    assert_eq!(tw["first_step"], 0);
    assert!(first > 0 && first <= last_stop, "resumed from step {first}, stopped at {last_stop}");
    assert_eq!(first + ts["steps"].as_u64().unwrap(), tw["steps"].as_u64().unwrap());
    let kept = std::fs::read_dir(split.join("checkpoints")).unwrap().count();
    assert_eq!(kept, 2, "the newest two checkpoints are kept");
}

#[test]
fn a_resumed_deposition_logs_exactly_the_uninterrupted_run() {
    check(
        "deposition.toml",
        &["stages.0.max_time_s = 0.1", "output.checkpoint_interval_steps = 300", "output.macro.interval_steps = 50"],
        &[2_001, 4_444],
    );
}

/// The disc breaks at step 197 and relaxes; the run stops long after, so the checkpoint it
/// resumes from holds a stage clock paused by the relaxation and the fragments' new contacts.
#[test]
fn a_resumed_run_with_a_breakage_logs_exactly_the_uninterrupted_run() {
    check("single_grain.toml", &["output.checkpoint_interval_steps = 100"], &[2_001]);
}

#[test]
fn a_damaged_newest_checkpoint_is_skipped_and_misuse_is_a_clear_error() {
    let dir = scratch("resume-damaged");
    let d = dir.to_str().unwrap();
    let scene = example("single_grain.toml");
    let sets = ["--set", "output.checkpoint_interval_steps = 200"];
    let mut a = vec![scene.as_str(), "--quiet", "-o", d, "--stop-at-step", "1100"];
    a.extend(sets);
    assert_eq!(simulate(&a).0, 75);
    let mut cks: Vec<_> = std::fs::read_dir(dir.join("checkpoints")).unwrap().map(|e| e.unwrap().path()).collect();
    cks.sort();
    assert_eq!(cks.len(), 2);
    let newest = cks.last().unwrap();
    let mut bytes = std::fs::read(newest).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xFF;
    std::fs::write(newest, bytes).unwrap();
    let (code, err) = simulate(&["--quiet", "--resume", d]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("skipped a newer checkpoint") && err.contains("checksum"), "{err}");
    assert!(err.contains("step_000000000800.ckpt"), "resumed from the older one: {err}");
    let whole = scratch("resume-damaged-whole");
    let mut a = vec![scene.as_str(), "--quiet", "-o", whole.to_str().unwrap()];
    a.extend(sets);
    assert_eq!(simulate(&a).0, 0);
    assert!(log(&dir).0 == log(&whole).0, "the run resumed from the older checkpoint differs");

    // A fresh run into a folder with checkpoints is refused without --force.
    let (code, err) = simulate(&[scene.as_str(), "--quiet", "-o", d]);
    assert_ne!(code, 0);
    assert!(err.contains("--force") || err.contains("checkpoints"), "{err}");
    // Nothing to resume.
    let empty = scratch("resume-nothing");
    let (code, err) = simulate(&["--resume", empty.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("no checkpoint in") && err.contains("output.checkpoint_interval_steps"), "{err}");
    // A foreign file where a checkpoint should be.
    std::fs::create_dir_all(empty.join("checkpoints")).unwrap();
    std::fs::write(empty.join("checkpoints/step_000000000001.ckpt"), b"hello").unwrap();
    let (code, err) = simulate(&["--resume", empty.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("not a crushdem checkpoint"), "{err}");
}

/// A resume killed at any moment — while it rebuilds the log from the old one, or later — leaves
/// the run resumable: the only complete copy of the log is never replaced before its successor
/// is finished, and the final log equals the uninterrupted run's.
#[test]
fn a_resume_killed_at_any_moment_loses_nothing() {
    let scene = example("deposition.toml");
    let sets = [
        "--set",
        "stages.0.max_time_s = 0.1",
        "--set",
        "output.checkpoint_interval_steps = 300",
        "--set",
        "output.particles.interval_steps = 5",
    ];
    let whole = scratch("resume-killed-whole");
    let mut a = vec![scene.as_str(), "--quiet", "-o", whole.to_str().unwrap()];
    a.extend(sets);
    assert_eq!(simulate(&a).0, 0);
    let dir = scratch("resume-killed");
    let d = dir.to_str().unwrap();
    let mut a = vec![scene.as_str(), "--quiet", "-o", d, "--stop-at-step", "4000"];
    a.extend(sets);
    assert_eq!(simulate(&a).0, 75);
    // Kills from the first milliseconds (the log being rebuilt) to late in the resumed run.
    for delay_ms in [5u64, 20, 40, 60, 80, 100, 130, 170, 220, 300] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_simulate"))
            .args(["--quiet", "--resume", d])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill();
        let _ = child.wait();
    }
    let (code, err) = simulate(&["--quiet", "--resume", d]);
    assert_eq!(code, 0, "{err}");
    assert!(log(&dir).0 == log(&whole).0, "the log after the killed resumes differs from the uninterrupted run's");
    assert!(!dir.join("run.mcap.resuming").exists());
}

/// A checkpoint of another run (here the same scene with another seed) copied into a run's
/// checkpoints is never resumed into its log: it is skipped for the run's own, and alone it is
/// an error naming both runs.
#[test]
fn a_checkpoint_of_another_run_is_refused() {
    let scene = example("single_grain.toml");
    let sets = ["--set", "output.checkpoint_interval_steps = 200"];
    let run = |dir: &Path, extra: &[&str]| {
        let mut a = vec![scene.as_str(), "--quiet", "-o", dir.to_str().unwrap()];
        a.extend(sets);
        a.extend(extra);
        simulate(&a)
    };
    let (mine, other, whole) = (scratch("foreign-mine"), scratch("foreign-other"), scratch("foreign-whole"));
    assert_eq!(run(&mine, &["--stop-at-step", "1100"]).0, 75);
    assert_eq!(run(&other, &["--seed", "99", "--stop-at-step", "1500"]).0, 75);
    assert_eq!(run(&whole, &[]).0, 0);
    let foreign = "step_000000001400.ckpt";
    std::fs::copy(other.join("checkpoints").join(foreign), mine.join("checkpoints").join(foreign)).unwrap();
    let (code, err) = simulate(&["--quiet", "--resume", mine.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains(foreign) && err.contains("belongs to another run"), "{err}");
    assert!(err.contains("step_000000001000.ckpt"), "resumed from its own newest: {err}");
    assert!(log(&mine).0 == log(&whole).0, "the run resumed past a foreign checkpoint differs");

    // Only the foreign checkpoint: an error, and the log is left as it was.
    let alone = scratch("foreign-alone");
    assert_eq!(run(&alone, &["--stop-at-step", "1100"]).0, 75);
    let before = std::fs::read(alone.join("run.mcap")).unwrap();
    for e in std::fs::read_dir(alone.join("checkpoints")).unwrap() {
        std::fs::remove_file(e.unwrap().path()).unwrap();
    }
    std::fs::copy(other.join("checkpoints").join(foreign), alone.join("checkpoints").join(foreign)).unwrap();
    let (code, err) = simulate(&["--quiet", "--resume", alone.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("belongs to another run") && err.contains("seed 99"), "{err}");
    assert_eq!(std::fs::read(alone.join("run.mcap")).unwrap(), before, "a refused resume leaves the log alone");
}
