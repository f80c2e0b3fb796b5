//! `silo-dem node` under `mpirun` (feature `mpi`): the ROS 2 node on rank 0, the silo over
//! the ranks. An independent Cyclone DDS peer (tests/python/mpi_node_peer.py) drives a
//! paused node through the co-simulation services (StepSimulation, a live insert move,
//! StepSimulation again) and writes what it received; the node over 1 and 2 ranks must
//! publish bitwise what one process publishes. A managed node (`--lifecycle`) walked as a
//! lifecycle manager walks it (configure, activate, deactivate, cleanup, configure again with
//! a changed insert, shutdown) does too, in every phase. SIGINT on rank 0 ends every rank with
//! status 0 and leaves a readable recording; what the ranks do not run is refused, at
//! start-up and live.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::node_process::{domain, python, Node};

/// A small cylindrical silo with its insert (2,000 spheres of twice the paper's diameters,
/// the time step scaled with the collision time), as tests/mpi.rs runs it; recirculating
/// (the node's default), one thread (the ranks run one each), topics at 100 Hz of simulation
/// time, started paused.
fn silo_args(fills: &Path) -> Vec<String> {
    let sets = [
        "silo.geometry=cylindrical".to_string(),
        "particles.size_scale=2".into(),
        "time_step_s=1.4909e-5".into(),
        "silo.width_m=0.3".into(),
        "silo.outlet_width_m=0.1".into(),
        "particles.count=2000".into(),
        "fill.max_settle_time_s=0.4".into(),
        format!("fill.cache_dir={}", fills.display()),
        "solver.threads=1".into(),
        "publish_rate_hz=100".into(),
        "paused=true".into(),
    ];
    sets.iter()
        .flat_map(|s| ["--set".to_string(), s.clone()])
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("mpi_node")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The fills of every test here (the first run makes it; the ranks load it).
fn fills() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_node_fills")
}

