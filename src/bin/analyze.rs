//! `analyze RUN_DIR_OR_LOG [-o OUT_DIR] [--plots]` — replay a log into Parquet tables (its
//! channels, then the analysis products per frame), no re-run.
//! `analyze figures RUN...` — the study's figures, several runs overlaid.
//! `analyze events RUN (--event K | --particle ID)` — one breakage replayed.
//! `analyze export-vtk RUN` — ParaView series of the discs and contacts.
//! `analyze inspect LOG` — what a log holds, and whether it is complete.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Parser, Subcommand};
use crushdem::analysis::pass::{self, rose_picture, Analysis, Kept, Options, RoseFrame};
use crushdem::analysis::{frame_charts, kept_charts, shear_charts, shear_curves, summarize, ShearCurves};
use crushdem::io::format::{META_ENVIRONMENT, META_RUN, META_RUN_END};
use crushdem::io::replay::{self, Ending, ReplayError};
use crushdem::io::tables;

/// Set once a write to stdout failed: the report stops there, the work does not.
static STDOUT_GONE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// `println!` that survives a closed stdout (`analyze RUN | head -1`): the tables are the
/// product, the lines only report them, so a reader that went away must not cost a table.
macro_rules! say {
    ($($arg:tt)*) => { say(format_args!($($arg)*)) };
}

fn say(line: std::fmt::Arguments) {
    use std::io::Write;
    use std::sync::atomic::Ordering;
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(line).and_then(|()| out.write_all(b"\n")) {
        STDOUT_GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("warning: cannot write to stdout ({e}); the report stops here, the work goes on");
        }
    }
}

const EXIT_STATUS: &str = "Exit status: 0 done (a cut log, as a killed run leaves, included); 1 a bad option or \
path, or a --rose-particle id the log never held (said once every table is written); 2 a damaged log (once what \
it holds is written), a file that is no crushdem log, or breakage events that disagree with their contacts; 3 \
`inspect` of a log that is not complete.";

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Replay crushdem logs into Parquet tables",
    args_conflicts_with_subcommands = true,
    after_help = EXIT_STATUS
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run directory (holding run.mcap or run.h5) or a log file.
    run: Option<PathBuf>,
    /// Output directory for the tables. Default: <run directory>/analysis.
    #[arg(short, long, value_name = "OUT_DIR")]
    out: Option<PathBuf>,
    /// Also draw the run's figures (PNG and SVG) under OUT_DIR/figures.
    #[arg(long)]
    plots: bool,
    #[command(flatten)]
    products: Products,
}

/// Choices of the per-frame products.
#[derive(clap::Args, Debug, Clone)]
struct Products {
    /// A_f threshold of a breakage candidate. Default: the run's own, else 0.33.
    #[arg(long, value_name = "A_F")]
    anisotropy_threshold: Option<f64>,
    /// Force chains: the alignment tolerance α of Peters et al. (2005).
    #[arg(long, value_name = "DEG", default_value_t = 45.0)]
    chain_angle_deg: f64,
    /// Particle ids for the contact-force rose (repeat or comma-separate). Default: a
    /// representative large particle. An id that no particles frame of the log holds is an
    /// error (exit 1), reported once every table and figure is written.
    #[arg(long = "rose-particle", value_name = "ID", value_delimiter = ',')]
    rose_particles: Vec<u64>,
    /// Shear strains of the snapshots and roses (the nearest frame to each).
    #[arg(long, value_name = "GAMMA", value_delimiter = ',', default_values_t = [0.0, 0.05, 0.1, 0.2, 0.35])]
    strains: Vec<f64>,
}

