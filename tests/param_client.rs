//! `silo_dem::ros::param_client` against the real `silo-dem node` (the small, fast silo) on a
//! domain of its own: get, describe with the geometric height range, an accepted set that the
//! node then reports, a refused set with the node's reason, and a timeout for a node that is
//! not there.
#![cfg(feature = "ros")]

mod common;

use std::time::{Duration, Instant};

use common::node_process::{domain, param_client, test_node, Node};
use silo_dem::config::ParameterValue;
use silo_dem::ros::param_client::ParamClientError;

const HEIGHT: &str = "insert.height_above_orifice_m";

#[test]
fn gets_describes_and_sets_parameters_of_the_node() {
    let d = domain(0);
    let _node = Node::start(d, &[], &[]);
    let mut own = test_node(d, "param_client_test");
    let client = param_client(&mut own, "/silo_dem", Duration::from_secs(20));

    assert_eq!(client.get_double(HEIGHT).unwrap(), 0.06);
    let range = client.double_range(HEIGHT).unwrap();
    // The geometric range, not the table's [0, 50] m: the outlet passage bounds it below,
    // the silo's 0.7 m top above.
    assert!(
        range.from > 0.02 && range.from < 0.04 && range.to > 0.3 && range.to < 0.7,
        "{range:?}"
    );

    client
        .set_one(HEIGHT, ParameterValue::Double(0.05))
        .unwrap();
    assert_eq!(client.get_double(HEIGHT).unwrap(), 0.05);

    // Below the range: refused with the node's reason, and nothing changed.
    match client.set_one(HEIGHT, ParameterValue::Double(range.from - 0.005)) {
        Err(ParamClientError::Refused { name, reason }) => {
            assert_eq!(name, HEIGHT);
            assert!(reason.contains("infeasible"), "{reason}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(client.get_double(HEIGHT).unwrap(), 0.05);
    assert!(matches!(
        client.set_one("silo.width_m", ParameterValue::Double(0.3)),
        Err(ParamClientError::Refused { .. })
    ));
    assert!(matches!(
        client.double_range("no.such.key"),
        Err(ParamClientError::NotSet { .. })
    ));

    let absent = param_client(&mut own, "/nobody_here", Duration::from_millis(1200));
    let t0 = Instant::now();
    match absent.get_double(HEIGHT) {
        Err(ParamClientError::Timeout { service, .. }) => {
            assert_eq!(service, "/nobody_here/get_parameters")
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    assert!(t0.elapsed() < Duration::from_secs(3));
}
