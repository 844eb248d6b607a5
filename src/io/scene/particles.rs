//! `[particles]`: discs from a list, a CSV file, a saved specimen and lattices, in that order,
//! each run remembered with the key that placed it (what an error about one of its discs names).

use std::path::{Path, PathBuf};

use super::raw::{RawLattice, RawParticle, RawParticles};
use super::{Ctx, MaterialNames, SceneError, SpecimenSource};
use crate::engine::math::{Rng, Vec2};
use crate::engine::particles::NewParticle;

/// The scene's discs so far and where each came from.
#[derive(Default)]
pub(super) struct Placed {
    pub(super) particles: Vec<NewParticle>,
    pub(super) sources: Sources,
    /// The specimen file the scene starts from (`particles.specimen`).
    pub(super) source_specimen: Option<SpecimenSource>,
    /// The box that specimen was prepared in, as its provenance records it.
    pub(super) specimen_box: Option<[f64; 4]>,
}

impl Placed {
    /// Appends `particles`, placed by `key`.
    pub(super) fn add(&mut self, key: String, particles: impl IntoIterator<Item = NewParticle>) {
        self.sources.0.push((self.particles.len(), key));
        self.particles.extend(particles);
    }
}

/// Where each run of particles came from: (first index, the key that placed them).
#[derive(Default)]
pub(super) struct Sources(Vec<(usize, String)>);

impl Sources {
    /// What placed particle `k`: its list entry, or its run's key and its place in the run.
    pub(super) fn of(&self, k: usize) -> String {
        let at = self.0.partition_point(|(first, _)| *first <= k).saturating_sub(1);
        let (first, key) = self.0.get(at).map_or((0, "particles"), |(f, key)| (*f, key.as_str()));
        if key.starts_with("particles.list[") {
            key.to_string()
        } else {
            format!("{key}, its particle {}", k - first)
        }
    }
}

/// Every disc `[particles]` places: its list, file, specimen and lattices (`seed` draws the
/// lattices' radii; `base_dir` resolves relative files).
pub(super) fn given(
    c: &Ctx,
    raw: &RawParticles,
    seed: u64,
    base_dir: Option<&Path>,
    m: &MaterialNames,
) -> Result<Placed, SceneError> {
    let mut placed = Placed::default();
    for (i, p) in raw.list.iter().enumerate() {
        let key = format!("particles.list[{i}]");
        let p = particle(c, &key, p, m)?;
        placed.add(key, [p]);
    }
    if let Some(f) = &raw.file {
        let path = resolve(base_dir, f);
        let particles = read_particle_csv(c, &path, m)?;
        placed.add(format!("particles.file (\"{}\")", path.display()), particles);
    }
    if let Some(f) = &raw.specimen {
        specimen_file(c, &resolve(base_dir, f), raw.material.is_some(), m, &mut placed)?;
    }
    let mut ids = std::collections::HashSet::new();
    if let Some(p) = placed.particles.iter().find(|p| p.id.is_some_and(|id| !ids.insert(id))) {
        return Err(c.invalid("particles.specimen", p.id.unwrap_or(0), "particle ids that appear once"));
    }
    for (i, l) in raw.lattice.iter().enumerate() {
        let particles = lattice(c, i, l, seed, m)?;
        placed.add(format!("particles.lattice[{i}]"), particles);
    }
    Ok(placed)
}

/// A file named in the scene: relative to the scene's folder, if it has one.
pub(super) fn resolve(base_dir: Option<&Path>, f: &str) -> PathBuf {
    match base_dir {
        Some(d) if Path::new(f).is_relative() => d.join(f),
        _ => PathBuf::from(f),
    }
}

/// One disc as a list entry or CSV row writes it; errors name `key`'s fields.
fn particle(c: &Ctx, key: &str, p: &RawParticle, m: &MaterialNames) -> Result<NewParticle, SceneError> {
    let x = Vec2::new(c.finite(&format!("{key}.x_m"), p.x_m)?, c.finite(&format!("{key}.y_m"), p.y_m)?);
    let r = c.positive(&format!("{key}.radius_m"), p.radius_m)?;
    let v = Vec2::new(c.finite(&format!("{key}.vx_m_s"), p.vx_m_s)?, c.finite(&format!("{key}.vy_m_s"), p.vy_m_s)?);
    let omega = c.finite(&format!("{key}.omega_rad_s"), p.omega_rad_s)?;
    let material = c.material_or(&format!("{key}.material"), &p.material, m)?;
    Ok(NewParticle { v, omega, material, ..NewParticle::at(x, r) })
}

