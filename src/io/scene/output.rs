//! `[output]`: what the log writes and how often, checkpoints, the saved specimen and states.

use super::raw::{RawChannel, RawOutput};
use super::{Ctx, OutputSettings, SceneError};
use crate::io::format::{ChannelSettings, LogSettings};

/// The output settings; `prepares_specimen`: the scene has a `[specimen]` (whose file is then
/// saved unless `output.specimen = false`).
pub(super) fn settings(c: &Ctx, o: &RawOutput, prepares_specimen: bool) -> Result<OutputSettings, SceneError> {
    if o.specimen == Some(true) && !prepares_specimen {
        return Err(c.invalid("output.specimen", true, "a scene with a [specimen] table to prepare"));
    }
    let channel = |name: &str, ch: &Option<RawChannel>| -> Result<Option<ChannelSettings>, SceneError> {
        match ch {
            None => Ok(None),
            Some(r) if r.interval_steps == 0 => Err(c.invalid(
                &format!("output.{name}.interval_steps"),
                0,
                "a whole number of steps ≥ 1 (leave the table out to turn the channel off)",
            )),
            Some(r) => Ok(Some(ChannelSettings { interval_steps: r.interval_steps, at_stage_end: r.at_stage_end })),
        }
    };
    let positive = |key: &str, v: Option<u64>, default: u64| match v {
        Some(0) => Err(c.invalid(key, 0, "a whole number of steps ≥ 1")),
        Some(n) => Ok(n),
        None => Ok(default),
    };
    Ok(OutputSettings {
        progress_interval_steps: positive("output.progress_interval_steps", o.progress_interval_steps, 1000)?,
        log: LogSettings {
            particles: channel("particles", &o.particles)?,
            contacts: channel("contacts", &o.contacts)?,
            walls: channel("walls", &o.walls)?,
            macro_series: channel("macro", &o.macro_series)?,
            foxglove: channel("foxglove", &o.foxglove)?,
            breakage: o.breakage.unwrap_or(true),
            flush_interval_steps: positive("output.flush_interval_steps", o.flush_interval_steps, 10_000)?,
        },
        save_specimen: o.specimen.unwrap_or(prepares_specimen),
        save_states: o.states.unwrap_or(false),
        checkpoint_interval_steps: match o.checkpoint_interval_steps {
            None => None,
            Some(n) => Some(positive("output.checkpoint_interval_steps", Some(n), 1)?),
        },
        checkpoints_kept: match o.checkpoints_kept {
            Some(n) if n < 2 => {
                return Err(c.invalid("output.checkpoints_kept", n, "at least 2 (one may be cut by a kill)"))
            }
            Some(n) => n as usize,
            None => 2,
        },
    })
}
