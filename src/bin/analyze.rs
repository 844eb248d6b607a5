//! `analyze RUN_DIR_OR_LOG [-o OUT_DIR]` — replay a log into Parquet tables, no re-run.
//! `analyze inspect LOG` — what a log holds, and whether it is complete.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Parser, Subcommand};
use crushdem::log::{META_ENVIRONMENT, META_RUN, META_RUN_END};
use crushdem::replay::{self, Ending};
use crushdem::tables;

#[derive(Parser, Debug)]
#[command(version, about = "Replay crushdem logs into Parquet tables", args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run directory (holding run.mcap or run.h5) or a log file.
    run: Option<PathBuf>,
    /// Output directory for the tables. Default: <run directory>/analysis.
    #[arg(short, long, value_name = "OUT_DIR")]
    out: Option<PathBuf>,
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
    },
}

fn main() {
    match real_main() {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}

fn real_main() -> Result<i32> {
    let args = Args::parse();
    match args.command {
        Some(Command::Inspect { log, scene }) => inspect(&log, scene),
        Some(Command::Figures { runs, out }) => figures(&runs, &out),
        None => {
            let Some(run) = args.run else {
                anyhow::bail!("no run given: `analyze RUN_DIR [-o OUT_DIR]` or `analyze inspect LOG` (see --help)");
            };
            analyze(&run, args.out)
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

fn analyze(run: &Path, out: Option<PathBuf>) -> Result<i32> {
    let out = out.unwrap_or_else(|| run_dir_of(run).join("analysis"));
    let t0 = std::time::Instant::now();
    let rep = tables::write_tables(run, &out)?;
    let wall = t0.elapsed().as_secs_f64();
    for (name, path, rows) in &rep.tables {
        println!("{name:<20} {rows:>10} rows  {}", path.display());
    }
    println!(
        "replayed {:.1} MB of log ({:.1} MB of frames) in {:.2} s",
        rep.bytes_read as f64 / 1e6,
        rep.payload_bytes as f64 / 1e6,
        wall
    );
    let last = match (rep.last_step, rep.last_time_s) {
        (Some(s), Some(t)) => format!("step {s} (t = {t:.6e} s)"),
        _ => "no frames".into(),
    };
    match (&rep.run_end, &rep.ending) {
        (Some(end), Ending::Complete) => {
            println!("log complete; run {}: {}; last frame at {last}", end["status"], end["message"]);
        }
        (_, ending) => {
            eprintln!("warning: log {}; the tables end at {last}", describe(ending));
        }
    }
    if let Some(e) = &rep.error {
        eprintln!("error: {e}");
        return Ok(2);
    }
    Ok(if matches!(rep.ending, Ending::Damaged { .. }) { 2 } else { 0 })
}

fn figures(runs: &[PathBuf], out: &Path) -> Result<i32> {
    use crushdem::analysis::{shear_charts, shear_curves, summarize};
    let mut curves = Vec::new();
    for r in runs {
        let name = run_dir_of(r).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let c = shear_curves(r, &name)?;
        if c.points.is_empty() {
            anyhow::bail!("{}: no shear samples (not a simple-shear run, or it never sheared)", r.display());
        }
        curves.push(c);
    }
    std::fs::create_dir_all(out)?;
    for (stem, chart) in shear_charts(&curves) {
        crushdem::plots::write(&chart, &out.join(stem)).map_err(|e| anyhow::anyhow!(e))?;
    }
    println!(
        "| run | γ | τ/σ_y end | peak τ/σ_y (at γ) | max ε_v (at γ) | ε_v end | B_r end | particles | mean σ_y (kPa) | max I |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for c in &curves {
        let Some(s) = summarize(c) else { continue };
        println!(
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
    println!("figures in {}", out.display());
    Ok(0)
}

fn inspect(log: &Path, show_scene: bool) -> Result<i32> {
    let ins = replay::inspect(log)?;
    println!("log        {} ({:.2} MB)", ins.path.display(), ins.file_bytes as f64 / 1e6);
    println!("state      {}", if ins.is_complete() { "complete".to_string() } else { describe(&ins.ending) });
    if let Some(run) = ins.metadata.get(META_RUN) {
        let g = |k: &str| run.get(k).map(String::as_str).unwrap_or("?");
        println!("run        {}  scene `{}` ({})  seed {}", g("run_id"), g("scene_name"), g("scene_file"), g("seed"));
        println!(
            "writer     crushdem {} (git {}), schema {}, features [{}]",
            g("crate_version"),
            g("git_revision"),
            g("schema_version"),
            g("features")
        );
        println!("scene hash {}", g("scene_sha256"));
        println!("log_time   {}", g("log_time"));
        if show_scene {
            println!("--- scene ---\n{}\n--- end of scene ---", g("scene_toml"));
        }
    } else {
        println!("run        (no run metadata record)");
    }
    if let Some(env) = ins.metadata.get(META_ENVIRONMENT) {
        println!("threads    {}", env.get("threads").map(String::as_str).unwrap_or("?"));
    }
    match ins.metadata.get(META_RUN_END) {
        Some(end) => println!(
            "run end    {} at step {}: {}",
            end.get("status").map(String::as_str).unwrap_or("?"),
            end.get("final_step").map(String::as_str).unwrap_or("?"),
            end.get("message").map(String::as_str).unwrap_or("")
        ),
        None => println!("run end    (missing: the run did not finish writing)"),
    }
    if let (Some((s0, s1)), Some((t0, t1))) = (ins.steps(), ins.times_s()) {
        println!("covers     steps {s0}–{s1}, t = {t0:.6e}–{t1:.6e} s");
    }
    println!(
        "{:<20} {:>9} {:>12} {:>12} {:>14} {:>14}",
        "channel", "messages", "first step", "last step", "first t (s)", "last t (s)"
    );
    for (topic, c) in &ins.channels {
        println!(
            "{:<20} {:>9} {:>12} {:>12} {:>14.6e} {:>14.6e}",
            topic, c.messages, c.first_step, c.last_step, c.first_time_s, c.last_time_s
        );
    }
    if let Some(e) = &ins.error {
        eprintln!("error: {e}");
        return Ok(2);
    }
    Ok(if ins.is_complete() { 0 } else { 3 })
}
