//! One replay of a log through every per-frame product: PSD, Hardin's indices, A_f and the
//! contact forces, fabric, force chains, roses, snapshots, and the breakage check. Frames stream
//! through: memory is one snapshot plus the pictures kept for the chosen strains.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::chains::{self, Chains};
use super::fabric::{self, Networks};
use super::forces::{self, ForceSummary, ParticleState};
use super::granulometry::Grading;
use super::snapshot::{Replay, Replayed, Snapshot};
use crate::analysis::plots::{Disc, Ink, Line, Picture};
use crate::engine::criterion::{self, ANISOTROPY_BINS};
use crate::engine::events::BreakageEvent;
use crate::engine::math::Vec2;
use crate::io::replay::Ending;
use crate::io::tables::{TableError, TableSet};

#[derive(Clone, Debug)]
pub struct Options {
    /// A_f threshold of a candidate; `None`: the run's own (`breakage.anisotropy_threshold` in
    /// the logged scene), else the study's 0.33.
    pub anisotropy_threshold: Option<f64>,
    /// Peters et al.'s alignment tolerance α.
    pub chain_angle_deg: f64,
    /// Particles whose contacts make the rose table and figure; empty: one representative large
    /// particle (the largest tenth by radius in the first frame with contacts, nearest the centroid).
    pub rose_particles: Vec<u64>,
    /// Shear strains of the snapshots and roses (the nearest frame to each).
    pub strains: Vec<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            anisotropy_threshold: None,
            chain_angle_deg: 45.0,
            rose_particles: Vec::new(),
            strains: vec![0.0, 0.05, 0.1, 0.2, 0.35],
        }
    }
}

/// The per-frame numbers a figure needs (the tables hold everything; `grading.curve` is left
/// empty here, so memory does not grow with frames × particles).
#[derive(Clone, Debug)]
pub struct FrameRow {
    pub step: u64,
    pub sim_time_s: f64,
    pub shear_strain: Option<f64>,
    pub grading: Grading,
    pub relative_breakage: f64,
    pub forces: Option<ForceSummary>,
    pub networks: Option<Networks>,
    pub chain_count: usize,
    pub chain_particle_fraction: f64,
}

/// A particle's contacts at one frame: (direction, normal force).
#[derive(Clone, Debug)]
pub struct RoseFrame {
    pub particle_id: u64,
    pub step: u64,
    pub shear_strain: Option<f64>,
    pub contacts: Vec<(Vec2, f64)>,
}

/// A frame kept for a chosen strain (or the first / last frame of a run without shear): its
/// picture, exact mass PSD and chain sizes, for the figures.
#[derive(Clone, Debug)]
pub struct Kept {
    pub label: String,
    pub step: u64,
    pub shear_strain: Option<f64>,
    pub picture: Picture,
    pub psd_curve: Vec<(f64, f64)>,
    pub chain_sizes: Vec<usize>,
}

#[derive(Debug)]
pub struct Analysis {
    pub anisotropy_threshold: f64,
    pub rows: Vec<FrameRow>,
    pub snapshots: Vec<Kept>,
    pub roses: Vec<RoseFrame>,
    pub rose_particles: Vec<u64>,
    /// Requested rose particles (`Options::rose_particles`) that no particles frame held: a
    /// mistyped id would otherwise just leave its rose out.
    pub rose_particles_missing: Vec<u64>,
    /// Smallest and largest particle id in the particles frames read; `None` without any.
    pub id_range: Option<(u64, u64)>,
    pub events_checked: u64,
    pub events_inconsistent: u64,
    pub tables: Vec<(String, PathBuf, u64)>,
    pub ending: Ending,
    /// A decoding error that stopped the replay early (everything before it was analysed).
    pub error: Option<String>,
}

/// The run's A_f threshold from the logged scene text.
pub(crate) fn threshold_of(run: &BTreeMap<String, String>) -> Option<f64> {
    let scene: toml::Value = toml::from_str(run.get("scene_toml")?).ok()?;
    scene.get("breakage")?.get("anisotropy_threshold")?.as_float()
}

struct Pass<'a> {
    opts: &'a Options,
    threshold: f64,
    tables: Option<TableSet>,
    b_p0: Option<f64>,
    out: Analysis,
    best: Vec<Option<(f64, Kept)>>,
    first: Option<Kept>,
    last: Option<Kept>,
    event: u64,
    /// Per requested rose particle: seen in some particles frame.
    rose_seen: Vec<bool>,
}

