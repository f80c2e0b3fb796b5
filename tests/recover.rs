#![cfg(feature = "record")]
//! `silo-dem recover` after a real kill -9 of a recording process: the rewritten file (and bag
//! directory) opens with the default calls of the Python `mcap` reader and with `rosbags`, and
//! holds every complete message of the cut one.

mod common;

use common::scratch::scratch;
use common::{python, synthetic};

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use python::{python, run_python};
use silo_dem::record::{report, RecordOptions, Recorder};

const END_MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn silo_dem(args: &[&Path]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    eprintln!(
        "silo-dem {args:?}: {}\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs examples/record_forever into `out` (a file, or a bag directory) and kills it with
/// SIGKILL after 2.2 s, i.e. with chunks on disk and one still open.
fn record_and_kill(out: &Path, sent: &Path) {
    let example = common::examples::example("record_forever");
    let mut child = Command::new(&example)
        .arg(out)
        .arg(sent)
        .arg("10")
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2200));
    child.kill().unwrap();
    child.wait().unwrap();
}

fn assert_cut(file: &Path) {
    let bytes = std::fs::read(file).unwrap();
    assert!(bytes.len() > 8, "nothing written");
    assert_ne!(&bytes[bytes.len() - 8..], END_MAGIC, "not cut off");
}

#[test]
fn a_file_cut_by_kill_9_is_recovered_for_the_default_readers() {
    let dir = scratch("recover_file");
    let cut = dir.join("cut.mcap");
    let sent = dir.join("sent.jsonl");
    record_and_kill(&cut, &sent);
    assert_cut(&cut);
    let before = std::fs::read(&cut).unwrap();

    let out = silo_dem(&[Path::new("recover"), &cut]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let recovered = dir.join("cut.recovered.mcap");
    let bytes = std::fs::read(&recovered).unwrap();
    assert_eq!(&bytes[bytes.len() - 8..], END_MAGIC);
    // As many messages as the streaming reader of `silo-dem report` finds in the cut file.
    let complete = report::read_recording(&cut).unwrap().total_messages();
    assert!(complete > 0);
    assert!(
        stdout.contains(&format!("recovered {complete} messages")) && stdout.contains("bytes lost"),
        "{stdout}"
    );
    run_python(
        &python(),
        "check_recovered.py",
        &[&cut, &recovered, &sent],
        &[],
    );

    // The input is never written over, whatever the spelling of the output.
    let same = dir.join(".").join("cut.mcap");
    let out = silo_dem(&[Path::new("recover"), &cut, Path::new("-o"), &same]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("is the recording being recovered"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&cut).unwrap(), before);
}

#[test]
fn a_bag_cut_by_kill_9_is_recovered_into_a_bag_rosbags_opens() {
    let dir = scratch("recover_bag");
    let bag = dir.join("run_bag");
    let sent = dir.join("sent.jsonl");
    record_and_kill(&bag, &sent);
    let cut = bag.join("run_bag_0.mcap");
    assert_cut(&cut);

    let out_dir = dir.join("fixed");
    let out = silo_dem(&[Path::new("recover"), &bag, Path::new("-o"), &out_dir]);
    assert!(out.status.success());
    let recovered = out_dir.join("fixed_0.mcap");
    assert!(out_dir.join("metadata.yaml").exists());
    run_python(
        &python(),
        "check_recovered.py",
        &[&cut, &recovered, &sent],
        &[],
    );
    let counts = report::read_recording(&cut).unwrap().counts;
    let expected = dir.join("counts.json");
    std::fs::write(
        &expected,
        serde_json::json!({ "counts": counts }).to_string(),
    )
    .unwrap();
    run_python(
        &python(),
        "check_rosbags.py",
        &[&recovered, &out_dir, &expected],
        &[],
    );
    // A second recovery into the same bag directory is refused, not mixed in.
    let out = silo_dem(&[Path::new("recover"), &bag, Path::new("-o"), &out_dir]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("already holds a recording"));
}

#[test]
fn a_finished_recording_is_copied_whole() {
    let dir = scratch("recover_finished");
    let file = dir.join("done.mcap");
    let recorder = Recorder::start(&file, RecordOptions::for_node("/silo_dem")).unwrap();
    let sender = recorder.sender();
    for i in 0..50 {
        let t = synthetic::telemetry(i, 0.05);
        assert_eq!(sender.send_telemetry(&t, 1_700_000_000_000_000_000 + i), 3);
    }
    recorder.finish().unwrap();
    let recovery = silo_dem::record::recover::recover(&file, None).unwrap();
    assert_eq!(recovery.output, dir.join("done.recovered.mcap"));
    assert_eq!(recovery.total_messages(), 150);
    assert_eq!(recovery.bytes_lost, 0);
    assert_eq!(recovery.stopped, None);
    let again = report::read_recording(&recovery.output).unwrap();
    assert_eq!(again.total_messages(), 150);
    assert_eq!(again.stopped, None);
    assert_eq!(
        again.wall_pressure,
        report::read_recording(&file).unwrap().wall_pressure
    );
}

#[test]
fn what_is_not_an_mcap_file_is_refused_by_name() {
    let dir = scratch("recover_garbage");
    let file = dir.join("notes.mcap");
    std::fs::write(&file, b"not a recording at all").unwrap();
    let err = silo_dem::record::recover::recover(&file, None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("notes.mcap is not an MCAP file"), "{err}");
    assert!(!dir.join("notes.recovered.mcap").exists());
}
