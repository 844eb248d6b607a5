//! Logs written by a real run and read back: MCAP → replay → Parquet, truncation, damage,
//! determinism across thread counts, the velocity the log reports.

mod common;

use std::collections::BTreeMap;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::Array;
use common::{read_parquet, run_logged, scratch, DEPOSITION};
use crushdem::io::replay::{self, Ending, Entry, Frame, ReplayError};
use crushdem::io::tables::write_tables;

const SHORT: &[&str] = &[
    "stages.0.max_time_s=0.02",
    "output.particles.interval_steps=100",
    "output.contacts.interval_steps=100",
    "output.macro.interval_steps=10",
    "output.walls.interval_steps=10",
];

/// Frames a channel writes over `steps` steps: at the start, every `interval`, at the end.
fn expected_frames(steps: u64, interval: u64) -> u64 {
    1 + steps / interval + u64::from(!steps.is_multiple_of(interval))
}

fn u64s(b: &arrow_array::RecordBatch, c: &str) -> Vec<u64> {
    b.column_by_name(c).unwrap().as_primitive::<UInt64Type>().values().to_vec()
}
fn f64s(b: &arrow_array::RecordBatch, c: &str) -> Vec<f64> {
    b.column_by_name(c).unwrap().as_primitive::<Float64Type>().values().to_vec()
}

#[test]
fn a_run_replays_into_tables_that_match_the_world() {
    let dir = scratch("roundtrip");
    let (scene, r) = run_logged(DEPOSITION, SHORT, &dir, false);
    r.expect("run completes");
    let w = &scene.world;
    let n = w.particles.len() as u64;
    let rep = write_tables(&dir, &dir.join("analysis")).expect("tables");
    assert_eq!(rep.ending, Ending::Complete);
    assert_eq!(rep.run_end.as_ref().unwrap()["status"], "completed");
    assert_eq!(rep.last_step, Some(w.step));

    let p = read_parquet(&dir.join("analysis/particles.parquet"));
    let frames = expected_frames(w.step, 100);
    assert_eq!(p.num_rows() as u64, frames * n);
    // The last frame is the final world, bit for bit.
    let steps = u64s(&p, "step");
    let last: Vec<usize> = (0..p.num_rows()).filter(|&k| steps[k] == w.step).collect();
    assert_eq!(last.len() as u64, n);
    let (ids, xs, rs) = (u64s(&p, "id"), f64s(&p, "x_m"), f64s(&p, "radius_m"));
    for (q, &k) in last.iter().enumerate() {
        assert_eq!(ids[k], w.particles.id[q]);
        assert_eq!(xs[k].to_bits(), w.particles.x[q].x.to_bits());
        assert_eq!(rs[k].to_bits(), w.particles.radius_m[q].to_bits());
    }
    assert_eq!(p.column_by_name("parent_id").unwrap().null_count(), p.num_rows(), "no fragments yet");

    let c = read_parquet(&dir.join("analysis/contacts.parquet"));
    let csteps = u64s(&c, "step");
    let active =
        w.contacts.record.iter().filter(|r| r.active).count() + w.contacts.wrecord.iter().filter(|r| r.active).count();
    assert_eq!(csteps.iter().filter(|&&s| s == w.step).count(), active);
    let is_wall = c.column_by_name("is_wall").unwrap().as_boolean();
    let id_j = c.column_by_name("id_j").unwrap();
    for k in 0..c.num_rows() {
        assert_eq!(is_wall.value(k), id_j.is_null(k), "wall contacts and only they have no id_j");
    }

    let m = read_parquet(&dir.join("analysis/macro.parquet"));
    assert_eq!(m.num_rows() as u64, expected_frames(w.step, 10));
    let s = read_parquet(&dir.join("analysis/stages.parquet"));
    assert_eq!(s.num_rows(), 2);
    assert_eq!(s.column_by_name("event").unwrap().as_string::<i32>().value(1), "ended");
    assert_eq!(s.column_by_name("reason").unwrap().as_string::<i32>().value(1), "max_time");

    let run = read_parquet(&dir.join("analysis/run.parquet"));
    assert_eq!(run.num_rows(), 1);
    assert_eq!(run.column_by_name("scene_toml").unwrap().as_string::<i32>().value(0), scene.toml);
    assert_eq!(run.column_by_name("status").unwrap().as_string::<i32>().value(0), "completed");

    // Every table carries the run's identity as key-value metadata.
    for (name, _, _) in &rep.tables {
        let f = std::fs::File::open(dir.join(format!("analysis/{name}.parquet"))).unwrap();
        let md = parquet::file::reader::SerializedFileReader::new(f).unwrap();
        use parquet::file::reader::FileReader;
        let kv: BTreeMap<String, String> = md
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .unwrap()
            .iter()
            .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
            .collect();
        for key in [
            "crushdem.run_id",
            "crushdem.scene_sha256",
            "crushdem.seed",
            "crushdem.crate_version",
            "crushdem.schema_version",
        ] {
            assert!(kv.get(key).is_some_and(|v| !v.is_empty()), "{name}: {key} missing in {kv:?}");
        }
        assert_eq!(kv["crushdem.seed"], "7");
    }
}

