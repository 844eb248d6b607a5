//! Checkpoints: the whole world (particles, contacts with their tangential springs, walls with
//! their servo state, Δt, counters, ledger), where the run is in its stages, and the logger's
//! own state, written between two steps so a run can go on from there exactly
//! (`simulate --resume`). One file per checkpoint, `RUN_DIR/checkpoints/step_STEP.ckpt`: a magic
//! line, then bincode of `Checkpoint` compressed with zstd, then a CRC-32 of what precedes it.
//! Written to a temporary name, synced and renamed, so a checkpoint is whole or absent; the
//! newest `keep` are kept.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::logger::LoggerState;
use crate::engine::stage::Cursor;
use crate::engine::world::World;

const MAGIC: &[u8; 16] = b"crushdem.ckpt.1\n";
/// A world is far below this uncompressed (≈ 1 KiB per particle); more is a damaged stream.
const MAX_UNCOMPRESSED_BYTES: u64 = 4 << 30;
/// Bumped when `Checkpoint` or anything in the world changes shape.
pub const CHECKPOINT_FORMAT: u32 = 6;

#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    pub crate_version: String,
    /// The effective scene text, where it came from, and the folder its relative paths start in.
    pub scene_toml: String,
    pub scene_file: String,
    pub scene_dir: Option<PathBuf>,
    pub overrides: Vec<String>,
    pub seed: u64,
    pub cursor: Cursor,
    pub logger: LoggerState,
    pub world: World,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("no checkpoint in {dir} (a run writes them with output.checkpoint_interval_steps)")]
    None { dir: PathBuf },
    #[error("no readable checkpoint in {dir}: {}", reasons.join("; "))]
    NoneReadable { dir: PathBuf, reasons: Vec<String> },
}

/// Where a run directory keeps its checkpoints.
pub fn dir_of(run_dir: &Path) -> PathBuf {
    run_dir.join("checkpoints")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io { path: path.to_path_buf(), source }
}

/// What `write` serialises: `Checkpoint` field for field, borrowed (no copy of the world).
#[derive(Serialize)]
pub struct CheckpointRef<'a> {
    pub format: u32,
    pub crate_version: &'a str,
    pub scene_toml: &'a str,
    pub scene_file: &'a str,
    pub scene_dir: &'a Option<PathBuf>,
    pub overrides: &'a [String],
    pub seed: u64,
    pub cursor: &'a Cursor,
    pub logger: &'a LoggerState,
    pub world: &'a World,
}

/// Writes `ck` atomically into `dir` and keeps the newest `keep` checkpoints there.
pub fn write(dir: &Path, ck: &CheckpointRef, keep: usize) -> Result<PathBuf, CheckpointError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join(format!("step_{:012}.ckpt", ck.world.step));
    let bytes = seal(MAGIC, ck).map_err(|reason| CheckpointError::Invalid { path: path.clone(), reason })?;
    write_atomic(&path, &bytes)?;
    let mut all = list(dir)?;
    while all.len() > keep.max(1) {
        let old = all.remove(0);
        std::fs::remove_file(&old).map_err(io(&old))?;
    }
    Ok(path)
}

/// The framing of checkpoints and state files: `magic`, then bincode of `value` compressed
/// with zstd, then a CRC-32 of what precedes it.
pub(crate) fn seal<T: Serialize + ?Sized>(magic: &[u8; 16], value: &T) -> Result<Vec<u8>, String> {
    let raw = bincode::serialize(value).map_err(|e| e.to_string())?;
    let mut bytes = magic.to_vec();
    bytes.extend(zstd::bulk::compress(&raw, 1).map_err(|e| e.to_string())?);
    let crc = crc32fast::hash(&bytes);
    bytes.extend(crc.to_le_bytes());
    Ok(bytes)
}

/// `seal`'s value back, after checking the magic (`what` names the kind of file) and the CRC.
pub(crate) fn unseal<T: serde::de::DeserializeOwned>(bytes: &[u8], magic: &[u8; 16], what: &str) -> Result<T, String> {
    bincode::deserialize(&unseal_raw(bytes, magic, what)?).map_err(|e| e.to_string())
}