impl Products {
    fn options(&self) -> Result<crushdem::analysis::pass::Options> {
        if let Some(a) = self.anisotropy_threshold {
            anyhow::ensure!((0.0..1.0).contains(&a), "--anisotropy-threshold {a}: expected a number in [0, 1)");
        }
        anyhow::ensure!(
            self.chain_angle_deg > 0.0 && self.chain_angle_deg < 90.0,
            "--chain-angle-deg {}: expected an angle in (0, 90)",
            self.chain_angle_deg
        );
        if let Some(g) = self.strains.iter().find(|g| !g.is_finite()) {
            anyhow::bail!("--strains {g}: expected finite shear strains");
        }
        Ok(crushdem::analysis::pass::Options {
            anisotropy_threshold: self.anisotropy_threshold,
            chain_angle_deg: self.chain_angle_deg,
            rose_particles: self.rose_particles.clone(),
            strains: self.strains.clone(),
        })
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Channels, message counts, steps and time covered, metadata, completeness.
    Inspect {
        /// Run directory or log file.
        log: PathBuf,
        /// Also print the scene text stored in the log.
        #[arg(long)]
        scene: bool,
    },
    /// The simple-shear figures of one or more runs overlaid (τ/σ_y, ε_v, B_r, particle count
    /// against γ; mass PSD of the specimen and at the end), as PNG and SVG, and a summary table.
    Figures {
        /// Run directories or log files; each is labelled by its directory name.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output directory for the figures.
        #[arg(short, long, value_name = "OUT_DIR", default_value = "figures")]
        out: PathBuf,
        #[command(flatten)]
        products: Products,
    },
    /// ParaView files: a `.vtp` of the discs and one of the contacts per particles frame, and
    /// the `discs.pvd` / `contacts.pvd` time series. A damaged log exits 2 once the frames before
    /// the damage are written, as `analyze RUN` does; a cut one (a killed run) exits 0.
    ExportVtk {
        /// Run directory or log file.
        run: PathBuf,
        /// Output directory. Default: <run directory>/vtk.
        #[arg(short, long, value_name = "OUT_DIR")]
        out: Option<PathBuf>,
        /// Export every N-th particles frame.
        #[arg(long, value_name = "N", default_value_t = 1)]
        every: usize,
        /// A_f threshold of the `candidate` flag. Default: the run's own, else 0.33.
        #[arg(long, value_name = "A_F")]
        anisotropy_threshold: Option<f64>,
    },
    /// One breakage replayed: the particle's A_f, F_max and σ_t against its strength over the
    /// frames before it broke, and its neighbourhood at the breaking step.
    Events {
        /// Run directory or log file.
        run: PathBuf,
        /// The K-th breakage event of the log (from 0).
        #[arg(long, value_name = "K", conflicts_with = "particle", required_unless_present = "particle")]
        event: Option<u64>,
        /// The breakage of this particle id.
        #[arg(long, value_name = "ID")]
        particle: Option<u64>,
        /// Output directory. Default: <run directory>/analysis/event_<K>.
        #[arg(short, long, value_name = "OUT_DIR")]
        out: Option<PathBuf>,
    },
}

fn main() {
    match real_main() {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(exit_code(&e));
        }
    }
}

/// 2 when the file given is no crushdem log (empty, not MCAP, another tool's), as for a damaged
/// one; 1 for the rest (options, paths, I/O).
fn exit_code(e: &anyhow::Error) -> i32 {
    use crushdem::analysis::event::EventError;
    use crushdem::analysis::vtk::VtkError;
    use crushdem::io::tables::TableError;
    let replay = if let Some(r) = e.downcast_ref::<ReplayError>() {
        Some(r)
    } else if let Some(TableError::Replay(r)) = e.downcast_ref() {
        Some(r)
    } else if let Some(VtkError::Replay(r)) = e.downcast_ref() {
        Some(r)
    } else if let Some(EventError::Replay(r) | EventError::Table(TableError::Replay(r))) = e.downcast_ref() {
        Some(r)
    } else {
        None
    };
    if replay.is_some_and(ReplayError::is_not_a_log) {
        2
    } else {
        1
    }
}

fn real_main() -> Result<i32> {
    let args = Args::parse();
    match args.command {
        Some(Command::Inspect { log, scene }) => inspect(&log, scene),
        Some(Command::Figures { runs, out, products }) => figures(&runs, &out, &products.options()?),
        Some(Command::Events { run, event, particle, out }) => events(&run, event, particle, out),
        Some(Command::ExportVtk { run, out, every, anisotropy_threshold }) => {
            export_vtk(&run, out, every, anisotropy_threshold)
        }
        None => {
            let Some(run) = args.run else {
                anyhow::bail!("no run given: `analyze RUN_DIR [-o OUT_DIR]` or `analyze inspect LOG` (see --help)");
            };
            analyze(&run, args.out, args.plots, &args.products.options()?)
        }
    }
}

