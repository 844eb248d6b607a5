//! Scene fixtures as data: every `good/*.toml` loads and runs a few steps; every
//! `bad/*.toml` fails with the message on its first line (`# expect: ...`).

use std::path::Path;

use crushdem::engine::sink::NullSink;
use crushdem::io::scene::Scene;

fn files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn good_scenes_load_and_run() {
    let good = files("tests/scenes/good");
    assert!(good.len() >= 3);
    for path in good.iter().chain(files("examples").iter()) {
        // A scene that starts from a specimen or state an earlier run saves (`runs/…`) is loaded
        // against one in tests/shear.rs and tests/state.rs; here only when that file exists.
        let text = std::fs::read_to_string(path).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let particles = table.get("particles");
        let saved = ["specimen", "state"].map(|k| particles.and_then(|p| p.get(k)).and_then(|s| s.as_str()));
        if saved.iter().flatten().any(|s| !path.parent().unwrap().join(s).exists()) {
            continue;
        }
        let mut scene = Scene::from_file(path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // Only the first stage, briefly: the fixtures test loading, not physics.
        scene.stages.truncate(1);
        scene.stages[0].max_steps = Some(20);
        // A stage that must meet its criteria (a shear box's consolidation) cannot in 20 steps.
        scene.stages[0].stop_when.required = false;
        crushdem::engine::stages::run(&mut scene.world, &scene.stages, &mut NullSink)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn bad_scenes_fail_with_their_message() {
    let bad = files("tests/scenes/bad");
    assert!(bad.len() >= 10);
    for path in bad {
        let text = std::fs::read_to_string(&path).unwrap();
        let expect =
            text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).expect("first line `# expect: ...`");
        let err = Scene::from_file(&path, &[]).err().unwrap_or_else(|| panic!("{} loaded", path.display())).to_string();
        assert!(err.contains(expect), "{}:\n  got      {err}\n  expected {expect}", path.display());
        assert!(err.contains(path.file_name().unwrap().to_str().unwrap()), "error names the file: {err}");
    }
}

#[test]
fn overrides_reach_any_key_and_report_bad_paths() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/deposition.toml");
    let s = Scene::from_file(
        &path,
        &["time_step.safety_factor=0.25".into(), "stages.0.name=drop".into(), "materials.grain.friction=0.1".into()],
    )
    .unwrap();
    assert_eq!(s.world.time_step.safety_factor, 0.25);
    assert_eq!(s.stages[0].name, "drop");
    assert_eq!(s.world.materials[0].law.friction, 0.1);
    assert!(s.toml.contains("safety_factor = 0.25"), "the stored scene text carries the override");
    let e = Scene::from_file(&path, &["stages.7.max_steps=1".into()]).unwrap_err().to_string();
    assert!(e.contains("index 7 is out of range"), "{e}");
    let e = Scene::from_file(&path, &["seed.x=1".into()]).unwrap_err().to_string();
    assert!(e.contains("not a table"), "{e}");
    let e = Scene::from_file(&path, &["noequals".into()]).unwrap_err().to_string();
    assert!(e.contains("key.path=value"), "{e}");
    let e = Scene::from_file(&path, &["time_step.safety_factor=fast".into()]).unwrap_err().to_string();
    assert!(e.contains("time_step.safety_factor") && e.contains("fast"), "{e}");
}

#[test]
fn same_seed_same_lattice_other_seed_other_radii() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/deposition.toml");
    let a = Scene::from_file(&path, &[]).unwrap();
    let b = Scene::from_file(&path, &[]).unwrap();
    let c = Scene::from_file(&path, &["seed=8".into()]).unwrap();
    assert_eq!(a.world.particles.radius_m, b.world.particles.radius_m);
    assert_ne!(a.world.particles.radius_m, c.world.particles.radius_m);
}