impl Pass<'_> {
    fn row(&mut self, table: &'static str, v: Value) -> Result<(), TableError> {
        match &mut self.tables {
            Some(t) => t.push_row(table, v),
            None => Ok(()),
        }
    }

    fn breakage(&mut self, e: &BreakageEvent) -> Result<(), TableError> {
        let a = criterion::anisotropy(e.contacts.iter().map(|c| (Vec2::new(c.nx, c.ny), c.normal_force_n)));
        let f_max = e.contacts.iter().fold(0.0f64, |m, c| m.max(c.normal_force_n));
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
        let ok = close(a, e.anisotropy) && close(f_max, e.f_max_n);
        self.out.events_checked += 1;
        self.out.events_inconsistent += u64::from(!ok);
        let k = self.event;
        self.event += 1;
        self.row(
            "breakage_check",
            json!({"event": k, "step": e.step, "sim_time_s": e.sim_time_s, "parent_id": e.parent_id,
                "anisotropy_logged": e.anisotropy, "anisotropy_recomputed": a, "f_max_logged_n": e.f_max_n,
                "f_max_recomputed_n": f_max, "tensile_stress_pa": e.tensile_stress_pa,
                "strength_pa": e.strength_pa, "consistent": ok}),
        )
    }

    fn snapshot(&mut self, s: Snapshot) -> Result<(), TableError> {
        let (step, t, g) = (s.step, s.sim_time_s, s.shear_strain);
        self.note_ids(&s);
        let mut grading = Grading::of(&s.diameters_m(), &s.mass_kg, &s.generation);
        let b_p0 = *self.b_p0.get_or_insert(grading.breakage_potential);
        let (b_t, b_r) = grading.hardin(b_p0);
        if self.tables.is_some() {
            for &(d, at) in &grading.curve {
                self.row(
                    "psd",
                    json!({"step": step, "sim_time_s": t, "shear_strain": g, "diameter_m": d, "mass_passing": at}),
                )?;
            }
            for &(d, at) in &grading.sieves {
                self.row(
                    "psd_sieves",
                    json!({"step": step, "sim_time_s": t, "shear_strain": g, "sieve_m": d, "mass_passing": at}),
                )?;
            }
            self.row(
                "breakage_index",
                json!({"step": step, "sim_time_s": t, "shear_strain": g, "particle_count": grading.particle_count,
                    "fragment_count": grading.fragment_count, "total_mass_kg": grading.total_mass_kg,
                    "breakage_potential": grading.breakage_potential, "total_breakage": b_t, "relative_breakage": b_r,
                    "d10_m": grading.d10_m, "d50_m": grading.d50_m, "d60_m": grading.d60_m,
                    "uniformity": grading.d60_m / grading.d10_m}),
            )?;
        }
        let curve = std::mem::take(&mut grading.curve);
        let mut row = FrameRow {
            step,
            sim_time_s: t,
            shear_strain: g,
            grading,
            relative_breakage: b_r,
            forces: None,
            networks: None,
            chain_count: 0,
            chain_particle_fraction: f64::NAN,
        };
        // Without a contacts frame every particle is contact-free: the pictures still show the
        // discs, the contact products are left out.
        let states = forces::particle_states(&s);
        let ch = chains::find(&s, &states, self.opts.chain_angle_deg.to_radians());
        if s.has_contacts() {
            let summary = forces::summarize(&s, &states, self.threshold);
            let nets = fabric::networks(&s);
            self.contact_tables(&s, &states, &summary, &nets, &ch)?;
            self.roses(&s)?;
            let in_chains = ch.chain_of.iter().filter(|c| c.is_some()).count();
            row.forces = Some(summary);
            row.networks = Some(nets);
            row.chain_count = ch.chains.len();
            row.chain_particle_fraction = in_chains as f64 / s.len().max(1) as f64;
        }
        self.keep_pictures(&s, &states, &ch, &curve);
        self.out.rows.push(row);
        Ok(())
    }

    /// The id range, and which requested rose particles this frame holds (fragments appear
    /// later than the first frame, so only the whole pass can tell an id never existed).
    fn note_ids(&mut self, s: &Snapshot) {
        if let (Some(&lo), Some(&hi)) = (s.id.iter().min(), s.id.iter().max()) {
            let r = self.out.id_range.get_or_insert((lo, hi));
            *r = (r.0.min(lo), r.1.max(hi));
        }
        for (seen, id) in self.rose_seen.iter_mut().zip(&self.opts.rose_particles) {
            *seen = *seen || s.id.contains(id);
        }
    }

    fn contact_tables(
        &mut self,
        s: &Snapshot,
        states: &[ParticleState],
        f: &ForceSummary,
        n: &Networks,
        ch: &Chains,
    ) -> Result<(), TableError> {
        if self.tables.is_none() {
            return Ok(());
        }
        let (step, t, g) = (s.step, s.sim_time_s, s.shear_strain);
        self.row(
            "contact_forces",
            json!({"step": step, "sim_time_s": t, "shear_strain": g, "contact_count": f.contact_count,
                "wall_contact_count": f.wall_contact_count, "anisotropy_threshold": self.threshold,
                "candidate_count": f.candidate_count,
                "candidate_fraction": f.candidate_count as f64 / f.loaded_count.max(1) as f64,
                "mean_normal_force_n": f.mean_normal_force_n,
                "mean_normal_force_candidates_n": f.mean_normal_force_candidates_n,
                "mean_normal_force_others_n": f.mean_normal_force_others_n,
                "max_normal_force_n": f.max_normal_force_n, "mean_anisotropy": f.mean_anisotropy}),
        )?;
        for (p, st) in states.iter().enumerate() {
            self.row(
                "particle_states",
                json!({"step": step, "sim_time_s": t, "id": s.id[p], "generation": s.generation[p],
                    "contact_count": st.contact_count, "anisotropy": st.anisotropy, "f_max_n": st.f_max_n,
                    "tensile_stress_pa": st.tensile_stress_pa, "major_stress_pa": st.major_stress_pa,
                    "major_direction_deg": st.major_direction_rad.to_degrees(),
                    "candidate": st.anisotropy > self.threshold, "chain": ch.chain_of[p]}),
            )?;
        }
        let deg = |r: f64| r.to_degrees();
        self.row(
            "fabric",
            json!({"step": step, "sim_time_s": t, "shear_strain": g, "fabric_xx": n.contacts.tensor.xx,
                "fabric_yy": n.contacts.tensor.yy, "fabric_xy": n.contacts.tensor.xy,
                "contact_anisotropy": n.contacts.anisotropy, "contact_direction_deg": deg(n.contacts.direction_rad),
                "force_anisotropy": n.forces.anisotropy, "force_direction_deg": deg(n.forces.direction_rad),
                "strong_contact_fraction": n.strong_fraction, "strong_stress_share": n.strong_stress_share,
                "strong_anisotropy": n.strong.anisotropy, "strong_direction_deg": deg(n.strong.direction_rad),
                "weak_anisotropy": n.weak.anisotropy, "weak_direction_deg": deg(n.weak.direction_rad),
                "coordination_number": n.coordination_number}),
        )?;
        let members: usize = ch.chains.iter().map(|c| c.members.len()).sum();
        let (orient, order) = chains::axial_mean(ch.chains.iter().map(|c| c.orientation_rad));
        let nc = ch.chains.len();
        let mean_of = |v: f64| if nc > 0 { v / nc as f64 } else { f64::NAN };
        self.row(
            "force_chains",
            json!({"step": step, "sim_time_s": t, "shear_strain": g, "chain_angle_deg": self.opts.chain_angle_deg,
                "stressed_particle_count": ch.stressed_count, "chain_count": nc, "particles_in_chains": members,
                "chain_particle_fraction": members as f64 / s.len().max(1) as f64,
                "mean_chain_particles": mean_of(members as f64),
                "max_chain_particles": ch.chains.iter().map(|c| c.members.len()).max().unwrap_or(0),
                "mean_chain_length_m": mean_of(ch.chains.iter().map(|c| c.length_m).sum()),
                "chain_orientation_deg": orient.to_degrees(), "chain_orientation_order": order}),
        )?;
        for (k, c) in ch.chains.iter().enumerate() {
            self.row(
                "chains",
                json!({"step": step, "sim_time_s": t, "shear_strain": g, "chain": k, "particle_count": c.members.len(),
                    "length_m": c.length_m, "orientation_deg": c.orientation_rad.to_degrees(),
                    "mean_major_stress_pa": c.mean_major_stress_pa,
                    "first_id": c.members.iter().map(|&p| s.id[p]).min().unwrap_or(0)}),
            )?;
        }
        Ok(())
    }

    fn roses(&mut self, s: &Snapshot) -> Result<(), TableError> {
        if self.out.rose_particles.is_empty() && !s.is_empty() {
            self.out.rose_particles = vec![representative(s)];
        }
        let ids = self.out.rose_particles.clone();
        for id in ids {
            let Some(p) = s.id.iter().position(|&i| i == id) else { continue };
            let mut contacts = Vec::new();
            for tch in s.touches(p) {
                contacts.push((tch.direction, tch.normal_n));
                let mut a = tch.direction.y.atan2(tch.direction.x).to_degrees();
                if a < 0.0 {
                    a += 360.0;
                }
                let v = json!({"step": s.step, "sim_time_s": s.sim_time_s, "shear_strain": s.shear_strain,
                    "particle_id": id, "other_id": tch.other.map(|o| s.id[o]), "wall_group": tch.wall_group,
                    "angle_deg": a, "normal_force_n": tch.normal_n, "tangential_force_n": tch.tangential_n});
                self.row("rose", v)?;
            }
            self.out.roses.push(RoseFrame { particle_id: id, step: s.step, shear_strain: s.shear_strain, contacts });
        }
        Ok(())
    }

    fn keep_pictures(&mut self, s: &Snapshot, states: &[ParticleState], ch: &Chains, curve: &[(f64, f64)]) {
        let label_of = |s: &Snapshot| match s.shear_strain {
            Some(g) => format!("γ = {g:.3} (step {})", s.step),
            None => format!("step {}, t = {:.4} s", s.step, s.sim_time_s),
        };
        let make = |label: String| Kept {
            picture: snapshot_picture(s, states, ch, self.threshold, &label),
            label,
            step: s.step,
            shear_strain: s.shear_strain,
            psd_curve: curve.to_vec(),
            chain_sizes: ch.chains.iter().map(|c| c.members.len()).collect(),
        };
        if self.first.is_none() {
            self.first = Some(make(label_of(s)));
        }
        if let Some(g) = s.shear_strain {
            for (k, &target) in self.opts.strains.iter().enumerate() {
                let d = (g - target).abs();
                if self.best[k].as_ref().is_none_or(|(best, _)| d < *best) {
                    self.best[k] = Some((d, make(format!("target γ = {target}: {}", label_of(s)))));
                }
            }
        }
        self.last = Some(make(label_of(s)));
    }
}

