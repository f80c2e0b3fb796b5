//! `simulate --checkpoint-every` and `--resume` at one process (issue #21): a run resumed from
//! its half-way checkpoint ends bitwise as the run that was not interrupted (the checkpoint it
//! writes at the end is the same file, its time series after the checkpoint the same rows),
//! and a checkpoint of another configuration, a corrupt or missing file, or a fill that has
//! not discharged are refused before any work, naming the key or the path.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::small_silo::{assert_same_bytes, checkpoints, simulate_args, time_series_after};

/// The small silo's fill, shared by the tests here (cached once).
fn fills() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("checkpoint_resume_fills")
}

fn silo_dem(args: &[String], extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(args)
        .args(extra)
        .env("RUST_LOG", "warn")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("the silo-dem binary")
}

/// The small silo (outlet 0.2 m) for `duration` into `out`, `extra` after; must succeed.
fn simulate(out: &Path, duration: &str, extra: &[&str]) -> String {
    let out = silo_dem(&simulate_args(&fills(), "0.2", duration, out), extra);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{extra:?}: {}\n{text}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("JSON")
}

/// 0.1 s of discharge with checkpoints every 0.05 s, and the same run resumed from its
/// 0.05 s checkpoint: the resumed run's checkpoint at 0.1 s is the uninterrupted run's, byte
/// for byte (particles, walls and their sums, contact history, insert, discharge counts,
/// time), and so are its time-series rows after 0.05 s (the checkpoint falls inside an output
/// interval: 3,354 steps against intervals of 1,341).
#[test]
fn a_run_resumed_from_its_half_way_checkpoint_ends_bitwise_as_the_uninterrupted_run() {
    let base = common::scratch::scratch("checkpoint_resume");
    let every = ["--checkpoint-every", "0.05"];
    let whole = base.join("whole");
    simulate(&whole, "0.1", &every);
    let written = checkpoints(&whole);
    assert_eq!(written.len(), 2, "{written:?}");
    let ((half_step, half), (end_step, end)) = (&written[0], &written[1]);
    // 0.05 s / 1.4909e-5 s, rounded.
    assert_eq!(end_step - half_step, 3354, "{written:?}");
    let half_text = half.display().to_string();
    let resumed = base.join("resumed");
    let text = simulate(
        &resumed,
        "0.1",
        &["--resume", half_text.as_str(), every[0], every[1]],
    );
    assert!(text.contains("resumed at t = 0.050 s"), "{text}");
    let again = checkpoints(&resumed);
    assert_eq!(
        again.iter().map(|c| c.0).collect::<Vec<_>>(),
        [*end_step],
        "the resumed run writes only the checkpoint after its start"
    );
    assert_same_bytes(end, &again[0].1);
    let (one, other) = (summary(&whole), summary(&resumed));
    let at = other["resumed_at_s"].as_f64().expect("resumed_at_s");
    // After 3,354 steps of 1.4909e-5 s.
    assert!((at - 3354.0 * 1.4909e-5).abs() < 1e-9, "resumed at {at}");
    assert!(one.get("resumed_at_s").is_none(), "{one}");
    let rows = time_series_after(&resumed, 0.0);
    assert_eq!(rows.len(), 4, "rows at 0.06, 0.08 and 0.1 s: {rows:?}");
    assert_eq!(rows, time_series_after(&whole, at));
    // The counts cover the whole discharge (they are in the checkpoint), and it discharged.
    for key in ["discharged_particles", "particles_remaining", "steps"] {
        assert_eq!(one[key], other[key], "{key}");
    }
    assert!(one["discharged_particles"].as_u64().unwrap() > 0, "{one}");
}

/// What `--resume` refuses, before any work: another configuration (a key that shapes the
/// silo, named with both values), a corrupt file, a missing one, a fill cache (its plug is
/// in); a live key may differ (it acts as a live change).
#[test]
fn resume_refuses_another_configuration_a_corrupt_or_missing_file_and_a_fill() {
    let base = common::scratch::scratch("checkpoint_resume_refusals");
    let first = base.join("first");
    simulate(&first, "0.002", &["--checkpoint-every", "0.001"]);
    let written = checkpoints(&first);
    let file = written
        .first()
        .expect("a checkpoint")
        .1
        .display()
        .to_string();
    let refused = |sets: &[&str], file: &str, expect: &[&str]| {
        let start = std::time::Instant::now();
        let mut extra = vec!["--resume", file];
        extra.extend_from_slice(sets);
        let out = silo_dem(
            &simulate_args(&fills(), "0.2", "0.01", &base.join("x")),
            &extra,
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?} was accepted");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(
            start.elapsed() < std::time::Duration::from_secs(5),
            "{extra:?}: not at once"
        );
        for part in expect {
            assert!(
                stderr.contains(part),
                "{extra:?}: '{stderr}' lacks '{part}'"
            );
        }
    };
    let named = format!("--resume {file}");
    let named = named.as_str();
    refused(
        &["--set", "particles.count=1999"],
        file.as_str(),
        &[named, "particles.count = 2000", "particles.count = 1999"],
    );
    refused(
        &["--set", "particles.density_kg_m3=1100"],
        file.as_str(),
        &[named, "particles.density_kg_m3 = ", "= 1100"],
    );
    let corrupt = base.join("corrupt.ckpt");
    std::fs::write(&corrupt, b"not a checkpoint at all").unwrap();
    let corrupt = corrupt.display().to_string();
    let named = format!("--resume {corrupt}");
    refused(
        &[],
        &corrupt,
        &[named.as_str(), "is not a silo-dem checkpoint"],
    );
    let missing = base.join("missing.ckpt").display().to_string();
    let named = format!("--resume {missing}");
    refused(&[], &missing, &[named.as_str(), "No such file"]);
    let fill = std::fs::read_dir(fills())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "ckpt"))
        .expect("the cached fill");
    let fill = fill.display().to_string();
    let named = format!("--resume {fill}");
    refused(&[], &fill, &[named.as_str(), "has not started"]);
    // A live key: the insert's new target from the resume on.
    let live = base.join("live");
    simulate(
        &live,
        "0.002",
        &[
            "--resume",
            file.as_str(),
            "--set",
            "insert.vertex_angle_deg=80",
        ],
    );
}
