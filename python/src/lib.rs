//! crushdem from Python: the library, not the CLI. A `Scene` is loaded from a file, TOML text or
//! a dict (with `--set`-style overrides); a `Simulation` runs it stage by stage, logging exactly
//! as `simulate` does when given a run directory (the same MCAP, replayable by `analyze`), and
//! hands its state out as Arrow record batches (pyarrow, through the C data interface: no copy
//! on the way into polars or pandas). Errors raise `SceneError` / `RunError` with the CLI's
//! messages; Ctrl-C stops a run at the next step and finalises its log. The Python package
//! (`python/crushdem`) re-exports this module with docstrings' types in `__init__.pyi`.

use std::path::{Path, PathBuf};

use arrow_pyarrow::ToPyArrow;
use crushdem::engine::sink::{EventSink, NullSink, SinkResult, Tee};
use crushdem::engine::stage::{Cursor, Stage, StageOutcome};
use crushdem::engine::world::{EngineError, World};
use crushdem::io::log::{Logger, McapLog, RunInfo};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

pyo3::create_exception!(
    _native,
    SceneError,
    PyValueError,
    "A scene that does not load: the message names the key, the value and what was expected."
);
pyo3::create_exception!(
    _native,
    RunError,
    PyRuntimeError,
    "A run that stopped on an error (the guard, a failed write); its log is finalised up to there."
);

/// A validated scene, ready to run once.
#[pyclass(unsendable, module = "crushdem")]
struct Scene {
    scene: Option<crushdem::io::scene::Scene>,
    overrides: Vec<String>,
}

fn scene_error(e: impl std::fmt::Display) -> PyErr {
    SceneError::new_err(e.to_string())
}

#[pymethods]
impl Scene {
    /// Reads a scene file; `set` holds `key.path=value` overrides, as `simulate --set` takes.
    #[staticmethod]
    #[pyo3(signature = (path, set = Vec::new()))]
    fn from_file(path: PathBuf, set: Vec<String>) -> PyResult<Scene> {
        let scene = crushdem::io::scene::Scene::from_file(&path, &set).map_err(scene_error)?;
        Ok(Scene { scene: Some(scene), overrides: set })
    }

    /// Parses scene text; relative paths in it (a specimen, a state) start in `base_dir`.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir = None, set = Vec::new(), name = "<python>".to_string()))]
    fn from_toml(text: &str, base_dir: Option<PathBuf>, set: Vec<String>, name: String) -> PyResult<Scene> {
        let scene =
            crushdem::io::scene::Scene::from_str(text, &name, base_dir.as_deref(), &set).map_err(scene_error)?;
        Ok(Scene { scene: Some(scene), overrides: set })
    }

    /// A scene from a dict shaped like the TOML file (tables as dicts, arrays as lists).
    #[staticmethod]
    #[pyo3(signature = (scene, base_dir = None, set = Vec::new()))]
    fn from_dict(scene: &Bound<'_, PyDict>, base_dir: Option<PathBuf>, set: Vec<String>) -> PyResult<Scene> {
        let toml::Value::Table(t) = to_toml(scene.as_any(), "")? else { unreachable!("a dict is a table") };
        let text = toml::to_string(&t).map_err(scene_error)?;
        Scene::from_toml(&text, base_dir, set, "<dict>".into())
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> PyResult<String> {
        Ok(self.get()?.name.clone())
    }

    /// The names of its stages, in order (an apparatus's first).
    #[getter]
    fn stages(&self) -> PyResult<Vec<String>> {
        Ok(stage_names(&self.get()?.stages))
    }

    /// The effective scene text (after the overrides), as the log stores it.
    #[getter]
    fn toml(&self) -> PyResult<String> {
        Ok(self.get()?.toml.clone())
    }

    fn __repr__(&self) -> String {
        match &self.scene {
            Some(s) => format!(
                "Scene({:?}, {} particles, stages {:?})",
                s.name,
                s.world.particles.len(),
                stage_names(&s.stages)
            ),
            None => "Scene(<taken by a Simulation>)".into(),
        }
    }
}

impl Scene {
    fn get(&self) -> PyResult<&crushdem::io::scene::Scene> {
        self.scene.as_ref().ok_or_else(|| SceneError::new_err("this Scene was taken by a Simulation; load it again"))
    }
}

fn stage_names(stages: &[Stage]) -> Vec<String> {
    stages.iter().map(|s| s.name.clone()).collect()
}

/// A Python value as TOML: bool, int, float, str, dict (str keys), list or tuple.
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let at = |what: &str| SceneError::new_err(format!("{}: {what}", if key.is_empty() { "<scene>" } else { key }));
    Ok(if v.is_instance_of::<PyBool>() {
        toml::Value::Boolean(v.extract()?)
    } else if v.is_instance_of::<PyInt>() {
        toml::Value::Integer(v.extract().map_err(|_| at("an integer beyond 64 bits"))?)
    } else if v.is_instance_of::<PyFloat>() {
        toml::Value::Float(v.extract()?)
    } else if v.is_instance_of::<PyString>() {
        toml::Value::String(v.extract()?)
    } else if let Ok(d) = v.downcast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String = k.extract().map_err(|_| at("a dict with str keys"))?;
            let sub = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
            t.insert(k, to_toml(&item, &sub)?);
        }
        toml::Value::Table(t)
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, item) in v.try_iter()?.enumerate() {
            a.push(to_toml(&item?, &format!("{key}[{i}]"))?);
        }
        toml::Value::Array(a)
    } else {
        return Err(at(&format!("a bool, int, float, str, dict or list, not {}", v.get_type().name()?)));
    })
}