#[test]
fn logged_velocities_are_at_the_logged_time() {
    // Free fall before the first contact: leapfrog's half-step velocity advanced by half a
    // step must give exactly v = g t (constant acceleration is integrated exactly).
    let dir = scratch("velocity");
    let (_, r) =
        run_logged(DEPOSITION, &["stages.0.max_time_s=0.004", "output.particles.interval_steps=20"], &dir, false);
    r.unwrap();
    let mut checked = 0;
    for e in replay::open(&dir).unwrap() {
        if let Entry::Frame { sim_time_s, frame: Frame::Particles(b), .. } = e.unwrap() {
            for (vy, vx) in f64s(&b, "vy_m_s").iter().zip(f64s(&b, "vx_m_s")) {
                assert!(
                    (vy + 9.81 * sim_time_s).abs() <= 1e-12 * (1.0 + 9.81 * sim_time_s),
                    "vy {vy} at t {sim_time_s}"
                );
                assert_eq!(vx, 0.0);
            }
            checked += 1;
        }
    }
    assert!(checked >= 5);
}

/// (topic, log_time, bytes) of every message, in file order.
fn messages(path: &std::path::Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}

#[test]
fn logs_are_bit_identical_for_any_thread_count() {
    // Settled until the candidate pairs span several chunks: on two threads the pair loop is
    // split (counted), so the comparison is of a parallel run with a serial one.
    let args = [
        "particles.lattice.0.nx=30",
        "particles.lattice.0.ny=40",
        "particles.lattice.0.spacing_m=0.0095",
        "stages.0.max_time_s=0.2",
        "output.particles.interval_steps=500",
        "output.contacts.interval_steps=500",
        "output.macro.interval_steps=50",
    ];
    let mut logs = Vec::new();
    for threads in [1, 2] {
        let dir = scratch(&format!("threads{threads}"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (pairs, split) = pool.install(|| {
            let before = crushdem::engine::team::split_runs();
            let (scene, r) = run_logged(DEPOSITION, &args, &dir, false);
            r.unwrap();
            (scene.world.contacts.pair_count(), crushdem::engine::team::split_runs() - before)
        });
        assert!(pairs > crushdem::engine::team::CHUNK, "{pairs} candidate pairs: the loop would not split");
        assert_eq!(split > 0, threads > 1, "{threads} threads: {split} runs split over the team");
        logs.push(messages(&dir.join("run.mcap")));
    }
    assert!(logs[0].len() > 50);
    assert!(logs[0] == logs[1], "messages differ between 1 and 2 threads");
}

#[test]
fn a_truncated_log_yields_every_complete_chunk() {
    let dir = scratch("truncate");
    let mut args = SHORT.to_vec();
    args.push("output.flush_interval_steps=500");
    let (scene, r) = run_logged(DEPOSITION, &args, &dir, false);
    r.unwrap();
    let n = scene.world.particles.len();
    let full = std::fs::read(dir.join("run.mcap")).unwrap();
    write_tables(&dir, &dir.join("analysis")).unwrap();
    let (mut last_steps, mut recovered) = (Vec::new(), Vec::new());
    for frac in [0.1, 0.3, 0.6, 0.9, 0.999] {
        let cut = (full.len() as f64 * frac) as usize;
        let sub = dir.join(format!("cut{cut}"));
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("run.mcap"), &full[..cut]).unwrap();
        let rep = write_tables(&sub, &sub.join("analysis")).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        assert!(matches!(rep.ending, Ending::Truncated { .. }), "cut at {cut}: {:?}", rep.ending);
        // A cut before the first complete chunk leaves no frames (and no table of them).
        let table = sub.join("analysis/particles.parquet");
        let rows = if table.exists() { read_parquet(&table).num_rows() } else { 0 };
        assert_eq!(rows % n, 0, "only whole frames");
        // Exactly the frames of the chunks that lie whole before the cut, as an independent
        // walk of the file's records counts them, and equal to the whole log's first ones.
        let whole_chunk_frames = common::particle_frames_in_whole_chunks(&full, cut);
        assert_eq!(rows / n, whole_chunk_frames, "cut at {cut}: frames recovered vs frames in whole chunks");
        recovered.push(whole_chunk_frames);
        if rows > 0 {
            let got = read_parquet(&table);
            let want = read_parquet(&dir.join("analysis/particles.parquet"));
            assert!(got == want.slice(0, rows), "cut at {cut}: the recovered frames differ from the whole log's");
        }
        // Cut inside the summary, the run's end record may survive; before it, the run is "truncated".
        if rep.run_end.is_none() {
            let run = read_parquet(&sub.join("analysis/run.parquet"));
            assert_eq!(run.column_by_name("status").unwrap().as_string::<i32>().value(0), "truncated");
        }
        let ins = replay::inspect(&sub).unwrap();
        assert!(!ins.is_complete());
        last_steps.push(rep.last_step.unwrap_or(0));
    }
    assert!(last_steps.windows(2).all(|w| w[0] <= w[1]), "{last_steps:?}");
    assert!(*last_steps.last().unwrap() > 0);
    // The cuts fall in different chunks, the later ones after whole chunks of frames.
    assert!(recovered.windows(2).all(|w| w[0] <= w[1]) && recovered[0] < recovered[4], "{recovered:?}");
}

#[test]
fn empty_foreign_and_missing_logs_are_clear_errors() {
    let dir = scratch("foreign");
    std::fs::write(dir.join("empty.mcap"), b"").unwrap();
    std::fs::write(dir.join("text.mcap"), b"step,x\n1,2\n").unwrap();
    assert!(matches!(replay::open(&dir.join("empty.mcap")), Err(ReplayError::Empty { .. })));
    let e = match replay::inspect(&dir.join("text.mcap")) {
        Err(e) => e.to_string(),
        Ok(i) => panic!("read a text file as a log: {i:?}"),
    };
    assert!(e.contains("not an MCAP file"), "{e}");
    let e = replay::open(&dir.join("nothing-here")).err().unwrap().to_string();
    assert!(e.contains("no such file"), "{e}");
    let e = replay::open(&dir).err().unwrap().to_string();
    assert!(e.contains("no run log here"), "{e}");
}

mod damaged {
    use super::*;
    use proptest::prelude::*;
    use std::sync::OnceLock;

    fn small_log() -> &'static Vec<u8> {
        static LOG: OnceLock<Vec<u8>> = OnceLock::new();
        LOG.get_or_init(|| {
            let dir = scratch("damage-src");
            let (_, r) =
                run_logged(DEPOSITION, &["stages.0.max_time_s=0.002", "output.macro.interval_steps=50"], &dir, false);
            r.unwrap();
            std::fs::read(dir.join("run.mcap")).unwrap()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]
        /// Flipped bytes and cuts anywhere: the reader returns frames or an error, never panics.
        #[test]
        fn damaged_logs_never_panic(
            flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..6),
            cut in 0.0f64..1.0,
        ) {
            let mut bytes = small_log().clone();
            for (at, v) in flips {
                let k = ((bytes.len() - 1) as f64 * at) as usize;
                bytes[k] ^= v | 1;
            }
            bytes.truncate(((bytes.len() as f64) * (0.5 + 0.5 * cut)) as usize);
            let dir = scratch(&format!("damage-{}", std::thread::current().name().unwrap_or("t").replace("::", "-")));
            let path = dir.join("run.mcap");
            std::fs::write(&path, &bytes).unwrap();
            if let Ok(reader) = replay::open(&path) {
                for e in reader {
                    if e.is_err() { break; }
                }
            }
            let _ = replay::inspect(&path);
        }
    }
}

