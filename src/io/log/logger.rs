//! The logging sink: decides what is due at each step (per-channel intervals, run start,
//! stage ends, the end of the run), computes each frame once, and hands it to every backend
//! (MCAP, HDF5). What a scene does not ask for is never computed.

use std::collections::BTreeMap;

use arrow_array::RecordBatch;
use serde_json::Value;

use super::{RunEnd, RunInfo};
use crate::engine::events::BreakageEvent;
use crate::engine::sink::{EventSink, SinkError, SinkResult};
use crate::engine::stage::{Stage, StageOutcome};
use crate::engine::world::{EngineError, World};
use crate::io::format::frames::{contacts_batch, macro_sample, particles_batch, walls_batch};
use crate::io::format::records::StageRecord;
use crate::io::format::Channel;
use crate::io::format::{ChannelSettings, LogSettings, META_ENVIRONMENT, META_RUN, META_RUN_END};
use crate::lab::shear::ShearBox;

/// A file format. Bulk frames arrive as record batches, small channels as JSON values.
pub trait Backend {
    fn metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> SinkResult;
    fn batch(&mut self, channel: Channel, sim_time_s: f64, batch: &RecordBatch) -> SinkResult;
    fn record(&mut self, channel: Channel, sim_time_s: f64, value: &Value) -> SinkResult;
    /// Makes everything written so far durable against a kill.
    fn flush(&mut self) -> SinkResult;
    /// Writes indexes and closes the file; nothing may be written after.
    fn finish(&mut self) -> SinkResult;
}

/// Counts for the end-of-run summary.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LogStats {
    pub messages: u64,
    pub particle_frames: u64,
    pub contact_frames: u64,
    pub breakage_events: u64,
}

const PERIODIC: [Channel; 5] = [Channel::Particles, Channel::Contacts, Channel::Walls, Channel::Macro, Channel::Scene];

pub struct Logger {
    backends: Vec<Box<dyn Backend>>,
    settings: LogSettings,
    info: RunInfo,
    last_written: [Option<u64>; 5],
    stage: (u32, String),
    last_flush_step: u64,
    finished: bool,
    pub stats: LogStats,
    checkpoints: Option<CheckpointPlan>,
    /// The simple-shear apparatus whose measurements the macro series carries (none: those
    /// columns are null).
    shear_box: Option<ShearBox>,
    /// Where the state at each stage's end goes (`output.states`), if anywhere.
    states_dir: Option<std::path::PathBuf>,
}

/// What the logger must remember across a resume (everything that decides what it writes next).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoggerState {
    last_written: [Option<u64>; 5],
    stage: (u32, String),
    last_flush_step: u64,
    pub stats: LogStats,
}

/// Where and how often the logger writes checkpoints.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointPlan {
    pub dir: std::path::PathBuf,
    pub interval_steps: u64,
    pub keep: usize,
    /// The folder the scene's relative paths start in (a resumed run re-reads the scene there).
    pub scene_dir: Option<std::path::PathBuf>,
    pub last_step: Option<u64>,
}

fn err(e: impl std::error::Error + Send + Sync + 'static) -> SinkError {
    Box::new(e)
}

impl Logger {
    pub fn new(backends: Vec<Box<dyn Backend>>, settings: LogSettings, info: RunInfo) -> Self {
        Logger {
            backends,
            settings,
            info,
            last_written: [None; 5],
            stage: (0, String::new()),
            last_flush_step: 0,
            finished: false,
            stats: LogStats::default(),
            checkpoints: None,
            shear_box: None,
            states_dir: None,
        }
    }

    /// The run this logger logs.
    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    /// Saves the state at every stage's end into `dir` (`state_file::stage_file_name`).
    pub fn states_into(&mut self, dir: std::path::PathBuf) {
        self.states_dir = Some(dir);
    }

    /// The macro series carries the measurements of this simple-shear apparatus.
    pub fn with_shear_box(mut self, shear_box: Option<ShearBox>) -> Self {
        self.shear_box = shear_box;
        self
    }