fn run_dir_of(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.to_path_buf()
    } else {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    }
}

fn describe(e: &Ending) -> String {
    match e {
        Ending::Complete => "complete".into(),
        Ending::Truncated { at_byte } => format!("truncated at byte {at_byte} (every complete chunk was read)"),
        Ending::Damaged { at_byte, reason } => {
            format!("damaged at byte {at_byte}: {reason} (everything before was read)")
        }
    }
}

/// How a log that is not whole ended, on stderr, in the same words for every subcommand; `ends`
/// is what stops there ("the tables end"). Damage is an error (exit 2); a cut log, what a killed
/// run leaves, only a warning (exit 0).
fn report_ending(ending: &Ending, ends: &str, last: &str) -> i32 {
    let (level, code) = if matches!(ending, Ending::Damaged { .. }) { ("error", 2) } else { ("warning", 0) };
    eprintln!("{level}: log {}; {ends} at {last}", describe(ending));
    code
}

fn frame_at(step: Option<u64>, time_s: Option<f64>) -> String {
    match (step, time_s) {
        (Some(s), Some(t)) => format!("step {s} (t = {t:.6e} s)"),
        _ => "no frames".into(),
    }
}

fn analyze(run: &Path, out: Option<PathBuf>, plots: bool, opts: &Options) -> Result<i32> {
    let out = out.unwrap_or_else(|| run_dir_of(run).join("analysis"));
    let t0 = std::time::Instant::now();
    let rep = tables::write_tables(run, &out)?;
    let wall = t0.elapsed().as_secs_f64();
    for (name, path, rows) in &rep.tables {
        say!("{name:<20} {rows:>10} rows  {}", path.display());
    }
    say!(
        "replayed {:.1} MB of log ({:.1} MB of frames) in {:.2} s",
        rep.bytes_read as f64 / 1e6,
        rep.payload_bytes as f64 / 1e6,
        wall
    );
    let t1 = std::time::Instant::now();
    let a = pass::analyze(run, Some(&out), opts)?;
    for (name, path, rows) in &a.tables {
        say!("{name:<20} {rows:>10} rows  {}", path.display());
    }
    say!(
        "analysed {} frames in {:.2} s (A_f threshold {}, chains α = {}°, rose of particle {:?})",
        a.rows.len(),
        t1.elapsed().as_secs_f64(),
        a.anisotropy_threshold,
        opts.chain_angle_deg,
        a.rose_particles
    );
    if a.events_checked > 0 {
        say!(
            "breakage check: {} of {} events' A_f and F_max recomputed from their contacts agree with the engine's",
            a.events_checked - a.events_inconsistent,
            a.events_checked
        );
    }
    // Said last, once every table and figure is written.
    let roses = missing_roses(&a, run);
    if a.events_inconsistent > 0 {
        eprintln!(
            "error: {} breakage events disagree with their own contact lists (see breakage_check)",
            a.events_inconsistent
        );
        return Ok(with_roses(2, roses));
    }
    let analysis_error = a.error.clone();
    if plots {
        let name = run_dir_of(run).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let curves = crushdem::analysis::shear_curves(run, &name)?;
        let dir = out.join("figures");
        let n = draw(&dir, &[(name, curves, a)])?;
        say!("{n} figures in {}", dir.display());
    }
    let last = frame_at(rep.last_step, rep.last_time_s);
    let code = match (&rep.run_end, &rep.ending) {
        (Some(end), Ending::Complete) => {
            say!("log complete; run {}: {}; last frame at {last}", end["status"], end["message"]);
            0
        }
        (_, ending) => report_ending(ending, "the tables end", &last),
    };
    if let Some(e) = &rep.error {
        eprintln!("error: {e}");
        return Ok(with_roses(2, roses));
    }
    if let Some(e) = analysis_error {
        eprintln!("error: the analysis stopped early: {e} (its tables hold every frame before that)");
        return Ok(with_roses(2, roses));
    }
    Ok(with_roses(code, roses))
}

