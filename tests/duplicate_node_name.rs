//! Two `silo-dem node` processes on one DDS domain: a second node under a fully qualified
//! name already on the graph refuses to start, naming the name and the remap, unless
//! `--allow-duplicate-name`; other names and namespaces start side by side.

mod common;

use common::node_process::{domain, Node};
use std::time::Duration;

/// Paced and on one thread: several nodes share the test machine.
const LIGHT: [&str; 6] = [
    "--set",
    "solver.threads=1",
    "--set",
    "real_time_factor=0.02",
    "--set",
    "shm.enabled=false",
];

#[test]
fn a_second_node_of_the_same_name_is_refused_unless_allowed() {
    let d = domain(0);
    let first = Node::start(d, &LIGHT, &[]);
    let (status, log) = Node::spawn(d, &LIGHT, &[]).wait_exit(Duration::from_secs(60));
    assert!(!status.success(), "the duplicate started: {status}\n{log}");
    assert!(
        log.contains("another node named /silo_dem is already on the ROS graph")
            && log.contains("-r __node:=silo_dem_2")
            && log.contains("--allow-duplicate-name"),
        "no clear refusal:\n{log}"
    );
    assert!(
        !log.contains("discharging"),
        "the duplicate got as far as the fill:\n{log}"
    );
    let mut allowed = LIGHT.to_vec();
    allowed.push("--allow-duplicate-name");
    let second = Node::start(d, &allowed, &[]);
    assert!(second.interrupt(Duration::from_secs(20)).success());
    assert!(first.interrupt(Duration::from_secs(20)).success());
}

#[test]
fn other_names_and_namespaces_do_not_clash() {
    let d = domain(1);
    let a = Node::start(d, &LIGHT, &["-r", "__node:=silo_a", "--"]);
    let b = Node::start(d, &LIGHT, &["-r", "__node:=silo_b", "--"]);
    let c = Node::start(
        d,
        &LIGHT,
        &["-r", "__node:=silo_a", "-r", "__ns:=/plant2", "--"],
    );
    for node in [c, b, a] {
        assert!(node.interrupt(Duration::from_secs(20)).success());
    }
}