/// The largest tenth of the particles by radius, the one nearest the centroid of all.
pub fn representative(s: &Snapshot) -> u64 {
    let mut r: Vec<f64> = s.radius_m.clone();
    r.sort_by(f64::total_cmp);
    let cut = r[(r.len() * 9 / 10).min(r.len() - 1)];
    let c = s.x_m.iter().fold(Vec2::ZERO, |a, &x| a + x) * (1.0 / s.len() as f64);
    (0..s.len())
        .filter(|&p| s.radius_m[p] >= cut)
        .min_by(|&a, &b| (s.x_m[a] - c).norm2().total_cmp(&(s.x_m[b] - c).norm2()).then(s.id[a].cmp(&s.id[b])))
        .map(|p| s.id[p])
        .unwrap_or(0)
}

/// Discs coloured by state (candidate over fragment over grain), disc–disc contact forces as
/// centre-to-centre lines of width ∝ f_n, chain links dark red.
pub fn snapshot_picture(s: &Snapshot, states: &[ParticleState], ch: &Chains, threshold: f64, label: &str) -> Picture {
    let discs = (0..s.len())
        .map(|p| Disc {
            x: s.x_m[p].x,
            y: s.x_m[p].y,
            r: s.radius_m[p],
            ink: if states[p].anisotropy > threshold {
                Ink::Candidate
            } else if s.generation[p] > 0 {
                Ink::Fragment
            } else {
                Ink::Grain
            },
            outline: false,
        })
        .collect();
    let rows = s.contacts.as_deref().unwrap_or(&[]);
    let f_max = rows.iter().fold(0.0f64, |a, c| a.max(c.normal_n));
    let mut is_link = vec![false; rows.len()];
    for &k in &ch.links {
        is_link[k] = true;
    }
    let lines = rows
        .iter()
        .enumerate()
        .filter_map(|(k, c)| {
            let j = c.j?;
            (c.normal_n > 0.0).then(|| Line {
                a: (s.x_m[c.i].x, s.x_m[c.i].y),
                b: (s.x_m[j].x, s.x_m[j].y),
                width_px: (6.0 * c.normal_n / f_max).round().max(1.0) as u32,
                ink: if is_link[k] { Ink::Chain } else { Ink::Force },
            })
        })
        .collect();
    Picture {
        title: format!("{label}: {} particles, {} chains", s.len(), ch.chains.len()),
        discs,
        lines,
        polygons: Vec::new(),
        legend: vec![
            ("grain".into(), Ink::Grain),
            ("fragment".into(), Ink::Fragment),
            (format!("candidate A_f > {threshold}"), Ink::Candidate),
            ("force chain".into(), Ink::Chain),
            ("contact force (width ∝ f_n)".into(), Ink::Force),
        ],
        width_px: 1400,
    }
}