/// The `--rose-particle` ids no particles frame of `log` held, as an error line; `None` if all
/// were found. Checked after the pass: a fragment's id first appears when its parent breaks.
fn missing_roses(a: &Analysis, log: &Path) -> Option<String> {
    let mut ids = a.rose_particles_missing.clone();
    let mut once = std::collections::BTreeSet::new();
    ids.retain(|id| once.insert(*id));
    if ids.is_empty() {
        return None;
    }
    let list = ids.iter().map(u64::to_string).collect::<Vec<_>>().join(",");
    let (which, them) =
        if ids.len() == 1 { ("no particle with this id", "it") } else { ("no particles with these ids", "them") };
    let whole = a.ending == Ending::Complete;
    let held = match (a.id_range, whole) {
        (Some((lo, hi)), true) => format!("its particles frames hold ids {lo}–{hi}"),
        (Some((lo, hi)), false) => format!("the particles frames read before the log ended hold ids {lo}–{hi}"),
        (None, true) => "it has no particles frame".into(),
        (None, false) => "no particles frame was read before the log ended".into(),
    };
    let file = replay::find_log(log).unwrap_or_else(|_| log.to_path_buf());
    Some(format!(
        "--rose-particle {list}: {which} in {} ({held}); every table was written, the rose leaves {them} out",
        file.display()
    ))
}

/// The exit status once the missing rose ids (if any) are reported: at least 1.
fn with_roses(code: i32, roses: Option<String>) -> i32 {
    match roses {
        Some(m) => {
            eprintln!("error: {m}");
            code.max(1)
        }
        None => code,
    }
}

