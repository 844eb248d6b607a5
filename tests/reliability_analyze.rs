//! `analyze` against what users hand it and what its tables promise. The tests run the
//! binaries on one tiny run (three discs settling for 400 steps), made once.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use common::{scratch, Scratch};

/// Three discs, two on the floor and one on top, a hair apart at the start: the first macro
/// rows have no contact, later ones do; particles and contacts every 50 steps, a chunk every 100.
const PILE: &str = r#"
format_version = 1
name = "pile"
gravity_m_s2 = [0.0, -9.81]

[materials.sand]
density_kg_m3 = 2650.0
normal_stiffness_n_m = 1e6
tangential_stiffness_n_m = 3e5
friction = 0.3
damping = { model = "ratio", normal = 0.3, tangential = 0.3 }

[particles]
list = [
  { x_m = 0.0, y_m = 0.0052, radius_m = 0.005 },
  { x_m = 0.0102, y_m = 0.0052, radius_m = 0.005 },
  { x_m = 0.0051, y_m = 0.0142, radius_m = 0.005 },
]

[walls.floor]
segments = [[-0.05, 0.0, 0.05, 0.0]]

# Counted in steps: at the stability limit the discs touch within them.
[time_step]
steps_per_contact = 0

[output]
flush_interval_steps = 100
particles = { interval_steps = 50 }
contacts = { interval_steps = 50 }
macro = { interval_steps = 10 }

[[stages]]
name = "settle"
max_steps = 400
"#;

