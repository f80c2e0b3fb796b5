#![cfg(all(feature = "record", unix))]
//! Stop when asked (issue #19, item 3), on the real binary: SIGINT during a fresh fill stops it
//! within ~1 s, writes the outputs with `"interrupted": true`, caches no fill and exits 130;
//! SIGTERM during the discharge exits 143 with a partial time series and a finished, readable
//! recording; the node stops within ~1 s of a SIGINT during its fill; a study stops, writes its
//! report and marks its partial cases so that a resume runs them again.
//!
//! The bounds are generous for a loaded 2-core host; the stop itself is one step.

mod common;

use common::scratch::scratch;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_silo-dem");
/// From the signal to the process's exit.
const STOP_BOUND: Duration = Duration::from_millis(1500);

/// One run at a time: they share the two cores, and the timing bounds need them.
static SERIAL: Mutex<()> = Mutex::new(());

fn signal(child: &Child, name: &str) -> Instant {
    let sent = Instant::now();
    let status = Command::new("kill")
        .arg(format!("-{name}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success(), "kill -{name}");
    sent
}

/// Waits for the exit; returns it and how long it took from `since`.
fn wait_exit(child: &mut Child, since: Instant, limit: Duration) -> (ExitStatus, Duration) {
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return (status, since.elapsed());
        }
        if since.elapsed() > limit {
            let _ = child.kill();
            panic!("no exit within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).unwrap()
}

fn csv_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .expect("timeseries.csv written")
        .lines()
        .skip(1)
        .count()
}

/// 4000 particles fill in some 10 s here (2000 took 5.5 s): a fresh fill, never cached.
fn slow_fill(cache: &Path) -> Vec<String> {
    vec![
        "--set=particles.count=4000".to_string(),
        format!("--set=fill.cache_dir={}", cache.display()),
    ]
}

#[test]
fn sigint_during_the_fill_stops_it_writes_the_outputs_and_exits_130() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("interrupt_fill");
    let (cache, out) = (dir.join("fills"), dir.join("out"));
    std::fs::create_dir_all(&cache).unwrap();
    let started = Instant::now();
    let mut child = Command::new(BIN)
        .arg("simulate")
        .args(slow_fill(&cache))
        .args(["--duration=0.5", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .env("RUST_LOG", "warn")
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "finished before the signal"
    );
    let sent = signal(&child, "INT");
    let (status, took) = wait_exit(&mut child, sent, Duration::from_secs(30));
    eprintln!(
        "SIGINT {:.1} s into the fill: exit {status} after {took:?}",
        (sent - started).as_secs_f64()
    );
    assert_eq!(status.code(), Some(130), "exit code after SIGINT");
    assert!(took < STOP_BOUND, "stopped {took:?} after SIGINT");
    let s = summary(&out);
    assert_eq!(s["interrupted"], true);
    // Interrupted in the fill: no discharge step was taken.
    assert_eq!(s["steps"], 0, "{s}");
    assert_eq!(s["discharged_particles"], 0);
    assert!(out.join("timeseries.csv").exists());
    for figure in ["silo.png", "flow_pattern_0.png", "discharge_rate.png"] {
        assert!(
            out.join(figure).exists(),
            "no {figure} in {}",
            out.display()
        );
    }
    let cached: Vec<_> = std::fs::read_dir(&cache).unwrap().collect();
    assert!(
        cached.is_empty(),
        "an interrupted fill was cached: {cached:?}"
    );
}

#[test]
fn sigterm_during_the_discharge_exits_143_with_partial_outputs_and_a_finished_recording() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("interrupt_discharge");
    let (file, out) = (dir.join("run.mcap"), dir.join("out"));
    let cache = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/silo-dem-fills");
    let mut child = Command::new(BIN)
        .arg("simulate")
        .args([
            "--set=particles.count=500",
            "--set=silo.width_m=0.2",
            "--set=measure.output_interval_s=0.05",
        ])
        .arg(format!("--set=fill.cache_dir={}", cache.display()))
        .args(["--duration=30", "--record"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "info")
        .spawn()
        .unwrap();
    // Wait for the discharge: the fill (cached or not) logs "filled ... discharging".
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("no 'discharging' log line");
        if line.contains("discharging") {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(1500));
    let sent = signal(&child, "TERM");
    let (status, took) = wait_exit(&mut child, sent, Duration::from_secs(30));
    eprintln!("SIGTERM in the discharge: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(143), "exit code after SIGTERM");
    assert!(took < STOP_BOUND, "stopped {took:?} after SIGTERM");
    let s = summary(&out);
    assert_eq!(s["interrupted"], true);
    let rows = csv_rows(&out.join("timeseries.csv"));
    let simulated = s["simulated_discharge_s"].as_f64().unwrap();
    assert!(rows >= 1 && simulated < 30.0, "{rows} rows, {simulated} s");
    assert!(out.join("discharge_rate.png").exists());
    assert!(std::fs::read(&file).unwrap().ends_with(b"\x89MCAP0\r\n"));
    let report = dir.join("report");
    let done = Command::new(BIN)
        .arg("report")
        .arg(&file)
        .arg("--out")
        .arg(&report)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(done.success(), "silo-dem report on the recording");
    assert!(
        std::fs::read_dir(&report).unwrap().any(|e| e
            .unwrap()
            .path()
            .extension()
            .is_some_and(|x| x == "csv")),
        "no table from the recording in {}",
        report.display()
    );
}

#[cfg(feature = "ros")]
#[test]
fn the_node_stops_within_a_second_of_sigint_during_its_fill() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("interrupt_node");
    let cache = dir.join("fills");
    std::fs::create_dir_all(&cache).unwrap();
    let mut child = Command::new(BIN)
        .arg("node")
        .args(slow_fill(&cache))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .env("ROS_DOMAIN_ID", "87")
        .env("RUST_LOG", "warn")
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3000));
    assert!(child.try_wait().unwrap().is_none(), "the node ended early");
    let sent = signal(&child, "INT");
    let (status, took) = wait_exit(&mut child, sent, Duration::from_secs(30));
    eprintln!("node: SIGINT during the fill: exit {status} after {took:?}");
    assert!(status.success(), "node exit after SIGINT: {status}");
    assert!(took < STOP_BOUND, "the node stopped {took:?} after SIGINT");
    let cached: Vec<_> = std::fs::read_dir(&cache).unwrap().collect();
    assert!(
        cached.is_empty(),
        "an interrupted fill was cached: {cached:?}"
    );
}

