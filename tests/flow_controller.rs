//! examples/flow_controller.rs closing the loop on the real `silo-dem node` (the small, fast
//! silo: 600 particles, 0.2 m wide), two processes on a domain of their own: the setpoint is
//! stepped (through the controller's own parameter service, as `ros2 param set` does) from one
//! reachable rate to another and the measured rate must settle inside a band within a stated
//! time; a setpoint beyond what the insert can give saturates the command at the height
//! descriptor's upper limit and holds it there; the controller's recording opens with
//! `silo-dem report`, which draws setpoint, rate and insert height together.
//! Figures behind the constants: docs/flow_control.md.
#![cfg(all(feature = "ros", feature = "record"))]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::node_process::{domain, manifest_dir, param_client, scratch_dir, test_node, Node};
use ros2_client::{MessageTypeName, Name};
use silo_dem::config::ParameterValue;
use silo_dem::msg::FlowControl;
use silo_dem::ros::param_client::ParamClient;

/// Setpoints (kg/s): the fast silo gives about 0.10 at 0.04 m and 0.16 at 0.06 m.
const FIRST: f64 = 0.10;
const SECOND: f64 = 0.15;
/// Beyond the 0.19 kg/s of an insert high in the bin.
const UNREACHABLE: f64 = 0.5;
/// After a step the rate (0.5 s window) must stay within BAND of the setpoint for HOLD_S of
/// simulated time, in a window that starts SETTLE_S after the step or, if a passing excursion
/// breaks that one, up to RETRY_S later (in steps of half a second). Measured: the band holds
/// from 1.6–1.8 s after the step on; one CI run of 19 on record saw an excursion of 0.020 kg/s in
/// [+3 s, +4 s] (docs/flow_control.md). A ringing, biased or wrong-signed loop fails it all the
/// same.
const BAND: f64 = 0.015;
const SETTLE_S: f64 = 3.0;
const HOLD_S: f64 = 1.0;
const RETRY_S: f64 = 2.0;
/// Simulated time after the unreachable step by which the command must sit at the limit: the
/// integrator ramps at ki·e ≈ 0.25 × (0.5 − 0.2) = 0.075 m/s, so about 0.55 m / 0.075 m/s =
/// 7.3 s (measured: 7.29 s).
const SATURATE_S: f64 = 9.0;

fn examples_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let profile_dir = exe.parent().and_then(Path::parent).expect("profile dir");
    let target_dir = profile_dir.parent().expect("target dir");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--example", "flow_controller", "--manifest-path"])
        .arg(manifest_dir().join("Cargo.toml"))
        .arg("--target-dir")
        .arg(target_dir);
    if profile_dir.file_name().is_some_and(|n| n == "release") {
        cmd.arg("--release");
    }
    assert!(cmd.status().expect("cargo build").success());
    profile_dir.join("examples")
}

