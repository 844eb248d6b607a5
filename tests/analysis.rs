//! The analysis from a real log against the engine that wrote it: a small simple shear with weak
//! grains (they crush within the first 1 % of shear), logged with particles and contacts every
//! 1 000 steps. Hardin's B_r per frame equals the engine's own, A_f recomputed from the logged
//! contacts equals the engine's A_f to the bit, every breakage event is consistent with its
//! contact list, one breakage replays, and damaged or truncated logs give what they hold.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use arrow_array::{Array, BooleanArray, Float64Array, UInt64Array};
use common::{read_parquet, scratch};
use crushdem::analysis::event::{replay_event, EventError, Which};
use crushdem::analysis::pass::{self, Analysis, Options};
use crushdem::engine::world::World;
use crushdem::io::replay::Ending;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
}

struct Run {
    dir: common::Scratch,
    world: World,
    analysis: Analysis,
}

/// The crushing run, logged and analysed once (tables into `dir/analysis`).
fn crushing() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = scratch("analysis-run");
        let text = std::fs::read_to_string(examples().join("shear_small.toml")).unwrap();
        let specimen = format!("particles.specimen = \"{}\"", common::small_specimen_file().display());
        let overrides = [
            specimen.as_str(),
            "breakage = { strength_1mm_pa = 5e5, d_min_break_m = 0.010 }",
            "simple_shear.consolidation.breakage = false",
            "simple_shear.target_shear_strain = 0.01",
            "output.particles.interval_steps = 1000",
            "output.contacts.interval_steps = 1000",
            "output.macro.interval_steps = 500",
        ];
        let (scene, r) = common::run_logged(&text, &overrides, &dir, false);
        r.unwrap();
        crushdem::io::tables::write_tables(&dir, &dir.join("analysis")).unwrap();
        let analysis = pass::analyze(&dir, Some(&dir.join("analysis")), &Options::default()).unwrap();
        Run { dir, world: scene.world, analysis }
    })
}

fn f64s<'a>(b: &'a arrow_array::RecordBatch, name: &str) -> &'a Float64Array {
    b.column_by_name(name).unwrap().as_any().downcast_ref().unwrap()
}

fn u64s<'a>(b: &'a arrow_array::RecordBatch, name: &str) -> &'a UInt64Array {
    b.column_by_name(name).unwrap().as_any().downcast_ref().unwrap()
}

#[test]
fn hardin_per_frame_equals_the_engines_and_mass_is_conserved() {
    let run = crushing();
    let a = &run.analysis;
    assert!(a.rows.len() > 5, "{} frames", a.rows.len());
    let macro_ = read_parquet(&run.dir.join("analysis").join("macro.parquet"));
    let (steps, br) = (u64s(&macro_, "step"), f64s(&macro_, "relative_breakage"));
    let mut compared = 0;
    for row in &a.rows {
        if let Some(k) = (0..macro_.num_rows()).find(|&k| steps.value(k) == row.step && !br.is_null(k)) {
            assert!((row.relative_breakage - br.value(k)).abs() < 1e-12, "step {}", row.step);
            compared += 1;
        }
    }
    assert!(compared > 5, "{compared} frames compared");
    let last = a.rows.last().unwrap();
    assert!(last.relative_breakage > 0.0 && last.grading.fragment_count > 0, "nothing broke");
    let m0 = a.rows[0].grading.total_mass_kg;
    for r in &a.rows {
        assert!((r.grading.total_mass_kg / m0 - 1.0).abs() < 1e-12, "mass changes at step {}", r.step);
    }
    // The tables: the exact curve ends at 1 in every frame, sieves never decrease.
    let dir = run.dir.join("analysis");
    let psd = read_parquet(&dir.join("psd.parquet"));
    let total: usize = a.rows.iter().map(|r| r.grading.particle_count).sum();
    assert_eq!(psd.num_rows(), total);
    let (st, at) = (u64s(&psd, "step"), f64s(&psd, "mass_passing"));
    for k in 0..psd.num_rows() {
        let end_of_frame = k + 1 == psd.num_rows() || st.value(k + 1) != st.value(k);
        if end_of_frame {
            assert!((at.value(k) - 1.0).abs() < 1e-12);
        }
    }
    let sieves = read_parquet(&dir.join("psd_sieves.parquet"));
    let (st, at) = (u64s(&sieves, "step"), f64s(&sieves, "mass_passing"));
    for k in 1..sieves.num_rows() {
        if st.value(k) == st.value(k - 1) {
            assert!(at.value(k) >= at.value(k - 1));
        }
    }
}

