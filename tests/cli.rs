//! The `simulate` command line: the default scene runs, failures exit non-zero and say why.

use std::process::Command;

fn simulate(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_simulate")).args(args).output().expect("simulate runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn default_scene_runs_and_summarises() {
    // Shortened so the test stays quick; the full default runs in about a second.
    let (ok, stdout, stderr) = simulate(&["--quiet", "--set", "stages.0.max_time_s=0.05", "--threads", "2"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("particles       580"), "{stdout}");
    assert!(stdout.contains("balance error"), "{stdout}");
}

#[test]
fn bad_scene_exits_nonzero_naming_the_key() {
    let bad = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/bad/negative_density.toml");
    let (ok, _, stderr) = simulate(&[bad]);
    assert!(!ok);
    assert!(stderr.contains("materials.grain.density_kg_m3 = -1900"), "{stderr}");
    let (ok, _, stderr) = simulate(&["--set", "stages.0.max_time_s=-1"]);
    assert!(!ok);
    assert!(stderr.contains("stages[0].max_time_s = -1"), "{stderr}");
}

#[test]
fn instability_exits_nonzero_naming_step_and_particle() {
    let (ok, stdout, stderr) = simulate(&[
        "--quiet",
        "--set",
        "time_step.allow_beyond_limit=true",
        "--set",
        "time_step.safety_factor=10",
        "--set",
        "stages.0.max_time_s=0.3",
    ]);
    assert!(!ok);
    assert!(stderr.contains("numerical instability at step") && stderr.contains("particle"), "{stderr}");
    // The summary still reports where the run stopped.
    assert!(stdout.contains("steps"), "{stdout}");
}
