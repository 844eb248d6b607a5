//! State hand-off through the real binary: a scene that starts from the state another run saved
//! at a stage's end (`particles.state`, `output.states`) and runs that run's remaining stages
//! ends in the same world, bit for bit — particles, tangential springs, walls and their servo
//! state, Δt, counters and ledger — and logs the same frames, as the one run that does both;
//! through breakage, a servo, free walls and a stage's friction. Misuse is a clear error.

mod common;

use std::path::{Path, PathBuf};

use common::{scratch, simulate};
use crushdem::io::state_file;

/// The frames of a log's particles, contacts and walls channels: (topic, log time, bytes).
fn frames(dir: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| ["particles", "contacts", "walls"].iter().any(|t| m.channel.topic.ends_with(t)))
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
        .collect()
}

fn states(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("states")).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v
}

/// What a hand-off carried: particles and loaded tangential springs (disc–disc, disc–wall) at
/// the split, particles at the end.
#[derive(Debug)]
struct Carried {
    particles: usize,
    springs: usize,
    wall_springs: usize,
    particles_at_end: usize,
}

/// The world of a state file, serialised (equal bytes, equal worlds), and the state.
fn world(path: &Path) -> (Vec<u8>, state_file::State) {
    let (s, _) = state_file::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (bincode::serialize(&s.world).unwrap(), s)
}

