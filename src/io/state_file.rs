//! State files: the whole physical state of a run between two steps — particles, contacts with
//! their tangential springs, walls with their motions and servo state, Δt, the step and time
//! counters, the energy ledger and the simple-shear apparatus's reference — for a new scene to
//! start from (`particles.state`): unload a sheared specimen, shear it again at another stress.
//! Unlike a checkpoint it holds no scene, stage cursor or logger: the new scene decides what
//! happens next. The framing is a checkpoint's (a magic line, zstd of bincode, a CRC-32).

use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::engine::world::World;
use crate::io::log::checkpoint::{seal, unseal, write_atomic, CheckpointError};
use crate::lab::shear::ShearBox;

const MAGIC: &[u8; 16] = b"crushdem.state1\n";
/// Bumped when `State` or anything in the world changes shape.
pub const STATE_FORMAT: u32 = 1;

/// Where a state came from: the run, its stage and the instant.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Provenance {
    pub run_id: String,
    pub scene_name: String,
    /// The stage that had just ended (index and name), if the state was saved at a stage's end.
    pub stage: Option<(u32, String)>,
    pub step: u64,
    pub time_s: f64,
}

impl Provenance {
    /// The state of `w` now, in run `run`, after `stage` (index and name) if at a stage's end:
    /// one recipe for the logger's `output.states` and the bindings' `save_state`.
    pub fn of(run: &crate::io::log::RunInfo, w: &World, stage: Option<(u32, String)>) -> Provenance {
        Provenance { run_id: run.run_id(), scene_name: run.scene_name.clone(), stage, step: w.step, time_s: w.time_s }
    }
}

#[derive(Serialize, Deserialize)]
pub struct State {
    pub format: u32,
    pub crate_version: String,
    pub provenance: Provenance,
    pub world: World,
    /// The simple-shear apparatus the walls hold, so that a run from this state measures γ, τ
    /// and B_r against the same references.
    pub shear_box: Option<ShearBox>,
}

/// What `write` serialises: `State` field for field, borrowed.
#[derive(Serialize)]
struct StateRef<'a> {
    format: u32,
    crate_version: &'a str,
    provenance: &'a Provenance,
    world: &'a World,
    shear_box: Option<&'a ShearBox>,
}

/// Writes the state of `world` to `path` atomically (whole or absent).
pub fn write(
    path: &Path,
    world: &World,
    shear_box: Option<&ShearBox>,
    provenance: &Provenance,
) -> Result<(), CheckpointError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| CheckpointError::Io { path: dir.to_path_buf(), source })?;
    }
    let state =
        StateRef { format: STATE_FORMAT, crate_version: env!("CARGO_PKG_VERSION"), provenance, world, shear_box };
    let bytes = seal(MAGIC, &state).map_err(|reason| CheckpointError::Invalid { path: path.to_path_buf(), reason })?;
    write_atomic(path, &bytes)
}

/// Reads a state file, checking its magic, CRC and format; with the file's SHA-256 (hex).
pub fn read(path: &Path) -> Result<(State, String), String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let state: State = unseal(&bytes, MAGIC, "crushdem state file")?;
    if state.format != STATE_FORMAT {
        return Err(format!("format {} (this build reads {STATE_FORMAT})", state.format));
    }
    let sha256 = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    Ok((state, sha256))
}

/// The file name a run gives the state at the end of stage `index` (`name` reduced to
/// letters, digits, `-` and `_`).
pub fn stage_file_name(index: usize, name: &str) -> String {
    let name: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    format!("stage_{index:02}_{name}.state")
}