#[test]
fn anisotropy_from_the_logged_contacts_equals_the_engines() {
    let run = crushing();
    let w = &run.world;
    // The engine's A_f, as `breakage::find` computes it, of every particle at the end.
    let engine: std::collections::HashMap<u64, f64> = (0..w.particles.len())
        .map(|k| {
            let a = crushdem::engine::criterion::anisotropy(w.contacts.contacts_of(k).map(|v| (v.normal, v.normal_n)));
            (w.particles.id[k], a)
        })
        .collect();
    let states = read_parquet(&run.dir.join("analysis").join("particle_states.parquet"));
    let (st, id, af) = (u64s(&states, "step"), u64s(&states, "id"), f64s(&states, "anisotropy"));
    let mut n = 0;
    for k in 0..states.num_rows() {
        if st.value(k) == w.step {
            assert_eq!(af.value(k).to_bits(), engine[&id.value(k)].to_bits(), "particle {}", id.value(k));
            n += 1;
        }
    }
    assert_eq!(n, w.particles.len(), "the last frame is the final state");
    let cand: &BooleanArray = states.column_by_name("candidate").unwrap().as_any().downcast_ref().unwrap();
    assert!((0..states.num_rows()).all(|k| cand.value(k) == (af.value(k) > 0.33)));
}