fn run(scene: &Path, out: &Path) {
    let (code, err) = simulate(&[scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--force", "--quiet"]);
    assert_eq!(code, 0, "{}: {err}", scene.display());
}

/// Runs `text` whole (saving its states), then the scene that starts from its state after
/// stage `split` and runs the stages after it; returns what the hand-off carried.
fn check(name: &str, text: &str, split: usize) -> Carried {
    let dir = scratch(&format!("state-{name}"));
    let mut whole: toml::Table = toml::from_str(text).unwrap();
    whole.get_mut("output").and_then(|o| o.as_table_mut()).unwrap().insert("states".into(), true.into());
    let whole_scene = dir.join("whole.toml");
    std::fs::write(&whole_scene, toml::to_string(&whole).unwrap()).unwrap();
    run(&whole_scene, &dir.join("whole"));
    let saved = states(&dir.join("whole"));
    let stages = whole["stages"].as_array().unwrap().len();
    assert_eq!(saved.len(), stages, "one state per stage: {saved:?}");

    // The rest: the same settings, no particles, walls or materials of its own, the stages
    // after the split.
    let mut rest = whole.clone();
    rest.remove("walls");
    rest.remove("materials");
    let state = saved[split].to_str().unwrap().to_string();
    rest.insert("particles".into(), toml::Table::from_iter([("state".to_string(), state.into())]).into());
    let later: Vec<toml::Value> = whole["stages"].as_array().unwrap()[split + 1..].to_vec();
    rest.insert("stages".into(), later.into());
    let rest_scene = dir.join("rest.toml");
    std::fs::write(&rest_scene, toml::to_string(&rest).unwrap()).unwrap();
    run(&rest_scene, &dir.join("rest"));

    let (_, at_split) = world(&saved[split]);
    let (a, end) = world(saved.last().unwrap());
    let (b, _) = world(states(&dir.join("rest")).last().unwrap());
    assert!(a == b, "{name}: the world after the hand-off differs from the one run's");
    // The frames the rest logs are the one run's at the same instants (its first, at the
    // state's step, the stage-end frames of the stage before).
    let (fa, fb) = (frames(&dir.join("whole")), frames(&dir.join("rest")));
    assert!(fb.len() > 3, "{name}: {} frames", fb.len());
    let t0 = fb[0].1;
    let tail: Vec<_> = fa.iter().filter(|f| f.1 >= t0).collect();
    assert_eq!(tail.len(), fb.len(), "{name}: frame counts from t = {t0} ns");
    for (x, y) in tail.iter().zip(&fb) {
        assert!(x.0 == y.0 && x.1 == y.1 && x.2 == y.2, "{name}: frame {} at {} ns differs", y.0, y.1);
    }
    let loaded = |s: &[f64]| s.iter().filter(|&&f| f != 0.0).count();
    let c = &at_split.world.contacts;
    Carried {
        particles: at_split.world.particles.len(),
        springs: loaded(&c.spring_n),
        wall_springs: loaded(&c.wspring_n),
        particles_at_end: end.world.particles.len(),
    }
}

/// The deposition cut in two while the discs pile up: about a hundred loaded tangential springs,
/// on discs and on the box, cross the hand-off.
#[test]
fn a_deposition_goes_on_from_its_state_as_in_one_run() {
    let text = include_str!("../examples/deposition.toml").replace(
        "[[stages]]\nname = \"deposit\"\nmax_time_s = 1.5",
        "[[stages]]\nname = \"fall\"\nmax_time_s = 0.15\n\n[[stages]]\nname = \"deposit\"\nmax_time_s = 0.1",
    );
    assert!(text.contains("\"fall\""));
    let c = check("deposition", &text, 0);
    assert!(c.springs > 50 && c.wall_springs > 3, "loaded springs at the split: {c:?}");
}

/// A grain crushed between platens in two stages: it breaks in the first, and its fragments
/// break on in the second (the scene's `[breakage]` after the hand-off).
#[test]
fn a_crushed_grain_goes_on_from_its_state_as_in_one_run() {
    let text = include_str!("../examples/single_grain.toml").replace(
        "[[stages]]\nname = \"crush\"\nmax_time_s = 0.06",
        "[[stages]]\nname = \"crush\"\nmax_time_s = 0.03\n\n[[stages]]\nname = \"crush on\"\nmax_time_s = 0.12",
    );
    assert!(text.contains("crush on"));
    let c = check("grain", &text, 0);
    assert!(c.particles == 8 && c.particles_at_end > 8, "broken before the split, and after it: {c:?}");
}

/// A servo lid, free side walls, a pushed wall, spin and friction set to 0 by the first stage
/// (the state's materials carry it over).
#[test]
fn walls_and_servo_go_on_from_a_state_as_in_one_run() {
    let text = include_str!("scenes/good/walls_in_motion.toml").replace("max_steps = 200", "max_steps = 400");
    check("walls", &text, 0);
}

#[test]
fn a_scene_from_a_state_refuses_what_the_state_holds_and_a_damaged_file() {
    let dir = scratch("state-misuse");
    let mut whole: toml::Table = toml::from_str(include_str!("scenes/good/walls_in_motion.toml")).unwrap();
    whole.get_mut("output").and_then(|o| o.as_table_mut()).unwrap().insert("states".into(), true.into());
    let scene = dir.join("whole.toml");
    std::fs::write(&scene, toml::to_string(&whole).unwrap()).unwrap();
    run(&scene, &dir.join("whole"));
    let state = states(&dir.join("whole"))[0].clone();
    let base = |extra: &str, state: &Path| {
        format!(
            "format_version = 1\n{extra}\n[particles]\nstate = \"{}\"\n\n[[stages]]\nname = \"on\"\nmax_steps = 10\n",
            state.display()
        )
    };
    let refuse = |text: String, expected: &str| {
        let p = dir.join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let (code, err) = simulate(&[p.to_str().unwrap(), "-o", dir.join("bad").to_str().unwrap(), "--force"]);
        assert_ne!(code, 0);
        assert!(err.contains(expected), "expected «{expected}» in: {err}");
    };
    refuse(
        base("[walls.extra]\nsegments = [[0.0, 0.0, 1.0, 0.0]]\n", &state),
        "walls.extra = (a wall group): expected no [walls] with particles.state",
    );
    refuse(base("", &state).replace("[particles]", "[particles]\nmaterial = \"sand\""), "particles.material");
    refuse(
        base(
            "[materials.sand]\ndensity_kg_m3 = 2650.0\nnormal_stiffness_n_m = 1e6\ntangential_stiffness_n_m = 1e6\nfriction = 0.5\ndamping = { model = \"ratio\", normal = 0.1, tangential = 0.1 }\n",
            &state,
        ),
        "materials = [\"sand\"]: expected the state's materials, [\"glass\", \"steel\"]",
    );
    refuse(
        base("", &state).replace("name = \"on\"", "name = \"on\"\nwall_motion = { roof = { kind = \"fixed\" } }"),
        "stages[0].wall_motion.roof = \"roof\": expected a wall group, one of [\"floor\", \"lid\", \"pusher\", \"sides\"]",
    );
    // A state cut short and one with a flipped byte: named, not a panic.
    let bytes = std::fs::read(&state).unwrap();
    let cut = dir.join("cut.state");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    refuse(base("", &cut), "expected a state file (output.states): damaged (checksum mismatch)");
    let mut flipped = bytes.clone();
    flipped[40] ^= 0x10;
    std::fs::write(&cut, &flipped).unwrap();
    refuse(base("", &cut), "damaged (checksum mismatch)");
    refuse(base("", &scene), "expected a state file (output.states): not a crushdem state file");
    refuse(base("", &dir.join("absent.state")), "particles.state = \"");
}

fn example(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/").to_string() + name
}

/// `examples/unload_shear_small.toml` from the state the small shear saves after shearing: the
/// cap's servo brings σ_y from 200 to 50 kPa, and the run measures the state's shear box.
#[test]
fn the_unload_example_unloads_a_sheared_specimen() {
    let dir = scratch("state-unload");
    let shear = dir.join("shear");
    let specimen = format!("particles.specimen = \"{}\"", common::small_specimen_file().display());
    let (code, err) = simulate(&[
        &example("shear_small.toml"),
        "-o",
        shear.to_str().unwrap(),
        "--force",
        "--quiet",
        "--set",
        &specimen,
        "--set",
        "simple_shear.target_shear_strain = 0.005",
        "--set",
        "output.states = true",
    ]);
    assert_eq!(code, 0, "{err}");
    let state = format!("particles.state = \"{}\"", shear.join("states/stage_01_shear.state").display());
    let unload = dir.join("unload");
    let (ok, out, err) = common::run_bin(
        env!("CARGO_BIN_EXE_simulate"),
        &[&example("unload_shear_small.toml"), "-o", unload.to_str().unwrap(), "--force", "--quiet", "--set", &state],
    );
    assert!(ok, "{err}");
    let line =
        out.lines().find(|l| l.starts_with("simple shear")).unwrap_or_else(|| panic!("no shear state in:\n{out}"));
    let kpa: f64 = line.split("σ_y = ").nth(1).and_then(|s| s.split(' ').next()).and_then(|s| s.parse().ok()).unwrap();
    assert!((kpa - 50.0).abs() <= 0.5, "σ_y {kpa} kPa after unloading to 50: {line}");
    assert!(line.contains("γ = 0.0050"), "γ goes on from the shear's: {line}");
}
