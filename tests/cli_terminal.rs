//! What `simulate` shows while it runs, on a terminal (a pseudo-terminal from util-linux
//! `script`) and without one: on both the status lines with the shear state, on the terminal the
//! progress bar too, and in both a stage's percentage counted by the stage's own clock, which the
//! relaxations after breakages pause.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{run_bin, scratch};

const SIMULATE: &str = env!("CARGO_BIN_EXE_simulate");

/// One argument for `sh -c`, quoted.
fn quoted(a: &str) -> String {
    format!("'{}'", a.replace('\'', r"'\''"))
}

/// A status line: its step, stage, percentage, whether it was relaxing, and the shear state.
#[derive(Debug, PartialEq)]
struct Status {
    step: u64,
    stage: String,
    percent: f64,
    relaxing: bool,
    shear: String,
}

/// The status lines in what a run wrote, on a terminal or not: on a terminal each comes after
/// the bar's erase (`ESC [2K`) and ends with `\r\n`.
fn statuses(out: &str) -> Vec<Status> {
    out.split(['\n', '\r'])
        .flat_map(|l| l.split("\x1b[2K"))
        .filter_map(|l| l.strip_prefix("  step "))
        .map(|l| {
            let (step, rest) = l.split_once(' ').unwrap();
            let (_, rest) = rest.split_once('`').unwrap();
            let (stage, rest) = rest.split_once('`').unwrap();
            let (percent, _) = rest.trim_start().split_once(" %").unwrap();
            Status {
                step: step.parse().unwrap(),
                stage: stage.to_string(),
                percent: percent.parse().unwrap(),
                relaxing: rest.contains("(relaxing after a breakage)"),
                shear: rest.split_once("; ").map_or(String::new(), |s| s.1.trim_end().to_string()),
            }
        })
        .collect()
}

#[test]
fn a_terminal_shows_the_bar_and_the_shear_state_and_percentages_count_the_stage_not_its_relaxations() {
    let dir = scratch("cli-terminal");
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let specimen = dir.join("specimen");
    let (ok, _, err) = run_bin(
        SIMULATE,
        &[examples.join("shear_small_specimen.toml").to_str().unwrap(), "--quiet", "-o", specimen.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    // The tutorial's crushable shear (300 kPa, weak grains) to γ = 0.5 %: grains break as the
    // shear starts and the packing relaxes for longer than the stage's whole 5 ms.
    let set_specimen = format!("particles.specimen = \"{}\"", specimen.join("specimen.parquet").display());
    let args = |out: &Path| {
        [
            examples.join("tutorial.toml").to_str().unwrap().to_string(),
            "-o".into(),
            out.to_str().unwrap().into(),
            "--threads".into(),
            "1".into(),
            "--set".into(),
            set_specimen.clone(),
            "--set".into(),
            "simple_shear.target_shear_strain = 0.005".into(),
            "--set".into(),
            "output.progress_interval_steps = 250".into(),
        ]
    };
    let line = std::iter::once(SIMULATE.to_string()).chain(args(&dir.join("tty"))).map(|a| quoted(&a));
    let line = line.collect::<Vec<_>>().join(" ");
    let Ok(tty) = Command::new("script")
        .args(["-qec", &line, "/dev/null"])
        .env("TERM", "xterm")
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
    else {
        eprintln!("skipped: no `script` (util-linux) here to give simulate a terminal");
        return;
    };
    let tty_out = String::from_utf8_lossy(&tty.stdout).into_owned();
    assert!(tty.status.success(), "{tty_out}");
    let plain = Command::new(SIMULATE).args(args(&dir.join("plain"))).output().unwrap();
    let plain_err = String::from_utf8_lossy(&plain.stderr).into_owned();
    assert!(plain.status.success(), "{plain_err}");

    // The bar was drawn on the terminal (its erase, its frame, its percentage and estimate), and
    // not without one.
    assert!(tty_out.contains("\x1b[2K") && tty_out.contains("] ") && tty_out.contains(" % ETA "), "{tty_out}");
    assert!(!plain_err.contains("\x1b[") && !plain_err.contains(" % ETA "), "{plain_err}");
    // The status lines are there on the terminal too, the same as without one, every 250 steps
    // from the first, with the shear state.
    let on_tty = statuses(&tty_out);
    let plain_lines = statuses(&plain_err);
    assert!(!on_tty.is_empty(), "no status lines on the terminal:\n{tty_out}");
    assert_eq!(on_tty, plain_lines, "the terminal's status lines differ from the plain ones");
    assert!(on_tty.iter().enumerate().all(|(k, s)| s.step == 250 * (k as u64 + 1)), "{on_tty:?}");
    let shear: Vec<&Status> = on_tty.iter().filter(|s| s.stage == "shear").collect();
    assert!(shear.len() > 10, "{on_tty:?}");
    for s in &shear {
        assert!(s.shear.contains("γ = ") && s.shear.contains("σ_y = ") && s.shear.contains("B_r = "), "{s:?}");
    }
    // The stage relaxed (so the percentages below can tell its clock from the run's), stood
    // still while it did, and was never done before it ended (at γ = 0.005, the stage-end line).
    assert!(shear.iter().any(|s| s.relaxing), "{shear:?}");
    for pair in shear.windows(2) {
        assert!(pair[1].percent >= pair[0].percent, "{pair:?}");
    }
    assert!(shear.iter().all(|s| s.percent < 100.0), "{shear:?}");
    assert!(shear.last().unwrap().percent > 50.0, "{shear:?}");
    let end = plain_err.lines().skip_while(|l| !l.starts_with("stage 1 `shear` ended")).nth(1).unwrap_or_default();
    assert!(end.trim_start().starts_with("γ = 0.0050"), "{plain_err}");
}