#[test]
fn every_breakage_event_agrees_with_its_contacts_and_one_replays() {
    let run = crushing();
    let a = &run.analysis;
    assert!(a.events_checked > 0);
    assert_eq!(a.events_inconsistent, 0);
    let out = run.dir.join("event0");
    let r = replay_event(&run.dir, Which::Event(0), Some(&out)).unwrap();
    let last = r.history.last().unwrap();
    assert!(last.at_break);
    assert_eq!(last.anisotropy, r.event.anisotropy);
    assert!(last.anisotropy > 0.33 && r.event.tensile_stress_pa >= r.event.strength_pa);
    assert!(r.history.len() >= 2, "no frame before the break");
    assert!(r.history[..r.history.len() - 1].iter().all(|h| h.step <= r.event.step && !h.at_break));
    assert!(r.neighbourhood.discs.len() > 9, "neighbours, the parent and eight fragments");
    let by_particle = replay_event(&run.dir, Which::Particle(r.event.parent_id), None).unwrap();
    assert_eq!(by_particle.index, 0);
    for f in ["event_history.parquet", "event_history.png", "event_history.svg", "neighbourhood.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert_eq!(read_parquet(&out.join("event_history.parquet")).num_rows(), r.history.len());
    let none = replay_event(&run.dir, Which::Event(100_000), None).unwrap_err();
    assert!(matches!(none, EventError::NoEvent { k: 100_000, .. }), "{none}");
    assert!(none.to_string().contains("no event 100000"), "{none}");
    let never = replay_event(&run.dir, Which::Particle(u64::MAX), None).unwrap_err();
    assert!(never.to_string().contains("never broke"), "{never}");
}

/// The contact forces, fabric and chain tables hold one row per frame with contacts, and the
/// candidates' mean force is bracketed as a part of the whole.
#[test]
fn per_frame_tables_are_consistent() {
    let run = crushing();
    let dir = run.dir.join("analysis");
    let frames = run.analysis.rows.iter().filter(|r| r.forces.is_some()).count();
    for t in ["contact_forces", "fabric", "force_chains"] {
        assert_eq!(read_parquet(&dir.join(format!("{t}.parquet"))).num_rows(), frames, "{t}");
    }
    for r in &run.analysis.rows {
        let f = r.forces.unwrap();
        let (c, o) = (f.mean_normal_force_candidates_n, f.mean_normal_force_others_n);
        if c.is_finite() && o.is_finite() {
            let (lo, hi) = (c.min(o), c.max(o));
            assert!(f.mean_normal_force_n >= lo - 1e-9 && f.mean_normal_force_n <= hi + 1e-9);
        }
        let n = r.networks.unwrap();
        assert!((n.contacts.tensor.xx + n.contacts.tensor.yy - 1.0).abs() < 1e-12);
        assert!(n.strong_fraction > 0.0 && n.strong_fraction < 1.0);
        assert!(n.strong_stress_share > n.strong_fraction, "the strong network carries more than its share");
    }
    let chains = read_parquet(&dir.join("chains.parquet"));
    let sizes: &arrow_array::UInt32Array =
        chains.column_by_name("particle_count").unwrap().as_any().downcast_ref().unwrap();
    assert!(chains.num_rows() > 0 && (0..chains.num_rows()).all(|k| sizes.value(k) >= 3));
    assert!(!run.analysis.rose_particles.is_empty() && !run.analysis.roses.is_empty());
    assert!(!run.analysis.snapshots.is_empty());
}

/// A log cut in the middle (a killed run) is analysed up to the cut; garbage is an error, never
/// a panic.
#[test]
fn a_truncated_log_gives_the_frames_before_the_cut() {
    let run = crushing();
    let bytes = std::fs::read(run.dir.join("run.mcap")).unwrap();
    let dir = scratch("analysis-cut");
    std::fs::write(dir.join("run.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let a = pass::analyze(&dir, Some(&dir.join("analysis")), &Options::default()).unwrap();
    assert!(matches!(a.ending, Ending::Truncated { .. }), "{:?}", a.ending);
    assert!(!a.rows.is_empty() && a.rows.len() < run.analysis.rows.len());
    for (x, y) in a.rows.iter().zip(&run.analysis.rows) {
        assert_eq!(x.relative_breakage, y.relative_breakage);
    }
    std::fs::write(dir.join("run.mcap"), b"not a log at all").unwrap();
    assert!(pass::analyze(&dir, None, &Options::default()).is_err());
}

/// The ParaView export: one discs file per particles frame and one contacts file where the
/// contacts channel has the frame, both series listed in step order; a cut log exports what it
/// holds.
#[test]
fn vtk_export_writes_every_frame_and_a_series() {
    let run = crushing();
    let out = run.dir.join("vtk");
    let e = crushdem::analysis::vtk::export(&run.dir, &out, 1, None).unwrap();
    assert_eq!(e.frames.len(), run.analysis.rows.len());
    assert!(e.frames.iter().all(|f| f.2.is_file() && f.3.as_ref().is_some_and(|c| c.is_file())));
    assert!(e.frames.windows(2).all(|w| w[0].0 < w[1].0));
    let pvd = std::fs::read_to_string(out.join("discs.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), e.frames.len());
    let every3 = crushdem::analysis::vtk::export(&run.dir, &run.dir.join("vtk3"), 3, None).unwrap();
    assert_eq!(every3.frames.len(), e.frames.len().div_ceil(3));
    let bytes = std::fs::read(run.dir.join("run.mcap")).unwrap();
    let cut = scratch("vtk-cut");
    std::fs::write(cut.join("run.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let part = crushdem::analysis::vtk::export(&cut, &cut.join("vtk"), 1, None).unwrap();
    assert!(matches!(part.ending, Ending::Truncated { .. }));
    assert!(!part.frames.is_empty() && part.frames.len() < e.frames.len());
}

/// Standard base64 (RFC 4648, with padding), as the Parquet footer's `ARROW:schema` holds it.
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text.bytes().filter(|&c| c != b'=').map(value).collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk.iter().enumerate().fold(0u32, |n, (k, &d)| n | (u32::from(d) << (18 - 6 * k)));
        out.extend(n.to_be_bytes()[1..chunk.len()].iter());
    }
    out
}

/// Every table of a run — the channel tables, the run and materials tables, the analysis tables
/// and `analyze events`'s — starts with the run's `run_id`, the same in every row, and carries
/// the run's metadata both in the Parquet footer and in the Arrow schema embedded in it (what
/// pyarrow and pandas read, pandas from `PANDAS_ATTRS`); the materials table and the metadata
/// hold the scene's materials as the engine built them, and the disc thickness.
#[test]
fn every_table_carries_the_run_its_materials_and_the_thickness() {
    use arrow_array::cast::AsArray;
    use crushdem::engine::contact::Damping;
    use crushdem::io::format::schema::{self, TABLE_METADATA};
    use std::collections::{BTreeMap, HashMap};

    let run = crushing();
    let events = run.dir.join("event_tables");
    replay_event(&run.dir, Which::Event(0), Some(&events)).unwrap();
    let runrow = read_parquet(&run.dir.join("analysis/run.parquet"));
    let id = crushdem::io::log::run_id_of(runrow.column_by_name("scene_toml").unwrap().as_string::<i32>().value(0));
    let thickness = crushdem::engine::math::THICKNESS_M;
    assert_eq!(f64s(&runrow, "thickness_m").value(0), thickness);

    // The materials table is the world's materials, index by index.
    let m = read_parquet(&run.dir.join("analysis/materials.parquet"));
    let w = &run.world.materials;
    assert_eq!(m.num_rows(), w.len());
    let index: &arrow_array::UInt16Array = m.column_by_name("material").unwrap().as_any().downcast_ref().unwrap();
    let names = m.column_by_name("name").unwrap().as_string::<i32>();
    let models = m.column_by_name("damping_model").unwrap().as_string::<i32>();
    for (k, mat) in w.iter().enumerate() {
        assert_eq!((index.value(k) as usize, names.value(k)), (k, mat.name.as_str()));
        assert_eq!(f64s(&m, "density_kg_m3").value(k), mat.density_kg_m3);
        assert_eq!(f64s(&m, "normal_stiffness_n_m").value(k), mat.law.normal_stiffness_n_m);
        assert_eq!(f64s(&m, "tangential_stiffness_n_m").value(k), mat.law.tangential_stiffness_n_m);
        assert_eq!(f64s(&m, "friction").value(k), mat.law.friction);
        let Damping::Constant { normal_n_s_m, tangential_n_s_m } = mat.law.damping else {
            panic!("the study's dashpots")
        };
        assert_eq!(models.value(k), "constant");
        assert_eq!(f64s(&m, "damping_normal_n_s_m").value(k), normal_n_s_m);
        assert_eq!(f64s(&m, "damping_tangential_n_s_m").value(k), tangential_n_s_m);
        assert!(f64s(&m, "damping_ratio_normal").is_null(k) && f64s(&m, "damping_ratio_tangential").is_null(k));
    }

    let mut files: Vec<PathBuf> = [run.dir.join("analysis"), events]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    let stems: Vec<String> = files.iter().map(|p| p.file_stem().unwrap().to_string_lossy().into_owned()).collect();
    let all = schema::TABLES.iter().copied().chain(schema::analysis_tables().into_iter().map(|(n, _)| n));
    for t in all {
        assert!(stems.iter().any(|s| s == t), "{t}.parquet not written");
    }
    for path in &files {
        let table = read_parquet(path);
        let name = path.display();
        assert_eq!(table.schema().field(0).name(), "run_id", "{name}");
        assert!(table.num_rows() > 0, "{name}");
        let ids = table.column(0).as_string::<i32>();
        assert!((0..ids.len()).all(|k| ids.value(k) == id), "{name}: run_id");

        let f = std::fs::File::open(path).unwrap();
        let builder = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f).unwrap();
        let footer: HashMap<String, String> = builder
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .unwrap()
            .iter()
            .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
            .collect();
        let embedded = arrow_ipc::convert::try_schema_from_ipc_buffer(&base64_decode(&footer["ARROW:schema"])).unwrap();
        let attrs: BTreeMap<String, String> = serde_json::from_str(&embedded.metadata()["PANDAS_ATTRS"]).unwrap();
        for (key, _) in TABLE_METADATA {
            let v = footer.get(*key).unwrap_or_else(|| panic!("{name}: no {key} in the footer"));
            assert_eq!(embedded.metadata().get(*key), Some(v), "{name}: {key} in the Arrow schema");
            assert_eq!(attrs.get(*key), Some(v), "{name}: {key} in PANDAS_ATTRS");
        }
        assert_eq!(attrs.len(), TABLE_METADATA.len(), "{name}");
        assert_eq!(footer["crushdem.run_id"], id, "{name}");
        assert_eq!(footer["crushdem.thickness_m"].parse::<f64>().unwrap(), thickness, "{name}");
        let listed: Vec<serde_json::Value> = serde_json::from_str(&footer["crushdem.materials"]).unwrap();
        assert_eq!(listed.len(), w.len(), "{name}");
        for (k, (l, mat)) in listed.iter().zip(w).enumerate() {
            assert_eq!((l["material"].as_u64(), l["name"].as_str()), (Some(k as u64), Some(mat.name.as_str())));
            assert_eq!(l["normal_stiffness_n_m"].as_f64(), Some(mat.law.normal_stiffness_n_m), "{name}");
        }
    }
}
