//! The laboratory built on the engine: gradings (`psd`), specimens drawn from them and prepared
//! by ordinary stages (`specimen`), and the stacked-ring simple-shear apparatus as wall groups,
//! two stages and its measurements (`shear`).

pub mod psd;
pub mod shear;
pub mod specimen;