/// A CSV with a header: `x_m,y_m,radius_m` and optionally `vx_m_s,vy_m_s,omega_rad_s,material`.
fn read_particle_csv(c: &Ctx, path: &Path, m: &MaterialNames) -> Result<Vec<NewParticle>, SceneError> {
    let shown = path.display().to_string();
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| c.invalid("particles.file", format!("\"{shown}\""), &format!("a readable CSV file ({e})")))?;
    let mut out = Vec::new();
    for (row, rec) in reader.deserialize::<RawParticle>().enumerate() {
        let rec = rec.map_err(|e| {
            c.invalid(
                "particles.file",
                format!("\"{shown}\" row {}", row + 2),
                &format!("columns x_m,y_m,radius_m[,vx_m_s,vy_m_s,omega_rad_s,material] ({e})"),
            )
        })?;
        out.push(particle(c, &format!("particles.file \"{shown}\" row {}", row + 2), &rec, m)?);
    }
    Ok(out)
}

/// The discs of a specimen file an earlier run saved, each of its own material unless
/// `particles.material` names one for all (`one_material`), and the file's provenance.
fn specimen_file(
    c: &Ctx,
    path: &Path,
    one_material: bool,
    m: &MaterialNames,
    placed: &mut Placed,
) -> Result<(), SceneError> {
    let loaded = crate::io::specimen_file::read(path).map_err(|e| {
        c.invalid("particles.specimen", format!("\"{}\"", path.display()), &format!("a specimen file: {e}"))
    })?;
    let mut particles = Vec::with_capacity(loaded.particles.len());
    for (p, material) in &loaded.particles {
        let material = match one_material {
            true => m.default,
            false => c.material("particles.specimen (material of the specimen)", material, &m.names)?,
        };
        particles.push(NewParticle { material, ..*p });
    }
    placed.add(format!("particles.specimen (\"{}\")", path.display()), particles);
    placed.specimen_box = loaded.provenance.pointer("/spec/box_m").and_then(|b| {
        let v: Vec<f64> = b.as_array()?.iter().filter_map(serde_json::Value::as_f64).collect();
        <[f64; 4]>::try_from(v).ok()
    });
    placed.source_specimen = Some(SpecimenSource {
        path: path.display().to_string(),
        sha256: loaded.sha256,
        provenance: loaded.provenance.to_string(),
    });
    Ok(())
}

/// `particles.lattice[i]`: `nx × ny` discs on a square grid, their radii uniform in
/// [radius_min_m, radius_max_m] from a stream of their own.
fn lattice(c: &Ctx, i: usize, l: &RawLattice, seed: u64, m: &MaterialNames) -> Result<Vec<NewParticle>, SceneError> {
    let k = |f: &str| format!("particles.lattice[{i}].{f}");
    let origin = c.vec(&k("origin_m"), l.origin_m)?;
    let spacing = c.positive(&k("spacing_m"), l.spacing_m)?;
    let rmin = c.positive(&k("radius_min_m"), l.radius_min_m)?;
    let rmax = c.positive(&k("radius_max_m"), l.radius_max_m)?;
    if rmax < rmin {
        return Err(c.invalid(&k("radius_max_m"), rmax, &format!("≥ radius_min_m = {rmin}")));
    }
    if 2.0 * rmax > spacing {
        return Err(c.invalid(&k("spacing_m"), spacing, &format!("≥ 2 × radius_max_m = {}", 2.0 * rmax)));
    }
    let v = c.vec(&k("velocity_m_s"), l.velocity_m_s)?;
    let material = c.material_or(&k("material"), &l.material, m)?;
    let count = u64::from(l.nx) * u64::from(l.ny);
    check_particle_budget(c, &k("nx"), format!("{} (× ny = {} → {count} discs)", l.nx, l.ny), count)?;
    // One random stream per lattice, so adding a lattice never changes another's radii.
    let mut rng = Rng::stream(seed, 0x1A77_1CE0 + i as u64);
    let mut out = Vec::with_capacity(count as usize);
    for row in 0..l.ny {
        for col in 0..l.nx {
            let x = origin + Vec2::new(col as f64 * spacing, row as f64 * spacing);
            let r = if rmax > rmin { rng.range(rmin, rmax) } else { rmin };
            out.push(NewParticle { v, material, ..NewParticle::at(x, r) });
        }
    }
    Ok(out)
}

/// The engine holds about this much per particle (tests/engine_memory.rs keeps it under it).
const BYTES_PER_PARTICLE: u64 = 1024;

/// Memory this machine can give a run now: Linux's `MemAvailable`, else a fixed 16 GiB.
fn available_memory_bytes() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
            line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kib| kib * 1024)
        })
        .unwrap_or(16 << 30)
}

/// Refuses a request for more particles than this machine's memory holds, before any is made.
pub(super) fn check_particle_budget(c: &Ctx, key: &str, value: String, count: u64) -> Result<(), SceneError> {
    let available = available_memory_bytes();
    if count.saturating_mul(BYTES_PER_PARTICLE) > available {
        return Err(c.invalid(
            key,
            value,
            &format!(
                "at most {} discs: the engine holds ≈ 1 KiB per disc and this machine has {:.1} GiB available",
                available / BYTES_PER_PARTICLE,
                available as f64 / f64::from(1u32 << 30)
            ),
        ));
    }
    Ok(())
}
