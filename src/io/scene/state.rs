//! `particles.state`: a scene that starts from a state file an earlier run saved
//! (`io::state_file`, `output.states`). The state gives the particles, the contacts with their
//! tangential springs, the walls with their motions and servo state, Δt, the step and time
//! counters, the energy ledger and the shear apparatus's references; the scene gives the rest
//! (materials, gravity, numerics, breakage, stages, output). Continued with the settings it
//! was saved under, a run goes on bit for bit as the one that saved it would have
//! (`tests/state.rs`).

use std::path::Path;

use super::raw::RawScene;
use super::{Ctx, SceneError, SpecimenSource};
use crate::engine::world::{Material, World};
use crate::lab::shear::ShearBox;

/// What a scene takes from its state file.
pub(super) struct FromState {
    pub(super) world: World,
    pub(super) shear_box: Option<ShearBox>,
    pub(super) source: SpecimenSource,
}

/// Reads `particles.state` and refuses what a state already holds or cannot go with.
pub(super) fn load(c: &Ctx, raw: &RawScene, file: &str, base_dir: Option<&Path>) -> Result<FromState, SceneError> {
    let p = &raw.particles;
    let holds = "nothing else in [particles]: the state holds the discs";
    if !p.list.is_empty() {
        return Err(c.invalid("particles.list", "(with particles.state)", holds));
    }
    if let Some(f) = &p.file {
        return Err(c.invalid("particles.file", format!("\"{f}\""), holds));
    }
    if !p.lattice.is_empty() {
        return Err(c.invalid("particles.lattice", "(with particles.state)", holds));
    }
    if let Some(f) = &p.specimen {
        return Err(c.invalid("particles.specimen", format!("\"{f}\""), holds));
    }
    if let Some(m) = &p.material {
        return Err(c.invalid(
            "particles.material",
            format!("\"{m}\""),
            "no material with particles.state: each disc keeps its own",
        ));
    }
    if let Some(name) = raw.walls.keys().next() {
        return Err(c.invalid(
            &format!("walls.{name}"),
            "(a wall group)",
            "no [walls] with particles.state: the state's walls are the scene's (stages move them by name)",
        ));
    }
    if raw.specimen.is_some() {
        return Err(c.invalid(
            "specimen",
            "(with particles.state)",
            "a scene that prepares a specimen from nothing, or one that starts from a state",
        ));
    }
    if raw.simple_shear.is_some() {
        return Err(c.invalid(
            "simple_shear",
            "(with particles.state)",
            "no [simple_shear] with particles.state: the state holds the apparatus's walls and references; \
             load it with [[stages]] that move its groups by name",
        ));
    }
    let path = super::particles::resolve(base_dir, file);
    let shown = format!("\"{}\"", path.display());
    let (state, sha256) = crate::io::state_file::read(&path)
        .map_err(|e| c.invalid("particles.state", &shown, &format!("a state file (output.states): {e}")))?;
    let provenance = serde_json::to_string(&state.provenance).unwrap_or_default();
    Ok(FromState {
        world: state.world,
        shear_box: state.shear_box,
        source: SpecimenSource { path: path.display().to_string(), sha256, provenance },
    })
}

/// The scene's `[materials]` in place of the state's (left out, the state's carry over as its
/// run left them, a stage's `friction` included): the same names in the same order (every
/// disc and wall names its material by index). Where one differs in its law or density, the
/// laws are mixed again and the forces count as stale, so that the first step evaluates them
/// under the scene's laws; the discs keep the masses they have.
pub(super) fn take_materials(c: &Ctx, world: &mut World, materials: Vec<Material>) -> Result<(), SceneError> {
    let names = |m: &[Material]| m.iter().map(|m| m.name.clone()).collect::<Vec<_>>();
    if names(&materials) != names(&world.materials) {
        return Err(c.invalid(
            "materials",
            format!("{:?}", names(&materials)),
            &format!("the state's materials, {:?} (its discs and walls name them by place)", names(&world.materials)),
        ));
    }
    if materials != world.materials {
        world.materials = materials;
        world.refresh_laws();
        world.forces_current = false;
    }
    Ok(())
}
