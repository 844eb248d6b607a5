//! ParaView files from a replayed log: per particles frame a `discs_STEP.vtp` (VTK XML PolyData:
//! one vertex per disc with its id, parent, generation, radius, velocity, spin, A_f and candidate
//! flag) and, where the contacts channel has the frame, a `contacts_STEP.vtp` (one line per
//! contact, centre to centre or centre to the wall contact point, with the normal and tangential
//! force, the normal, the ids and the wall group), plus `discs.pvd` and `contacts.pvd` series
//! keyed by simulated time. ASCII, with floats in Rust's shortest round-trip form, so the values
//! read back are the logged ones exactly.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::analysis::forces;
use crate::analysis::snapshot::{Replay, Replayed, Snapshot};
use crate::io::replay::{Ending, ReplayError};

#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error(transparent)]
    Replay(#[from] ReplayError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct Export {
    /// (step, simulated time, discs file, contacts file if any).
    pub frames: Vec<(u64, f64, PathBuf, Option<PathBuf>)>,
    pub ending: Ending,
    pub error: Option<String>,
}

fn array<T: std::fmt::Display>(out: &mut String, ty: &str, name: &str, comps: usize, values: impl Iterator<Item = T>) {
    let _ = write!(
        out,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
    );
    for (k, v) in values.enumerate() {
        out.push(if k % 12 == 0 { '\n' } else { ' ' });
        let _ = write!(out, "{v}");
    }
    out.push_str("\n        </DataArray>\n");
}

fn piece(out: &mut String, points: usize, verts: usize, lines: usize) {
    let _ = writeln!(
        out,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n    <Piece NumberOfPoints=\"{points}\" NumberOfVerts=\"{verts}\" NumberOfLines=\"{lines}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
}

const END: &str = "    </Piece>\n  </PolyData>\n</VTKFile>\n";

/// `discs_STEP.vtp` of a snapshot (A_f from its contacts; `threshold` marks candidates).
pub fn discs_vtp(s: &Snapshot, threshold: f64) -> String {
    let n = s.len();
    let states = forces::particle_states(s);
    let mut o = String::with_capacity(n * 200);
    piece(&mut o, n, n, 0);
    o.push_str("      <PointData Scalars=\"radius_m\" Vectors=\"velocity_m_s\">\n");
    array(&mut o, "UInt64", "id", 1, s.id.iter());
    array(&mut o, "Int64", "parent_id", 1, s.parent_id.iter().map(|p| p.map_or(-1, |v| v as i64)));
    array(&mut o, "UInt32", "generation", 1, s.generation.iter());
    array(&mut o, "Float64", "radius_m", 1, s.radius_m.iter());
    array(&mut o, "Float64", "mass_kg", 1, s.mass_kg.iter());
    array(&mut o, "Float64", "velocity_m_s", 3, s.v_m_s.iter().flat_map(|v| [v.x, v.y, 0.0]));
    array(&mut o, "Float64", "omega_rad_s", 1, s.omega_rad_s.iter());
    array(&mut o, "UInt32", "contact_count", 1, states.iter().map(|p| p.contact_count));
    array(&mut o, "Float64", "anisotropy", 1, states.iter().map(|p| p.anisotropy));
    array(&mut o, "UInt8", "candidate", 1, states.iter().map(|p| u8::from(p.anisotropy > threshold)));
    array(&mut o, "Float64", "major_stress_pa", 1, states.iter().map(|p| p.major_stress_pa));
    o.push_str("      </PointData>\n      <Points>\n");
    array(&mut o, "Float64", "Points", 3, s.x_m.iter().flat_map(|x| [x.x, x.y, 0.0]));
    o.push_str("      </Points>\n      <Verts>\n");
    array(&mut o, "Int64", "connectivity", 1, 0..n);
    array(&mut o, "Int64", "offsets", 1, 1..=n);
    o.push_str("      </Verts>\n");
    o.push_str(END);
    o
}

/// `contacts_STEP.vtp`: a line per contact (disc–disc: centre to centre; wall: centre to the
/// contact point), forces as cell data.
pub fn contacts_vtp(s: &Snapshot) -> String {
    let rows = s.contacts.as_deref().unwrap_or(&[]);
    let n = rows.len();
    let mut o = String::with_capacity(n * 300);
    piece(&mut o, 2 * n, 0, n);
    o.push_str("      <CellData Scalars=\"normal_force_n\" Vectors=\"normal\">\n");
    array(&mut o, "Float64", "normal_force_n", 1, rows.iter().map(|c| c.normal_n));
    array(&mut o, "Float64", "tangential_force_n", 1, rows.iter().map(|c| c.tangential_n));
    array(&mut o, "Float64", "normal", 3, rows.iter().flat_map(|c| [c.normal.x, c.normal.y, 0.0]));
    array(&mut o, "UInt64", "id_i", 1, rows.iter().map(|c| s.id[c.i]));
    array(&mut o, "Int64", "id_j", 1, rows.iter().map(|c| c.j.map_or(-1, |j| s.id[j] as i64)));
    array(&mut o, "UInt8", "is_wall", 1, rows.iter().map(|c| u8::from(c.j.is_none())));
    array(&mut o, "Int32", "wall_group", 1, rows.iter().map(|c| c.wall_group.map_or(-1, i32::from)));
    o.push_str("      </CellData>\n      <Points>\n");
    array(
        &mut o,
        "Float64",
        "Points",
        3,
        rows.iter().flat_map(|c| {
            let (a, b) = (s.x_m[c.i], c.j.map_or(c.point_m, |j| s.x_m[j]));
            [a.x, a.y, 0.0, b.x, b.y, 0.0]
        }),
    );
    o.push_str("      </Points>\n      <Lines>\n");
    array(&mut o, "Int64", "connectivity", 1, 0..2 * n);
    array(&mut o, "Int64", "offsets", 1, (1..=n).map(|k| 2 * k));
    o.push_str("      </Lines>\n");
    o.push_str(END);
    o
}

fn pvd(entries: &[(f64, String)]) -> String {
    let mut o = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(o, "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{file}\"/>");
    }
    o.push_str("  </Collection>\n</VTKFile>\n");
    o
}

