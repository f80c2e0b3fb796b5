//! The crate's examples, built with the cargo, profile and target directory of the running
//! test binary, so that a test never runs a stale binary lying in target/.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// `cargo <args>` on this crate, in the running test's profile and target directory.
pub fn cargo_like_this_test(args: &[&str]) -> Command {
    let exe = std::env::current_exe().expect("test binary path");
    // target/<profile>/deps/<test binary>
    let profile_dir = exe.parent().and_then(Path::parent).expect("profile dir");
    let target_dir = profile_dir.parent().expect("target dir");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(args)
        .arg("--manifest-path")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
        .arg("--target-dir")
        .arg(target_dir);
    if profile_dir.file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    cmd
}

/// The examples' directory, once `cargo build --examples` has run (a no-op when `cargo test`
/// built them already; `cargo test --test NAME` alone does not).
pub fn examples_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let status = cargo_like_this_test(&["build", "--examples"])
            .status()
            .expect("run cargo build --examples");
        assert!(status.success(), "cargo build --examples failed");
        let exe = std::env::current_exe().expect("test binary path");
        exe.parent()
            .and_then(Path::parent)
            .expect("profile dir")
            .join("examples")
    })
}

/// The built example `name`.
pub fn example(name: &str) -> PathBuf {
    examples_dir().join(name)
}