/// Roses of one particle side by side: wedges of the 18 A_f bins (radius ∝ the bin's Σ f_n) and
/// each contact as a spoke of length ∝ f_n, one scale for all (the largest bin reaches the rim).
pub fn rose_picture(id: u64, frames: &[&RoseFrame]) -> Picture {
    let bins = |f: &RoseFrame| {
        let mut b = [0.0f64; ANISOTROPY_BINS];
        for &(n, fnn) in &f.contacts {
            b[criterion::bin_of(n)] += fnn.abs();
        }
        b
    };
    let scale = frames.iter().flat_map(|f| bins(f)).fold(0.0f64, f64::max).max(1e-300);
    let mut p = Picture {
        title: format!("Contact-force rose of particle {id}"),
        width_px: 360 * frames.len().max(1) as u32,
        ..Default::default()
    };
    for (k, f) in frames.iter().enumerate() {
        let o = Vec2::new(2.4 * k as f64, 0.0);
        let ink = Ink::Series(k);
        for (b, v) in bins(f).iter().enumerate() {
            let (a0, a1) = (b as f64 * 20f64.to_radians(), (b + 1) as f64 * 20f64.to_radians());
            let r = v / scale;
            let mut pts = vec![(o.x, o.y)];
            for s in 0..=4 {
                let a = a0 + (a1 - a0) * s as f64 / 4.0;
                pts.push((o.x + r * a.cos(), o.y + r * a.sin()));
            }
            p.polygons.push((pts, ink));
        }
        for &(n, fnn) in &f.contacts {
            // On the wedges' scale: a spoke never outreaches its own bin.
            let tip = o + n * (fnn.abs() / scale);
            p.lines.push(Line { a: (o.x, o.y), b: (tip.x, tip.y), width_px: 2, ink: Ink::Force });
        }
        // The unit circle frames each rose (the largest bin of all reaches it).
        p.discs.push(Disc { x: o.x, y: o.y, r: 1.0, ink: Ink::Grain, outline: true });
        let label = match f.shear_strain {
            Some(g) => format!("γ = {g:.3}"),
            None => format!("step {}", f.step),
        };
        p.legend.push((label, ink));
    }
    p
}