/// Ctrl-C between steps: Python's signal handlers run every `every` steps, and a
/// KeyboardInterrupt they raise stops the run (the engine's interrupt, which finalises the log).
struct Signals {
    every: u64,
    error: Option<PyErr>,
    progress: Option<u64>,
    stage: String,
}

impl EventSink for Signals {
    fn stage_started(&mut self, _w: &World, _index: usize, stage: &Stage) -> SinkResult {
        self.stage = stage.name.clone();
        Ok(())
    }
    fn between_steps(&mut self, w: &World, _at: &Cursor) -> SinkResult {
        if self.error.is_none() && w.step.is_multiple_of(self.every) {
            self.error = Python::attach(|py| py.check_signals().err());
        }
        if self.progress.is_some_and(|n| w.step.is_multiple_of(n)) {
            let line = format!(
                "{}: step {}, t = {:.4e} s, Δt {:.3e} s, {} particles\n",
                self.stage,
                w.step,
                w.time_s,
                w.dt_s,
                w.particles.len()
            );
            Python::attach(|py| -> PyResult<()> {
                py.import("sys")?.getattr("stderr")?.call_method1("write", (line,))?;
                Ok(())
            })
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    }
    fn interrupted(&self) -> bool {
        self.error.is_some()
    }
}

/// A scene being run: its world, stages, log and where it is.
#[pyclass(unsendable, module = "crushdem")]
struct Simulation {
    scene: crushdem::io::scene::Scene,
    info: RunInfo,
    logger: Option<Logger>,
    run_dir: Option<PathBuf>,
    signals: Signals,
    next_stage: usize,
    started: bool,
    finished: bool,
    last_stage: Option<(u32, String)>,
}

fn run_error(e: &EngineError) -> PyErr {
    RunError::new_err(e.to_string())
}

#[pymethods]
impl Simulation {
    /// Takes `scene` (a Scene runs once). With `log_dir`, the run is logged there as
    /// `simulate -o log_dir` logs it (`run.mcap`, and `states/` with `output.states`); an
    /// existing log is replaced only with `force`. `progress` writes a line to stderr every
    /// `output.progress_interval_steps`.
    #[new]
    #[pyo3(signature = (scene, log_dir = None, force = false, progress = false))]
    fn new(scene: &mut Scene, log_dir: Option<PathBuf>, force: bool, progress: bool) -> PyResult<Simulation> {
        scene.get()?;
        let s = scene.scene.take().expect("checked");
        let info = RunInfo::of_scene(&s, &scene.overrides);
        let logger = match &log_dir {
            None => None,
            Some(dir) => Some(open_log(dir, &s, info.clone(), force)?),
        };
        let every = s.output.progress_interval_steps;
        Ok(Simulation {
            signals: Signals { every: 100, error: None, progress: progress.then_some(every), stage: String::new() },
            scene: s,
            info,
            logger,
            run_dir: log_dir,
            next_stage: 0,
            started: false,
            finished: false,
            last_stage: None,
        })
    }

    /// Runs the next stage to its end (its limits or criteria, breakage and relaxations
    /// included) and returns its outcome: `{"stage", "reason", "steps", "time_s"}`.
    fn run_stage(&mut self, py: Python<'_>) -> PyResult<Py<PyDict>> {
        let Some(stage) = self.scene.stages.get(self.next_stage).cloned() else {
            return Err(RunError::new_err(format!("every stage has run ({})", self.scene.stages.len())));
        };
        if self.finished {
            return Err(RunError::new_err("this run is finished"));
        }
        let index = self.next_stage;
        let result = self.with_sink(|w, sink| crushdem::engine::stages::run_stage(w, index, &stage, sink));
        match result {
            Ok(o) => {
                self.next_stage += 1;
                self.last_stage = Some((index as u32, stage.name.clone()));
                outcome(py, &stage.name, &o)
            }
            Err(e) => Err(self.fail(e)),
        }
    }

