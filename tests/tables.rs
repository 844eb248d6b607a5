//! The materials table against the scene parser: for every scene the repository ships that loads
//! on its own, and for one with two materials of the two damping models, integer values, tension
//! allowed and a `--set` override, the rows `analyze` builds from the `crushdem.run` record (as
//! `simulate` writes it) are the materials the engine was built with.

use std::path::Path;

use crushdem::engine::contact::Damping;
use crushdem::engine::world::Material;
use crushdem::io::log::RunInfo;
use crushdem::io::scene::Scene;
use crushdem::io::tables::{material_rows, run_metadata};
use serde_json::Value;

const TWO_MATERIALS: &str = r#"
format_version = 1
name = "two-materials"

[materials.steel]
density_kg_m3 = 7800
normal_stiffness_n_m = 4e6
tangential_stiffness_n_m = 2e6
friction = 0.4
damping = { model = "constant", normal_n_s_m = 8, tangential_n_s_m = 4.5 }

[materials.glass]
density_kg_m3 = 2500.0
normal_stiffness_n_m = 2e6
tangential_stiffness_n_m = 1e6
friction = 0.2
damping = { model = "ratio", normal = 0.3, tangential = 0.1 }

[contact]
allow_tension = true

[particles]
material = "glass"
list = [{ x_m = 0.0, y_m = 0.02, radius_m = 0.005 }]

[walls.floor]
material = "steel"
segments = [[-0.1, 0.0, 0.1, 0.0]]

[[stages]]
name = "fall"
max_time_s = 0.01
"#;

/// The record `simulate` writes for `scene`, and the materials table `analyze` builds from it.
fn rows_of(scene: &Scene, overrides: &[String]) -> Vec<Value> {
    let record = RunInfo::of_scene(scene, overrides).metadata(&scene.world, &scene.output.log);
    let rows = material_rows(&record);
    // The metadata key holds the same list.
    let meta = run_metadata(&record);
    let listed = &meta.iter().find(|(k, _)| k == "crushdem.materials").expect("materials key").1;
    assert_eq!(serde_json::from_str::<Value>(listed).unwrap(), Value::Array(rows.clone()));
    rows
}

fn check(rows: &[Value], materials: &[Material], what: &str) {
    assert_eq!(rows.len(), materials.len(), "{what}");
    for (k, (r, m)) in rows.iter().zip(materials).enumerate() {
        let f = |key: &str| r[key].as_f64().unwrap_or_else(|| panic!("{what}: {key} of {} is {}", m.name, r[key]));
        assert_eq!(r["material"].as_u64(), Some(k as u64), "{what}");
        assert_eq!(r["name"].as_str(), Some(m.name.as_str()), "{what}");
        assert_eq!(f("density_kg_m3"), m.density_kg_m3, "{what}");
        assert_eq!(f("normal_stiffness_n_m"), m.law.normal_stiffness_n_m, "{what}");
        assert_eq!(f("tangential_stiffness_n_m"), m.law.tangential_stiffness_n_m, "{what}");
        assert_eq!(f("friction"), m.law.friction, "{what}");
        assert_eq!(r["allow_tension"].as_bool(), Some(m.law.allow_tension), "{what}");
        let (model, given, null) = match m.law.damping {
            Damping::Constant { normal_n_s_m, tangential_n_s_m } => (
                "constant",
                [("damping_normal_n_s_m", normal_n_s_m), ("damping_tangential_n_s_m", tangential_n_s_m)],
                ["damping_ratio_normal", "damping_ratio_tangential"],
            ),
            Damping::Ratio { normal, tangential } => (
                "ratio",
                [("damping_ratio_normal", normal), ("damping_ratio_tangential", tangential)],
                ["damping_normal_n_s_m", "damping_tangential_n_s_m"],
            ),
        };
        assert_eq!(r["damping_model"].as_str(), Some(model), "{what}");
        for (key, v) in given {
            assert_eq!(f(key), v, "{what}: {key}");
        }
        for key in null {
            assert!(r[key].is_null(), "{what}: {key} should be null for the {model} model");
        }
    }
}

#[test]
fn the_materials_table_is_the_engines_materials() {
    let set = vec!["materials.glass.friction=0.25".to_string()];
    let scene = Scene::from_str(TWO_MATERIALS, "two.toml", None, &set).unwrap();
    let rows = rows_of(&scene, &set);
    assert_eq!(rows[0]["name"], "glass", "materials are numbered in name order");
    assert_eq!(rows[0]["friction"], 0.25, "the effective scene text, after --set");
    assert_eq!(rows[1]["damping_normal_n_s_m"], 8.0, "an integer in the scene is a float in the table");
    check(&rows, &scene.world.materials, "two materials");

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    for dir in ["examples", "tests/scenes/good"] {
        let mut paths: Vec<_> = std::fs::read_dir(root.join(dir)).unwrap().map(|e| e.unwrap().path()).collect();
        paths.sort();
        for p in paths.iter().filter(|p| p.extension().is_some_and(|x| x == "toml")) {
            // Scenes that start from a specimen someone prepares first do not load alone.
            let Ok(scene) = Scene::from_file(p, &[]) else { continue };
            check(&rows_of(&scene, &[]), &scene.world.materials, &p.display().to_string());
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} scenes loaded");
}