fn write_file(path: &Path, text: &str) -> Result<(), VtkError> {
    let io = |e| VtkError::Io { path: path.to_path_buf(), source: e };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    f.write_all(text.as_bytes()).map_err(io)?;
    f.flush().map_err(io)
}

/// Writes every particles frame of `log` (every `every`-th) into `out_dir` with the two series.
/// A truncated or damaged log exports what it holds; the series files are written either way.
/// `threshold`: the A_f of a candidate; `None` takes the run's own (else 0.33).
pub fn export(log: &Path, out_dir: &Path, every: usize, threshold: Option<f64>) -> Result<Export, VtkError> {
    std::fs::create_dir_all(out_dir).map_err(|e| VtkError::Io { path: out_dir.to_path_buf(), source: e })?;
    let mut reader = Replay::open(log)?;
    let mut done = Export { frames: Vec::new(), ending: Ending::Complete, error: None };
    let (mut discs, mut contacts) = (Vec::new(), Vec::new());
    let mut threshold = threshold;
    let mut seen = 0usize;
    for item in reader.by_ref() {
        let s = match item? {
            Replayed::Run(values) => {
                threshold = threshold.or_else(|| crate::analysis::pass::threshold_of(&values));
                continue;
            }
            Replayed::Breakage(_) => continue,
            Replayed::Snapshot(s) => *s,
        };
        seen += 1;
        if !(seen - 1).is_multiple_of(every.max(1)) {
            continue;
        }
        let (step, t) = (s.step, s.sim_time_s);
        let name = format!("discs_{step:012}.vtp");
        write_file(&out_dir.join(&name), &discs_vtp(&s, threshold.unwrap_or(0.33)))?;
        discs.push((t, name.clone()));
        let mut cpath = None;
        if s.has_contacts() {
            let cname = format!("contacts_{step:012}.vtp");
            write_file(&out_dir.join(&cname), &contacts_vtp(&s))?;
            contacts.push((t, cname.clone()));
            cpath = Some(out_dir.join(cname));
        }
        done.frames.push((step, t, out_dir.join(name), cpath));
    }
    done.error = reader.error.take();
    write_file(&out_dir.join("discs.pvd"), &pvd(&discs))?;
    if !contacts.is_empty() {
        write_file(&out_dir.join("contacts.pvd"), &pvd(&contacts))?;
    }
    done.ending = reader.ending();
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::snapshot::ContactRow;
    use crate::engine::math::Vec2;

    #[test]
    fn counts_and_exact_values_in_the_xml() {
        let s = Snapshot::new(
            5,
            vec![(3, 0, Vec2::new(0.1, 0.2), 0.01, 1.5), (9, 1, Vec2::new(0.12, 0.2), 0.01, 1.5)],
            Some(vec![ContactRow {
                i: 0,
                j: Some(1),
                wall_group: None,
                normal_n: 123.456_789_012_345_67,
                tangential_n: -1.0,
                normal: Vec2::new(1.0, 0.0),
                point_m: Vec2::new(0.11, 0.2),
            }]),
        );
        let d = discs_vtp(&s, 0.33);
        assert!(d.contains("NumberOfPoints=\"2\" NumberOfVerts=\"2\" NumberOfLines=\"0\""));
        assert!(d.contains("\n3 9\n") && d.contains("\n0.1 0.2 0 0.12 0.2 0\n"));
        let c = contacts_vtp(&s);
        assert!(c.contains("NumberOfPoints=\"2\" NumberOfVerts=\"0\" NumberOfLines=\"1\""));
        assert!(c.contains("\n123.45678901234567\n"), "shortest round-trip float");
        assert!(c.contains("Name=\"id_j\" NumberOfComponents=\"1\" format=\"ascii\">\n9\n"));
        let p = pvd(&[(0.5, "discs_000000000005.vtp".into())]);
        assert!(p.contains("timestep=\"0.5\"") && p.contains("file=\"discs_000000000005.vtp\""));
    }
}