/// `unseal`'s bytes before they are decoded (bincode: a struct's fields in order, so a leading
/// `u32` is its first four bytes).
fn unseal_raw(bytes: &[u8], magic: &[u8; 16], what: &str) -> Result<Vec<u8>, String> {
    if bytes.len() < magic.len() + 4 || &bytes[..magic.len()] != magic {
        return Err(format!("not a {what}"));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if crc32fast::hash(body).to_le_bytes() != crc {
        return Err("damaged (checksum mismatch)".into());
    }
    // Streamed, so memory follows the file's real size (a bulk decompression reserves its
    // whole cap up front); the cap stops a damaged stream from growing without end.
    let mut raw = Vec::new();
    let decoder = zstd::stream::read::Decoder::new(&body[magic.len()..]).map_err(|e| e.to_string())?;
    std::io::Read::read_to_end(&mut std::io::Read::take(decoder, MAX_UNCOMPRESSED_BYTES), &mut raw)
        .map_err(|e| e.to_string())?;
    Ok(raw)
}

/// Writes `bytes` to `path` through a temporary name, synced and renamed, so that the file is
/// whole or absent.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(io(path))?;
    if let Some(d) = path.parent().and_then(|d| std::fs::File::open(d).ok()) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The checkpoint files of `dir`, oldest first.
pub fn list(dir: &Path) -> Result<Vec<PathBuf>, CheckpointError> {
    let mut v: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                name.starts_with("step_") && name.ends_with(".ckpt")
            })
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(CheckpointError::Io { path: dir.to_path_buf(), source: e }),
    };
    v.sort();
    Ok(v)
}

/// Reads one checkpoint, checking its magic, CRC and format.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let invalid = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason };
    let raw = unseal_raw(&bytes, MAGIC, "crushdem checkpoint").map_err(invalid)?;
    // The format first: another format's world has another shape, which would not decode.
    let format: u32 = bincode::deserialize(&raw).map_err(|e| invalid(e.to_string()))?;
    if format != CHECKPOINT_FORMAT {
        return Err(invalid(format!("format {format} (this build reads {CHECKPOINT_FORMAT})")));
    }
    bincode::deserialize(&raw).map_err(|e| invalid(e.to_string()))
}

/// The newest readable checkpoint of `dir` that `fits` (e.g. belongs to this run), with the
/// reasons any newer one was skipped.
pub fn newest(
    dir: &Path,
    fits: impl Fn(&Checkpoint) -> Result<(), String>,
) -> Result<(PathBuf, Checkpoint, Vec<String>), CheckpointError> {
    let mut skipped = Vec::new();
    for p in list(dir)?.into_iter().rev() {
        match read(&p) {
            Ok(ck) => match fits(&ck) {
                Ok(()) => return Ok((p, ck, skipped)),
                Err(why) => skipped.push(format!("{}: {why}", p.display())),
            },
            Err(e) => skipped.push(e.to_string()),
        }
    }
    if skipped.is_empty() {
        Err(CheckpointError::None { dir: dir.to_path_buf() })
    } else {
        Err(CheckpointError::NoneReadable { dir: dir.to_path_buf(), reasons: skipped })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkpoint_of_another_format_is_refused_by_its_format() {
        // An earlier format's world has another shape: the format is read before the rest, so
        // the error says which format the file has, not that its bytes would not decode.
        let dir = std::env::temp_dir().join(format!("crushdem-ckpt-format-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("step_000000000001.ckpt");
        let older = seal(MAGIC, &(CHECKPOINT_FORMAT - 1, "a world of another shape")).unwrap();
        std::fs::write(&path, older).unwrap();
        let err = read(&path).err().expect("refused").to_string();
        assert!(
            err.contains(&format!("format {} (this build reads {CHECKPOINT_FORMAT})", CHECKPOINT_FORMAT - 1)),
            "{err}"
        );
        // This format with a body that does not decode: the decoder's error.
        std::fs::write(&path, seal(MAGIC, &(CHECKPOINT_FORMAT, "not a world")).unwrap()).unwrap();
        let err = read(&path).err().expect("refused").to_string();
        assert!(!err.contains("this build reads"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
