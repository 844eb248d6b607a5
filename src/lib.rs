//! crushdem: a 2D discrete-element simulator of crushable granular materials.
//!
//! Layers, bottom up: `math` → `particles`, `geometry` → `contact` (pure kernels),
//! `neighbor`, `boundary` → `contacts` (store + force loop), `integrate` → `world` →
//! `stepper`, `stages`, `measure` → `scene` (TOML in, World out). Reporting goes through
//! the `sink::EventSink` trait; nothing here writes a file format.

pub mod boundary;
pub mod contact;
pub mod contacts;
pub mod geometry;
pub mod integrate;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod particles;
pub mod scene;
pub mod sink;
pub mod stages;
pub mod stepper;
pub mod world;
