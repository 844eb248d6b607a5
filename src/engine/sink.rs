//! How the engine reports: a sink trait (rapier's `EventHandler` pattern). The engine
//! calls it; loggers, progress displays and test recorders implement it. The engine never
//! names a file format.

use crate::engine::events::BreakageEvent;
use crate::engine::stage::{Cursor, Stage, StageOutcome};
use crate::engine::world::{EngineError, World};

pub type SinkError = Box<dyn std::error::Error + Send + Sync>;
pub type SinkResult = Result<(), SinkError>;

pub trait EventSink {
    /// Before the first step; `first_stage` is the stage the run starts with (the run-start
    /// samples belong to it).
    fn run_started(&mut self, _world: &World, _first_stage: Option<&Stage>) -> SinkResult {
        Ok(())
    }
    fn stage_started(&mut self, _world: &World, _index: usize, _stage: &Stage) -> SinkResult {
        Ok(())
    }
    /// After every step; the sink decides what it wants at which interval.
    fn step_done(&mut self, _world: &World) -> SinkResult {
        Ok(())
    }
    /// Between two steps of a stage, where `world` and `at` are everything a run needs to go
    /// on exactly as it would have (a checkpoint may be taken here).
    fn between_steps(&mut self, _world: &World, _at: &Cursor) -> SinkResult {
        Ok(())
    }
    fn stage_ended(&mut self, _world: &World, _index: usize, _stage: &Stage, _outcome: &StageOutcome) -> SinkResult {
        Ok(())
    }
    /// A particle broke (after the replacement, so `world` holds the fragments).
    fn breakage(&mut self, _world: &World, _event: &BreakageEvent) -> SinkResult {
        Ok(())
    }
    /// Something the user should know that does not stop the run (a relaxation cut by its cap).
    fn warning(&mut self, _world: &World, _message: &str) -> SinkResult {
        Ok(())
    }
    /// Always called, also when the run failed, so a logger can finalise its file.
    fn run_ended(&mut self, _world: &World, _result: Result<(), &EngineError>) -> SinkResult {
        Ok(())
    }
    /// Polled after every step: true stops the run cleanly (SIGINT, a time budget).
    fn interrupted(&self) -> bool {
        false
    }
}

/// Discards everything.
pub struct NullSink;
impl EventSink for NullSink {}

/// Fans one event stream out to several sinks, in order.
pub struct Tee<'a>(pub Vec<&'a mut dyn EventSink>);

impl EventSink for Tee<'_> {
    fn run_started(&mut self, w: &World, first: Option<&Stage>) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.run_started(w, first))
    }
    fn stage_started(&mut self, w: &World, i: usize, st: &Stage) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.stage_started(w, i, st))
    }
    fn step_done(&mut self, w: &World) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.step_done(w))
    }
    fn between_steps(&mut self, w: &World, at: &Cursor) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.between_steps(w, at))
    }
    fn stage_ended(&mut self, w: &World, i: usize, st: &Stage, o: &StageOutcome) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.stage_ended(w, i, st, o))
    }
    fn breakage(&mut self, w: &World, e: &BreakageEvent) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.breakage(w, e))
    }
    fn warning(&mut self, w: &World, m: &str) -> SinkResult {
        self.0.iter_mut().try_for_each(|s| s.warning(w, m))
    }
    fn run_ended(&mut self, w: &World, r: Result<(), &EngineError>) -> SinkResult {
        // Every sink gets to finalise, even if one fails; the first error is returned.
        let mut first = Ok(());
        for s in self.0.iter_mut() {
            let res = s.run_ended(w, r);
            if first.is_ok() {
                first = res;
            }
        }
        first
    }
    fn interrupted(&self) -> bool {
        self.0.iter().any(|s| s.interrupted())
    }
}
