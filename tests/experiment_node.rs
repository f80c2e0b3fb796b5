//! `silo-dem experiment PLAN.yaml --node /silo_dem` (issue #16): the same two-step plan played
//! against a running node (the reduced silo, on a domain of its own) and as a batch run. The
//! node's insert parameters end at the plan's last values, experiment.json has the batch's
//! keys (low-speed fraction null: the node does not publish it), and each step's rate agrees
//! with the batch run's: |Δ| ≤ 3 σ_combined, σ_combined = √(σ_node² + σ_batch²), each σ the
//! batch-means standard error of its window (two independent windows of the same steady
//! flow, so 3 σ is a 0.3 % false-alarm bound per step).
#![cfg(feature = "ros")]

mod common;

use std::process::Command;
use std::time::Duration;

use common::node_process::{domain, param_client, test_node, Node};
use common::scratch::scratch;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_silo-dem");

/// The reduced silo of tests/experiment.rs, for the batch run (the node gets the same keys).
const SMALL: [(&str, &str); 7] = [
    ("silo.outlet_width_m", "0.05"),
    ("insert.base_radius_m", "0.02"),
    ("insert.height_above_orifice_m", "0.03"),
    ("insert.max_translation_speed_m_per_s", "0.05"),
    ("discharge.rate_window_s", "0.2"),
    ("measure.output_interval_s", "0.025"),
    ("solver.threads", "1"),
];

const STEPS: &str = "settle_s: 0.2
hold_s: 0.4
steps:
  - set: {insert.height_above_orifice_m: 0.045}
    settle_s: 0.3
  - set: {insert.height_above_orifice_m: 0.04, insert.vertex_angle_deg: 70}
";

fn steps(out: &std::path::Path) -> Vec<Value> {
    let text = std::fs::read_to_string(out.join("experiment.json")).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["interrupted"], false, "{json}");
    json["steps"].as_array().unwrap().clone()
}

#[test]
fn a_plan_played_on_the_node_sets_its_parameters_and_agrees_with_the_batch_run() {
    let dir = scratch("experiment_node");
    let d = domain(1);
    let sets: Vec<String> = SMALL.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let mut extra: Vec<&str> = Vec::new();
    for s in &sets {
        extra.extend(["--set", s.as_str()]);
    }
    let _node = Node::start(d, &extra, &[]);

    // The batch plan carries the node's configuration (fast_silo_args + SMALL) as its `set`.
    let cache = common::node_process::manifest_dir().join("target/silo-dem-fills");
    let mut plan = format!(
        "set:\n  particles.count: 600\n  silo.width_m: 0.2\n  fill.cache_dir: {}\n",
        cache.display()
    );
    for (k, v) in SMALL {
        plan.push_str(&format!("  {k}: {v}\n"));
    }
    plan.push_str(STEPS);
    let plan_path = dir.join("plan.yaml");
    std::fs::write(&plan_path, plan).unwrap();

    let node_out = dir.join("node");
    let result = Command::new(BIN)
        .args(["experiment"])
        .arg(&plan_path)
        .args(["--node", "/silo_dem", "--out"])
        .arg(&node_out)
        .env("ROS_DOMAIN_ID", d.to_string())
        .env("RUST_LOG", "info,rustdds=warn,ros2_client=warn")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    assert!(
        stderr.contains("config/set"),
        "the ignored set is warned: {stderr}"
    );

    // The node's insert parameters are the plan's last values.
    let mut own = test_node(d, "experiment_node_test");
    let client = param_client(&mut own, "/silo_dem", Duration::from_secs(20));
    assert_eq!(
        client.get_double("insert.height_above_orifice_m").unwrap(),
        0.04
    );
    assert_eq!(client.get_double("insert.vertex_angle_deg").unwrap(), 70.0);

    let batch_out = dir.join("batch");
    let result = Command::new(BIN)
        .args(["experiment"])
        .arg(&plan_path)
        .arg("--out")
        .arg(&batch_out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    for f in [
        "experiment.csv",
        "rate_vs_height.png",
        "pressure_profile.png",
        "timeseries.png",
    ] {
        assert!(node_out.join(f).is_file(), "{f}");
    }

    let (on_node, batch) = (steps(&node_out), steps(&batch_out));
    assert_eq!(on_node.len(), 2);
    let targets = [(60.0, 0.045, 0.3), (70.0, 0.04, 0.2)];
    for (i, (n, b)) in on_node.iter().zip(&batch).enumerate() {
        let keys: Vec<&String> = b.as_object().unwrap().keys().collect();
        let node_keys: Vec<&String> = n.as_object().unwrap().keys().collect();
        assert_eq!(node_keys, keys, "step {i}: the batch run's keys");
        assert!(n["low_speed_area_fraction"].is_null(), "{n}");
        let num = |s: &Value, k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k}: {s}"));
        let (angle, height, settle) = targets[i];
        assert_eq!(n["set"], b["set"]);
        assert!((num(n, "vertex_angle_deg") - angle).abs() < 1e-9, "{n}");
        assert!(
            (num(n, "height_above_orifice_m") - height).abs() < 1e-9,
            "{n}"
        );
        assert!(
            num(n, "t_start_s") >= num(n, "t_arrived_s") + settle - 1e-9,
            "{n}"
        );
        assert!(num(n, "t_end_s") - num(n, "t_start_s") >= 0.4 - 1e-9, "{n}");
        for side in ["left", "right"] {
            let p = n["mean_segment_pressure_pa"][side].as_array().unwrap();
            assert!(
                !p.is_empty() && p.iter().all(|v| v.as_f64().unwrap() >= 0.0),
                "{n}"
            );
        }
        assert!(num(n, "insert_force_n").is_finite(), "{n}");
        let (rn, sn) = (
            num(n, "discharge_rate_particles_per_s"),
            num(n, "discharge_rate_se_particles_per_s"),
        );
        let (rb, sb) = (
            num(b, "discharge_rate_particles_per_s"),
            num(b, "discharge_rate_se_particles_per_s"),
        );
        let sigma = (sn * sn + sb * sb).sqrt();
        assert!(rn > 50.0 && sn > 0.0, "step {i}: node {rn} ± {sn}");
        assert!(
            (rn - rb).abs() <= 3.0 * sigma,
            "step {i}: node {rn:.1} ± {sn:.1} vs batch {rb:.1} ± {sb:.1} particles/s"
        );
        eprintln!("step {i}: node {rn:.1} ± {sn:.1}, batch {rb:.1} ± {sb:.1} particles/s");
    }
}

/// A node that refuses the set (`--lock-parameters`): the run stops with the node's reason,
/// naming the step and the key, and writes no experiment.json.
#[test]
fn a_refused_set_stops_the_run_naming_the_step_and_the_key() {
    let dir = scratch("experiment_node_refused");
    let d = domain(0);
    let _node = Node::start(d, &["--lock-parameters"], &[]);
    let plan_path = dir.join("plan.yaml");
    std::fs::write(
        &plan_path,
        "settle_s: 0.2\nhold_s: 0.5\nsteps:\n  - set: {insert.height_above_orifice_m: 0.045}\n",
    )
    .unwrap();
    let out = dir.join("out");
    let result = Command::new(BIN)
        .args(["experiment"])
        .arg(&plan_path)
        .args(["--node", "/silo_dem", "--out"])
        .arg(&out)
        .env("ROS_DOMAIN_ID", d.to_string())
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "{stderr}");
    assert!(
        stderr.contains("step 0, insert.height_above_orifice_m: the node refused the set")
            && stderr.contains("locked"),
        "{stderr}"
    );
    assert!(!out.join("experiment.json").exists());
}