#[test]
fn sigint_during_a_study_exits_130_and_marks_its_cases_interrupted() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let out = scratch("interrupt_study");
    let mut child = Command::new(BIN)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["study", "paper", "--quick", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .env("RUST_LOG", "warn")
        .spawn()
        .unwrap();
    // A fresh out dir: the shared fill is made from scratch, several seconds.
    std::thread::sleep(Duration::from_millis(3000));
    assert!(
        child.try_wait().unwrap().is_none(),
        "finished before the signal"
    );
    let sent = signal(&child, "INT");
    let (status, took) = wait_exit(&mut child, sent, Duration::from_secs(60));
    eprintln!("study: SIGINT in the shared fill: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(130), "exit code after SIGINT");
    // Every case still writes its (partial) outputs and figures, then the report: a few
    // seconds at most on a loaded host, against minutes for the quick study.
    assert!(
        took < Duration::from_secs(5),
        "stopped {took:?} after SIGINT"
    );
    let report = std::fs::read_to_string(out.join("REPORT.md")).expect("REPORT.md");
    assert!(
        report.contains("**Interrupted** (SIGINT/SIGTERM)") && report.contains("baseline"),
        "REPORT.md is not marked interrupted:\n{report}"
    );
    let record: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("baseline/case.json")).expect("baseline/case.json"),
    )
    .unwrap();
    // Marked, so a resumed study runs the case again.
    assert_eq!(record["interrupted"], true);
    assert_eq!(summary(&out.join("baseline"))["interrupted"], true);
}
