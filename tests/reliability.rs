//! What a second writer, a closed stdout and absurd requests do to a run: each is refused or
//! survived with the run's data intact, through the real binary.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{scratch, simulate};

fn example(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/").to_string() + name
}

/// Every message of a finished log: topic, time, sequence, bytes.
fn messages(dir: &Path) -> Vec<(String, u64, u32, Vec<u8>)> {
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "a finished log has a summary");
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.sequence, m.data.into_owned())
        })
        .collect()
}

/// A second `simulate` on a run directory that is being written — even with `--force` — is
/// refused with a clear error, and the first run's log comes out whole.
#[test]
fn a_second_writer_on_a_run_directory_is_refused() {
    let scene = example("deposition.toml");
    let sets = ["--set", "stages.0.max_time_s = 0.6", "--set", "output.particles.interval_steps = 20"];
    let reference = scratch("writers-reference");
    let mut a = vec![scene.as_str(), "--quiet", "-o", reference.to_str().unwrap()];
    a.extend(sets);
    assert_eq!(simulate(&a).0, 0);

    let dir = scratch("writers");
    let d = dir.to_str().unwrap();
    let mut first = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args([scene.as_str(), "--quiet", "-o", d])
        .args(sets)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first writer holds the directory once its lock names it.
    let lock = dir.join(".crushdem.lock");
    let named = format!("process {}", first.id());
    let t0 = Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |s| s != named) {
        assert!(t0.elapsed() < Duration::from_secs(20), "the first writer never locked the directory");
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut b = vec![scene.as_str(), "--quiet", "-o", d, "--force"];
    b.extend(sets);
    let (code, err) = simulate(&b);
    let status = first.wait().unwrap();
    assert_ne!(code, 0, "the second writer must not run");
    assert!(err.contains("is in use") && err.contains(&named), "{err}");
    assert!(status.success(), "the first writer finishes");
    assert!(messages(&dir) == messages(&reference), "the first writer's log is whole and equals a lone run's");
    // Once the first writer is gone, the directory is free again.
    assert_eq!(simulate(&b).0, 0);
}