    /// Writes a checkpoint every `plan.interval_steps` steps (between two steps of a stage).
    pub fn checkpoint_into(&mut self, plan: CheckpointPlan) {
        self.checkpoints = Some(plan);
    }

    pub fn state(&self) -> LoggerState {
        LoggerState {
            last_written: self.last_written,
            stage: self.stage.clone(),
            last_flush_step: self.last_flush_step,
            stats: self.stats.clone(),
        }
    }

    /// Continues a run's log: the backends already hold everything up to the checkpoint.
    pub fn restore(&mut self, s: LoggerState) {
        self.last_written = s.last_written;
        self.stage = s.stage;
        self.last_flush_step = s.last_flush_step;
        self.stats = s.stats;
    }

    fn channel_settings(&self, c: Channel) -> Option<ChannelSettings> {
        match c {
            Channel::Particles => self.settings.particles,
            Channel::Contacts => self.settings.contacts,
            Channel::Walls => self.settings.walls,
            Channel::Macro => self.settings.macro_series,
            Channel::Scene => self.settings.foxglove,
            Channel::Stage | Channel::Breakage => None,
        }
    }

    fn each(&mut self, mut f: impl FnMut(&mut dyn Backend) -> SinkResult) -> SinkResult {
        if self.finished {
            return Err("the log is already finished".into());
        }
        self.backends.iter_mut().try_for_each(|b| f(b.as_mut()))
    }

    fn batch(&mut self, c: Channel, t: f64, b: &RecordBatch) -> SinkResult {
        self.stats.messages += 1;
        self.each(|be| be.batch(c, t, b))
    }

    fn record(&mut self, c: Channel, t: f64, v: &Value) -> SinkResult {
        self.stats.messages += 1;
        self.each(|be| be.record(c, t, v))
    }

    fn write_periodic(&mut self, w: &World, c: Channel) -> SinkResult {
        let Some(k) = PERIODIC.iter().position(|&p| p == c) else { return Ok(()) };
        if self.channel_settings(c).is_none() || self.last_written[k] == Some(w.step) {
            return Ok(());
        }
        self.last_written[k] = Some(w.step);
        match c {
            Channel::Particles => {
                self.stats.particle_frames += 1;
                self.batch(c, w.time_s, &particles_batch(w).map_err(err)?)
            }
            Channel::Contacts => {
                self.stats.contact_frames += 1;
                self.batch(c, w.time_s, &contacts_batch(w).map_err(err)?)
            }
            Channel::Walls => self.batch(c, w.time_s, &walls_batch(w).map_err(err)?),
            Channel::Macro => {
                let v = serde_json::to_value(macro_sample(w, self.shear_box.as_ref(), self.stage.0, &self.stage.1))
                    .map_err(err)?;
                self.record(c, w.time_s, &v)
            }
            Channel::Scene => self.record(c, w.time_s, &crate::io::format::foxglove::scene_update(w)),
            Channel::Stage | Channel::Breakage => Ok(()),
        }
    }

    /// Every enabled periodic channel now (run start, stage ends, run end).
    fn write_all_now(&mut self, w: &World, only_at_stage_end: bool) -> SinkResult {
        for c in PERIODIC {
            if self.channel_settings(c).is_some_and(|s| !only_at_stage_end || s.at_stage_end) {
                self.write_periodic(w, c)?;
            }
        }
        Ok(())
    }

    fn flush(&mut self, step: u64) -> SinkResult {
        self.each(|b| b.flush())?;
        self.last_flush_step = step;
        Ok(())
    }

    fn stage_record(&mut self, w: &World, index: usize, name: &str, outcome: Option<&StageOutcome>) -> SinkResult {
        let rec = StageRecord {
            step: w.step,
            sim_time_s: w.time_s,
            index: index as u32,
            name: name.to_string(),
            event: if outcome.is_some() { "ended" } else { "started" }.to_string(),
            reason: outcome.map(|o| o.reason.as_str().to_string()),
            stage_steps: outcome.map(|o| o.steps),
            stage_time_s: outcome.map(|o| o.time_s),
        };
        let v = serde_json::to_value(rec).map_err(err)?;
        self.record(Channel::Stage, w.time_s, &v)
    }
}

