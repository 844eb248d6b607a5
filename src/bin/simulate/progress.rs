//! What a run shows while it runs: stage lines on stderr, and a progress bar when stderr is a
//! terminal.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crushdem::engine::measure;
use crushdem::engine::sink::{EventSink, SinkResult};
use crushdem::engine::stage::{Stage, StageOutcome};
use crushdem::engine::world::{EngineError, World};
use crushdem::lab::shear::{describe, measure as measure_shear};
use indicatif::ProgressBar;

use crate::note;

/// Stage lines on stderr, and a progress bar when stderr is a terminal.
pub struct Progress {
    pub lines: bool,
    pub bar: ProgressBar,
    pub stage_started: Instant,
    pub stage_step0: u64,
    pub stage_t0: f64,
    pub stage: Option<Stage>,
    pub sigint: Arc<AtomicBool>,
    pub sigterm: Arc<AtomicBool>,
    /// Without a terminal, a status line every this many steps (`output.progress_interval_steps`).
    pub interval_steps: u64,
    /// `--stop-at-step`, and the last step seen.
    pub stop_at: Option<u64>,
    pub step: u64,
    /// The simple-shear apparatus whose state the status lines show.
    pub shear_box: Option<crushdem::lab::shear::ShearBox>,
}

impl Progress {
    fn fraction(&self, w: &World) -> f64 {
        let Some(s) = &self.stage else { return 0.0 };
        let by_steps = s.max_steps.map_or(0.0, |n| (w.step - self.stage_step0) as f64 / n.max(1) as f64);
        let by_time = s.max_time_s.map_or(0.0, |t| (w.time_s - self.stage_t0) / t);
        by_steps.max(by_time).clamp(0.0, 1.0)
    }
    fn say(&self, line: String) {
        if self.lines {
            self.bar.suspend(|| note(&line));
        }
    }
}

impl EventSink for Progress {
    fn stage_started(&mut self, w: &World, i: usize, s: &Stage) -> SinkResult {
        self.stage_started = Instant::now();
        self.stage_step0 = w.step;
        self.stage_t0 = w.time_s;
        self.stage = Some(s.clone());
        self.bar.reset();
        self.bar.set_position(0);
        self.say(format!(
            "stage {i} `{}`: {} particles, Δt = {:.3e} s ({:.2} × the limit {:.3e} s set by {})",
            s.name,
            w.particles.len(),
            w.dt_s,
            w.dt_s / w.limit.dt_s,
            w.limit.dt_s,
            w.limit.mode
        ));
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        self.step = w.step;
        if !self.bar.is_hidden() && w.step.is_multiple_of(128) {
            let name = self.stage.as_ref().map_or("", |s| s.name.as_str());
            let rate = (w.step - self.stage_step0) as f64 / self.stage_started.elapsed().as_secs_f64().max(1e-9);
            self.bar.set_position((self.fraction(w) * 1000.0) as u64);
            self.bar.set_message(format!("{name} step {} t={:.3e}s {:.0} steps/s", w.step, w.time_s, rate));
        } else if self.lines && self.bar.is_hidden() && w.step.is_multiple_of(self.interval_steps.max(1)) {
            // A log file or a cluster job's output: where the run is, and the shear state if any.
            let name = self.stage.as_ref().map_or("", |s| s.name.as_str());
            let rate = (w.step - self.stage_step0) as f64 / self.stage_started.elapsed().as_secs_f64().max(1e-9);
            let shear =
                self.shear_box.as_ref().map_or(String::new(), |sb| format!("; {}", describe(&measure_shear(w, sb))));
            self.say(format!(
                "  step {} t = {:.4e} s, `{name}` {:.1} %, {} particles, Δt = {:.3e} s, {:.3e} particle-steps/s{shear}",
                w.step,
                w.time_s,
                100.0 * self.fraction(w),
                w.particles.len(),
                w.dt_s,
                rate * w.particles.len() as f64
            ));
        }
        Ok(())
    }
    fn stage_ended(&mut self, w: &World, i: usize, s: &Stage, o: &StageOutcome) -> SinkResult {
        self.say(format!(
            "stage {i} `{}` ended ({}) after {} steps, {:.4e} s simulated, {:.2} s wall, UFR {:.2e}",
            s.name,
            o.reason.as_str(),
            o.steps,
            o.time_s,
            self.stage_started.elapsed().as_secs_f64(),
            measure::unbalanced_force_ratio(w)
        ));
        if let Some(sb) = &self.shear_box {
            self.say(format!("    {}", describe(&measure_shear(w, sb))));
        }
        Ok(())
    }
    fn warning(&mut self, _w: &World, message: &str) -> SinkResult {
        // Warnings show even with --quiet.
        self.bar.suspend(|| note(format!("warning: {message}")));
        Ok(())
    }
    fn run_ended(&mut self, _w: &World, _r: Result<(), &EngineError>) -> SinkResult {
        self.bar.finish_and_clear();
        Ok(())
    }
    fn interrupted(&self) -> bool {
        self.sigint.load(Ordering::Relaxed)
            || self.sigterm.load(Ordering::Relaxed)
            || self.stop_at.is_some_and(|s| self.step >= s)
    }
}
