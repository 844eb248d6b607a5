//! The serde layer: the scene file's tables as they are written, before any validation.
//! Parsing is strict (`deny_unknown_fields`), so a typo is an error, not a silent default.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::shear::RawSimpleShear;
use super::specimen::RawSpecimen;

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene {
    pub(super) format_version: u32,
    #[serde(default)]
    pub(super) name: Option<String>,
    #[serde(default, deserialize_with = "seed_value")]
    pub(super) seed: u64,
    #[serde(default)]
    pub(super) gravity_m_s2: Option<[f64; 2]>,
    /// Required, except with `particles.state` (whose materials then carry over).
    #[serde(default)]
    pub(super) materials: BTreeMap<String, RawMaterial>,
    #[serde(default)]
    pub(super) contact: RawContact,
    #[serde(default)]
    pub(super) time_step: RawTimeStep,
    #[serde(default)]
    pub(super) guard: RawGuard,
    #[serde(default)]
    pub(super) particles: RawParticles,
    #[serde(default)]
    pub(super) walls: BTreeMap<String, RawWallGroup>,
    #[serde(default)]
    pub(super) stages: Vec<RawStage>,
    #[serde(default)]
    pub(super) output: RawOutput,
    #[serde(default)]
    pub(super) specimen: Option<RawSpecimen>,
    #[serde(default)]
    pub(super) breakage: Option<RawBreakage>,
    #[serde(default)]
    pub(super) simple_shear: Option<RawSimpleShear>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBreakage {
    pub(super) strength_1mm_pa: Option<f64>,
    pub(super) size_exponent: Option<f64>,
    pub(super) anisotropy_threshold: Option<f64>,
    pub(super) d_min_break_m: Option<f64>,
    pub(super) weibull_modulus: Option<f64>,
    pub(super) check_interval_steps: Option<u64>,
    pub(super) insertion: Option<String>,
    #[serde(default)]
    pub(super) relaxation: RawRelaxation,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRelaxation {
    pub(super) unbalanced_force_ratio_below: Option<f64>,
    pub(super) max_steps: Option<u64>,
    pub(super) check_interval_steps: Option<u64>,
    pub(super) growth_steps: Option<u64>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMaterial {
    pub(super) density_kg_m3: f64,
    pub(super) normal_stiffness_n_m: f64,
    pub(super) tangential_stiffness_n_m: f64,
    pub(super) friction: f64,
    pub(super) damping: RawDamping,
}

#[derive(Deserialize, Debug)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub(super) enum RawDamping {
    Constant { normal_n_s_m: f64, tangential_n_s_m: f64 },
    Ratio { normal: f64, tangential: f64 },
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawContact {
    #[serde(default)]
    pub(super) allow_tension: bool,
    pub(super) verlet_skin_m: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTimeStep {
    pub(super) safety_factor: Option<f64>,
    pub(super) fixed_dt_s: Option<f64>,
    #[serde(default)]
    pub(super) allow_beyond_limit: bool,
    pub(super) dashpot: Option<String>,
    pub(super) steps_per_contact: Option<f64>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGuard {
    pub(super) max_overlap_ratio: Option<f64>,
    pub(super) energy_factor: Option<f64>,
    pub(super) max_step_ratio: Option<f64>,
}

/// A seed is any u64: TOML integers stop at 2⁶³ − 1, so larger ones come as decimal strings
/// (`--seed` writes them so).
fn seed_value<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct Seed;
    impl serde::de::Visitor<'_> for Seed {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "an integer in 0 ..= {} (as a string above 2⁶³ − 1)", u64::MAX)
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<u64, E> {
            v.trim().parse().map_err(|_| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_any(Seed)
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParticles {
    pub(super) material: Option<String>,
    #[serde(default)]
    pub(super) list: Vec<RawParticle>,
    pub(super) file: Option<String>,
    #[serde(default)]
    pub(super) lattice: Vec<RawLattice>,
    /// A specimen file saved by an earlier run (`specimen.parquet`).
    pub(super) specimen: Option<String>,
    /// A state file saved by an earlier run (`states/stage_….state`): the whole world.
    pub(super) state: Option<String>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParticle {
    pub(super) x_m: f64,
    pub(super) y_m: f64,
    pub(super) radius_m: f64,
    #[serde(default)]
    pub(super) vx_m_s: f64,
    #[serde(default)]
    pub(super) vy_m_s: f64,
    #[serde(default)]
    pub(super) omega_rad_s: f64,
    #[serde(default)]
    pub(super) material: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLattice {
    pub(super) origin_m: [f64; 2],
    pub(super) nx: u32,
    pub(super) ny: u32,
    pub(super) spacing_m: f64,
    pub(super) radius_min_m: f64,
    pub(super) radius_max_m: f64,
    #[serde(default)]
    pub(super) velocity_m_s: [f64; 2],
    pub(super) material: Option<String>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawWallGroup {
    pub(super) segments: Vec<[f64; 4]>,
    pub(super) material: Option<String>,
    #[serde(default)]
    pub(super) motion: RawMotion,
}

#[derive(Deserialize, Debug, Default, Clone)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub(super) enum RawMotion {
    #[default]
    Fixed,
    Velocity {
        velocity_m_s: [f64; 2],
    },
    Free {
        axis: [f64; 2],
        mass_kg: f64,
        #[serde(default)]
        damping_n_s_m: f64,
    },
    Travel {
        direction: [f64; 2],
        distance_m: f64,
        max_speed_m_s: f64,
        max_stress_pa: Option<f64>,
        length_m: Option<f64>,
        #[serde(default = "default_gain")]
        gain: f64,
    },
    Servo {
        direction: [f64; 2],
        target_stress_pa: Option<f64>,
        target_force_n: Option<f64>,
        length_m: Option<f64>,
        #[serde(default = "default_gain")]
        gain: f64,
        max_speed_m_s: f64,
        /// A prescribed velocity across the servo direction (the top ring of a shear box).
        #[serde(default)]
        drive_velocity_m_s: [f64; 2],
    },
}

fn default_gain() -> f64 {
    0.5
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawStage {
    pub(super) name: String,
    pub(super) max_steps: Option<u64>,
    pub(super) max_time_s: Option<f64>,
    #[serde(default)]
    pub(super) stop_when: RawStopWhen,
    #[serde(default = "default_check_interval")]
    pub(super) check_interval_steps: u64,
    pub(super) gravity_m_s2: Option<[f64; 2]>,
    pub(super) friction: Option<f64>,
    #[serde(default)]
    pub(super) wall_motion: BTreeMap<String, RawMotion>,
    pub(super) radius_growth: Option<RawGrowth>,
    #[serde(default)]
    pub(super) zero_velocities: bool,
    #[serde(default)]
    pub(super) kinetic_damping: bool,
    pub(super) breakage: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGrowth {
    pub(super) factor: f64,
    pub(super) duration_s: f64,
}

fn default_check_interval() -> u64 {
    100
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawStopWhen {
    pub(super) kinetic_energy_below_j: Option<f64>,
    pub(super) unbalanced_force_ratio_below: Option<f64>,
    #[serde(default)]
    pub(super) walls_arrived: bool,
    #[serde(default)]
    pub(super) load_free_settles: bool,
    pub(super) servo_within: Option<f64>,
    #[serde(default)]
    pub(super) min_time_s: f64,
    #[serde(default)]
    pub(super) required: bool,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawOutput {
    pub(super) progress_interval_steps: Option<u64>,
    pub(super) flush_interval_steps: Option<u64>,
    pub(super) particles: Option<RawChannel>,
    pub(super) contacts: Option<RawChannel>,
    pub(super) walls: Option<RawChannel>,
    #[serde(rename = "macro")]
    pub(super) macro_series: Option<RawChannel>,
    pub(super) foxglove: Option<RawChannel>,
    pub(super) checkpoint_interval_steps: Option<u64>,
    pub(super) checkpoints_kept: Option<u64>,
    pub(super) breakage: Option<bool>,
    pub(super) specimen: Option<bool>,
    pub(super) states: Option<bool>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(super) struct RawChannel {
    pub(super) interval_steps: u64,
    #[serde(default = "yes")]
    pub(super) at_stage_end: bool,
}

fn yes() -> bool {
    true
}