    /// Runs every stage left, then finishes the log; returns their outcomes.
    fn run(&mut self, py: Python<'_>) -> PyResult<Vec<Py<PyDict>>> {
        let mut out = Vec::new();
        while self.next_stage < self.scene.stages.len() {
            out.push(self.run_stage(py)?);
        }
        self.finish()?;
        Ok(out)
    }

    /// Advances the world `n` steps outside any stage: no criteria, breakage check or log (so a
    /// logged Simulation refuses it, and its log stays the one `simulate` writes).
    #[pyo3(signature = (n = 1))]
    fn step(&mut self, n: u64) -> PyResult<()> {
        if self.logger.is_some() {
            return Err(RunError::new_err("step() is not logged: run stages, or make a Simulation without log_dir"));
        }
        self.with_sink(|_, _| Ok(())).map_err(|e| run_error(&e))?;
        let w = &mut self.scene.world;
        for k in 0..n {
            if k % 100 == 0 {
                Python::attach(|py| py.check_signals())?;
            }
            crushdem::engine::stepper::step(w).map_err(|e| run_error(&e))?;
        }
        Ok(())
    }

    /// Ends the run: the log gets its end record and is closed (idempotent; also on `with`'s
    /// exit and when the Simulation is dropped).
    fn finish(&mut self) -> PyResult<()> {
        if self.finished {
            return Ok(());
        }
        // A run never stepped still starts (its log then holds the start), as `simulate` would.
        if let Err(e) = self.with_sink(|_, _| Ok(())) {
            return Err(self.fail(e));
        }
        self.finished = true;
        if let Some(l) = self.logger.as_mut() {
            l.run_ended(&self.scene.world, Ok(())).map_err(|e| RunError::new_err(e.to_string()))?;
        }
        Ok(())
    }

    /// Saves the whole physical state (`particles.state` starts a scene from it).
    fn save_state(&self, path: PathBuf) -> PyResult<()> {
        let w = &self.scene.world;
        let provenance = crushdem::io::state_file::Provenance::of(&self.info, w, self.last_stage.clone());
        crushdem::io::state_file::write(&path, w, self.scene.shear_box.as_ref(), &provenance)
            .map_err(|e| RunError::new_err(e.to_string()))
    }

    /// Saves the specimen a preparation made (a scene with `[specimen]`, once its preparation
    /// stages have run) as `simulate` saves `specimen.parquet`: checked against its
    /// specification first (a RunError says what it missed, and nothing is written).
    fn save_specimen(&self, path: PathBuf) -> PyResult<()> {
        let Some(plan) = &self.scene.specimen else {
            return Err(RunError::new_err("this scene prepares no specimen (it has no [specimen] table)"));
        };
        if self.next_stage < plan.stage_count {
            return Err(RunError::new_err(format!(
                "the preparation has {} stages and {} have run",
                plan.stage_count, self.next_stage
            )));
        }
        let w = &self.scene.world;
        let report = crushdem::lab::specimen::report(w, &plan.spec, &plan.draw, plan.first_box_group);
        report.check(&plan.spec).map_err(RunError::new_err)?;
        let provenance = crushdem::io::specimen_file::provenance(&self.info, w, &plan.spec, &report);
        crushdem::io::specimen_file::write(&path, w, &provenance).map_err(|e| RunError::new_err(e.to_string()))
    }

    /// Every particle now, as a pyarrow.RecordBatch with the `/frame/particles` columns.
    fn particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let b = crushdem::io::format::frames::particles_batch(&self.scene.world)
            .map_err(|e| RunError::new_err(e.to_string()))?;
        b.to_pyarrow(py)
    }

    /// Every active contact now (disc–disc, then disc–wall), the `/frame/contacts` columns.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let b = crushdem::io::format::frames::contacts_batch(&self.scene.world)
            .map_err(|e| RunError::new_err(e.to_string()))?;
        b.to_pyarrow(py)
    }

    /// Every wall group now, the `/frame/walls` columns.
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let b = crushdem::io::format::frames::walls_batch(&self.scene.world)
            .map_err(|e| RunError::new_err(e.to_string()))?;
        b.to_pyarrow(py)
    }

    /// The macro state now, as the `/series/macro` row would hold it (a dict; the shear
    /// columns are None without a shear box).
    fn macro_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (index, name) = self.last_stage.clone().unwrap_or_default();
        let sample =
            crushdem::io::format::frames::macro_sample(&self.scene.world, self.scene.shear_box.as_ref(), index, &name);
        let text = serde_json::to_string(&sample).map_err(|e| RunError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Simulated time (s).
    #[getter]
    fn time_s(&self) -> f64 {
        self.scene.world.time_s
    }
    /// Steps taken.
    #[getter]
    fn step_count(&self) -> u64 {
        self.scene.world.step
    }
    /// The time step (s).
    #[getter]
    fn dt_s(&self) -> f64 {
        self.scene.world.dt_s
    }
    /// The stages' names, and how many have run.
    #[getter]
    fn stages(&self) -> Vec<String> {
        stage_names(&self.scene.stages)
    }
    #[getter]
    fn stages_done(&self) -> usize {
        self.next_stage
    }
    /// The run id (`crushdem.run`'s): the same scene text gives the same id.
    #[getter]
    fn run_id(&self) -> String {
        self.info.run_id()
    }
    /// Where the log goes (None: not logged).
    #[getter]
    fn log_dir(&self) -> Option<PathBuf> {
        self.run_dir.clone()
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_exc))]
    fn __exit__(&mut self, _exc: &Bound<'_, PyTuple>) -> PyResult<bool> {
        self.finish()?;
        Ok(false)
    }
}

