//! `analyze events`: one breakage replayed for debugging — the particle's A_f, F_max and σ_t
//! against its strength over the frames before it broke and at the breaking step (the event
//! record holds the exact breaking state), and a picture of its neighbourhood.

use std::path::{Path, PathBuf};

use serde_json::json;

use super::snapshot::{Replay, Replayed, Snapshot};
use crate::analysis::plots::{Chart, Disc, Ink, Line, Picture, Series};
use crate::engine::criterion;
use crate::engine::events::BreakageEvent;
use crate::engine::math::{Vec2, THICKNESS_M};
use crate::io::replay::{self, Entry, Frame, ReplayError};
use crate::io::tables::{TableError, TableSet};

/// Which breakage: the K-th event of the log (from 0), or the first of a particle id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    Event(u64),
    Particle(u64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryPoint {
    pub step: u64,
    pub sim_time_s: f64,
    pub shear_strain: Option<f64>,
    pub contact_count: usize,
    pub anisotropy: f64,
    pub f_max_n: f64,
    pub tensile_stress_pa: f64,
    pub at_break: bool,
}

#[derive(Debug)]
pub struct EventReplay {
    pub index: u64,
    pub event: BreakageEvent,
    pub history: Vec<HistoryPoint>,
    /// Step of the particles frame the neighbourhood was drawn from (≤ the event's step).
    pub neighbourhood_step: Option<u64>,
    pub neighbourhood: Picture,
}

#[derive(Debug, thiserror::Error)]
pub enum EventError {
    #[error(transparent)]
    Replay(#[from] ReplayError),
    #[error(transparent)]
    Table(#[from] TableError),
    #[error("the log has {count} breakage events (numbered from 0); there is no event {k}")]
    NoEvent { k: u64, count: u64 },
    #[error("particle {id} never broke in this log ({count} breakage events)")]
    NeverBroke { id: u64, count: u64 },
}

fn find_event(log: &Path, which: Which) -> Result<(u64, BreakageEvent), EventError> {
    let mut count = 0;
    for entry in replay::open(log)? {
        if let Entry::Frame { frame: Frame::Breakage(e), .. } = entry? {
            let hit = match which {
                Which::Event(k) => k == count,
                Which::Particle(id) => e.parent_id == id,
            };
            if hit {
                return Ok((count, *e));
            }
            count += 1;
        }
    }
    Err(match which {
        Which::Event(k) => EventError::NoEvent { k, count },
        Which::Particle(id) => EventError::NeverBroke { id, count },
    })
}

fn point_of(s: &Snapshot, p: usize) -> HistoryPoint {
    let f_max = s.touches(p).fold(0.0f64, |a, t| a.max(t.normal_n));
    HistoryPoint {
        step: s.step,
        sim_time_s: s.sim_time_s,
        shear_strain: s.shear_strain,
        contact_count: s.contact_count(p),
        anisotropy: criterion::anisotropy(s.touches(p).map(|t| (t.direction, t.normal_n))),
        f_max_n: f_max,
        tensile_stress_pa: f_max / (std::f64::consts::PI * s.radius_m[p] * THICKNESS_M),
        at_break: false,
    }
}

/// Replays the breakage `which` of `log`; with `out_dir`, writes `event_history.parquet` and the
/// figures `event_history` and `neighbourhood` (PNG and SVG) there.
pub fn replay_event(log: &Path, which: Which, out_dir: Option<&Path>) -> Result<EventReplay, EventError> {
    let (index, e) = find_event(log, which)?;
    let mut history = Vec::new();
    let mut last: Option<Snapshot> = None;
    let mut run = std::collections::BTreeMap::new();
    for item in Replay::open(log)? {
        let s = match item? {
            Replayed::Snapshot(s) => s,
            Replayed::Run(values) => {
                run = values;
                continue;
            }
            Replayed::Breakage(_) => continue,
        };
        if s.step > e.step {
            break;
        }
        if let Some(k) = s.id.iter().position(|&i| i == e.parent_id) {
            if s.has_contacts() {
                history.push(point_of(&s, k));
            }
            last = Some(*s);
        }
    }
    let f_max = e.contacts.iter().fold(0.0f64, |a, c| a.max(c.normal_force_n));
    history.push(HistoryPoint {
        step: e.step,
        sim_time_s: e.sim_time_s,
        // γ of the last frame before the break (the macro series has it to its own interval).
        shear_strain: last.as_ref().and_then(|s| s.shear_strain),
        contact_count: e.contacts.len(),
        anisotropy: criterion::anisotropy(e.contacts.iter().map(|c| (Vec2::new(c.nx, c.ny), c.normal_force_n))),
        f_max_n: f_max,
        tensile_stress_pa: e.tensile_stress_pa,
        at_break: true,
    });
    let neighbourhood = neighbourhood_picture(&e, index, last.as_ref());
    let out =
        EventReplay { index, neighbourhood_step: last.as_ref().map(|s| s.step), neighbourhood, history, event: e };
    if let Some(dir) = out_dir {
        write(&out, dir, &run)?;
    }
    Ok(out)
}

/// The particles within four parent radii of the parent, from the last frame at or before the
/// break; the parent at its breaking position (red rim), its fragments (orange rims) and its
/// contact forces at the breaking step as spokes of width ∝ f_n (F_max in red).
fn neighbourhood_picture(e: &BreakageEvent, index: u64, s: Option<&Snapshot>) -> Picture {
    let centre = Vec2::new(e.parent_x_m, e.parent_y_m);
    let reach = 4.0 * e.parent_radius_m;
    let mut p = Picture {
        title: format!("Breakage event {index}: particle {} at step {}", e.parent_id, e.step),
        width_px: 900,
        legend: vec![
            ("the parent (rim) and its contacts".into(), Ink::Highlight),
            ("fragments".into(), Ink::Fragment),
            ("neighbours".into(), Ink::Grain),
            ("contact forces (width ∝ f_n)".into(), Ink::Force),
        ],
        ..Default::default()
    };
    if let Some(s) = s {
        for k in 0..s.len() {
            if s.id[k] != e.parent_id && (s.x_m[k] - centre).norm() <= reach + s.radius_m[k] {
                let ink = if s.generation[k] > 0 { Ink::Fragment } else { Ink::Grain };
                p.discs.push(Disc { x: s.x_m[k].x, y: s.x_m[k].y, r: s.radius_m[k], ink, outline: false });
            }
        }
    }
    p.discs.push(Disc { x: centre.x, y: centre.y, r: e.parent_radius_m, ink: Ink::Highlight, outline: true });
    for f in &e.fragments {
        p.discs.push(Disc { x: f.x_m, y: f.y_m, r: f.radius_m, ink: Ink::Fragment, outline: true });
    }
    let f_max = e.contacts.iter().fold(0.0f64, |a, c| a.max(c.normal_force_n)).max(1e-300);
    for c in &e.contacts {
        let tip = centre + Vec2::new(c.nx, c.ny) * e.parent_radius_m;
        p.lines.push(Line {
            a: (centre.x, centre.y),
            b: (tip.x, tip.y),
            width_px: (8.0 * c.normal_force_n / f_max).round().max(1.0) as u32,
            ink: if c.normal_force_n == f_max { Ink::Highlight } else { Ink::Force },
        });
    }
    p
}

fn write(r: &EventReplay, dir: &Path, run: &std::collections::BTreeMap<String, String>) -> Result<(), EventError> {
    let mut t = TableSet::owning(dir, vec!["event_history"])?;
    t.set_run_metadata(run);
    for h in &r.history {
        t.push_row(
            "event_history",
            json!({"step": h.step, "sim_time_s": h.sim_time_s, "shear_strain": h.shear_strain,
                "particle_id": r.event.parent_id, "contact_count": h.contact_count, "anisotropy": h.anisotropy,
                "f_max_n": h.f_max_n, "tensile_stress_pa": h.tensile_stress_pa, "strength_pa": r.event.strength_pa,
                "at_break": h.at_break}),
        )?;
    }
    t.close()?;
    let x_of = |h: &HistoryPoint| h.sim_time_s;
    let chart = Chart {
        title: format!("Particle {}: the breakage criterion before event {}", r.event.parent_id, r.index),
        x_label: "simulated time (s)".into(),
        y_label: "ratio".into(),
        log_x: false,
        series: vec![
            Series {
                name: "σ_t / σ_max(r)".into(),
                points: r.history.iter().map(|h| (x_of(h), h.tensile_stress_pa / r.event.strength_pa)).collect(),
                light: false,
                marker: false,
                group: 0,
            },
            Series {
                name: "A_f".into(),
                points: r.history.iter().map(|h| (x_of(h), h.anisotropy)).collect(),
                light: false,
                marker: false,
                group: 1,
            },
        ],
    };
    let err = |e: String| EventError::Table(TableError::Write { path: PathBuf::from(dir), reason: e });
    std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
    crate::analysis::plots::write(&chart, &dir.join("event_history")).map_err(err)?;
    crate::analysis::plots::write_picture(&r.neighbourhood, &dir.join("neighbourhood")).map_err(err)?;
    Ok(())
}