#[test]
fn a_corrupt_chunk_stops_the_replay_there_and_says_so() {
    let dir = scratch("corrupt");
    let (_, r) = run_logged(DEPOSITION, SHORT, &dir, false);
    r.unwrap();
    let mut bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x5a;
    }
    let sub = dir.join("bad");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(sub.join("run.mcap"), &bytes).unwrap();
    let rep = write_tables(&sub, &sub.join("analysis")).unwrap();
    match &rep.ending {
        Ending::Damaged { at_byte, reason } => {
            assert!(*at_byte > 0 && !reason.is_empty());
        }
        e => panic!("expected damage, got {e:?}"),
    }
    let p = read_parquet(&sub.join("analysis/particles.parquet"));
    assert!(p.num_rows() > 0, "frames before the damage are kept");
    let run = read_parquet(&sub.join("analysis/run.parquet"));
    assert_eq!(run.column_by_name("status").unwrap().as_string::<i32>().value(0), "damaged");
}

#[cfg(feature = "hdf5")]
#[test]
fn hdf5_and_mcap_replay_into_the_same_tables() {
    let dir = scratch("hdf5");
    let (_, r) = run_logged(DEPOSITION, SHORT, &dir, true);
    r.unwrap();
    let a = write_tables(&dir.join("run.mcap"), &dir.join("from_mcap")).unwrap();
    let b = write_tables(&dir.join("run.h5"), &dir.join("from_h5")).unwrap();
    assert_eq!(b.ending, Ending::Complete);
    assert_eq!(a.tables.len(), b.tables.len());
    for (name, _, rows) in &a.tables {
        let x = read_parquet(&dir.join(format!("from_mcap/{name}.parquet")));
        let y = read_parquet(&dir.join(format!("from_h5/{name}.parquet")));
        assert_eq!(x.num_rows() as u64, *rows);
        // Bitwise equality, NaN included (the macro series starts with an undefined force ratio).
        for (cx, cy) in x.columns().iter().zip(y.columns()) {
            assert_eq!(cx.to_data(), cy.to_data(), "{name}");
        }
    }
}

