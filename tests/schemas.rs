//! `schemas/` is the contract: it must equal what the code declares and what it writes.
//! Regenerate after an intended change with `CRUSHDEM_BLESS_SCHEMAS=1 cargo test --test schemas`
//! (and bump SCHEMA_VERSION and schemas/CHANGELOG.md).

mod common;

use std::path::Path;

use common::{run_logged, scratch, DEPOSITION};
use crushdem::io::format::schema::{self, contract_files, fields_of_arrow};
use serde_json::Value;

fn schemas_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/schemas"))
}

fn read_json(rel: &str) -> Value {
    let p = schemas_dir().join(rel);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn schema_files_match_the_code() {
    let bless = std::env::var_os("CRUSHDEM_BLESS_SCHEMAS").is_some();
    let mut stale = Vec::new();
    for (rel, text) in contract_files() {
        let p = schemas_dir().join(&rel);
        if bless {
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, &text).unwrap();
        } else if std::fs::read_to_string(&p).ok().as_deref() != Some(text.as_str()) {
            stale.push(rel);
        }
    }
    assert!(
        stale.is_empty(),
        "schemas/ disagrees with the code for {stale:?}; if intended, bless (see this file's doc)"
    );
    let changelog = std::fs::read_to_string(schemas_dir().join("CHANGELOG.md")).unwrap();
    assert!(
        changelog.contains(&format!("## {}", schema::SCHEMA_VERSION)),
        "CHANGELOG.md has no entry for the schema version"
    );
}

#[test]
fn written_logs_and_tables_match_the_schema_files() {
    let dir = scratch("schemas");
    let (_, r) = run_logged(DEPOSITION, &["stages.0.max_time_s=0.002"], &dir, true);
    r.unwrap();
    // MCAP: every channel's schema record is its schemas/mcap file.
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    assert_eq!(summary.channels.len(), 6);
    for ch in summary.channels.values() {
        let rel = format!("mcap/{}.json", ch.topic.trim_start_matches('/').replace('/', "."));
        let sch = ch.schema.as_ref().expect("every channel has a schema");
        let written: Value = serde_json::from_slice(&sch.data).unwrap();
        assert_eq!(written, read_json(&rel), "{rel}");
    }
    // Parquet: the field lists of the files written.
    let rep = crushdem::io::tables::write_tables(&dir.join("run.mcap"), &dir.join("analysis")).unwrap();
    assert_eq!(rep.tables.len(), crushdem::io::format::schema::TABLES.len());
    for (name, path, _) in &rep.tables {
        let f = std::fs::File::open(path).unwrap();
        let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f).unwrap();
        let fields = fields_of_arrow(b.schema());
        assert_eq!(Value::Array(fields), read_json(&format!("parquet/{name}.json"))["fields"], "{name}");
    }
    #[cfg(feature = "hdf5")]
    {
        let f = hdf5::File::open(dir.join("run.h5")).unwrap();
        for entry in std::fs::read_dir(schemas_dir().join("hdf5")).unwrap() {
            let doc: Value = serde_json::from_str(&std::fs::read_to_string(entry.unwrap().path()).unwrap()).unwrap();
            for t in doc["tables"].as_array().unwrap() {
                let g = f.group(t["path"].as_str().unwrap()).unwrap();
                let mut want: Vec<String> =
                    t["columns"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap().to_string()).collect();
                let mut have: Vec<String> =
                    g.datasets().unwrap().iter().map(|d| d.name().rsplit('/').next().unwrap().to_string()).collect();
                want.sort();
                have.sort();
                assert_eq!(have, want, "{}", t["path"]);
            }
        }
    }
}

#[test]
fn breakage_events_serialise_with_the_schema_fields() {
    let e = crushdem::engine::events::BreakageEvent {
        step: 1,
        sim_time_s: 0.5,
        parent_id: 3,
        parent_generation: 0,
        parent_x_m: 0.0,
        parent_y_m: 0.0,
        parent_radius_m: 0.01,
        parent_vx_m_s: 0.0,
        parent_vy_m_s: 0.0,
        parent_omega_rad_s: 0.0,
        f_max_n: 1.0,
        f_max_nx: 1.0,
        f_max_ny: 0.0,
        anisotropy: 0.4,
        tensile_stress_pa: 1.0,
        strength_pa: 1.0,
        fragments: vec![crushdem::engine::events::Fragment { id: 9, radius_m: 0.001, x_m: 0.0, y_m: 0.0 }],
        contacts: vec![],
    };
    let v = serde_json::to_value(&e).unwrap();
    let s = read_json("mcap/events.breakage.json");
    let mut keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    let mut want: Vec<&String> = s["properties"].as_object().unwrap().keys().collect();
    keys.sort();
    want.sort();
    assert_eq!(keys, want);
    let fk: Vec<&String> = v["fragments"][0].as_object().unwrap().keys().collect();
    let mut fw: Vec<&String> =
        s["properties"]["fragments"]["items"]["properties"].as_object().unwrap().keys().collect();
    let mut fk = fk;
    fk.sort();
    fw.sort();
    assert_eq!(fk, fw);
}

/// `docs/tables/` is generated from the same field lists (bless as above).
#[test]
fn table_pages_match_the_code() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/tables"));
    let bless = std::env::var_os("CRUSHDEM_BLESS_SCHEMAS").is_some();
    let mut stale = Vec::new();
    for (file, text) in schema::table_pages() {
        let p = dir.join(&file);
        if bless {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(&p, &text).unwrap();
        } else if std::fs::read_to_string(&p).ok().as_deref() != Some(text.as_str()) {
            stale.push(file);
        }
    }
    assert!(stale.is_empty(), "docs/tables disagrees with the code for {stale:?}; bless (see this file's doc)");
}
