//! Bad flag values are refused before any work with the flag, the value and the allowed range:
//! times (--duration, --vtk-every, --record-particles-every, --checkpoint-every, --set-at) must
//! be finite and > 0, --threads has the range of solver.threads, more threads than cores are
//! warned about, checkpoints need --out, and --resume a file that exists.

use std::io::{BufRead, BufReader};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn simulate(args: &[&str]) -> Output {
    let out_dir = concat!(env!("CARGO_TARGET_TMPDIR"), "/flag_errors_never_written");
    Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(["simulate", "--out", out_dir])
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap()
}

fn refused(args: &[&str], must_contain: &[&str]) {
    let start = Instant::now();
    let out = simulate(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "{args:?}: {} in {:?}\n{stderr}",
        out.status,
        start.elapsed()
    );
    assert!(!out.status.success(), "{args:?} was accepted");
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "{args:?}: not at once"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    for part in must_contain {
        assert!(stderr.contains(part), "{args:?}: '{stderr}' lacks '{part}'");
    }
}

#[test]
fn times_must_be_finite_and_positive() {
    for flag in [
        "--duration",
        "--vtk-every",
        "--record-particles-every",
        "--checkpoint-every",
    ] {
        for value in ["-1", "0", "NaN", "inf", "-inf"] {
            refused(
                &[flag, value],
                &[
                    &format!("invalid value '{value}' for '{flag}"),
                    "allowed finite and > 0",
                ],
            );
        }
        refused(&[flag, "soon"], &[flag, "'soon' is not a number"]);
    }
    for time in ["0", "-0.5", "nan", "inf"] {
        let entry = format!("{time}:insert.vertex_angle_deg=90");
        refused(
            &["--set-at", &entry],
            &[&format!("--set-at {entry}"), "allowed finite and > 0"],
        );
    }
}

#[test]
fn checkpoints_need_out_and_resume_needs_a_file() {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(["simulate", "--checkpoint-every", "0.1"])
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "accepted without --out");
    assert!(start.elapsed() < Duration::from_secs(3), "not at once");
    assert!(
        stderr.contains("--checkpoint-every needs --out DIR"),
        "{stderr}"
    );
    let missing = concat!(env!("CARGO_TARGET_TMPDIR"), "/flag_errors_no_such.ckpt");
    let named = format!("--resume {missing}");
    refused(&["--resume", missing], &[named.as_str(), "No such file"]);
}

#[test]
fn threads_have_the_range_of_solver_threads() {
    for value in ["1025", "-1", "100000"] {
        refused(
            &["--threads", value],
            &[
                &format!("--threads {value}"),
                &format!("'solver.threads' = {value}"),
                "[0, 1024]",
            ],
        );
    }
    refused(
        &["--set", "solver.threads=1025"],
        &["'solver.threads' = 1025", "[0, 1024]"],
    );
}

#[test]
fn more_threads_than_cores_are_warned_about_before_the_fill() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores + 1).to_string();
    let out_dir = concat!(env!("CARGO_TARGET_TMPDIR"), "/flag_errors_threads");
    let mut child = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(["simulate", "--out", out_dir, "--threads", &threads])
        .env("RUST_BACKTRACE", "0")
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let expected = format!("solver.threads = {threads} is more than the {cores} cores");
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut seen = Vec::new();
    let found = loop {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(line) if line.contains(&expected) => break true,
            Ok(line) => seen.push(line),
            Err(_) => break false,
        }
    };
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(found, "no warning '{expected}' in:\n{}", seen.join("\n"));
    assert!(
        !seen.iter().any(|l| l.contains("filled")),
        "warned only after the fill"
    );
}