struct Controller(Child);
impl Drop for Controller {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn interrupt(child: &mut Child) {
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let end = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "process did not end after SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    }
}

type Trace = Arc<Mutex<Vec<FlowControl>>>;

fn stamp(m: &FlowControl) -> f64 {
    m.header.stamp.as_nanos() as f64 * 1e-9
}

/// Waits (wall time, bounded) until the trace reaches simulated time `t`; a stall names the
/// last sample and the node's warnings and errors (a solver that stopped says why there).
fn wait_until(trace: &Trace, t: f64, node: &Node) {
    let end = Instant::now() + Duration::from_secs(480);
    loop {
        let last = trace.lock().unwrap().last().cloned();
        if last.as_ref().is_some_and(|m| stamp(m) >= t) {
            return;
        }
        if Instant::now() >= end {
            let log: Vec<String> = node
                .drain_log()
                .lines()
                .filter(|l| (l.contains("ERROR") || l.contains("WARN")) && !l.contains("wrappers"))
                .map(str::to_string)
                .collect();
            panic!(
                "the controller trace did not reach t = {t} s; last sample {last:?}; node:\n{}",
                log.join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn window(trace: &Trace, from: f64, to: f64) -> Vec<FlowControl> {
    trace
        .lock()
        .unwrap()
        .iter()
        .filter(|m| (from..=to).contains(&stamp(m)))
        .cloned()
        .collect()
}

fn assert_settled(trace: &Trace, setpoint: f64, step_at: f64, node: &Node) {
    let mut tried = Vec::new();
    let mut delay = SETTLE_S;
    while delay <= SETTLE_S + RETRY_S {
        let (from, to) = (step_at + delay, step_at + delay + HOLD_S);
        wait_until(trace, to, node);
        let w = window(trace, from, to);
        assert!(w.len() > 10, "{} samples in [{from}, {to}] s", w.len());
        let worst = w
            .iter()
            .map(|m| (m.mass_kg_per_s - setpoint).abs())
            .fold(0.0, f64::max);
        println!("setpoint {setpoint} kg/s stepped at {step_at:.2} s: worst |error| {worst:.4} kg/s in [{from:.2}, {to:.2}] s, height {:.4} m", w.last().unwrap().height_above_orifice_m);
        if worst <= BAND {
            return;
        }
        tried.push(format!("[{from:.2}, {to:.2}] s: worst {worst:.4}"));
        delay += 0.5;
    }
    panic!(
        "rate not within {BAND} kg/s of {setpoint} for {HOLD_S} s in any window from {SETTLE_S} to {} s after the step at {step_at} s: {}",
        SETTLE_S + RETRY_S + HOLD_S,
        tried.join("; ")
    );
}

/// The two reachable steps, then the unreachable one: some 20 s of simulated time, 106 and
/// 141 s of wall time in all (node start and the example's build check included) in two runs
/// on the shared 2-core machine.
#[test]
fn holds_a_stepped_setpoint_and_saturates_an_unreachable_one() {
    closed_loop();
}

fn closed_loop() {
    let d = domain(4);
    let dir = scratch_dir("flow_controller");
    let node_mcap = dir.join("node.mcap");
    let flow_mcap = dir.join("flow.mcap");
    let node = Node::start(d, &["--record", node_mcap.to_str().unwrap()], &[]);
    let mut controller = Controller(
        Command::new(examples_dir().join("flow_controller"))
            .args(["--record", flow_mcap.to_str().unwrap()])
            .args(["--ros-args", "-p"])
            .arg(format!("target_mass_rate_kg_per_s:={FIRST}"))
            .env("ROS_DOMAIN_ID", d.to_string())
            .env("RUST_LOG", "info,rustdds=warn,ros2_client=warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the flow controller"),
    );

    // The test's own node: the controller's topic, its parameter service, the silo's descriptor.
    let mut own = test_node(d, "flow_controller_test");
    let topic = own
        .create_topic(
            &Name::parse("/flow_controller/flow_control").unwrap(),
            MessageTypeName::new("silo_dem", "FlowControl"),
            &ros2_client::DEFAULT_SUBSCRIPTION_QOS,
        )
        .unwrap();
    let sub = own
        .create_subscription::<FlowControl>(&topic, None)
        .unwrap();
    let trace: Trace = Arc::default();
    let sink = trace.clone();
    std::thread::spawn(move || loop {
        match sub.take() {
            Ok(Some((m, _))) => sink.lock().unwrap().push(m),
            _ => std::thread::sleep(Duration::from_millis(2)),
        }
    });
    let timeout = Duration::from_secs(20);
    let silo = param_client(&mut own, "/silo_dem", timeout);
    let limits = silo.double_range("insert.height_above_orifice_m").unwrap();
    let control = param_client(&mut own, "/flow_controller", timeout);

    wait_until(&trace, 0.5, &node);
    let start = stamp(trace.lock().unwrap().first().unwrap());
    assert_settled(&trace, FIRST, start, &node);

    let step_at = stamp(trace.lock().unwrap().last().unwrap());
    control
        .set_one("target_mass_rate_kg_per_s", ParameterValue::Double(SECOND))
        .unwrap();
    assert_eq!(
        control.get_double("target_mass_rate_kg_per_s").unwrap(),
        SECOND
    );
    assert_settled(&trace, SECOND, step_at, &node);

    saturates(&trace, &control, &silo, limits.to, &node);

    interrupt(&mut controller.0);
    let out = dir.join("report");
    let status = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .arg("report")
        .arg(&flow_mcap)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    assert!(out.join("flow_control.png").is_file());
    let rec = silo_dem::record::report::read_recording(&flow_mcap).unwrap();
    assert!(rec.flow_control.len() > 50 && rec.stopped.is_none());
}

/// Steps the setpoint beyond what the insert can do: the command ramps to the descriptor's
/// limit, never falls back, and stays there.
fn saturates(trace: &Trace, control: &ParamClient, silo: &ParamClient, limit: f64, node: &Node) {
    let sat_at = stamp(trace.lock().unwrap().last().unwrap());
    control
        .set_one(
            "target_mass_rate_kg_per_s",
            ParameterValue::Double(UNREACHABLE),
        )
        .unwrap();
    // The integrator ramps the command up (ki·e ≈ 0.075 m/s) and stops at the limit.
    wait_until(trace, sat_at + SATURATE_S + 1.0, node);
    let ramp = window(trace, sat_at, sat_at + SATURATE_S + 1.0);
    for pair in ramp.windows(2) {
        // No oscillation: the command only rises, never falls back.
        assert!(
            pair[1].command_height_above_orifice_m >= pair[0].command_height_above_orifice_m,
            "{pair:?}"
        );
    }
    let reached = ramp
        .iter()
        .find(|m| m.command_height_above_orifice_m == limit)
        .map(|m| stamp(m) - sat_at);
    let last = ramp.last().unwrap();
    println!(
        "unreachable {UNREACHABLE} kg/s stepped at {sat_at:.2} s: command at the limit {limit:.4} m {reached:?} s after the step; at {:.2} s rate {:.4} kg/s, height {:.4} m",
        stamp(last),
        last.mass_kg_per_s,
        last.height_above_orifice_m
    );
    let w = window(trace, sat_at + SATURATE_S, sat_at + SATURATE_S + 1.0);
    assert!(w.len() > 10);
    for m in &w {
        // At the descriptor's limit and held there.
        assert_eq!(m.command_max_m, limit);
        assert_eq!(m.command_height_above_orifice_m, limit, "{m:?}");
        assert!(m.saturated && m.mass_kg_per_s < UNREACHABLE);
    }
    assert_eq!(
        silo.get_double("insert.height_above_orifice_m").unwrap(),
        limit
    );
}
