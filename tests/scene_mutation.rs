//! Mutated scenes — a value of the wrong type or size put in any key, a key removed or invented,
//! the text cut short — never panic and never hang: each loads and runs a few steps within a
//! bound, or is refused with a message that names the key (or the file and place of a syntax
//! error).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crushdem::io::scene::{Scene, SceneError};
use proptest::prelude::*;

fn scenes() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut v: Vec<PathBuf> = ["examples", "tests/scenes/good"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// Every leaf of a TOML tree as a `--set` path (`a.b.0.c`).
fn leaves(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
    let join = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
    match v {
        toml::Value::Table(t) => t.iter().for_each(|(k, v)| leaves(v, &join(k), out)),
        toml::Value::Array(a) if a.iter().any(|x| x.is_table() || x.is_array()) => {
            a.iter().enumerate().for_each(|(i, v)| leaves(v, &join(&i.to_string()), out))
        }
        _ => out.push(prefix.to_string()),
    }
}

/// Values of every TOML type and of absurd sizes.
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "1e-300",
    "0.5",
    "3",
    "4611686018427387904",
    "\"text\"",
    "true",
    "[]",
    "[1.0]",
    "[0.0, -1e9]",
    "{}",
    "1e-7",
    "1e12",
];

#[derive(Debug, Clone)]
enum Mutation {
    Set { leaf: usize, value: usize },
    Remove { leaf: usize },
    Invent { leaf: usize },
    Truncate { at_permille: u16 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..VALUES.len()).prop_map(|(leaf, value)| Mutation::Set { leaf, value }),
        1 => any::<usize>().prop_map(|leaf| Mutation::Remove { leaf }),
        1 => any::<usize>().prop_map(|leaf| Mutation::Invent { leaf }),
        1 => (0u16..1000).prop_map(|at_permille| Mutation::Truncate { at_permille }),
    ]
}

fn remove(v: &mut toml::Value, keys: &[&str]) {
    match (v, keys) {
        (toml::Value::Table(t), [k]) => {
            t.remove(*k);
        }
        (toml::Value::Table(t), [k, rest @ ..]) => t.get_mut(*k).into_iter().for_each(|c| remove(c, rest)),
        (toml::Value::Array(a), [i, rest @ ..]) => {
            if let Some(c) = i.parse::<usize>().ok().and_then(|i| a.get_mut(i)) {
                if rest.is_empty() {
                    *c = toml::Value::Table(toml::Table::new());
                } else {
                    remove(c, rest);
                }
            }
        }
        _ => {}
    }
}

/// The scene text and `--set` overrides a mutation makes of `text`.
fn mutate(text: &str, m: &Mutation) -> (String, Vec<String>) {
    let tree: toml::Value = toml::from_str(text).unwrap();
    let mut paths = Vec::new();
    leaves(&tree, "", &mut paths);
    let pick = |i: usize| paths[i % paths.len()].clone();
    match *m {
        Mutation::Set { leaf, value } => (text.to_string(), vec![format!("{}={}", pick(leaf), VALUES[value])]),
        Mutation::Invent { leaf } => {
            let p = pick(leaf);
            let parent = p.rsplit_once('.').map_or(String::new(), |(a, _)| format!("{a}."));
            (text.to_string(), vec![format!("{parent}no_such_key=1")])
        }
        Mutation::Remove { leaf } => {
            let mut t = tree.clone();
            let p = pick(leaf);
            remove(&mut t, &p.split('.').collect::<Vec<_>>());
            (toml::to_string(&t).unwrap(), Vec::new())
        }
        Mutation::Truncate { at_permille } => {
            let mut cut = text.len() * at_permille as usize / 1000;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            (text[..cut].to_string(), Vec::new())
        }
    }
}

/// What a refused scene must say: the key (or the assignment, or the file and place).
fn names_its_cause(e: &SceneError) -> bool {
    let text = e.to_string();
    match e {
        SceneError::Invalid { key, .. } | SceneError::Parse { key, .. } => {
            !key.is_empty() && text.contains(key.as_str())
        }
        SceneError::Override { assignment, .. } => text.contains(assignment.as_str()),
        SceneError::Syntax { file, .. } | SceneError::Io { file, .. } => text.contains(file.as_str()),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn a_mutated_scene_loads_and_runs_or_names_its_key(scene in 0usize..64, m in mutation()) {
        let all = scenes();
        let path = &all[scene % all.len()];
        let (text, sets) = mutate(&std::fs::read_to_string(path).unwrap(), &m);
        let file = path.display().to_string();
        let t0 = Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            match Scene::from_str(&text, &file, path.parent(), &sets) {
                Ok(mut s) => {
                    // A few steps of each stage (and of each relaxation after a breakage, which
                    // has its own cap): no panic, and whatever error comes is the run's.
                    for st in &mut s.stages {
                        st.max_steps = Some(st.max_steps.unwrap_or(u64::MAX).min(30));
                        st.stop_when.required = false;
                    }
                    if let Some(b) = s.world.breakage.as_mut() {
                        b.relaxation_max_steps = b.relaxation_max_steps.min(30);
                    }
                    let _ = crushdem::engine::stages::run(&mut s.world, &s.stages, &mut crushdem::engine::sink::NullSink);
                    Ok(())
                }
                Err(e) => Err(e),
            }
        }));
        prop_assert!(outcome.is_ok(), "{file} with {m:?} panicked");
        if let Ok(Err(e)) = &outcome {
            prop_assert!(names_its_cause(e), "{file} with {m:?}: the error does not name its key: {e}");
        }
        prop_assert!(t0.elapsed() < Duration::from_secs(30), "{file} with {m:?} took {:?}", t0.elapsed());
    }
}
