//! Files in and out: `format` (the log contract: channels, field lists, records, frames), `scene`
//! (TOML → a validated scene), `specimen_file` (a prepared specimen as Parquet), `state_file`
//! (the whole physical state, for a new scene to start from), `log` (the
//! logging sink and its MCAP / HDF5 backends, checkpoints), `replay` (bounded-memory readers of
//! a log) and `tables` (a replay → Parquet).

pub mod format;
pub mod log;
pub mod replay;
pub mod scene;
pub mod specimen_file;
pub mod state_file;
pub mod tables;