impl Simulation {
    /// Runs `f` with the world and the sink (the log and Ctrl-C), the run started first if it
    /// was not (`start_run`: Δt, the forces, the ledger, the log's start).
    fn with_sink<T>(
        &mut self,
        f: impl FnOnce(&mut World, &mut dyn EventSink) -> Result<T, EngineError>,
    ) -> Result<T, EngineError> {
        let mut null = NullSink;
        let log: &mut dyn EventSink = match self.logger.as_mut() {
            Some(l) => l,
            None => &mut null,
        };
        let mut sink = Tee(vec![log, &mut self.signals]);
        let w = &mut self.scene.world;
        if !self.started {
            crushdem::engine::stages::start_run(w, self.scene.stages.first(), &mut sink)?;
            self.started = true;
        }
        f(w, &mut sink)
    }

    /// A run that stopped: the log is finalised with the state where it stopped; Ctrl-C comes
    /// back as the KeyboardInterrupt it was, anything else as a RunError.
    fn fail(&mut self, e: EngineError) -> PyErr {
        self.finished = true;
        if let Some(l) = self.logger.as_mut() {
            let _ = l.run_ended(&self.scene.world, Err(&e));
        }
        match self.signals.error.take() {
            Some(interrupt) => interrupt,
            None => run_error(&e),
        }
    }
}

impl Drop for Simulation {
    fn drop(&mut self) {
        if !self.finished {
            if let Some(l) = self.logger.as_mut() {
                let _ = l.run_ended(&self.scene.world, Ok(()));
            }
        }
    }
}

/// The run directory and its logger, as `simulate -o DIR` makes them.
fn open_log(dir: &Path, s: &crushdem::io::scene::Scene, info: RunInfo, force: bool) -> PyResult<Logger> {
    let io = |e: std::io::Error| RunError::new_err(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(dir).map_err(io)?;
    let path = dir.join("run.mcap");
    if path.exists() && !force {
        return Err(RunError::new_err(format!(
            "{} already holds a log; choose another log_dir or pass force=True to replace it",
            path.display()
        )));
    }
    let settings = s.output.log.clone();
    let mcap = McapLog::create(&path, &settings).map_err(|e| RunError::new_err(e.to_string()))?;
    let mut logger = Logger::new(vec![Box::new(mcap)], settings, info).with_shear_box(s.shear_box.clone());
    if s.output.save_states {
        logger.states_into(dir.join("states"));
    }
    Ok(logger)
}

fn outcome(py: Python<'_>, stage: &str, o: &StageOutcome) -> PyResult<Py<PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stage", stage)?;
    d.set_item("reason", o.reason.as_str())?;
    d.set_item("steps", o.steps)?;
    d.set_item("time_s", o.time_s)?;
    Ok(d.unbind())
}

/// Replays a log (a run directory or its `run.mcap` / `run.h5`) into the Parquet tables and the
/// analysis products, as `analyze RUN` does (into `RUN/analysis` unless `out_dir`); returns
/// `{table name: path}`.
#[pyfunction]
#[pyo3(signature = (run, out_dir = None))]
fn analyze(run: PathBuf, out_dir: Option<PathBuf>) -> PyResult<std::collections::BTreeMap<String, PathBuf>> {
    let dir = if run.is_dir() { run.clone() } else { run.parent().map(Path::to_path_buf).unwrap_or_default() };
    let out = out_dir.unwrap_or_else(|| dir.join("analysis"));
    let err = |e: crushdem::io::tables::TableError| RunError::new_err(e.to_string());
    let rep = crushdem::io::tables::write_tables(&run, &out).map_err(err)?;
    let a = crushdem::analysis::pass::analyze(&run, Some(&out), &Default::default()).map_err(err)?;
    Ok(rep.tables.into_iter().chain(a.tables).map(|(name, path, _)| (name, path)).collect())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<Simulation>()?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
