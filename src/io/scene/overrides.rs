//! `--set key.path=value` overrides, applied to the TOML tree before it is read.

use super::SceneError;

/// `a.b.0.c=value`: the value is read as TOML (`1e-3`, `true`, `[0, 1]`, `"text"`), and a
/// bare word that is not TOML is taken as a string.
pub(super) fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), SceneError> {
    let err = |m: String| SceneError::Override { assignment: assignment.to_string(), message: m };
    let (path, raw) = assignment.split_once('=').ok_or_else(|| err("expected key.path=value".into()))?;
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(err("empty key in path".into()));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &keys, value).map_err(err);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(cur: &mut toml::Value, keys: &[&str], value: toml::Value) -> Result<(), String> {
    let (key, rest) = (keys[0], &keys[1..]);
    let child = match cur {
        toml::Value::Table(t) => {
            if rest.is_empty() {
                t.insert(key.to_string(), value);
                return Ok(());
            }
            t.entry(key.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
        }
        toml::Value::Array(a) => {
            let n = a.len();
            let i =
                key.parse::<usize>().map_err(|_| format!("`{key}` must be an index into an array of {n} entries"))?;
            let slot = a.get_mut(i).ok_or_else(|| format!("index {i} is out of range: the array has {n} entries"))?;
            if rest.is_empty() {
                *slot = value;
                return Ok(());
            }
            slot
        }
        other => return Err(format!("cannot enter `{key}`: the value there is a {}, not a table", other.type_str())),
    };
    set_path(child, rest, value)
}
