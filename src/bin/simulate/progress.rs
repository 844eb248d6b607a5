//! What a run shows while it runs, on stderr: stage lines, a status line every
//! `output.progress_interval_steps` (with the shear state when there is an apparatus), and below
//! them a progress bar when stderr is a terminal.
//!
//! A stage's progress is counted as its limits count it: steps and simulated time since it
//! started, less the relaxations after breakages (`Cursor::paused_steps`, `paused_s`), which
//! pause the stage. The time left is an estimate: the rest of the stage at the rate the stage
//! has progressed per wall-clock second so far, relaxations included.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crushdem::engine::measure;
use crushdem::engine::sink::{EventSink, SinkResult};
use crushdem::engine::stage::{Cursor, Stage, StageOutcome};
use crushdem::engine::world::{EngineError, World};
use crushdem::lab::shear::{describe, measure as measure_shear, ShearBox};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::note;

/// How far `stage` is at `step` and `time_s`, from 0 to 1, by its own clock: the steps and time
/// its limits count (those since it started, less its relaxations so far, as `at` holds them),
/// against the nearer of its limits.
pub fn stage_fraction(stage: &Stage, at: &Cursor, step: u64, time_s: f64) -> f64 {
    let steps = step.saturating_sub(at.step0 + at.paused_steps);
    let elapsed_s = time_s - at.t0_s - at.paused_s;
    let by_steps = stage.max_steps.map_or(0.0, |n| steps as f64 / n.max(1) as f64);
    let by_time = stage.max_time_s.filter(|&t| t > 0.0).map_or(0.0, |t| elapsed_s / t);
    by_steps.max(by_time).clamp(0.0, 1.0)
}

/// The part of a stage that must have passed before its rate says anything: a breakage at a
/// stage's start can hold it for thousands of steps of relaxation, and a rate from the first
/// steps alone is noise.
const MIN_PROGRESS_FOR_ETA: f64 = 0.005;

/// Where the running stage is by its own clock, from the cursor the engine reports between two
/// steps; and how fast it has moved since this process began following it (the stage's start,
/// or the resume).
pub struct StageClock {
    stages: Vec<Stage>,
    /// The cursor of the last report between two steps, and the step it was made at.
    at: Option<(Cursor, u64)>,
    fraction: f64,
    /// When this process began following the stage, and the step and fraction then.
    since: Instant,
    step_since: u64,
    fraction_since: f64,
}

impl StageClock {
    pub fn new(stages: Vec<Stage>) -> Self {
        StageClock { stages, at: None, fraction: 0.0, since: Instant::now(), step_since: 0, fraction_since: 0.0 }
    }

    /// The running stage (none before the first report between two steps).
    pub fn stage(&self) -> Option<&Stage> {
        self.at.and_then(|(c, _)| self.stages.get(c.stage))
    }

    /// The engine is between two steps of a stage at `at`.
    pub fn between_steps(&mut self, w: &World, at: &Cursor) {
        let Some(stage) = self.stages.get(at.stage) else { return };
        let fraction = stage_fraction(stage, at, w.step, w.time_s);
        if self.at.is_none_or(|(c, _)| c.stage != at.stage) {
            (self.since, self.step_since, self.fraction_since) = (Instant::now(), w.step, fraction);
        }
        self.at = Some((*at, w.step));
        self.fraction = fraction;
    }

    /// A step is done. The step that follows a report between steps is the stage's; any more
    /// before the next report relax the packing after a breakage, and the stage stands still.
    pub fn step_done(&mut self, w: &World) {
        if let Some((at, step)) = self.at {
            if w.step == step + 1 {
                if let Some(stage) = self.stages.get(at.stage) {
                    self.fraction = stage_fraction(stage, &at, w.step, w.time_s);
                }
            }
        }
    }

    /// The stage is over: the next report starts another.
    pub fn stage_ended(&mut self) {
        self.at = None;
        self.fraction = 0.0;
    }

    /// How far the stage is, from 0 to 1.
    pub fn fraction(&self) -> f64 {
        self.fraction
    }