/// `silo-dem node ARGS` as one process (`ranks` None) or under `mpirun -np ranks` (as root
/// and with more ranks than cores, as CI runs it), on `domain`.
fn node_command(ranks: Option<usize>, domain: u16, args: &[String]) -> Command {
    let mut cmd = common::ranks::silo_dem_command(ranks);
    cmd.arg("node")
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RUST_LOG", "info,rustdds=warn,ros2_client=warn")
        .env("RUST_BACKTRACE", "0")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

/// The process to send SIGINT to: the node itself, or rank 0 under mpirun (its pid from
/// its first log line).
fn sigint_target(node: &mut Node, ranks: Option<usize>) -> u32 {
    if ranks.is_none() {
        return node.child.id();
    }
    let lines = node.wait_for_line("say rank 0's pid", Duration::from_secs(60), |l| {
        l.contains("MPI rank 0 of")
    });
    let line = lines.last().unwrap();
    let at = line.find("(pid ").expect("pid") + 5;
    line[at..]
        .split(')')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no pid in {line}"))
}

fn sigint(pid: u32) {
    let status = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status()
        .expect("run kill");
    assert!(status.success(), "kill -INT {pid}");
}

/// Runs the peer against the node on `domain`: `steps` before and after the insert is set to
/// 0.08 m, and `extra` arguments; what it wrote.
fn run_peer(domain: u16, out: &Path, steps: [u64; 2], extra: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/mpi_node_peer.py");
    let run = Command::new(python())
        .arg(&script)
        .args(["--domain", &domain.to_string(), "--out"])
        .arg(out)
        .args(["--steps-before", &steps[0].to_string(), "--height", "0.08"])
        .args(["--steps-after", &steps[1].to_string()])
        .args(extra)
        .output()
        .expect("run the peer");
    assert!(
        run.status.success(),
        "peer: {}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

/// The co-simulation drive: 6,000 steps, the insert raised, 6,000 steps, reset, 3,000 steps.
fn drive(domain: u16, out: &Path) -> serde_json::Value {
    run_peer(domain, out, [6000, 6000], &["--steps-after-reset", "3000"])
}

/// A node (one process or `ranks`) driven by the peer (6,000 steps, the insert raised,
/// 6,000 steps, ResetSimulation, 3,000 steps), then stopped by SIGINT (on rank 0);
/// what the peer received, the exit status and the node's log.
fn driven_node(
    ranks: Option<usize>,
    name: &str,
    extra: &[&str],
) -> (serde_json::Value, std::process::ExitStatus, String) {
    let dir = scratch(name);
    let domain = domain(if ranks.is_some() { 1 } else { 0 });
    let mut args = silo_args(&fills());
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut node = Node::spawn_command(node_command(ranks, domain, &args));
    let pid = sigint_target(&mut node, ranks);
    let received = drive(domain, &dir.join("peer.json"));
    sigint(pid);
    let (status, log) = ended(node, ranks, "SIGINT");
    (received, status, log)
}

/// The exit status of `node` (within 60 s of `after`) and its log.
fn ended(mut node: Node, ranks: Option<usize>, after: &str) -> (std::process::ExitStatus, String) {
    let status = node
        .try_wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| {
            panic!(
                "{ranks:?} ranks: no exit after {after}\n{}",
                node.drain_log()
            )
        });
    (status, node.drain_log())
}

/// What the peer received and the ranks must publish as one process does: the `/clock` after
/// each step call, every sample of the topics and the `/diagnostics` of the last state.
const PUBLISHED: [&str; 5] = [
    "clocks",
    "wall_pressure",
    "discharge_rate",
    "insert",
    "diagnostics",
];

/// The messages of `topic` in an MCAP file.
fn recorded(path: &Path, topic: &str) -> usize {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mcap::MessageStream::new(&bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a readable message"))
        .filter(|m| m.channel.topic == topic)
        .count()
}

#[test]
fn a_node_over_1_and_2_ranks_recirculating_publishes_bitwise_the_telemetry_of_one_process() {
    let (one, status, log) = driven_node(None, "one", &[]);
    assert!(status.success(), "one process: {status}\n{log}");
    let mut two = serde_json::Value::Null;
    for ranks in [1, 2] {
        let (received, status, log) = driven_node(Some(ranks), &format!("np{ranks}"), &[]);
        assert!(status.success(), "{ranks} ranks: {status}\n{log}");
        for key in PUBLISHED {
            assert_eq!(
                received[key], one[key],
                "{ranks} ranks vs one process: {key}"
            );
        }
        two = received;
    }
    // What was compared holds a discharge, the insert's move and a reset (a run where
    // nothing happens would compare equal too).
    let rates = one["discharge_rate"].as_array().unwrap();
    assert!(rates.len() >= 15, "{rates:?}");
    let count = |r: &serde_json::Value| r["cumulative_particles"].as_u64().unwrap();
    assert!(rates.iter().map(count).max().unwrap() > 0, "{rates:?}");
    assert_eq!(count(rates.last().unwrap()), 0, "no reset: {rates:?}");
    let inserts = one["insert"].as_array().unwrap();
    let heights: Vec<f64> = inserts
        .iter()
        .map(|i| i["height_above_orifice_m"].as_f64().unwrap())
        .collect();
    let highest = heights.iter().copied().fold(f64::MIN, f64::max);
    assert!(highest > heights[0] + 1e-3, "{heights:?}");
    assert_eq!(one["set_height"]["successful"], true, "{one}");
    assert_eq!(two["set_height"]["successful"], true, "{two}");
    // Spheres were put back before the diagnostics (taken before the reset, when the count
    // was at its highest): more in the silo and out of it than it was filled with.
    let in_silo: u64 = one["diagnostics"]["particles in the silo"]
        .as_str()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{one}"));
    let out = rates.iter().map(count).max().unwrap();
    assert!(in_silo + out > 2000, "none put back: {in_silo} + {out}");
    // The ranks take the live switch as one process does.
    for (who, r) in [("one process", &one), ("2 ranks", &two)] {
        assert_eq!(r["set_recirculate"]["successful"], true, "{who}: {r}");
        assert_eq!(r["recirculate_after"], true, "{who}: {r}");
    }
}

/// SIGINT on rank 0 while the silo runs (not paused): every rank leaves its loop, mpirun
/// exits 0, and the recording rank 0 kept is a whole MCAP file.
#[test]
fn sigint_on_rank_0_of_a_running_node_ends_every_rank_with_status_0_and_a_readable_recording() {
    let dir = scratch("sigint");
    let mcap = dir.join("node.mcap");
    let mut args = silo_args(&fills());
    args.extend(["--set".into(), "paused=false".into(), "--record".into()]);
    args.push(mcap.display().to_string());
    let mut node = Node::spawn_command(node_command(Some(2), domain(2), &args));
    let pid = sigint_target(&mut node, Some(2));
    node.wait_for_line("start discharging", Duration::from_secs(240), |l| {
        l.contains("silo_dem::ros::solver") && l.contains("discharging")
    });
    // Some telemetry of the running silo first.
    std::thread::sleep(Duration::from_secs(5));
    sigint(pid);
    let status = node
        .try_wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("no exit after SIGINT\n{}", node.drain_log()));
    let log = node.drain_log();
    assert!(status.success(), "{status}\n{log}");
    assert!(recorded(&mcap, "/silo_dem/wall_pressure") > 0, "{log}");
    assert!(recorded(&mcap, "/clock") > 0, "{log}");
}

/// The lifecycle walk (tests/python/mpi_node_peer.py `--lifecycle`): phases of 4,000, 4,000
/// and (after cleanup and the insert set to 0.08 m) 4,000 steps.
fn walk(domain: u16, out: &Path) -> serde_json::Value {
    run_peer(domain, out, [4000, 4000], &["--lifecycle"])
}

/// A managed node (one process or `ranks`) walked by the peer to its shutdown; what the peer
/// received, the exit status and the node's log.
fn walked_managed_node(
    ranks: Option<usize>,
    name: &str,
) -> (serde_json::Value, std::process::ExitStatus, String) {
    let dir = scratch(name);
    let domain = domain(if ranks.is_some() { 5 } else { 4 });
    let mut args = silo_args(&fills());
    args.push("--lifecycle".into());
    let node = Node::spawn_command(node_command(ranks, domain, &args));
    let received = walk(domain, &dir.join("peer.json"));
    // The shutdown transition ends every rank by itself.
    let (status, log) = ended(node, ranks, "the shutdown transition");
    (received, status, log)
}

/// `key` of the walk's `phase` with one sample per instant and none stamped at the instant
/// where the phase before it settled. Each deactivation sends a sample of its own that repeats
/// that instant (paused: an empty window), and it reaches the peer before or after the peer's
/// cut between the phases as the wall clock has it (seen in CI: one process's phase 1 began
/// with it, the ranks' did not).
fn after_the_cut(walk: &serde_json::Value, phase: usize, key: &str) -> serde_json::Value {
    let samples = &walk["phases"][phase][key];
    let Some(list) = samples.as_array() else {
        return samples.clone();
    };
    let stamp = |s: &serde_json::Value| {
        let t = &s["header"]["stamp"];
        t["sec"]
            .as_u64()
            .zip(t["nanosec"].as_u64())
            .map(|(s, n)| s * 1_000_000_000 + n)
    };
    let before = phase
        .checked_sub(1)
        .and_then(|p| walk["phases"][p]["clocks"].as_array()?.last()?.as_u64());
    let mut seen = std::collections::HashSet::new();
    let kept = list.iter().filter(|s| match stamp(s) {
        Some(t) => Some(t) != before && seen.insert(t),
        None => true,
    });
    serde_json::Value::Array(kept.cloned().collect())
}

#[test]
fn a_managed_node_over_1_and_2_ranks_walks_the_lifecycle_as_one_process() {
    use lifecycle::*;
    let (one, status, log) = walked_managed_node(None, "managed-one");
    assert!(status.success(), "one process: {status}\n{log}");
    let states: Vec<u64> = one["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    let walked = [
        UNCONFIGURED,
        INACTIVE,
        ACTIVE,
        INACTIVE,
        ACTIVE,
        INACTIVE,
        UNCONFIGURED,
        INACTIVE,
        ACTIVE,
    ];
    assert_eq!(states, walked, "{one}");
    assert_eq!(one["set_height"]["successful"], true, "{one}");
    for ranks in [1, 2] {
        let (received, status, log) =
            walked_managed_node(Some(ranks), &format!("managed-np{ranks}"));
        assert!(status.success(), "{ranks} ranks: {status}\n{log}");
        for key in ["states", "answers", "set_height"] {
            assert_eq!(
                received[key], one[key],
                "{ranks} ranks vs one process: {key}"
            );
        }
        for phase in 0..3 {
            for key in PUBLISHED {
                assert_eq!(
                    after_the_cut(&received, phase, key),
                    after_the_cut(&one, phase, key),
                    "{ranks} ranks vs one process: phase {phase}, {key}"
                );
            }
        }
    }
    let answers = one["answers"].as_array().unwrap();
    assert!(answers.iter().all(|a| a == true), "{answers:?}");
    // What was compared: a second phase that resumed where the deactivation stopped, and a
    // third, after cleanup, that is a new silo (t from 0) with the insert set while
    // unconfigured (a run where nothing changes would compare equal too).
    let phases = one["phases"].as_array().unwrap();
    let clock = |p: usize| phases[p]["clocks"][0].as_u64().unwrap();
    assert!(clock(1).abs_diff(2 * clock(0)) <= 1, "{phases:?}");
    assert_eq!(clock(2), clock(0), "{phases:?}");
    let height = |p: usize| {
        phases[p]["insert"][0]["height_above_orifice_m"]
            .as_f64()
            .unwrap()
    };
    assert!((height(0) - 0.06).abs() < 1e-6, "{}", height(0));
    assert!((height(2) - 0.08).abs() < 1e-6, "{}", height(2));
    // Filled with the insert higher: not the first silo again.
    assert_ne!(phases[2]["diagnostics"], phases[0]["diagnostics"]);
    let discharged = |r: &serde_json::Value| r["cumulative_particles"].as_u64().unwrap();
    let rates = phases[1]["discharge_rate"].as_array().unwrap();
    assert!(rates.iter().map(discharged).max().unwrap() > 0, "{rates:?}");
    assert_eq!(phases.len(), 3);
    for (p, phase) in phases.iter().enumerate() {
        let samples = phase["wall_pressure"].as_array().unwrap().len();
        assert!(samples >= 4, "phase {p}: {samples} samples");
        assert!(phase["diagnostics"].is_object(), "phase {p}: {phase}");
    }
}

/// SIGINT on rank 0 of a managed node that was never configured (no solver to stop): the
/// followers, waiting for a configure, are told the end, and mpirun exits 0.
#[test]
fn sigint_on_rank_0_of_an_unconfigured_managed_node_ends_every_rank_with_status_0() {
    let mut args = silo_args(&fills());
    args.push("--lifecycle".into());
    let mut node = Node::spawn_command(node_command(Some(2), domain(6), &args));
    let pid = sigint_target(&mut node, Some(2));
    node.wait_for_line("come up unconfigured", Duration::from_secs(60), |l| {
        l.contains("managed node, unconfigured")
    });
    sigint(pid);
    let (status, log) = ended(node, Some(2), "SIGINT");
    assert!(status.success(), "{status}\n{log}");
    assert!(!log.contains("discharging"), "filled unconfigured: {log}");
}

/// lifecycle_msgs/msg/State ids.
mod lifecycle {
    pub const UNCONFIGURED: u64 = 1;
    pub const INACTIVE: u64 = 2;
    pub const ACTIVE: u64 = 3;
}

/// Before any work, alike on every rank: the planar silo and more than one thread per rank.
#[test]
fn a_node_under_mpirun_refuses_the_planar_silo_and_threads() {
    let refusal = |sets: &[&str]| {
        let mut args = Vec::new();
        for s in sets {
            args.extend(["--set".to_string(), s.to_string()]);
        }
        let out = node_command(Some(2), domain(3), &args)
            .stderr(Stdio::piped())
            .output()
            .expect("mpirun (openmpi-bin)");
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!out.status.success(), "{stderr}");
        assert!(
            !stderr.contains("filling"),
            "refused after work began: {stderr}"
        );
        stderr
    };
    let stderr = refusal(&["discharge.recirculate=false"]);
    assert!(
        stderr.contains("silo.geometry = planar is out of range {cylindrical} under mpirun"),
        "{stderr}"
    );
    let stderr = refusal(&[
        "silo.geometry=cylindrical",
        "discharge.recirculate=false",
        "solver.threads=2",
    ]);
    assert!(
        stderr.contains("solver.threads = 2 is out of range [1, 1] under mpirun"),
        "{stderr}"
    );
}
