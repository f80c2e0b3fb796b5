//! One large `set_parameters` request must not hold the parameter services or the shutdown:
//! 1,000 and 10,000 entries are refused whole with the reason (more entries than declared
//! parameters), a repeated name is refused, every declared parameter at once is answered, and
//! a get sent meanwhile is answered (tests/python/large_request_peer.py, Cyclone DDS). Then a
//! clean stop logs no ERROR line and the Cyclone requests no `related_sample_identity` WARN.
//!
//! Needs `SILO_DEM_PYTHON` (tests/run.sh sets it).

mod common;

use common::node_process::{domain, run_peer, Node};
use std::time::{Duration, Instant};

#[test]
fn large_requests_are_answered_fast_and_a_clean_stop_logs_no_error() {
    let d = domain(0);
    let node = Node::start(d, &["--set", "solver.threads=1"], &[]);
    run_peer("large_request_peer.py", d, &[]);
    let sent = Instant::now();
    let (status, log) = {
        let status = std::process::Command::new("kill")
            .args(["-INT", &node.child.id().to_string()])
            .status()
            .expect("kill");
        assert!(status.success());
        node.wait_exit(Duration::from_secs(20))
    };
    eprintln!("node stopped {:?} after SIGINT", sent.elapsed());
    assert!(status.success(), "exit status {status}\n{log}");
    let errors: Vec<&str> = log.lines().filter(|l| l.contains(" ERROR ")).collect();
    assert!(
        errors.is_empty(),
        "ERROR lines on a clean stop:\n{}",
        errors.join("\n")
    );
    assert!(
        !log.contains("related_sample_identity missing"),
        "the Cyclone requests' identity warning is back:\n{log}"
    );
    // The refusals are logged once per request, not once per entry.
    let refusals = log.matches("parameter request refused").count();
    assert!(
        (1..=10).contains(&refusals),
        "{refusals} refusal lines\n{log}"
    );
}