impl EventSink for Logger {
    fn run_started(&mut self, w: &World, first_stage: Option<&Stage>) -> SinkResult {
        if let Some(st) = first_stage {
            self.stage = (0, st.name.clone());
        }
        let run = self.info.metadata(w, &self.settings);
        let env = self.info.environment();
        self.each(|b| b.metadata(META_RUN, &run))?;
        self.each(|b| b.metadata(META_ENVIRONMENT, &env))?;
        self.write_all_now(w, false)?;
        self.flush(w.step)
    }

    fn stage_started(&mut self, w: &World, index: usize, stage: &Stage) -> SinkResult {
        self.stage = (index as u32, stage.name.clone());
        self.stage_record(w, index, &stage.name, None)
    }

    fn step_done(&mut self, w: &World) -> SinkResult {
        for c in PERIODIC {
            if let Some(s) = self.channel_settings(c) {
                if w.step.is_multiple_of(s.interval_steps) {
                    self.write_periodic(w, c)?;
                }
            }
        }
        if w.step.saturating_sub(self.last_flush_step) >= self.settings.flush_interval_steps {
            self.flush(w.step)?;
        }
        Ok(())
    }

    fn between_steps(&mut self, w: &World, at: &crate::engine::stage::Cursor) -> SinkResult {
        let Some(plan) = &self.checkpoints else { return Ok(()) };
        if w.step == 0 || !w.step.is_multiple_of(plan.interval_steps) || plan.last_step == Some(w.step) {
            return Ok(());
        }
        let plan = plan.clone();
        // Everything logged so far must be durable before a checkpoint says it is there. The
        // flush does not move `last_flush_step`: the log's content stays what it is without
        // checkpoints.
        self.each(|b| b.flush())?;
        let state = self.state();
        let ck = super::checkpoint::CheckpointRef {
            format: super::checkpoint::CHECKPOINT_FORMAT,
            crate_version: env!("CARGO_PKG_VERSION"),
            scene_toml: &self.info.scene_toml,
            scene_file: &self.info.scene_file,
            scene_dir: &plan.scene_dir,
            overrides: &self.info.overrides,
            seed: self.info.seed,
            cursor: at,
            logger: &state,
            world: w,
        };
        super::checkpoint::write(&plan.dir, &ck, plan.keep).map_err(err)?;
        if let Some(p) = self.checkpoints.as_mut() {
            p.last_step = Some(w.step);
        }
        Ok(())
    }

    fn stage_ended(&mut self, w: &World, index: usize, stage: &Stage, outcome: &StageOutcome) -> SinkResult {
        self.write_all_now(w, true)?;
        self.stage_record(w, index, &stage.name, Some(outcome))?;
        self.flush(w.step)?;
        if let Some(dir) = &self.states_dir {
            let provenance =
                crate::io::state_file::Provenance::of(&self.info, w, Some((index as u32, stage.name.clone())));
            let path = dir.join(crate::io::state_file::stage_file_name(index, &stage.name));
            crate::io::state_file::write(&path, w, self.shear_box.as_ref(), &provenance).map_err(err)?;
        }
        Ok(())
    }

    fn breakage(&mut self, w: &World, event: &BreakageEvent) -> SinkResult {
        if self.settings.breakage {
            self.stats.breakage_events += 1;
            let v = serde_json::to_value(event).map_err(err)?;
            self.record(Channel::Breakage, w.time_s, &v)?;
        }
        Ok(())
    }

    fn run_ended(&mut self, w: &World, result: Result<(), &EngineError>) -> SinkResult {
        if self.finished {
            return Ok(());
        }
        // The state where the run stopped, also (especially) when it failed.
        let frames = self.write_all_now(w, false);
        let end = RunEnd::of(w, result).metadata();
        // Every backend gets its end record and is finished, whatever failed before.
        let mut first = frames;
        for b in self.backends.iter_mut() {
            let r = b.metadata(META_RUN_END, &end).and_then(|_| b.finish());
            if first.is_ok() {
                first = r;
            }
        }
        self.finished = true;
        first
    }
}
