//! The log contract: the channels and their topics, what each holds (`schema`: every field with
//! its type, unit and meaning, from which the Arrow schemas, JSON Schemas and `schemas/` are
//! generated), the small channels' records, and how a world becomes a frame (`frames`,
//! `foxglove`). Writers (`log`), readers (`replay`) and tables all build on it.

pub mod foxglove;
pub mod frames;
pub mod records;
pub mod schema;

use serde_json::json;

/// Topics of the MCAP channels (HDF5 groups and Parquet tables use the last component).
pub mod topic {
    pub const PARTICLES: &str = "/frame/particles";
    pub const CONTACTS: &str = "/frame/contacts";
    pub const WALLS: &str = "/frame/walls";
    pub const MACRO: &str = "/series/macro";
    pub const STAGE: &str = "/run/stage";
    pub const BREAKAGE: &str = "/events/breakage";
    pub const SCENE: &str = "/foxglove/scene";
}

/// Message encoding of the bulk channels: each message is a complete Arrow IPC stream
/// (schema + one record batch), so `pyarrow.ipc.open_stream(message.data)` reads it alone.
pub const ARROW_ENCODING: &str = "arrow.ipc.stream";
/// Schema encoding of the bulk channels: the field table of `schemas/mcap/*.json`.
pub const ARROW_SCHEMA_ENCODING: &str = "crushdem.fields.json";

/// Names of the MCAP metadata records.
pub const META_RUN: &str = "crushdem.run";
pub const META_ENVIRONMENT: &str = "crushdem.environment";
pub const META_RUN_END: &str = "crushdem.run_end";

/// What `log_time` and `publish_time` of every message mean.
pub const LOG_TIME_MEANING: &str = "simulated time in nanoseconds, round(sim_time_s * 1e9); publish_time is the same";

/// When a periodic channel writes: every `interval_steps` (counted from step 0 of the run),
/// at the start of the run, and at the end of each stage if `at_stage_end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelSettings {
    pub interval_steps: u64,
    pub at_stage_end: bool,
}

/// Which channels a scene asked for. A channel that is `None` is neither computed nor written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogSettings {
    pub particles: Option<ChannelSettings>,
    pub contacts: Option<ChannelSettings>,
    pub walls: Option<ChannelSettings>,
    pub macro_series: Option<ChannelSettings>,
    /// The `foxglove.SceneUpdate` channel (MCAP only), off unless asked for.
    pub foxglove: Option<ChannelSettings>,
    /// Breakage events are written when they happen (there is nothing to compute).
    pub breakage: bool,
    /// The open chunk is closed and the file flushed at least this often (and at every stage
    /// end; chunks also close at 1 MiB), so a killed run loses at most this many steps.
    pub flush_interval_steps: u64,
}

impl Default for LogSettings {
    fn default() -> Self {
        LogSettings {
            particles: None,
            contacts: None,
            walls: None,
            macro_series: None,
            foxglove: None,
            breakage: true,
            flush_interval_steps: 10_000,
        }
    }
}

impl LogSettings {
    pub fn json(&self) -> serde_json::Value {
        let ch = |c: &Option<ChannelSettings>| match c {
            Some(c) => json!({ "interval_steps": c.interval_steps, "at_stage_end": c.at_stage_end }),
            None => serde_json::Value::Null,
        };
        json!({
            "particles": ch(&self.particles),
            "contacts": ch(&self.contacts),
            "walls": ch(&self.walls),
            "macro": ch(&self.macro_series),
            "foxglove": ch(&self.foxglove),
            "breakage": self.breakage,
            "flush_interval_steps": self.flush_interval_steps,
        })
    }
}

/// Where the run came from: everything the log's header metadata holds besides the world.
/// `log_time` of a message at simulated time `t`.
pub fn log_time_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// The log's channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Channel {
    Particles,
    Contacts,
    Walls,
    Macro,
    Stage,
    Breakage,
    /// `foxglove.SceneUpdate` (MCAP only; HDF5 has no such table).
    Scene,
}

impl Channel {
    pub fn topic(self) -> &'static str {
        use topic::*;
        match self {
            Channel::Particles => PARTICLES,
            Channel::Contacts => CONTACTS,
            Channel::Walls => WALLS,
            Channel::Macro => MACRO,
            Channel::Stage => STAGE,
            Channel::Breakage => BREAKAGE,
            Channel::Scene => SCENE,
        }
    }
    pub fn of_topic(topic: &str) -> Option<Channel> {
        use Channel::*;
        [Particles, Contacts, Walls, Macro, Stage, Breakage, Scene].into_iter().find(|c| c.topic() == topic)
    }
    /// Channels a backend must be ready for under these settings.
    pub fn enabled(settings: &LogSettings) -> Vec<Channel> {
        let mut v = Vec::new();
        for (c, on) in [
            (Channel::Particles, settings.particles.is_some()),
            (Channel::Contacts, settings.contacts.is_some()),
            (Channel::Walls, settings.walls.is_some()),
            (Channel::Macro, settings.macro_series.is_some()),
            (Channel::Stage, true),
            (Channel::Breakage, settings.breakage),
            (Channel::Scene, settings.foxglove.is_some()),
        ] {
            if on {
                v.push(c);
            }
        }
        v
    }
}
