//! `[materials.<name>]` → the world's materials, in name order (a `BTreeMap`), so indices do
//! not depend on the file's layout.

use std::collections::BTreeMap;

use super::raw::{RawDamping, RawMaterial, RawParticles};
use super::{Ctx, MaterialNames, SceneError};
use crate::engine::contact::{ContactLaw, Damping};
use crate::engine::world::Material;

/// Every material with its contact law (`allow_tension` is the scene's `contact` setting).
pub(super) fn materials(
    c: &Ctx,
    raw: &BTreeMap<String, RawMaterial>,
    allow_tension: bool,
) -> Result<Vec<Material>, SceneError> {
    if raw.is_empty() {
        return Err(c.invalid("materials", "{}", "at least one material table, e.g. [materials.grain]"));
    }
    raw.iter().map(|(name, m)| material(c, name, m, allow_tension)).collect()
}

fn material(c: &Ctx, name: &str, m: &RawMaterial, allow_tension: bool) -> Result<Material, SceneError> {
    let k = |f: &str| format!("materials.{name}.{f}");
    let damping = match m.damping {
        RawDamping::Constant { normal_n_s_m, tangential_n_s_m } => Damping::Constant {
            normal_n_s_m: c.non_negative(&k("damping.normal_n_s_m"), normal_n_s_m)?,
            tangential_n_s_m: c.non_negative(&k("damping.tangential_n_s_m"), tangential_n_s_m)?,
        },
        RawDamping::Ratio { normal, tangential } => Damping::Ratio {
            normal: c.non_negative(&k("damping.normal"), normal)?,
            tangential: c.non_negative(&k("damping.tangential"), tangential)?,
        },
    };
    Ok(Material {
        name: name.to_string(),
        density_kg_m3: c.positive(&k("density_kg_m3"), m.density_kg_m3)?,
        law: ContactLaw {
            normal_stiffness_n_m: c.positive(&k("normal_stiffness_n_m"), m.normal_stiffness_n_m)?,
            tangential_stiffness_n_m: c.non_negative(&k("tangential_stiffness_n_m"), m.tangential_stiffness_n_m)?,
            damping,
            friction: c.non_negative(&k("friction"), m.friction)?,
            allow_tension,
        },
    })
}

/// The materials' names, and the default a disc or wall without a `material` of its own takes
/// (`particles.material`, else the first).
pub(super) fn names(
    c: &Ctx,
    raw: &BTreeMap<String, RawMaterial>,
    particles: &RawParticles,
) -> Result<MaterialNames, SceneError> {
    let names: Vec<String> = raw.keys().cloned().collect();
    let default = match &particles.material {
        Some(n) => c.material("particles.material", n, &names)?,
        None => 0,
    };
    Ok(MaterialNames { names, default })
}