/// Every figure of the runs into `dir`: the shear curves and per-frame charts overlaid, and each
/// run's snapshots and roses. Returns how many figures.
fn draw(dir: &Path, runs: &[(String, ShearCurves, Analysis)]) -> Result<usize> {
    use crushdem::analysis::plots::{write, write_picture};
    std::fs::create_dir_all(dir)?;
    let fail = |e: String| anyhow::anyhow!(e);
    let mut n = 0;
    let curves: Vec<ShearCurves> = runs.iter().map(|r| r.1.clone()).filter(|c| !c.points.is_empty()).collect();
    if !curves.is_empty() {
        for (stem, chart) in shear_charts(&curves) {
            write(&chart, &dir.join(stem)).map_err(fail)?;
            n += 1;
        }
    }
    let named: Vec<(&str, &Analysis)> = runs.iter().map(|r| (r.0.as_str(), &r.2)).collect();
    for (stem, chart) in frame_charts(&named) {
        write(&chart, &dir.join(stem)).map_err(fail)?;
        n += 1;
    }
    let prefix = |name: &str| if runs.len() > 1 { format!("{name}_") } else { String::new() };
    for (name, _, a) in runs {
        for (stem, chart) in kept_charts(name, a) {
            write(&chart, &dir.join(format!("{}{stem}", prefix(name)))).map_err(fail)?;
            n += 1;
        }
        for k in &a.snapshots {
            let tag = match k.shear_strain {
                // No dot in a stem: `with_extension` would cut at it.
                Some(g) => format!("gamma_{g:.3}").replace('.', "p"),
                None => format!("step_{}", k.step),
            };
            let mut pic = k.picture.clone();
            pic.title = format!("{name}, {}", pic.title);
            write_picture(&pic, &dir.join(format!("{}snapshot_{tag}", prefix(name)))).map_err(fail)?;
            n += 1;
        }
        for &id in &a.rose_particles {
            let frames: Vec<&RoseFrame> = a.roses.iter().filter(|r| r.particle_id == id).collect();
            let chosen = pick_rose_frames(&frames, &a.snapshots);
            if !chosen.is_empty() {
                let mut pic = rose_picture(id, &chosen);
                pic.title = format!("{name}: {}", pic.title);
                write_picture(&pic, &dir.join(format!("{}rose_{id}", prefix(name)))).map_err(fail)?;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// The rose frames at the snapshots' steps (the chosen strains), else the first and last.
fn pick_rose_frames<'a>(frames: &[&'a RoseFrame], kept: &[Kept]) -> Vec<&'a RoseFrame> {
    let at: Vec<&RoseFrame> = frames.iter().copied().filter(|f| kept.iter().any(|k| k.step == f.step)).collect();
    if !at.is_empty() {
        return at;
    }
    let mut v: Vec<&RoseFrame> = frames.first().into_iter().copied().collect();
    if let Some(l) = frames.last().filter(|l| frames.len() > 1 && l.step != v[0].step) {
        v.push(l);
    }
    v
}

fn export_vtk(run: &Path, out: Option<PathBuf>, every: usize, threshold: Option<f64>) -> Result<i32> {
    anyhow::ensure!(every >= 1, "--every {every}: expected a positive number of frames");
    if let Some(a) = threshold {
        anyhow::ensure!((0.0..1.0).contains(&a), "--anisotropy-threshold {a}: expected a number in [0, 1)");
    }
    let out = out.unwrap_or_else(|| run_dir_of(run).join("vtk"));
    let e = crushdem::analysis::vtk::export(run, &out, every, threshold)?;
    let with_contacts = e.frames.iter().filter(|f| f.3.is_some()).count();
    say!(
        "{} frames ({} with contacts) in {}: open discs.pvd{} in ParaView",
        e.frames.len(),
        with_contacts,
        out.display(),
        if with_contacts > 0 { " and contacts.pvd" } else { "" }
    );
    let last = e.frames.last();
    let last = frame_at(last.map(|f| f.0), last.map(|f| f.1));
    let code = match e.ending {
        Ending::Complete => 0,
        ref ending => report_ending(ending, "the series ends", &last),
    };
    if let Some(err) = &e.error {
        eprintln!("error: {err}");
        return Ok(2);
    }
    Ok(code)
}

fn events(run: &Path, event: Option<u64>, particle: Option<u64>, out: Option<PathBuf>) -> Result<i32> {
    use crushdem::analysis::event::{replay_event, Which};
    let which = match (event, particle) {
        (Some(k), _) => Which::Event(k),
        (None, Some(id)) => Which::Particle(id),
        (None, None) => anyhow::bail!("give --event K or --particle ID"),
    };
    let probe = replay_event(run, which, None)?;
    let out = out.unwrap_or_else(|| run_dir_of(run).join("analysis").join(format!("event_{}", probe.index)));
    let r = replay_event(run, which, Some(&out))?;
    let e = &r.event;
    say!(
        "event {}: particle {} (generation {}, r = {:.3} mm) broke at step {} (t = {:.6e} s) into {} fragments",
        r.index,
        e.parent_id,
        e.parent_generation,
        e.parent_radius_m * 1e3,
        e.step,
        e.sim_time_s,
        e.fragments.len()
    );
    say!(
        "  F_max = {:.4e} N, σ_t = {:.4e} Pa against σ_max(r) = {:.4e} Pa, A_f = {:.4}, {} contacts",
        e.f_max_n,
        e.tensile_stress_pa,
        e.strength_pa,
        e.anisotropy,
        e.contacts.len()
    );
    say!("{:>12} {:>10} {:>5} {:>8} {:>12} {:>10}", "step", "γ", "n_c", "A_f", "F_max (N)", "σ_t/σ_max");
    for h in &r.history {
        say!(
            "{:>12} {:>10} {:>5} {:>8.4} {:>12.4e} {:>10.4}{}",
            h.step,
            h.shear_strain.map(|g| format!("{g:.4}")).unwrap_or_else(|| "-".into()),
            h.contact_count,
            h.anisotropy,
            h.f_max_n,
            h.tensile_stress_pa / e.strength_pa,
            if h.at_break { "  ← breaking state (event record)" } else { "" }
        );
    }
    match r.neighbourhood_step {
        Some(s) => say!("neighbourhood from the particles frame at step {s}; written to {}", out.display()),
        None => say!("no particles frame holds the particle before it broke; written to {}", out.display()),
    }
    Ok(0)
}

fn figures(runs: &[PathBuf], out: &Path, opts: &Options) -> Result<i32> {
    let mut all = Vec::new();
    for r in runs {
        let name = run_dir_of(r).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let c = shear_curves(r, &name)?;
        if c.points.is_empty() {
            anyhow::bail!("{}: no shear samples (not a simple-shear run, or it never sheared)", r.display());
        }
        let a = pass::analyze(r, None, opts)?;
        all.push((name, c, a));
    }
    let roses: Vec<String> = runs.iter().zip(&all).filter_map(|(r, (_, _, a))| missing_roses(a, r)).collect();
    let n = draw(out, &all)?;
    let curves: Vec<&ShearCurves> = all.iter().map(|r| &r.1).collect();
    say!(
        "| run | γ | τ/σ_y end | peak τ/σ_y (at γ) | max ε_v (at γ) | ε_v end | B_r end | particles | mean σ_y (kPa) | max I |"
    );
    say!("|---|---|---|---|---|---|---|---|---|---|");
    for c in curves {
        let Some(s) = summarize(c) else { continue };
        say!(
            "| {}{} | {:.4} | {:.3} | {:.3} ({:.3}) | {:.4} ({:.3}) | {:.4} | {:.4} | {} → {} | {:.1} | {:.2e} |",
            c.name,
            if c.complete { "" } else { " (log incomplete)" },
            s.gamma_end,
            s.ratio_end,
            s.ratio_peak,
            s.gamma_at_peak,
            s.contraction_max,
            s.gamma_at_contraction_max,
            s.volumetric_end,
            s.breakage_end,
            s.particles_start,
            s.particles_end,
            s.mean_vertical_stress_pa / 1e3,
            s.max_inertial_number
        );
    }
    say!("{n} figures in {}", out.display());
    let mut code = 0;
    for m in roses {
        code = with_roses(code, Some(m));
    }
    Ok(code)
}

fn inspect(log: &Path, show_scene: bool) -> Result<i32> {
    let ins = replay::inspect(log)?;
    say!("log        {} ({:.2} MB)", ins.path.display(), ins.file_bytes as f64 / 1e6);
    say!("state      {}", if ins.is_complete() { "complete".to_string() } else { describe(&ins.ending) });
    if let Some(run) = ins.metadata.get(META_RUN) {
        let g = |k: &str| run.get(k).map(String::as_str).unwrap_or("?");
        say!("run        {}  scene `{}` ({})  seed {}", g("run_id"), g("scene_name"), g("scene_file"), g("seed"));
        say!(
            "writer     crushdem {} (git {}), schema {}, features [{}]",
            g("crate_version"),
            g("git_revision"),
            g("schema_version"),
            g("features")
        );
        say!("scene hash {}", g("scene_sha256"));
        say!("log_time   {}", g("log_time"));
        if show_scene {
            say!("--- scene ---\n{}\n--- end of scene ---", g("scene_toml"));
        }
    } else {
        say!("run        (no run metadata record)");
    }
    if let Some(env) = ins.metadata.get(META_ENVIRONMENT) {
        say!("threads    {}", env.get("threads").map(String::as_str).unwrap_or("?"));
    }
    match ins.metadata.get(META_RUN_END) {
        Some(end) => say!(
            "run end    {} at step {}: {}",
            end.get("status").map(String::as_str).unwrap_or("?"),
            end.get("final_step").map(String::as_str).unwrap_or("?"),
            end.get("message").map(String::as_str).unwrap_or("")
        ),
        None => say!("run end    (missing: the run did not finish writing)"),
    }
    if let (Some((s0, s1)), Some((t0, t1))) = (ins.steps(), ins.times_s()) {
        say!("covers     steps {s0}–{s1}, t = {t0:.6e}–{t1:.6e} s");
    }
    say!(
        "{:<20} {:>9} {:>12} {:>12} {:>14} {:>14}",
        "channel",
        "messages",
        "first step",
        "last step",
        "first t (s)",
        "last t (s)"
    );
    for (topic, c) in &ins.channels {
        say!(
            "{:<20} {:>9} {:>12} {:>12} {:>14.6e} {:>14.6e}",
            topic,
            c.messages,
            c.first_step,
            c.last_step,
            c.first_time_s,
            c.last_time_s
        );
    }
    if let Some(e) = &ins.error {
        eprintln!("error: {e}");
        return Ok(2);
    }
    Ok(if ins.is_complete() { 0 } else { 3 })
}