#[test]
fn every_fuzz_seed_is_read_or_refused_without_a_panic() {
    // The fuzz target's corpus (`fuzz/seeds/`, the inputs `cargo +nightly fuzz run replay` kept
    // for new coverage, the crashers it found among them), replayed as the target does: frames
    // or an error from `open` and its entries, and from `inspect`, never a panic.
    let dir = scratch("fuzz-seeds");
    let seeds = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds");
    let mut paths: Vec<_> = std::fs::read_dir(&seeds).unwrap().map(|e| e.unwrap().path()).collect();
    paths.sort();
    assert!(paths.len() > 100, "{} seeds in {}", paths.len(), seeds.display());
    let (mut opened, mut inspected) = (0, 0);
    for seed in &paths {
        let log = dir.join("run.mcap");
        std::fs::copy(seed, &log).unwrap();
        let outcome = std::panic::catch_unwind(|| {
            let opened = replay::open(&log).map(|reader| reader.take_while(|e| e.is_ok()).count()).is_ok();
            (opened, replay::inspect(&log).is_ok())
        });
        let (o, i) = outcome.unwrap_or_else(|_| panic!("reading the seed {} panicked", seed.display()));
        opened += o as usize;
        inspected += i as usize;
    }
    // The corpus reaches both sides of the reader: logs it reads and logs it refuses.
    assert!(opened > 0 && opened < paths.len(), "{opened} of {} seeds opened", paths.len());
    assert!(inspected > 0, "no seed inspected");
}

#[test]
fn a_lying_string_length_is_damage_not_a_huge_allocation() {
    // Found by the fuzz target: a metadata record whose name claims 4 GiB.
    let dir = scratch("lying-length");
    let (_, r) = run_logged(DEPOSITION, &["stages.0.max_time_s=0.001"], &dir, false);
    r.unwrap();
    let mut bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let name = b"crushdem.run";
    let at = bytes.windows(name.len()).position(|w| w == name).expect("run metadata record");
    bytes[at - 4..at].copy_from_slice(&u32::MAX.to_le_bytes());
    let sub = dir.join("bad");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(sub.join("run.mcap"), &bytes).unwrap();
    let ins = replay::inspect(&sub).unwrap();
    match ins.ending {
        Ending::Damaged { reason, .. } => assert!(reason.contains("metadata record is malformed"), "{reason}"),
        e => panic!("expected damage, got {e:?}"),
    }
}

