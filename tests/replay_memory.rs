//! Replay memory is bounded by about a chunk or a frame, not by the log: a log of many large
//! frames is replayed into Parquet while a counting allocator records the peak heap.

mod common;

#[path = "common/counting.rs"]
mod counting;

use std::sync::atomic::Ordering;

use counting::{NOW, PEAK};

use crushdem::engine::math::Vec2;
use crushdem::engine::particles::NewParticle;
use crushdem::engine::sink::EventSink;
use crushdem::io::format::LogSettings;
use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};

#[test]
fn replay_memory_is_bounded_by_a_frame_not_the_log() {
    let dir = common::scratch("memory");
    // 40 000 particles on a lattice; 60 frames of particles ≈ 5 MB each uncompressed.
    let mut w = common::world(common::law(
        1e6,
        0.0,
        crushdem::engine::contact::Damping::Constant { normal_n_s_m: 0.0, tangential_n_s_m: 0.0 },
        0.0,
        false,
    ));
    for k in 0..40_000 {
        let (i, j) = (k % 200, k / 200);
        w.add_particle(NewParticle::at(Vec2::new(0.01 * i as f64, 0.01 * j as f64), 0.004 + 1e-6 * (k % 100) as f64));
    }
    w.refresh_time_step().unwrap();
    crushdem::engine::stepper::ensure_forces(&mut w).unwrap();
    let settings = LogSettings {
        particles: Some(crushdem::io::format::ChannelSettings { interval_steps: 1, at_stage_end: true }),
        ..LogSettings::default()
    };
    let info = RunInfo {
        scene_name: "memory".into(),
        scene_file: "-".into(),
        scene_toml: String::new(),
        overrides: vec![],
        seed: 0,
        threads: 1,
        specimen_source: None,
        state_source: None,
    };
    let backends: Vec<Box<dyn Backend>> = vec![Box::new(McapLog::create(&dir.join("run.mcap"), &settings).unwrap())];
    let mut log = Logger::new(backends, settings, info);
    log.run_started(&w, None).unwrap();
    for _ in 0..60 {
        w.step += 1;
        w.time_s += 1e-6;
        w.particles.x[0].x += 1e-9;
        log.step_done(&w).unwrap();
    }
    log.run_ended(&w, Ok(())).unwrap();
    drop(log);
    drop(w);

    let base = NOW.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let rep = crushdem::io::tables::write_tables(&dir, &dir.join("analysis")).unwrap();
    let peak = PEAK.load(Ordering::Relaxed) - base;
    let frame = rep.payload_bytes / 61;
    eprintln!("payload {} MB, frame {} MB, replay peak {} MB", rep.payload_bytes >> 20, frame >> 20, peak >> 20);
    assert_eq!(rep.tables.iter().find(|t| t.0 == "particles").unwrap().2, 61 * 40_000);
    assert!(rep.payload_bytes > 250 << 20, "the log must be much larger than the bound");
    // A frame in each of its three forms (compressed chunk, IPC bytes, decoded batch) plus
    // the Parquet writer's open row group (131 072 rows of 16 columns): a fixed bound, a small
    // fraction of the log.
    assert!(peak < 12 * frame as usize, "peak {peak} B for frames of {frame} B");
    assert!(peak < rep.payload_bytes as usize / 5);

    // The analysis pass over the same log (tables, pictures of the first and last frame and
    // of the current one, per-frame summaries): bounded by a few frames too.
    let base = NOW.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let opts = crushdem::analysis::pass::Options::default();
    let a = crushdem::analysis::pass::analyze(&dir, Some(&dir.join("analysis")), &opts).unwrap();
    let peak = PEAK.load(Ordering::Relaxed) - base;
    eprintln!("analysis peak {} MB", peak >> 20);
    assert_eq!(a.rows.len(), 61);
    assert_eq!(a.snapshots.len(), 2);
    assert!(peak < 20 * frame as usize, "peak {peak} B for frames of {frame} B");
    assert!(peak < rep.payload_bytes as usize / 3);
}
