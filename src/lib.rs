//! crushdem: a 2D discrete-element simulator of crushable granular materials.
//!
//! Four layers, each using only those before it:
//!
//! - [`engine`]: the step and everything it touches — particles, contact kernels, the broad
//!   phase, walls, the contact store and its force loop, the integrator, the world, stages and
//!   the breakage transaction between steps. It reports through [`engine::sink::EventSink`]
//!   and names no file format.
//! - [`lab`]: what a study builds from the engine — gradings, specimens and their preparation,
//!   the stacked-ring simple-shear apparatus and its measurements.
//! - [`io`]: scenes in (TOML), logs out (MCAP, HDF5), checkpoints, replay of a log, Parquet
//!   tables, specimen files; `io::format` is the log contract they share.
//! - [`analysis`]: products computed from a log alone, their figures and VTK export.
//!
//! The `simulate` and `analyze` binaries wire them together.

pub mod analysis;
pub mod engine;
pub mod io;
pub mod lab;
