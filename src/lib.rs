//! crushdem: a 2D discrete-element simulator of crushable granular materials.
//!
//! Engine layers, bottom up: `math` → `particles`, `geometry` → `contact` (pure kernels),
//! `neighbor`, `boundary` → `contacts` (store + force loop), `integrate` → `world` →
//! `stepper`, `stages`, `measure` → `scene` (TOML in, World out). The engine reports
//! through the `sink::EventSink` trait and names no file format. Above it: `log` (sinks
//! writing MCAP / HDF5), `replay` (bounded-memory readers of those logs) and `tables`
//! (Parquet), which the `simulate` and `analyze` binaries wire together.

pub mod analysis;
pub mod boundary;
pub mod breakage;
pub mod contact;
pub mod contacts;
pub mod criterion;
pub mod events;
pub mod format;
pub mod geometry;
pub mod integrate;
pub mod log;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod owners;
pub mod particles;
pub mod plots;
pub mod psd;
pub mod replay;
pub mod scene;
pub mod shear;
pub mod sink;
pub mod specimen;
pub mod specimen_file;
pub mod stage;
pub mod stages;
pub mod stepper;
pub mod tables;
pub mod team;
pub mod vtk;
pub mod world;
