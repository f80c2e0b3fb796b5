//! The real Python readers and peers (MCAP/rosbag2 readers, Cyclone DDS, iceoryx2) of the
//! tests: the interpreter and running one checker script.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// The interpreter with the readers and peers; a missing one fails the test (a skipped
/// real-peer check must not count as passing).
pub fn python() -> String {
    match std::env::var("SILO_DEM_PYTHON") {
        Ok(py) if !py.is_empty() => py,
        _ => panic!(
            "SILO_DEM_PYTHON is not set: this test runs the real Python readers or peers (MCAP, \
             rosbags, Cyclone DDS, iceoryx2) and must not pass without them. Run tests/run.sh, or make a venv with \
             `pip install -r tests/python/requirements.txt` and set SILO_DEM_PYTHON=<venv>/bin/python"
        ),
    }
}

/// [`python`], once it is seen to import `modules` (e.g. `"iceoryx2, numpy"`); fails the test
/// naming them otherwise.
pub fn python_importing(modules: &str) -> String {
    let py = python();
    let imports = Command::new(&py)
        .args(["-c", &format!("import {modules}")])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        imports,
        "SILO_DEM_PYTHON={py} cannot import {modules}: run `bash tests/run.sh`, or install \
         tests/python/requirements.txt into it"
    );
    py
}

/// Runs `tests/python/<script>` with `args` then `extra`; fails the test on a non-zero exit.
pub fn run_python(py: &str, script: &str, args: &[&Path], extra: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    let out = Command::new(py)
        .arg(&script)
        .args(args)
        .args(extra)
        .output()
        .expect("run python");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{} {:?}:\n{text}", script.display(), args);
    assert!(out.status.success(), "{} failed:\n{text}", script.display());
}
