#![cfg(all(feature = "ros", feature = "record"))]
//! A managed node (`silo-dem node --lifecycle`, a small fast silo) driven by the independent
//! Cyclone DDS Python peer: the lifecycle walk configure → activate → deactivate → activate →
//! shutdown with its states, transition events, refusals and quiet topics, and the SimulateSteps
//! action (and StepSimulation) advancing /clock by exactly N·time_step_s, step by step. The
//! shutdown must end the process cleanly, with the recording finished.
//!
//! Needs `SILO_DEM_PYTHON` = a Python with `cyclonedds` (tests/run.sh sets it).

mod common;

use std::time::Duration;

use common::node_process::{domain, peer_output, scratch_dir, Node, FAST_INSERT};

#[test]
fn cyclone_peer_walks_the_lifecycle_and_simulates_steps() {
    let domain = domain(0);
    let record = scratch_dir("lifecycle").join("managed.mcap");
    // The same small silo as tests/ros_peer.rs (and so the same cached fill).
    let args: Vec<&str> = ["--lifecycle"]
        .iter()
        .chain(&FAST_INSERT)
        .chain(&["--record", record.to_str().unwrap()])
        .copied()
        .collect();
    let mut node = Node::spawn(domain, &args, &[]);
    // Up, unconfigured: no solver yet (it starts at configure).
    let mut log = node.wait_for_line("come up as a managed node", Duration::from_secs(30), |l| {
        l.contains("managed node, unconfigured")
    });
    assert!(
        !log.iter().any(|l| l.contains("discharging")),
        "a managed node must not fill before configure:\n{}",
        log.join("\n")
    );

    let (peer_passed, text) = peer_output("lifecycle_peer_test.py", domain, &[]);

    // The shutdown transition ends the process by itself.
    let status = node.try_wait_exit(Duration::from_secs(20));
    log.extend(node.log.try_iter());
    assert!(peer_passed, "Python peer failed:\n{text}");
    let status = status.unwrap_or_else(|| {
        panic!(
            "the node did not exit within 20 s of the shutdown transition:\n{}",
            log.join("\n")
        )
    });
    assert!(
        status.success(),
        "node exit status {status}:\n{}",
        log.join("\n")
    );
    assert!(
        log.iter()
            .any(|l| l.contains("recording") && l.contains("closed")),
        "the recording was not finished at shutdown:\n{}",
        log.join("\n")
    );
    every_step_is_on_the_recorded_clock(&text, &record);
}

/// The peer printed the SimulateSteps / StepSimulation windows (start time, steps); the
/// recording (lossless, unlike DDS keep-last-1) must hold /clock at every one of those steps.
fn every_step_is_on_the_recorded_clock(peer_output: &str, record: &std::path::Path) {
    let line = peer_output
        .lines()
        .find(|l| l.contains("step_windows"))
        .expect("the peer printed its step windows");
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    let dt_ns = v["time_step_s"].as_f64().unwrap() * 1e9;
    let bytes = std::fs::read(record).unwrap();
    let mut clocks = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/clock" {
            clocks.push(
                silo_dem::msg::decode_cdr::<silo_dem::msg::Clock>(&m.data)
                    .unwrap()
                    .clock
                    .as_nanos() as i64,
            );
        }
    }
    clocks.sort_unstable();
    for w in v["step_windows"].as_array().unwrap() {
        let start = w["start_ns"].as_i64().unwrap();
        let n = w["n"].as_u64().unwrap();
        let missing: Vec<u64> = (1..=n)
            .filter(|k| {
                let t = start + (*k as f64 * dt_ns).round() as i64;
                let i = clocks.partition_point(|c| *c < t - 1);
                clocks.get(i).is_none_or(|c| (c - t).abs() > 1)
            })
            .collect();
        assert!(
            missing.is_empty(),
            "window from {start} ns, {n} steps: no /clock recorded at steps {:?}",
            &missing[..missing.len().min(20)]
        );
    }
}