#[test]
fn a_replay_into_an_old_output_leaves_no_stale_table() {
    let dir = scratch("stale");
    let (_, r) = run_logged(DEPOSITION, SHORT, &dir, false);
    r.unwrap();
    write_tables(&dir, &dir.join("analysis")).unwrap();
    assert!(dir.join("analysis/contacts.parquet").is_file());
    // The same scene without the contact channel, replayed into the same folder.
    let text = DEPOSITION.replace("contacts = { interval_steps = 5000 }", "");
    assert_ne!(text, DEPOSITION);
    let (_, r) = run_logged(&text, &["stages.0.max_time_s=0.002"], &dir, false);
    r.unwrap();
    let rep = write_tables(&dir, &dir.join("analysis")).unwrap();
    assert!(rep.tables.iter().all(|t| t.0 != "contacts"));
    assert!(!dir.join("analysis/contacts.parquet").exists());
}

/// A breakage event sent through the logger comes back from every format as it went in, and
/// flattens into the three breakage tables.
#[test]
fn breakage_events_round_trip_into_their_tables() {
    use crushdem::engine::events::{BreakageEvent, ContactAtBreak, Fragment};
    use crushdem::engine::sink::EventSink;
    use crushdem::io::log::{Backend, Logger, McapLog, RunInfo};
    let dir = scratch("breakage");
    let scene = crushdem::io::scene::Scene::from_str(DEPOSITION, "test.toml", None, &[]).unwrap();
    let mut w = scene.world.clone();
    crushdem::engine::stepper::ensure_forces(&mut w).unwrap();
    #[allow(unused_mut)]
    let mut backends: Vec<Box<dyn Backend>> =
        vec![Box::new(McapLog::create(&dir.join("run.mcap"), &scene.output.log).unwrap())];
    #[cfg(feature = "hdf5")]
    backends
        .push(Box::new(crushdem::io::log::hdf5_log::Hdf5Log::create(&dir.join("run.h5"), &scene.output.log).unwrap()));
    let mut log = Logger::new(backends, scene.output.log.clone(), RunInfo::of_scene(&scene, &[]));
    let event = |k: u64| BreakageEvent {
        step: 10 + k,
        sim_time_s: 1e-3 * k as f64,
        parent_id: 5 + k,
        parent_generation: 0,
        parent_x_m: 0.1,
        parent_y_m: 0.2,
        parent_radius_m: 0.004,
        parent_vx_m_s: f64::NAN, // non-finite survives as NaN
        parent_vy_m_s: 0.0,
        parent_omega_rad_s: 1.5,
        f_max_n: 15.7e3,
        f_max_nx: 0.6,
        f_max_ny: 0.8,
        anisotropy: 0.4,
        tensile_stress_pa: 1.25e6,
        strength_pa: 1.2e6,
        fragments: vec![
            Fragment { id: 900 + 2 * k, radius_m: 0.002, x_m: 0.1, y_m: 0.2 },
            Fragment { id: 901 + 2 * k, radius_m: 0.001, x_m: 0.103, y_m: 0.2 },
        ],
        contacts: vec![ContactAtBreak {
            other_id: None,
            wall_group: Some(0),
            normal_force_n: 15.7e3,
            tangential_force_n: -3.0,
            nx: 0.6,
            ny: 0.8,
        }],
    };
    log.run_started(&w, None).unwrap();
    for k in 0..2 {
        log.breakage(&w, &event(k)).unwrap();
    }
    log.run_ended(&w, Ok(())).unwrap();
    drop(log);

    let mut logs = vec![dir.join("run.mcap")];
    if cfg!(feature = "hdf5") {
        logs.push(dir.join("run.h5"));
    }
    for path in logs {
        let got: Vec<BreakageEvent> = replay::open(&path)
            .unwrap()
            .filter_map(|e| match e.unwrap() {
                Entry::Frame { frame: Frame::Breakage(b), .. } => Some(*b),
                _ => None,
            })
            .collect();
        assert_eq!(got.len(), 2, "{}", path.display());
        for (k, g) in got.iter().enumerate() {
            let (mut g, mut want) = (g.clone(), event(k as u64));
            assert!(g.parent_vx_m_s.is_nan());
            (g.parent_vx_m_s, want.parent_vx_m_s) = (0.0, 0.0);
            assert_eq!(g, want, "{}", path.display());
        }
        let out = dir.join(format!("tables-{}", path.extension().unwrap().to_str().unwrap()));
        write_tables(&path, &out).unwrap();
        let ev = read_parquet(&out.join("breakage_events.parquet"));
        let fr = read_parquet(&out.join("breakage_fragments.parquet"));
        let ct = read_parquet(&out.join("breakage_contacts.parquet"));
        assert_eq!((ev.num_rows(), fr.num_rows(), ct.num_rows()), (2, 4, 2));
        assert_eq!(u64s(&ev, "event"), vec![0, 1]);
        assert_eq!(u64s(&fr, "event"), vec![0, 0, 1, 1]);
        assert_eq!(u64s(&fr, "parent_id"), vec![5, 5, 6, 6]);
        assert_eq!(u64s(&fr, "id"), vec![900, 901, 902, 903]);
        assert_eq!(u64s(&ct, "step"), vec![10, 11]);
        assert_eq!(ct.column_by_name("other_id").unwrap().null_count(), 2);
        assert_eq!(
            ev.column_by_name("fragment_count")
                .unwrap()
                .as_primitive::<arrow_array::types::UInt32Type>()
                .values()
                .to_vec(),
            vec![2, 2]
        );
    }
}

