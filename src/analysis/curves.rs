//! Analysis products computed from a log alone. So far: the simple-shear curves of a run and the
//! study's comparison charts (docs/physics.md §5–6).

use std::path::Path;

use arrow_array::{Array, Float64Array};

use crate::analysis::plots::{Chart, Series};
use crate::io::replay::{self, Entry, Frame, ReplayError};

/// One macro sample of a shear run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearPoint {
    pub shear_strain: f64,
    pub volumetric_strain: f64,
    pub stress_ratio: f64,
    pub vertical_stress_pa: f64,
    pub relative_breakage: f64,
    pub particle_count: u64,
    pub inertial_number: f64,
    pub sim_time_s: f64,
}

/// A shear run as curves: every macro sample while shearing, and the diameters of the first and
/// last particle frames (for the PSD before and after).
#[derive(Clone, Debug, Default)]
pub struct ShearCurves {
    pub name: String,
    pub points: Vec<ShearPoint>,
    pub initial_diameters_m: Vec<f64>,
    pub final_diameters_m: Vec<f64>,
    /// Whether the log is complete (a run still going or killed has a truncated one).
    pub complete: bool,
}

/// Replays `log` (a run directory or log file) into its shear curves.
pub fn shear_curves(log: &Path, name: &str) -> Result<ShearCurves, ReplayError> {
    let mut reader = replay::open(log)?;
    let mut c = ShearCurves { name: name.to_string(), ..Default::default() };
    let mut last_particles = None;
    for entry in reader.by_ref() {
        let Entry::Frame { frame, .. } = entry? else { continue };
        match frame {
            Frame::Macro(m) => {
                if let (Some(g), Some(e), Some(r)) = (m.shear_strain, m.volumetric_strain, m.stress_ratio) {
                    c.points.push(ShearPoint {
                        shear_strain: g,
                        volumetric_strain: e,
                        stress_ratio: r,
                        vertical_stress_pa: m.vertical_stress_pa.unwrap_or(f64::NAN),
                        relative_breakage: m.relative_breakage.unwrap_or(f64::NAN),
                        particle_count: m.particle_count,
                        inertial_number: m.inertial_number.unwrap_or(f64::NAN),
                        sim_time_s: m.sim_time_s,
                    });
                }
            }
            Frame::Particles(batch) => {
                let d = diameters(&batch);
                if c.initial_diameters_m.is_empty() {
                    c.initial_diameters_m = d;
                } else {
                    last_particles = Some(d);
                }
            }
            _ => {}
        }
    }
    c.final_diameters_m = last_particles.unwrap_or_else(|| c.initial_diameters_m.clone());
    c.complete = reader.ending() == replay::Ending::Complete;
    Ok(c)
}

fn diameters(batch: &arrow_array::RecordBatch) -> Vec<f64> {
    batch
        .column_by_name("radius_m")
        .and_then(|a| a.as_any().downcast_ref::<Float64Array>())
        .map(|a| (0..a.len()).map(|k| 2.0 * a.value(k)).collect())
        .unwrap_or_default()
}

/// The study's figures for several runs overlaid: τ/σ_y, ε_v, B_r and particle count against γ,
/// and the mass PSD before (light) and after. (file stem, chart).
pub fn shear_charts(runs: &[ShearCurves]) -> Vec<(&'static str, Chart)> {
    let vs_gamma = |title: &str, y: &str, f: fn(&ShearPoint) -> f64| Chart {
        title: title.into(),
        x_label: "shear strain γ".into(),
        y_label: y.into(),
        log_x: false,
        series: runs
            .iter()
            .enumerate()
            .map(|(i, r)| Series {
                name: r.name.clone(),
                points: r.points.iter().map(|p| (p.shear_strain, f(p))).collect(),
                light: false,
                marker: false,
                group: i,
            })
            .collect(),
    };
    let psd = Chart {
        title: "Mass PSD: the specimen (light) and the end of the run".into(),
        x_label: "diameter D (mm)".into(),
        y_label: "mass passing".into(),
        log_x: true,
        series: runs
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                [(&r.initial_diameters_m, true, "specimen"), (&r.final_diameters_m, false, "end")].map(
                    |(d, light, w)| {
                        let points = crate::lab::psd::mass_psd(d).into_iter().map(|(d, p)| (1e3 * d, p)).collect();
                        Series { name: format!("{} ({w})", r.name), points, light, marker: false, group: i }
                    },
                )
            })
            .collect(),
    };
    vec![
        ("stress_ratio", vs_gamma("Stress ratio", "τ / σ_y (top ring)", |p| p.stress_ratio)),
        ("volumetric_strain", vs_gamma("Volumetric strain (contraction positive)", "ε_v", |p| p.volumetric_strain)),
        ("relative_breakage", vs_gamma("Hardin's relative breakage", "B_r", |p| p.relative_breakage)),
        ("particle_count", vs_gamma("Particles", "count", |p| p.particle_count as f64)),
        ("psd", psd),
    ]
}

/// A run's headline numbers, for tables in docs: (γ reached, τ/σ_y at the end, peak τ/σ_y and its
/// γ, largest contraction ε_v and its γ, ε_v at the end, B_r at the end, particles at the start and
/// end, mean σ_y while shearing, largest I).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearSummary {
    pub gamma_end: f64,
    pub ratio_end: f64,
    pub ratio_peak: f64,
    pub gamma_at_peak: f64,
    pub contraction_max: f64,
    pub gamma_at_contraction_max: f64,
    pub volumetric_end: f64,
    pub breakage_end: f64,
    pub particles_start: u64,
    pub particles_end: u64,
    pub mean_vertical_stress_pa: f64,
    pub max_inertial_number: f64,
}

