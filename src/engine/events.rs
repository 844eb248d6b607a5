//! Events the engine reports through the sink, as plain data. Their field names are the
//! breakage channel's (see `log::schema::BREAKAGE`); a test keeps the two equal.

use serde::{Deserialize, Deserializer, Serialize};

/// JSON has no NaN or infinity: serde_json writes them as `null`, and this reads `null` back
/// as NaN, so a non-finite value (a failing run's last state) survives the round trip as NaN.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One particle replaced by fragments: enough to replay why it broke.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BreakageEvent {
    pub step: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub sim_time_s: f64,
    pub parent_id: u64,
    pub parent_generation: u32,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_x_m: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_y_m: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_radius_m: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_vx_m_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_vy_m_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub parent_omega_rad_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub f_max_n: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub f_max_nx: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub f_max_ny: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub anisotropy: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub tensile_stress_pa: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub strength_pa: f64,
    pub fragments: Vec<Fragment>,
    pub contacts: Vec<ContactAtBreak>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fragment {
    pub id: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub radius_m: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub x_m: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub y_m: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactAtBreak {
    /// `None` for a wall.
    pub other_id: Option<u64>,
    pub wall_group: Option<u16>,
    #[serde(deserialize_with = "f64_or_nan")]
    pub normal_force_n: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub tangential_force_n: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub nx: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub ny: f64,
}
