//! The optional `/foxglove/scene` channel: a `foxglove.SceneUpdate` (JSON, with Foxglove's own
//! JSON Schema from `assets/foxglove/`) that draws the discs, the strong contact forces and the
//! walls in Foxglove's 3D panel, frame `world`, z up out of the plane.

use serde_json::{json, Value};

use super::log_time_ns;
use crate::engine::world::World;

/// Foxglove's schema of the channel, verbatim.
pub const SCENE_UPDATE_SCHEMA: &str =
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/foxglove/SceneUpdate.json"));

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

fn pose(x: f64, y: f64) -> Value {
    json!({"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

fn point(x: f64, y: f64) -> Value {
    json!({"x": x, "y": y, "z": 0.0})
}

fn entity(id: &str, stamp: &Value, cylinders: Vec<Value>, lines: Vec<Value>, metadata: Vec<Value>) -> Value {
    json!({
        "timestamp": stamp, "frame_id": "world", "id": id, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false, "metadata": metadata, "arrows": [], "cubes": [], "spheres": [],
        "cylinders": cylinders, "lines": lines, "triangles": [], "texts": [], "models": [],
    })
}

fn line_list(points: Vec<Value>, thickness_m: f64, c: Value) -> Value {
    json!({"type": 2, "pose": pose(0.0, 0.0), "thickness": thickness_m, "scale_invariant": false,
        "points": points, "color": c, "colors": [], "indices": []})
}

/// The scene of the world now: discs as flat cylinders (grain grey, fragment orange, breakage
/// candidate blue when the run crushes), disc–disc contact forces above the mean as lines in
/// three widths (up to 2, 4 and beyond 4 times the mean), the wall segments.
pub fn scene_update(w: &World) -> Value {
    let ns = log_time_ns(w.time_s);
    let stamp = json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000});
    let p = &w.particles;
    let threshold = w.breakage.as_ref().map(|b| b.anisotropy_threshold);
    let mut radii: Vec<f64> = p.radius_m.clone();
    radii.sort_by(f64::total_cmp);
    let r_med = radii.get(radii.len() / 2).copied().unwrap_or(1e-3);
    let discs = (0..p.len())
        .map(|k| {
            let candidate = threshold.is_some_and(|t| {
                crate::engine::criterion::anisotropy(w.contacts.contacts_of(k).map(|v| (v.normal, v.normal_n))) > t
            });
            let c = if candidate {
                color(0.47, 0.67, 0.9, 1.0)
            } else if p.generation[k] > 0 {
                color(1.0, 0.67, 0.35, 1.0)
            } else {
                color(0.8, 0.8, 0.8, 1.0)
            };
            let d = 2.0 * p.radius_m[k];
            json!({"pose": pose(p.x[k].x, p.x[k].y), "size": {"x": d, "y": d, "z": 0.2 * r_med},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": c})
        })
        .collect();
    let c = &w.contacts;
    let active: Vec<usize> = (0..c.record.len()).filter(|&k| c.record[k].active).collect();
    let mean = active.iter().map(|&k| c.record[k].normal_n).sum::<f64>() / active.len().max(1) as f64;
    let mut classes = [Vec::new(), Vec::new(), Vec::new()];
    for &k in &active {
        let f = c.record[k].normal_n;
        if f > mean {
            let class = if f > 4.0 * mean {
                2
            } else if f > 2.0 * mean {
                1
            } else {
                0
            };
            let (a, b) = (p.x[c.i()[k] as usize], p.x[c.j()[k] as usize]);
            classes[class].push(point(a.x, a.y));
            classes[class].push(point(b.x, b.y));
        }
    }
    let forces = classes
        .into_iter()
        .enumerate()
        .filter(|(_, pts)| !pts.is_empty())
        .map(|(k, pts)| line_list(pts, r_med * [0.15, 0.3, 0.5][k], color(0.6, 0.08, 0.08, 1.0)))
        .collect();
    let walls: Vec<Value> = w.walls.segments.iter().flat_map(|s| [point(s.a.x, s.a.y), point(s.b.x, s.b.y)]).collect();
    let wall_lines =
        if walls.is_empty() { vec![] } else { vec![line_list(walls, 0.3 * r_med, color(0.1, 0.1, 0.1, 1.0))] };
    let meta = vec![
        json!({"key": "step", "value": w.step.to_string()}),
        json!({"key": "sim_time_s", "value": w.time_s.to_string()}),
        json!({"key": "particles", "value": p.len().to_string()}),
        json!({"key": "mean_normal_force_n", "value": mean.to_string()}),
    ];
    json!({
        "deletions": [],
        "entities": [
            entity("discs", &stamp, discs, vec![], meta),
            entity("forces", &stamp, vec![], forces, vec![]),
            entity("walls", &stamp, vec![], wall_lines, vec![]),
        ],
    })
}