/// The summary of a run's curves, or `None` when it never sheared.
pub fn summarize(c: &ShearCurves) -> Option<ShearSummary> {
    let (first, last) = (c.points.first()?, c.points.last()?);
    let peak = c.points.iter().max_by(|a, b| a.stress_ratio.total_cmp(&b.stress_ratio))?;
    let contraction = c.points.iter().max_by(|a, b| a.volumetric_strain.total_cmp(&b.volumetric_strain))?;
    let n = c.points.len() as f64;
    Some(ShearSummary {
        gamma_end: last.shear_strain,
        ratio_end: last.stress_ratio,
        ratio_peak: peak.stress_ratio,
        gamma_at_peak: peak.shear_strain,
        contraction_max: contraction.volumetric_strain,
        gamma_at_contraction_max: contraction.shear_strain,
        volumetric_end: last.volumetric_strain,
        breakage_end: last.relative_breakage,
        particles_start: first.particle_count,
        particles_end: last.particle_count,
        mean_vertical_stress_pa: c.points.iter().map(|p| p.vertical_stress_pa).sum::<f64>() / n,
        max_inertial_number: c.points.iter().map(|p| p.inertial_number).fold(0.0, f64::max),
    })
}

/// Per-frame charts of one or more analysed runs against γ (or simulated time for a run without
/// shear): the study's Figure 13 (mean normal force of all particles, light, and of the
/// candidates), contact and force anisotropy, and the share of particles in force chains.
pub fn frame_charts(runs: &[(&str, &crate::analysis::pass::Analysis)]) -> Vec<(&'static str, Chart)> {
    use crate::analysis::pass::FrameRow;
    let sheared = runs.iter().any(|(_, a)| a.rows.iter().any(|r| r.shear_strain.is_some()));
    let x_of = move |r: &FrameRow| if sheared { r.shear_strain } else { Some(r.sim_time_s) };
    let x_label = if sheared { "shear strain γ" } else { "simulated time (s)" };
    let series = |name: String,
                  group: usize,
                  light: bool,
                  a: &crate::analysis::pass::Analysis,
                  f: &dyn Fn(&FrameRow) -> Option<f64>| Series {
        name,
        points: a.rows.iter().filter_map(|r| Some((x_of(r)?, f(r)?))).collect(),
        light,
        marker: false,
        group,
    };
    let chart = |title: &str, y: &str, s: Vec<Series>| Chart {
        title: title.into(),
        x_label: x_label.into(),
        y_label: y.into(),
        log_x: false,
        series: s,
    };
    let mut forces = Vec::new();
    let mut aniso = Vec::new();
    let mut chains = Vec::new();
    for (k, (name, a)) in runs.iter().enumerate() {
        let thr = a.anisotropy_threshold;
        forces.push(series(format!("{name} (all)"), k, true, a, &|r| r.forces.map(|f| f.mean_normal_force_n)));
        forces.push(series(format!("{name} (A_f > {thr})"), k, false, a, &|r| {
            r.forces.map(|f| f.mean_normal_force_candidates_n)
        }));
        aniso.push(series(format!("{name} (contacts)"), k, false, a, &|r| r.networks.map(|n| n.contacts.anisotropy)));
        aniso.push(series(format!("{name} (forces)"), k, true, a, &|r| r.networks.map(|n| n.forces.anisotropy)));
        chains.push(series(name.to_string(), k, false, a, &|r| r.forces.map(|_| r.chain_particle_fraction)));
    }
    vec![
        ("normal_force", chart("Average normal contact force: all particles and candidates", "mean f_n (N)", forces)),
        ("anisotropy", chart("Fabric anisotropy", "a (2(λ1 − λ2)/(λ1 + λ2))", aniso)),
        ("force_chains", chart("Particles in force chains (Peters et al. 2005)", "fraction", chains)),
    ]
}

/// One run's charts at its kept frames (the chosen strains): the exact mass PSD (PSD evolution)
/// and the complementary distribution of force-chain lengths, P(a chain has ≥ n particles).
pub fn kept_charts(name: &str, a: &crate::analysis::pass::Analysis) -> Vec<(&'static str, Chart)> {
    let label = |k: &crate::analysis::pass::Kept| match k.shear_strain {
        Some(g) => format!("γ = {g:.3}"),
        None => format!("step {}", k.step),
    };
    let psd = Chart {
        title: format!("{name}: mass PSD at the chosen strains"),
        x_label: "diameter D (mm)".into(),
        y_label: "mass passing".into(),
        log_x: true,
        series: a
            .snapshots
            .iter()
            .enumerate()
            .map(|(i, k)| Series {
                name: label(k),
                points: k.psd_curve.iter().map(|&(d, p)| (1e3 * d, p)).collect(),
                light: false,
                marker: false,
                group: i,
            })
            .collect(),
    };
    let lengths = Chart {
        title: format!("{name}: force-chain lengths"),
        x_label: "particles in the chain n".into(),
        y_label: "fraction of chains with ≥ n particles".into(),
        log_x: false,
        series: a
            .snapshots
            .iter()
            .enumerate()
            .filter(|(_, k)| !k.chain_sizes.is_empty())
            .map(|(i, k)| {
                let max = k.chain_sizes.iter().copied().max().unwrap_or(3);
                let total = k.chain_sizes.len() as f64;
                let points = (3..=max)
                    .map(|n| (n as f64, k.chain_sizes.iter().filter(|&&s| s >= n).count() as f64 / total))
                    .collect();
                Series { name: label(k), points, light: false, marker: false, group: i }
            })
            .collect(),
    };
    vec![("psd_evolution", psd), ("chain_lengths", lengths)]
}
