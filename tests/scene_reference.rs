//! The scene reference, docs/scenes.md, is checked against the code: every key the scene parser
//! accepts (found by probing it: an unknown key is an error that lists the keys expected there)
//! is named on that page, and every full key path in its tables is one the parser
//! knows. A new key without documentation, or documentation of a key that no longer exists,
//! fails here.

use std::collections::BTreeSet;
use std::path::Path;

use crushdem::io::scene::Scene;

const PROBE: &str = "zz_probe";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The keys expected at `path` of the scene `file` (with `--set` overrides `extra` applied
/// first), or `None` when `path` is not a table.
fn expected(file: &str, extra: &[String], path: &str, value: &str) -> Option<Vec<String>> {
    let p = root().join(file);
    let text = std::fs::read_to_string(&p).unwrap();
    let key = if path.is_empty() { PROBE.to_string() } else { format!("{path}.{PROBE}") };
    let mut o: Vec<String> = extra.to_vec();
    if value.is_empty() {
        o.push(format!("{key} = 1"));
    } else {
        o.push(format!("{path} = {value}"));
    }
    let err = Scene::from_str(&text, file, p.parent(), &o).err()?.to_string();
    let tail = err.split(&format!("unknown field `{PROBE}`, expected ")).nth(1)?;
    let list = tail.lines().next().unwrap_or("");
    Some(list.split('`').skip(1).step_by(2).map(str::to_string).collect())
}

/// Every key path under `set` (the path `--set` reaches; `shown` is how the README writes it):
/// tables, arrays of tables (`[]`, through their first entry when the scene has one) and maps
/// of user-named tables (`NAME`).
fn walk(file: &str, extra: &[String], set: &str, shown: &str, out: &mut BTreeSet<String>) {
    let Some(fields) = expected(file, extra, set, "") else { return };
    for f in fields {
        let join = |base: &str| if base.is_empty() { f.clone() } else { format!("{base}.{f}") };
        let (sub_set, sub_shown) = (join(set), join(shown));
        out.insert(sub_shown.clone());
        if expected(file, extra, &sub_set, "").is_some() {
            walk(file, extra, &sub_set, &sub_shown, out);
        } else if expected(file, extra, &format!("{sub_set}.zz_name"), "").is_some() {
            walk(file, extra, &format!("{sub_set}.zz_name"), &format!("{sub_shown}.NAME"), out);
        } else if expected(file, extra, &format!("{sub_set}.0"), "").is_some() {
            walk(file, extra, &format!("{sub_set}.0"), &format!("{sub_shown}[]"), out);
        } else if let Some(items) = expected(file, extra, &sub_set, &format!("[{{ {PROBE} = 1 }}]")) {
            for i in items {
                out.insert(format!("{sub_shown}[].{i}"));
            }
        }
    }
}

#[test]
fn every_scene_key_is_in_the_readme_and_every_readme_key_exists() {
    let mut keys = BTreeSet::new();
    // Scenes that hold each optional table, so the probe reaches inside it.
    for (file, extra) in [
        ("examples/deposition.toml", vec![]),
        ("examples/single_grain.toml", vec![]),
        ("examples/specimen.toml", vec![]),
        ("examples/shear_small.toml", vec![]),
    ] {
        walk(file, &extra, "", "", &mut keys);
    }
    assert!(keys.len() > 60, "the probe found only {} keys: {keys:?}", keys.len());
    let readme = std::fs::read_to_string(root().join("docs/scenes.md")).unwrap();
    let ticked: BTreeSet<&str> = readme.split('`').skip(1).step_by(2).collect();
    let words: BTreeSet<String> =
        ticked.iter().flat_map(|t| t.split(|c: char| !(c.is_alphanumeric() || c == '_')).map(str::to_string)).collect();
    let missing: Vec<&String> = keys
        .iter()
        .filter(|k| {
            let leaf = k.rsplit('.').next().unwrap();
            !words.contains(leaf)
        })
        .collect();
    assert!(missing.is_empty(), "scene keys docs/scenes.md never names: {missing:?}");
    // The other way: every full key path at the start of a README table row is a key.
    let known = |doc: &str| {
        let doc = doc.replace("[i]", "[]");
        let parts: Vec<&str> = doc.split('.').collect();
        keys.iter().any(|k| {
            let kp: Vec<&str> = k.split('.').collect();
            // NAME and GROUP stand for the user's names; a [] array marker may follow a part.
            kp.len() == parts.len() && kp.iter().zip(&parts).all(|(a, b)| a == b || (*a == "NAME" && *b == "GROUP"))
        }) || keys.iter().any(|k| k.starts_with(&format!("{doc}.")))
    };
    let mut unknown = Vec::new();
    for line in readme.lines().filter(|l| l.starts_with("| `")) {
        let first = line.split('|').nth(1).unwrap_or("");
        let Some(doc) = first.split('`').nth(1) else { continue };
        let doc = doc.split(' ').next().unwrap();
        if !doc.contains('.') || doc.ends_with(".*") || doc.contains('/') {
            continue;
        }
        if !known(doc) {
            unknown.push(doc.to_string());
        }
    }
    assert!(unknown.is_empty(), "docs/scenes.md names keys the parser does not know: {unknown:?}\nknown: {keys:?}");
    eprintln!("{} scene keys, all named in docs/scenes.md", keys.len());
}

/// The tutorial shows `examples/tutorial.toml` verbatim (and `tests/scenes.rs` runs the file).
#[test]
fn the_tutorial_shows_its_scene_file_verbatim() {
    let doc = std::fs::read_to_string(root().join("docs/tutorial.md")).unwrap();
    let scene = std::fs::read_to_string(root().join("examples/tutorial.toml")).unwrap();
    assert!(
        doc.contains(&format!("```toml\n{scene}```")),
        "docs/tutorial.md's scene differs from examples/tutorial.toml"
    );
}