/// The pile's run directory, simulated once per test binary.
fn pile() -> &'static str {
    static RUN: OnceLock<(Scratch, String)> = OnceLock::new();
    &RUN.get_or_init(|| {
        let dir = scratch("reliability-pile");
        std::fs::write(dir.join("pile.toml"), PILE).unwrap();
        let run = dir.join("run");
        let out = Command::new(env!("CARGO_BIN_EXE_simulate"))
            .args(["--quiet", "--threads", "1", "-o", s(&run), s(&dir.join("pile.toml"))])
            .output()
            .expect("simulate runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let run = s(&run).to_string();
        (dir, run)
    })
    .1
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

/// A run directory of its own holding `bytes` as its `run.mcap`.
fn run_dir_with(name: &str, bytes: &[u8]) -> Scratch {
    let dir = scratch(name);
    std::fs::write(dir.join("run.mcap"), bytes).unwrap();
    dir
}

struct Ran {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn analyze(args: &[&str]) -> Ran {
    let out = Command::new(env!("CARGO_BIN_EXE_analyze")).args(args).output().expect("analyze runs");
    Ran {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The file names directly under `dir`.
fn files_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// An MCAP file as another tool writes one: one channel, one message, no crushdem metadata.
fn foreign_mcap(messages: bool) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut buf).unwrap();
        if messages {
            let ch = w.add_channel(0, "/chatter", "json", &Default::default()).unwrap();
            let header = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 1, publish_time: 1 };
            w.write_to_known_channel(&header, br#"{"text":"hello"}"#).unwrap();
        }
        w.finish().unwrap();
    }
    buf.into_inner()
}

#[test]
fn a_valid_mcap_that_is_not_a_crushdem_log_is_refused_like_a_damaged_one() {
    for (name, messages) in [("foreign-message", true), ("foreign-empty", false)] {
        let dir = run_dir_with(name, &foreign_mcap(messages));
        let want = format!("{} is an MCAP file but not a crushdem log", dir.join("run.mcap").display());
        let r = analyze(&[s(&dir), "-o", s(&dir.join("analysis"))]);
        assert_eq!(r.code, Some(2), "{name}: {}\n{}", r.stdout, r.stderr);
        assert!(r.stderr.contains(&want) && r.stderr.contains("no `crushdem.run` metadata record"), "{}", r.stderr);
        assert!(!r.stderr.contains("the tables end at"), "{}", r.stderr);
        let r = analyze(&["export-vtk", s(&dir)]);
        assert_eq!(r.code, Some(2), "{name}: {}\n{}", r.stdout, r.stderr);
        assert!(r.stderr.contains(&want), "{}", r.stderr);
        // `inspect` still says what the file holds, then why it is no crushdem log.
        let r = analyze(&["inspect", s(&dir)]);
        assert_eq!(r.code, Some(2), "{name}: {}\n{}", r.stdout, r.stderr);
        assert!(r.stderr.contains(&want), "{}", r.stderr);
        assert_eq!(r.stdout.contains("/chatter"), messages, "{}", r.stdout);
    }
    // A crushdem log is still one.
    let r = analyze(&["inspect", pile()]);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
}

#[cfg(feature = "hdf5")]
#[test]
fn a_valid_hdf5_file_that_is_not_a_crushdem_log_is_refused_like_a_damaged_one() {
    let dir = scratch("foreign-h5");
    let path = dir.join("run.h5");
    let f = hdf5::File::create(&path).unwrap();
    f.new_dataset::<f64>().shape(3).create("temperature").unwrap().write(&[1.0, 2.0, 3.0]).unwrap();
    f.close().unwrap();
    let r = analyze(&[s(&dir), "-o", s(&dir.join("analysis"))]);
    assert_eq!(r.code, Some(2), "{}\n{}", r.stdout, r.stderr);
    let want = format!("{} is an HDF5 file but not a crushdem log", path.display());
    assert!(r.stderr.contains(&want) && r.stderr.contains("no `crushdem.run` metadata record"), "{}", r.stderr);
}

#[test]
fn a_rose_particle_the_log_never_held_fails_after_every_table_is_written() {
    let dir = scratch("rose-unknown");
    let (good, bad) = (dir.join("good"), dir.join("bad"));
    let r = analyze(&[pile(), "-o", s(&good), "--plots", "--rose-particle", "1"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let r = analyze(&[pile(), "-o", s(&bad), "--plots", "--rose-particle", "1,999"]);
    assert_eq!(r.code, Some(1), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stderr.contains("--rose-particle 999") && r.stderr.contains("ids 0–2"), "{}", r.stderr);
    assert!(!r.stderr.contains("--rose-particle 1,") && !r.stderr.contains("panicked"), "{}", r.stderr);
    assert_eq!(files_in(&bad), files_in(&good), "every table is still written");
    assert_eq!(files_in(&bad.join("figures")), files_in(&good.join("figures")), "and every figure");
    let rose = common::read_parquet(&bad.join("rose.parquet"));
    assert!(rose.num_rows() > 0, "the rose of the id that exists");
}

/// The byte ranges of a log's chunk records (after the 8-byte magic: opcode, u64 length, body).
fn chunks(log: &[u8]) -> Vec<std::ops::Range<usize>> {
    let (mut at, mut out) = (8, Vec::new());
    while at + 9 <= log.len() {
        let len = u64::from_le_bytes(log[at + 1..at + 9].try_into().unwrap()) as usize;
        if log[at] == 0x06 {
            out.push(at..at + 9 + len);
        }
        at += 9 + len;
    }
    out
}

#[test]
fn export_vtk_reports_a_damaged_log_as_analyze_does() {
    let whole = std::fs::read(Path::new(pile()).join("run.mcap")).unwrap();
    let normal = analyze(&["export-vtk", pile(), "-o", s(&scratch("vtk-whole").join("vtk"))]);
    assert_eq!(normal.code, Some(0), "{}", normal.stderr);
    // Garble the end of a middle chunk's compressed records: its frames are lost, not the earlier ones.
    let mut bytes = whole.clone();
    let all = chunks(&bytes);
    assert!(all.len() >= 3, "{} chunks", all.len());
    let end = all[all.len() / 2].end;
    for b in &mut bytes[end - 24..end - 8] {
        *b ^= 0x5a;
    }
    let dir = run_dir_with("vtk-damaged", &bytes);
    let r = analyze(&[s(&dir), "-o", s(&dir.join("analysis"))]);
    assert_eq!(r.code, Some(2), "{}\n{}", r.stdout, r.stderr);
    let at = r.stderr.find("log damaged at byte ").unwrap_or_else(|| panic!("{}", r.stderr));
    let damage = &r.stderr[at..at + r.stderr[at..].find(" (everything before was read)").unwrap()];
    let r = analyze(&["export-vtk", s(&dir), "-o", s(&dir.join("vtk"))]);
    assert_eq!(r.code, Some(2), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stderr.contains(damage), "want `{damage}` in:\n{}", r.stderr);
    let written = files_in(&dir.join("vtk"));
    let frames = written.iter().filter(|f| f.starts_with("discs_")).count();
    assert!(written.contains("discs.pvd") && frames > 0, "{written:?}");
    assert!(normal.stdout.starts_with("9 frames") && frames < 9, "{frames} of {}", normal.stdout);
    // A cut log (a killed run) is no damage: both exit 0.
    let cut = run_dir_with("vtk-cut", &whole[..whole.len() * 2 / 3]);
    for args in [vec![s(&cut), "-o", s(&cut.join("analysis"))], vec!["export-vtk", s(&cut)]] {
        let r = analyze(&args);
        assert_eq!(r.code, Some(0), "{args:?}: {}\n{}", r.stdout, r.stderr);
        assert!(r.stderr.contains("truncated at byte"), "{}", r.stderr);
    }
}

/// `analyze ARGS` with its stdout a pipe whose reading end is already closed.
fn with_closed_stdout(args: &[&str]) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_analyze"))
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .expect("analyze runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_closed_stdout_neither_panics_nor_loses_a_table() {
    let dir = scratch("closed-stdout");
    let (open, closed) = (dir.join("open"), dir.join("closed"));
    let r = analyze(&[pile(), "-o", s(&open), "--plots"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let (code, stderr) = with_closed_stdout(&[pile(), "-o", s(&closed), "--plots"]);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(files_in(&closed), files_in(&open));
    assert_eq!(files_in(&closed.join("figures")), files_in(&open.join("figures")));
    let vtk = dir.join("vtk");
    for args in [vec!["inspect", pile(), "--scene"], vec!["export-vtk", pile(), "-o", s(&vtk)]] {
        let (code, stderr) = with_closed_stdout(&args);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(code, Some(0), "{args:?}: {stderr}");
    }
    assert!(vtk.join("discs.pvd").is_file());
}

#[test]
fn the_unbalanced_force_ratio_is_nan_without_contact_force_to_compare_with() {
    use arrow_array::{Float64Array, UInt64Array};
    use crushdem::engine::contact::Damping;
    use crushdem::engine::math::Vec2;
    use crushdem::engine::measure::unbalanced_force_ratio;
    let mut w = common::world(common::law(1e6, 3e5, Damping::Ratio { normal: 0.3, tangential: 0.3 }, 0.3, false));
    common::disc(&mut w, Vec2::new(0.0, 0.1), 0.005, Vec2::ZERO, 0.0);
    // Nothing pulls and nothing touches: nothing is out of balance.
    assert_eq!(unbalanced_force_ratio(&w), 0.0);
    // Falling free: a net force but no contact force to measure it against.
    w.gravity_m_s2 = Vec2::new(0.0, -9.81);
    assert!(unbalanced_force_ratio(&w).is_nan(), "{}", unbalanced_force_ratio(&w));
    // The logged series says the same: NaN while nothing touches, finite once something does.
    let dir = scratch("ufr");
    let r = analyze(&[pile(), "-o", s(&dir)]);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    let m = common::read_parquet(&dir.join("macro.parquet"));
    let col = |n: &str| m.column_by_name(n).unwrap().clone();
    let (ufr, c, wc) = (col("unbalanced_force_ratio"), col("contact_count"), col("wall_contact_count"));
    let ufr: &Float64Array = ufr.as_any().downcast_ref().unwrap();
    let c: &UInt64Array = c.as_any().downcast_ref().unwrap();
    let wc: &UInt64Array = wc.as_any().downcast_ref().unwrap();
    let (mut none, mut some) = (0, 0);
    for k in 0..m.num_rows() {
        if c.value(k) + wc.value(k) == 0 {
            assert!(ufr.value(k).is_nan(), "row {k}: {}", ufr.value(k));
            none += 1;
        } else {
            assert!(ufr.value(k).is_finite(), "row {k}: {}", ufr.value(k));
            some += 1;
        }
    }
    assert!(none > 0 && some > 0, "{none} rows without contacts, {some} with");
}