    /// Whether the step `w` has just taken is one of a relaxation after a breakage.
    pub fn relaxing(&self, w: &World) -> bool {
        self.at.is_some_and(|(_, step)| w.step > step + 1)
    }

    /// Steps this process has taken in the stage, relaxations included, and the wall time they took.
    pub fn steps_and_wall_s(&self, w: &World) -> (u64, f64) {
        (w.step.saturating_sub(self.step_since), self.since.elapsed().as_secs_f64())
    }

    /// Wall-clock seconds to the stage's limit, when `wall_s` have passed since this process
    /// began following it: the rest of the stage at the rate it has progressed so far, the
    /// relaxations' cost included. None before it has moved `MIN_PROGRESS_FOR_ETA`.
    pub fn seconds_left(&self, wall_s: f64) -> Option<f64> {
        let done = self.fraction - self.fraction_since;
        (done >= MIN_PROGRESS_FOR_ETA).then(|| (1.0 - self.fraction) * wall_s / done)
    }

    /// The estimate for people: `~12 s`, `~4 min`; `≤ ~12 s` where the stage's stop criteria may
    /// end it before its limit; `?` before there is a rate.
    pub fn eta(&self) -> String {
        match self.seconds_left(self.since.elapsed().as_secs_f64()) {
            Some(left) => self.eta_text(left),
            None => "?".into(),
        }
    }

    fn eta_text(&self, left_s: f64) -> String {
        let bound = if self.stage().is_some_and(|s| !s.stop_when.is_empty()) { "≤ " } else { "" };
        format!("{bound}~{}", human_seconds(left_s))
    }
}

/// A wall-clock duration, as precise as an estimate deserves.
fn human_seconds(s: f64) -> String {
    if s < 10.0 {
        format!("{s:.1} s")
    } else if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// The progress bar on a terminal (stderr), hidden elsewhere and with `--quiet`.
pub fn bar(terminal: bool, quiet: bool) -> ProgressBar {
    if !terminal || quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr_with_hz(5));
    b.set_style(
        ProgressStyle::with_template("{spinner} [{bar:16}] {wide_msg}").expect("static template").progress_chars("=> "),
    );
    b
}

/// Stage lines and status lines on stderr, and a progress bar below them when stderr is a terminal.
pub struct Progress {
    pub lines: bool,
    pub bar: ProgressBar,
    pub clock: StageClock,
    /// When the stage started (for the wall time its end line gives).
    pub stage_started: Instant,
    pub sigint: Arc<AtomicBool>,
    pub sigterm: Arc<AtomicBool>,
    /// A status line every this many steps (`output.progress_interval_steps`).
    pub interval_steps: u64,
    /// `--stop-at-step`, and the last step seen.
    pub stop_at: Option<u64>,
    pub step: u64,
    /// The simple-shear apparatus whose state the status lines show.
    pub shear_box: Option<ShearBox>,
}

impl Progress {
    fn say(&self, line: String) {
        if self.lines {
            self.bar.suspend(|| note(&line));
        }
    }

    /// Steps per wall-clock second in this stage so far, relaxations included.
    fn rate(&self, w: &World) -> f64 {
        let (steps, wall_s) = self.clock.steps_and_wall_s(w);
        steps as f64 / wall_s.max(1e-9)
    }

    fn stage_name(&self) -> &str {
        self.clock.stage().map_or("", |s| s.name.as_str())
    }

    /// Where the run is, and the shear state if there is an apparatus.
    fn status_line(&self, w: &World) -> String {
        let relaxing = if self.clock.relaxing(w) { " (relaxing after a breakage)" } else { "" };
        let shear =
            self.shear_box.as_ref().map_or(String::new(), |sb| format!("; {}", describe(&measure_shear(w, sb))));
        format!(
            "  step {} t = {:.4e} s, `{}` {:.1} %{relaxing}, ETA {}, {} particles, Δt = {:.3e} s, {:.3e} particle-steps/s{shear}",
            w.step,
            w.time_s,
            self.stage_name(),
            100.0 * self.clock.fraction(),
            self.clock.eta(),
            w.particles.len(),
            w.dt_s,
            self.rate(w) * w.particles.len() as f64
        )
    }

