//! Bakes the source revision into the binaries for the log's metadata ("unknown" outside git),
//! and tells the tests whether the processor they run on runs a form of the pair loop's lanes.
use std::process::Command;

fn main() {
    // The lanes' bit-identity test needs AVX2 or AVX-512F on x86-64 (NEON is part of aarch64,
    // whose binaries may run under an emulator): on a processor with none the test is reported
    // as ignored (with its reason) rather than passing without comparing anything. The tests
    // are taken to run where they are built, or on the target's emulator.
    println!("cargo::rustc-check-cfg=cfg(host_has_lanes)");
    let target = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    #[cfg(target_arch = "x86_64")]
    let host_lanes = std::arch::is_x86_feature_detected!("avx2") || std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    let host_lanes = false;
    if target == "aarch64" || (target == "x86_64" && cfg!(target_arch = "x86_64") && host_lanes) {
        println!("cargo:rustc-cfg=host_has_lanes");
    }
    // The revision changes with HEAD or the branch it names; "-dirty" with the code. Not
    // `.git/index`: `git status` (this script's own, or a user's) rewrites it, and a rerun
    // rebuilds the crate, so the README's second command would recompile after the first.
    // (A path that does not exist would rerun it every time: only existing ones are named.)
    let run =
        |args: &[&str]| Command::new("git").args(args).output().ok().filter(|o| o.status.success()).map(|o| o.stdout);
    // HEAD lives in the git directory, refs in the common one (they differ in a worktree, where
    // `.git` is a file).
    let dir = |arg: &str| run(&["rev-parse", arg]).map(|o| String::from_utf8_lossy(&o).trim().to_string());
    let (git_dir, common_dir) = (dir("--git-dir").unwrap_or(".git".into()), dir("--git-common-dir"));
    let common_dir = common_dir.unwrap_or_else(|| git_dir.clone());
    let mut watched = vec![format!("{git_dir}/HEAD"), format!("{common_dir}/packed-refs")];
    if let Ok(head) = std::fs::read_to_string(format!("{git_dir}/HEAD")) {
        if let Some(r) = head.trim().strip_prefix("ref: ") {
            watched.push(format!("{common_dir}/{r}"));
        }
    }
    watched.extend(["src", "examples", "Cargo.toml", "Cargo.lock"].map(String::from));
    for path in watched.iter().filter(|p| std::path::Path::new(p).exists()) {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Some(rev) = run(&["rev-parse", "--short=12", "HEAD"]) {
        let mut rev = String::from_utf8_lossy(&rev).trim().to_string();
        if run(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty()) {
            rev.push_str("-dirty");
        }
        println!("cargo:rustc-env=CRUSHDEM_GIT_REVISION={rev}");
    }
}