/// Replays `log` through every per-frame product; with `out_dir`, writes the analysis tables
/// there (see `log::schema::analysis_tables`).
pub fn analyze(log: &Path, out_dir: Option<&Path>, opts: &Options) -> Result<Analysis, TableError> {
    let mut reader = Replay::open(log)?;
    let mut pass = Pass {
        opts,
        threshold: opts.anisotropy_threshold.unwrap_or(0.33),
        tables: out_dir.map(TableSet::for_analysis).transpose()?,
        b_p0: None,
        out: Analysis {
            anisotropy_threshold: 0.33,
            rows: Vec::new(),
            snapshots: Vec::new(),
            roses: Vec::new(),
            rose_particles: opts.rose_particles.clone(),
            rose_particles_missing: Vec::new(),
            id_range: None,
            events_checked: 0,
            events_inconsistent: 0,
            tables: Vec::new(),
            ending: Ending::Complete,
            error: None,
        },
        best: vec![None; opts.strains.len()],
        first: None,
        last: None,
        event: 0,
        rose_seen: vec![false; opts.rose_particles.len()],
    };
    for item in reader.by_ref() {
        match item? {
            Replayed::Run(values) => {
                if let Some(t) = pass.tables.as_mut() {
                    t.set_run_metadata(&values);
                }
                if opts.anisotropy_threshold.is_none() {
                    pass.threshold = threshold_of(&values).unwrap_or(0.33);
                }
            }
            Replayed::Snapshot(s) => pass.snapshot(*s)?,
            Replayed::Breakage(e) => pass.breakage(&e)?,
        }
    }
    pass.out.error = reader.error.take();
    pass.out.rose_particles_missing =
        opts.rose_particles.iter().zip(&pass.rose_seen).filter(|(_, &seen)| !seen).map(|(&id, _)| id).collect();
    pass.out.anisotropy_threshold = pass.threshold;
    pass.out.ending = reader.ending();
    let mut kept: Vec<Kept> = pass.best.into_iter().flatten().map(|(_, k)| k).collect();
    kept.dedup_by_key(|k| k.step);
    if kept.is_empty() {
        kept.extend(pass.first);
        if let Some(l) = pass.last.filter(|l| kept.first().is_none_or(|f| f.step != l.step)) {
            kept.push(l);
        }
    }
    pass.out.snapshots = kept;
    if let Some(t) = pass.tables.take() {
        pass.out.tables = t.close()?;
    }
    Ok(pass.out)
}
