//! Any bytes as a run log: the replay reader must return frames or an error, never panic.
//! `cargo +nightly fuzz run replay -- -max_total_time=60` (seeds: `fuzz/seeds/`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("crushdem-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("run.mcap");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(reader) = crushdem::io::replay::open(&path) {
        for entry in reader {
            if entry.is_err() {
                break;
            }
        }
    }
    let _ = crushdem::io::replay::inspect(&path);
});
