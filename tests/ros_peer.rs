//! Starts the real `silo-dem node` (a small, fast silo) and runs the Cyclone DDS Python peer
//! against it: topics, parameters, co-simulation services, malformed requests, the parameter
//! lock with a remapped name, and the MCAP recording a SIGINT leaves behind.
//!
//! Needs `SILO_DEM_PYTHON` = a Python with `cyclonedds` and `mcap` installed (tests/run.sh sets
//! it to its venv; tests/python/requirements.txt).

mod common;

use std::path::Path;
use std::time::Duration;

use common::node_process::{domain, run_peer, scratch_dir, Node, FAST_INSERT};

const PEER: &str = "ros_peer_test.py";

/// The small fast silo (about 90 µs per step on one core, fill cached), with an insert that
/// moves fast enough for the test to see it arrive; returns once the solver is discharging.
fn start(domain: u16, extra: &[&str], ros_args: &[&str]) -> Node {
    let args: Vec<&str> = FAST_INSERT.iter().chain(extra).copied().collect();
    Node::start(domain, &args, ros_args)
}

fn check_recording(file: &Path, node: &str) {
    assert!(file.exists(), "{} missing", file.display());
    run_peer(
        PEER,
        0,
        &["--check-mcap", file.to_str().unwrap(), "--node", node],
    );
}

#[test]
fn cyclone_peer_against_the_node() {
    let d = domain(0);
    let bag = scratch_dir("bag").join("run");
    let node = start(d, &["--record-bag", bag.to_str().unwrap()], &[]);
    run_peer(PEER, d, &[]);
    let status = node.interrupt(Duration::from_secs(20));
    assert!(status.success(), "node exit status after SIGINT: {status}");
    assert!(bag.join("metadata.yaml").exists(), "bag metadata.yaml");
    check_recording(&bag.join("run_0.mcap"), "/silo_dem");
}

#[test]
fn locked_and_remapped_node_refuses_changes_and_records() {
    let d = domain(1);
    let file = scratch_dir("locked").join("locked.mcap");
    let node = start(
        d,
        &["--lock-parameters", "--record", file.to_str().unwrap()],
        &["-r", "__node:=silo_locked", "-r", "__ns:=/plant1", "--"],
    );
    run_peer(
        PEER,
        d,
        &["--node", "/plant1/silo_locked", "--expect-locked"],
    );
    let status = node.interrupt(Duration::from_secs(20));
    assert!(status.success(), "node exit status after SIGINT: {status}");
    check_recording(&file, "/plant1/silo_locked");
}
