//! What logging costs and how fast `analyze` replays.
//!
//! - `log_cost/{none,every_100}/N`: 100 steps of a dense packing without a log, and with
//!   particle + contact frames and the macro series every 100 steps written to MCAP.
//! - `replay/{read,tables,analysis}`: streaming a log of 20 000-disc frames, alone, into Parquet,
//!   and through every analysis product, as bytes of uncompressed frame data per second.

mod common;

use std::time::Duration;

use common::packing;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use crushdem::engine::sink::{EventSink, NullSink};
use crushdem::io::format::{ChannelSettings, LogSettings};
use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};

fn settings(every: u64) -> LogSettings {
    let ch = Some(ChannelSettings { interval_steps: every, at_stage_end: true });
    LogSettings { particles: ch, contacts: ch, walls: ch, macro_series: ch, ..LogSettings::default() }
}

fn info() -> RunInfo {
    RunInfo {
        scene_name: "bench".into(),
        scene_file: "-".into(),
        scene_toml: String::new(),
        overrides: vec![],
        seed: 0,
        threads: 0,
        specimen_source: None,
        state_source: None,
    }
}

fn logger(path: &std::path::Path, every: u64) -> Logger {
    let s = settings(every);
    let b: Vec<Box<dyn Backend>> = vec![Box::new(McapLog::create(path, &s).expect("log"))];
    Logger::new(b, s, info())
}

fn log_cost(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("crushdem-bench-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("log_cost");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    for n in [2_000usize, 20_000] {
        let mut w = packing(n);
        g.throughput(Throughput::Elements(100 * n as u64));
        g.bench_with_input(BenchmarkId::new("none", n), &n, |b, _| {
            b.iter(|| {
                for _ in 0..100 {
                    crushdem::engine::stepper::step(&mut w).unwrap();
                    NullSink.step_done(&w).unwrap();
                }
            })
        });
        let path = dir.join(format!("cost-{n}.mcap"));
        let mut log = logger(&path, 100);
        log.run_started(&w, None).unwrap();
        g.bench_with_input(BenchmarkId::new("every_100", n), &n, |b, _| {
            b.iter(|| {
                for _ in 0..100 {
                    crushdem::engine::stepper::step(&mut w).unwrap();
                    log.step_done(&w).unwrap();
                }
            })
        });
        log.run_ended(&w, Ok(())).unwrap();
        let _ = std::fs::remove_file(&path);
    }
    g.finish();
}

/// The pieces of one logged frame set, to see where the logging time goes.
fn frame_parts(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("crushdem-bench-parts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let w = packing(20_000);
    let mut g = c.benchmark_group("frame_parts");
    g.sample_size(20);
    g.bench_function("particles_batch", |b| b.iter(|| crushdem::io::format::frames::particles_batch(&w).unwrap()));
    g.bench_function("contacts_batch", |b| b.iter(|| crushdem::io::format::frames::contacts_batch(&w).unwrap()));
    g.bench_function("macro_sample", |b| b.iter(|| crushdem::io::format::frames::macro_sample(&w, None, 0, "s")));
    let batch = crushdem::io::format::frames::particles_batch(&w).unwrap();
    g.bench_function("ipc_encode_particles", |b| {
        b.iter(|| {
            let mut buf = Vec::new();
            let mut sw = arrow_ipc::writer::StreamWriter::try_new(&mut buf, &batch.schema()).unwrap();
            sw.write(&batch).unwrap();
            sw.finish().unwrap();
            drop(sw);
            buf.len()
        })
    });
    let mut mc = McapLog::create(&dir.join("parts.mcap"), &settings(1)).unwrap();
    g.bench_function("mcap_write_particles", |b| {
        b.iter(|| {
            mc.batch(crushdem::io::format::Channel::Particles, 0.0, &batch).unwrap();
            mc.flush().unwrap();
        })
    });
    g.finish();
}

fn replay(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("crushdem-bench-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut w = packing(20_000);
    let mut log = logger(&dir.join("run.mcap"), 1);
    log.run_started(&w, None).unwrap();
    for _ in 0..30 {
        crushdem::engine::stepper::step(&mut w).unwrap();
        log.step_done(&w).unwrap();
    }
    log.run_ended(&w, Ok(())).unwrap();
    let rep = crushdem::io::tables::write_tables(&dir, &dir.join("analysis")).unwrap();
    eprintln!(
        "replay log: {:.1} MB on disk, {:.1} MB of frames",
        rep.bytes_read as f64 / 1e6,
        rep.payload_bytes as f64 / 1e6
    );
    let mut g = c.benchmark_group("replay");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.throughput(Throughput::Bytes(rep.payload_bytes));
    g.bench_function("read", |b| {
        b.iter(|| {
            let mut n = 0;
            for e in crushdem::io::replay::open(&dir).unwrap() {
                e.unwrap();
                n += 1;
            }
            n
        })
    });
    g.bench_function("tables", |b| b.iter(|| crushdem::io::tables::write_tables(&dir, &dir.join("analysis")).unwrap()));
    // Every analysis table of the same 31 frames of 20 000 discs (PSD, Hardin, A_f, fabric,
    // chains, rose, pictures kept): the per-frame analysis against the plain replay above.
    let opts = crushdem::analysis::pass::Options::default();
    g.bench_function("analysis", |b| {
        b.iter(|| crushdem::analysis::pass::analyze(&dir, Some(&dir.join("analysis")), &opts).unwrap())
    });
    g.finish();
}

criterion_group!(benches, log_cost, frame_parts, replay);
criterion_main!(benches);