/// `simulate … | head -1`: the summary cannot be printed, and the run still ends as it would
/// (exit 0, its timing written, its log finished).
#[test]
fn a_closed_stdout_does_not_stop_a_run() {
    let dir = scratch("closed-stdout");
    let mut child = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args([example("deposition.toml").as_str(), "-o", dir.to_str().unwrap(), "--set", "stages.0.max_time_s = 0.02"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(dir.join("timing.json").exists());
    assert!(!messages(&dir).is_empty());
}

/// `--threads` far beyond the machine is capped with a warning, not obeyed for minutes.
#[test]
fn an_absurd_thread_count_is_capped_with_a_warning() {
    let dir = scratch("threads");
    let t0 = Instant::now();
    let (code, err) = simulate(&[
        example("deposition.toml").as_str(),
        "--quiet",
        "-o",
        dir.to_str().unwrap(),
        "--threads",
        "100000",
        "--set",
        "stages.0.max_time_s = 0.01",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("--threads 100000") && err.contains("using"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(60));
}

const MATERIAL: &str = r#"format_version = 1
[materials.grain]
density_kg_m3 = 1900.0
normal_stiffness_n_m = 3.5e7
tangential_stiffness_n_m = 1.2e7
friction = 0.5
damping = { model = "constant", normal_n_s_m = 2.7e3, tangential_n_s_m = 1.6e3 }
"#;

/// Loads a scene and runs its stages to their end, or its first error.
fn run_scene(text: &str, sets: &[&str]) -> Result<(), crushdem::engine::world::EngineError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let mut scene = crushdem::io::scene::Scene::from_str(text, "test.toml", None, &sets).unwrap();
    crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut crushdem::engine::sink::NullSink).map(|_| ())
}

/// Whatever moves farther than its smallest radius in one step — a disc under absurd gravity, a
/// disc shot at 1e6 m/s, a lid driven at 1e4 m/s — stops the run with the step, the mover and
/// the distance, instead of passing through walls and discs and "succeeding".
#[test]
fn a_step_that_would_tunnel_stops_the_run() {
    use crushdem::engine::world::EngineError::Tunnelling;
    let deposition = std::fs::read_to_string(example("deposition.toml")).unwrap();
    match run_scene(&deposition, &["gravity_m_s2=[0.0, -1e9]"]) {
        Err(Tunnelling { what, distance_m, min_radius_m, .. }) => {
            assert!(what.starts_with("particle "), "{what}");
            assert!(distance_m > min_radius_m);
        }
        other => panic!("gravity of 1e9 m/s²: {other:?}"),
    }
    // At the stability limit (the accuracy rule's smaller step would make the bound's speed a
    // collision the overlap guard stops instead).
    let box_ = r#"
[time_step]
steps_per_contact = 0
[walls.box]
segments = [[0.0, 0.0, 0.1, 0.0], [0.1, 0.0, 0.1, 0.1], [0.1, 0.1, 0.0, 0.1], [0.0, 0.1, 0.0, 0.0]]
[[stages]]
name = "run"
max_steps = 200
"#;
    let fast =
        format!("{MATERIAL}[particles]\nlist = [{{ x_m = 0.05, y_m = 0.05, radius_m = 0.002, vx_m_s = 1e6 }}]\n{box_}");
    match run_scene(&fast, &[]) {
        Err(e @ Tunnelling { .. }) => {
            let text = e.to_string();
            assert!(text.contains("particle 0 moved") && text.contains("guard.max_step_ratio"), "{text}");
        }
        other => panic!("a disc at 1e6 m/s: {other:?}"),
    }
    // Just below the bound the same disc runs (and bounces off the box): the guard is the bound.
    let dt = crushdem::io::scene::Scene::from_str(&fast, "t", None, &[]).unwrap().world.dt_s;
    let slow = fast.replace("vx_m_s = 1e6", &format!("vx_m_s = {}", 0.9 * 0.002 / dt));
    assert_eq!(run_scene(&slow, &[]), Ok(()));
    let lid = format!(
        "{MATERIAL}[particles]\nlist = [{{ x_m = 0.05, y_m = 0.002, radius_m = 0.002 }}]\n[walls.lid]\nsegments = \
         [[0.0, 0.09, 0.1, 0.09]]\nmotion = {{ kind = \"velocity\", velocity_m_s = [0.0, -1e4] }}\n{box_}"
    );
    match run_scene(&lid, &[]) {
        Err(Tunnelling { what, .. }) => assert_eq!(what, "wall group `lid`"),
        other => panic!("a lid at 1e4 m/s: {other:?}"),
    }
}

/// A particle that flies off beyond 10⁶ smallest radii stops the run at the next rebuild.
#[test]
fn a_particle_that_leaves_the_domain_stops_the_run() {
    let two = format!(
        "{MATERIAL}[particles]\nlist = [{{ x_m = 0.0, y_m = 0.0, radius_m = 0.001 }}, {{ x_m = 0.01, y_m = 0.0, \
         radius_m = 0.001 }}]\n[[stages]]\nname = \"run\"\nmax_steps = 10\n"
    );
    let mut scene = crushdem::io::scene::Scene::from_str(&two, "t", None, &[]).unwrap();
    scene.world.particles.x[1].x = 2e3;
    scene.world.verlet.invalidate();
    match crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut crushdem::engine::sink::NullSink) {
        Err(crushdem::engine::world::EngineError::LeftDomain { particle_id, .. }) => assert_eq!(particle_id, 1),
        other => panic!("{other:?}"),
    }
}

/// Seeds up to 2⁶⁴ − 1 are accepted on the command line and logged as given.
#[test]
fn any_u64_seed_is_accepted() {
    let dir = scratch("big-seed");
    let (code, err) = simulate(&[
        example("deposition.toml").as_str(),
        "--quiet",
        "-o",
        dir.to_str().unwrap(),
        "--seed",
        "18446744073709551615",
        "--set",
        "stages.0.max_time_s = 0.001",
    ]);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let run = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|m| m.name == "crushdem.run")
        .unwrap();
    assert_eq!(run.metadata["seed"], "18446744073709551615");
}

/// Reading a checkpoint takes memory in proportion to its size: a resume runs under a 3 GB
/// address-space limit.
#[cfg(target_os = "linux")]
#[test]
fn a_resume_fits_in_a_small_address_space() {
    let dir = scratch("small-vm");
    let d = dir.to_str().unwrap();
    let (code, err) = simulate(&[
        example("single_grain.toml").as_str(),
        "--quiet",
        "-o",
        d,
        "--set",
        "output.checkpoint_interval_steps = 200",
        "--stop-at-step",
        "500",
    ]);
    assert_eq!(code, 75, "{err}");
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v 3000000 && exec {} --quiet --resume {d} --threads 2", env!("CARGO_BIN_EXE_simulate")))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
