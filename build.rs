//! Bakes the source revision into the binaries for the log's metadata ("unknown" outside git).
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    let run =
        |args: &[&str]| Command::new("git").args(args).output().ok().filter(|o| o.status.success()).map(|o| o.stdout);
    if let Some(rev) = run(&["rev-parse", "--short=12", "HEAD"]) {
        let mut rev = String::from_utf8_lossy(&rev).trim().to_string();
        if run(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty()) {
            rev.push_str("-dirty");
        }
        println!("cargo:rustc-env=CRUSHDEM_GIT_REVISION={rev}");
    }
}