    fn update_bar(&self, w: &World) {
        let relaxing = if self.clock.relaxing(w) { " relaxing" } else { "" };
        self.bar.set_position((self.clock.fraction() * 1000.0) as u64);
        self.bar.set_message(format!(
            "{:5.1} % ETA {}  {} step {}{relaxing} t={:.3e}s {:.0} steps/s",
            100.0 * self.clock.fraction(),
            self.clock.eta(),
            self.stage_name(),
            w.step,
            w.time_s,
            self.rate(w)
        ));
    }
}

impl EventSink for Progress {
    fn stage_started(&mut self, w: &World, i: usize, s: &Stage) -> SinkResult {
        self.stage_started = Instant::now();
        self.bar.reset();
        self.bar.set_position(0);
        self.bar.set_message(format!("  0.0 % ETA ?  {} step {}", s.name, w.step));
        self.say(format!(
            "stage {i} `{}`: {} particles, Δt = {:.3e} s from {} ({:.2} × the stability limit {:.3e} s set by {})",
            s.name,
            w.particles.len(),
            w.dt_s,
            w.dt_rule,
            w.dt_s / w.limit.dt_s,
            w.limit.dt_s,
            w.limit.mode
        ));
        Ok(())
    }
    fn between_steps(&mut self, w: &World, at: &Cursor) -> SinkResult {
        self.clock.between_steps(w, at);
        Ok(())
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        self.step = w.step;
        self.clock.step_done(w);
        if !self.bar.is_hidden() && w.step.is_multiple_of(128) {
            self.update_bar(w);
        }
        // Where the run is, and the shear state if any: on a terminal above the bar, elsewhere
        // (a log file, a cluster job's output) alone.
        if self.lines && w.step.is_multiple_of(self.interval_steps.max(1)) {
            self.say(self.status_line(w));
        }
        Ok(())
    }
    fn stage_ended(&mut self, w: &World, i: usize, s: &Stage, o: &StageOutcome) -> SinkResult {
        self.clock.stage_ended();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crushdem::engine::stage::{StageActions, StopWhen};

    fn stage(max_steps: Option<u64>, max_time_s: Option<f64>) -> Stage {
        Stage {
            name: "shear".into(),
            max_steps,
            max_time_s,
            stop_when: StopWhen::default(),
            check_interval_steps: 1,
            actions: StageActions::default(),
        }
    }

    /// A stage started at step 100, t = 1 s, that has relaxed 400 steps and 8 ms since.
    const AT: Cursor = Cursor { stage: 0, step0: 100, t0_s: 1.0, paused_steps: 400, paused_s: 0.008 };

    #[test]
    fn a_stage_progresses_by_its_own_clock_not_through_its_relaxations() {
        // 1000 steps and 16 ms since the start, 600 and 8 ms of them the stage's own.
        let (step, time_s) = (1100, 1.016);
        assert!((stage_fraction(&stage(None, Some(0.02)), &AT, step, time_s) - 0.4).abs() < 1e-12);
        assert!((stage_fraction(&stage(Some(1000), None), &AT, step, time_s) - 0.6).abs() < 1e-12);
        // The nearer limit counts.
        assert!((stage_fraction(&stage(Some(1000), Some(0.02)), &AT, step, time_s) - 0.6).abs() < 1e-12);
        assert!((stage_fraction(&stage(Some(5000), Some(0.01)), &AT, step, time_s) - 0.8).abs() < 1e-12);
        // Never past either end.
        assert_eq!(stage_fraction(&stage(Some(500), None), &AT, step, time_s), 1.0);
        assert_eq!(stage_fraction(&stage(Some(500), None), &AT, 100, 1.0), 0.0);
        assert_eq!(stage_fraction(&stage(None, None), &AT, step, time_s), 0.0);
    }

    #[test]
    fn the_time_left_is_the_rest_at_the_rate_so_far_relaxations_included() {
        let mut clock = StageClock::new(vec![stage(Some(1000), None)]);
        let mut w = World::new(Vec::new(), 1e-4);
        let mut at = Cursor { stage: 0, step0: 0, t0_s: 0.0, paused_steps: 0, paused_s: 0.0 };
        clock.between_steps(&w, &at);
        assert_eq!(clock.seconds_left(1.0), None, "no rate before any progress");
        // 100 steps of the stage, then 300 of relaxation, in 8 s: the stage's other 900 steps
        // take 72 s at that rate, which counts the relaxations' cost.
        w.step = 100;
        clock.between_steps(&w, &at);
        w.step = 400;
        at.paused_steps = 300;
        clock.between_steps(&w, &at);
        assert!((clock.fraction() - 0.1).abs() < 1e-12);
        assert!((clock.seconds_left(8.0).unwrap() - 72.0).abs() < 1e-9);
        assert_eq!(clock.eta_text(72.0), "~72 s");
        assert_eq!(human_seconds(4.31), "4.3 s");
        assert_eq!(human_seconds(600.0), "10 min");
        assert_eq!(human_seconds(9000.0), "2.5 h");
    }

    /// Records what the clock says between steps and after each step of a real run.
    struct Probe {
        clock: StageClock,
        /// (fraction, relaxing, reported between steps)
        seen: Vec<(f64, bool, bool)>,
        last: Option<Cursor>,
        breakages: usize,
    }

    impl EventSink for Probe {
        fn between_steps(&mut self, w: &World, at: &Cursor) -> SinkResult {
            self.clock.between_steps(w, at);
            self.seen.push((self.clock.fraction(), false, true));
            self.last = Some(*at);
            Ok(())
        }
        fn step_done(&mut self, w: &World) -> SinkResult {
            self.clock.step_done(w);
            self.seen.push((self.clock.fraction(), self.clock.relaxing(w), false));
            Ok(())
        }
        fn breakage(&mut self, _w: &World, _e: &crushdem::engine::events::BreakageEvent) -> SinkResult {
            self.breakages += 1;
            Ok(())
        }
    }

    /// The single-grain crushing (examples/single_grain.toml): one stage of 0.06 s, whose
    /// relaxations after the breakage make the run simulate more than that.
    #[test]
    fn a_crushing_stage_reaches_its_end_when_the_engine_ends_it_and_not_before() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/single_grain.toml");
        let scene = crushdem::io::scene::Scene::from_file(&path, &[]).unwrap();
        let mut w = scene.world.clone();
        let mut probe =
            Probe { clock: StageClock::new(scene.stages.clone()), seen: Vec::new(), last: None, breakages: 0 };
        let outcomes = crushdem::engine::stages::run(&mut w, &scene.stages, &mut probe).unwrap();
        assert_eq!(outcomes.len(), 1);
        let last = probe.last.unwrap();
        assert!(probe.breakages > 0 && last.paused_steps > 0, "the stage relaxed: {last:?}");
        assert!(w.time_s > scene.stages[0].max_time_s.unwrap(), "the relaxations are simulated time");
        assert!(probe.seen.iter().any(|s| s.1), "steps were seen as relaxation");
        // Forward only, and standing still while relaxing.
        for pair in probe.seen.windows(2) {
            assert!(pair[1].0 >= pair[0].0, "{pair:?}");
            if pair[1].1 {
                assert_eq!(pair[1].0, pair[0].0, "a relaxation moved the stage");
            }
        }
        // 100 % is where the engine ended the stage (its last report between steps), not before.
        let between: Vec<f64> = probe.seen.iter().filter(|s| s.2).map(|s| s.0).collect();
        let (end, before) = between.split_last().unwrap();
        assert!(*end > 0.999, "the stage ended at {end}");
        assert!(before.iter().all(|&f| f < 1.0), "100 % before the end: {:?}", &before[before.len() - 5..]);
    }
}
