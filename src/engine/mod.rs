//! The step and what it touches, bottom up: `math`, `team` → `particles`, `geometry`, `contact`
//! (pure kernels), `criterion` (the breakage criterion, pure) → `boundary`, `neighbor`, `owners`
//! → `integrate` → `contacts` (store + force loop) → `world` → `measure`, `stepper`, `breakage`
//! → `stage`, `events`, `sink` → `stages` (the runner). Nothing here imports `lab`, `io` or
//! `analysis`.

pub mod boundary;
pub mod breakage;
pub mod contact;
pub mod contacts;
pub mod criterion;
pub mod events;
pub mod geometry;
pub mod integrate;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod owners;
pub mod particles;
pub mod simd;
pub mod sink;
pub mod stage;
pub mod stages;
pub mod stepper;
pub mod team;
pub mod world;