/// The optional Foxglove channel: Foxglove's schema record, one scene per particles frame with a
/// cylinder per disc at its logged position, deterministic across thread counts, skipped by the
/// replay (the tables are those of the same run without it) and by the HDF5 backend.
#[test]
fn the_foxglove_channel_draws_every_particles_frame_and_changes_no_table() {
    let mut with: Vec<String> = SHORT.iter().map(|s| s.to_string()).collect();
    with.push("output.foxglove = { interval_steps = 100 }".into());
    let with: Vec<&str> = with.iter().map(String::as_str).collect();
    let mut logs = Vec::new();
    for threads in [1, 2] {
        let dir = scratch(&format!("foxglove{threads}"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (_, r) = pool.install(|| run_logged(DEPOSITION, &with, &dir, true));
        r.unwrap();
        let msgs = messages(&dir.join("run.mcap"));
        logs.push((dir, msgs));
    }
    assert!(logs[0].1 == logs[1].1, "messages differ between 1 and 2 threads");
    let (dir, msgs) = &logs[0];
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let ch = summary.channels.values().find(|c| c.topic == "/foxglove/scene").expect("the channel");
    let sch = ch.schema.as_ref().unwrap();
    assert_eq!(
        (sch.name.as_str(), sch.encoding.as_str(), ch.message_encoding.as_str()),
        ("foxglove.SceneUpdate", "jsonschema", "json")
    );
    assert!(
        &sch.data[..] == crushdem::io::format::foxglove::SCENE_UPDATE_SCHEMA.as_bytes(),
        "not Foxglove's schema verbatim"
    );
    let scenes: Vec<&(String, u64, Vec<u8>)> = msgs.iter().filter(|m| m.0 == "/foxglove/scene").collect();
    let frames: Vec<&(String, u64, Vec<u8>)> = msgs.iter().filter(|m| m.0 == "/frame/particles").collect();
    assert_eq!(scenes.len(), frames.len());
    let last: serde_json::Value = serde_json::from_slice(&scenes.last().unwrap().2).unwrap();
    let discs = &last["entities"][0];
    assert_eq!(discs["id"], "discs");
    let tables = write_tables(&dir.join("run.mcap"), &dir.join("analysis")).unwrap();
    let particles = read_parquet(&dir.join("analysis/particles.parquet"));
    let n_last = discs["cylinders"].as_array().unwrap().len();
    let xs = f64s(&particles, "x_m");
    assert_eq!(discs["cylinders"][n_last - 1]["pose"]["position"]["x"].as_f64().unwrap(), xs[xs.len() - 1]);
    // The same run without the channel replays into the same tables, row for row.
    let plain = scratch("foxglove-off");
    run_logged(DEPOSITION, SHORT, &plain, false).1.unwrap();
    let other = write_tables(&plain.join("run.mcap"), &plain.join("analysis")).unwrap();
    let rows = |t: &crushdem::io::tables::TablesReport| t.tables.iter().map(|x| (x.0.clone(), x.2)).collect::<Vec<_>>();
    assert_eq!(rows(&tables), rows(&other));
    if cfg!(feature = "hdf5") {
        assert!(dir.join("run.h5").is_file());
    }
}
