//! Products computed from a log alone (docs/physics.md §6): the shear curves, and per particles frame the
//! PSD and Hardin's indices, A_f and the contact forces of all particles and of the breakage
//! candidates, fabric and the strong/weak networks, force chains, contact-force roses and
//! snapshots; the replay of one breakage. Pure functions of a `Snapshot` each, driven by `pass`.
//! `plots` draws the figures (data in, files out); `vtk` writes ParaView files from a replay.

pub mod chains;
pub mod curves;
pub mod event;
pub mod fabric;
pub mod forces;
pub mod granulometry;
pub mod pass;
pub mod plots;
pub mod snapshot;
pub mod vtk;

pub use curves::{
    frame_charts, kept_charts, shear_charts, shear_curves, summarize, ShearCurves, ShearPoint, ShearSummary,
};
