//! `silo-dem node`: configuration, recorder, node and solver wired together, until
//! SIGINT/SIGTERM, SetSimulationState(STATE_QUITTING), or a solver error.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use log::{error, info, warn};
use thiserror::Error;

use crate::config::{Config, ParameterValue};
use crate::error::ConfigError;
use crate::msg::ParameterEvent;
use crate::ros::managed_solver::{ManagedSolver, SolverHost};
use crate::ros::node::{
    command_channel, telemetry_channel, PublishTap, RosNode, RosNodeError, RosNodeOptions,
    ServiceMappingChoice,
};
use crate::ros::qos_overrides::{is_qos_override, QosOverrides};
use crate::ros::ros_args::NodeParameters;
use crate::ros::ros_args::{RosArgs, RosArgsError};
use crate::ros::solver::{self, Among, SolverError, SolverOptions, SolverReport};
use crate::snapshot::{Command, Telemetry};

#[derive(Debug, Error)]
pub enum NodeRunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("--set {assignment}: {source}")]
    Set {
        assignment: String,
        source: ConfigError,
    },
    #[error(transparent)]
    RosArgs(#[from] RosArgsError),
    #[error(
        "unexpected argument(s) after --ros-args … --: {0:?} (put node options before --ros-args)"
    )]
    ExtraArguments(Vec<String>),
    #[error(transparent)]
    Node(#[from] RosNodeError),
    #[cfg(feature = "record")]
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    #[error(transparent)]
    Solver(#[from] SolverError),
    #[error("cannot install the signal handlers: {0}")]
    Signals(std::io::Error),
    #[error("cannot start the solver thread: {0}")]
    Thread(std::io::Error),
    #[error("the solver thread panicked")]
    SolverPanicked,
    #[error("--record/--record-bag need the `record` feature")]
    NoRecordFeature,
    /// What the MPI ranks do not run (the planar silo, threads).
    #[error("{0}")]
    Ranks(String),
}

/// The command line of `silo-dem node`.
#[derive(Clone, Debug, Default)]
pub struct NodeArgs {
    /// YAML configuration file (keys not given keep the paper's defaults).
    pub config: Option<PathBuf>,
    /// `--set key=value`, in order.
    pub set: Vec<String>,
    pub lock_parameters: bool,
    /// `--lifecycle`: a managed node.
    pub lifecycle: bool,
    pub service_mapping: ServiceMappingChoice,
    /// MCAP file to record every published message into.
    pub record: Option<PathBuf>,
    /// rosbag2 directory (MCAP storage) to record into.
    pub record_bag: Option<PathBuf>,
    /// What followed `--ros-args` (up to an optional `--`).
    pub ros_args: Vec<String>,
    /// `--allow-duplicate-name`: skip the graph check for another node of this name.
    pub allow_duplicate_name: bool,
}

/// How a node run ended.
#[derive(Clone, Debug)]
pub struct NodeRunSummary {
    pub solver: SolverReport,
    pub published: u64,
    pub dropped_telemetry: u64,
    pub stopped_by: &'static str,
}

/// The node's configuration: the paper's defaults with `discharge.recirculate: true` (the node
/// runs until stopped), then the file, `--set`, the ROS parameters and `--lock-parameters`.
/// A file, `--set` or ROS parameter that names `discharge.recirculate` wins over that default.
pub fn node_config(args: &NodeArgs) -> Result<Config, NodeRunError> {
    let mut config = Config::paper();
    config.discharge.recirculate = true;
    if let Some(path) = &args.config {
        config.merge_yaml_file(path)?;
    }
    for assignment in &args.set {
        config
            .apply_override(assignment)
            .map_err(|source| NodeRunError::Set {
                assignment: assignment.clone(),
                source,
            })?;
    }
    config.validate()?;
    if args.lock_parameters {
        config.set_parameter("lock_parameters", &ParameterValue::Bool(true))?;
    }
    if args.lifecycle {
        config.set_parameter("lifecycle", &ParameterValue::Bool(true))?;
    }
    Ok(config)
}

/// Sends a copy of every published message to the recorders; never blocks (a lagging
/// recorder drops and counts).
#[cfg(feature = "record")]
struct RecordTap(Vec<crate::record::RecordSender>);

#[cfg(feature = "record")]
impl PublishTap for RecordTap {
    fn telemetry(&self, t: &Telemetry) {
        let now = crate::record::wall_time_ns();
        for r in &self.0 {
            r.send_telemetry(t, now);
            r.send_clock(t.sim_time_s, now);
        }
    }

    fn parameter_event(&self, event: &ParameterEvent) {
        let now = crate::record::wall_time_ns();
        for r in &self.0 {
            r.send_parameter_event(event.clone(), now);
        }
    }

    fn step_clock(&self, sim_time_s: f64) {
        let now = crate::record::wall_time_ns();
        for r in &self.0 {
            r.send_clock(sim_time_s, now);
        }
    }

    fn recording(&self) -> Option<crate::ros::diagnostics::RecordingStats> {
        (!self.0.is_empty()).then(|| {
            let mut total = crate::ros::diagnostics::RecordingStats::default();
            for s in self.0.iter().map(|r| r.stats()) {
                total.queue_depth += s.queue_depth;
                total.queue_capacity += s.queue_capacity;
                total.bytes_written += s.bytes_written;
                total.dropped += s.dropped;
            }
            total
        })
    }
}

#[cfg(feature = "record")]
type Recorders = Vec<crate::record::RecorderHandle>;
#[cfg(not(feature = "record"))]
type Recorders = Vec<()>;

#[cfg(feature = "record")]
fn start_recorders(
    args: &NodeArgs,
    fqn: &str,
    publisher_qos: &QosOverrides,
) -> Result<(Recorders, Option<Box<dyn PublishTap>>), NodeRunError> {
    use crate::record::{Qos, QosDurability, QosHistory, QosReliability, RecordOptions, Recorder};
    let options = || {
        let mut o = RecordOptions::for_node(fqn);
        // The QoS this node's writers offer (/clock reliable, so reliable and best-effort
        // subscribers both match; qos_overrides applied).
        for t in o.topics.iter_mut() {
            let Some(q) = publisher_qos.qos_for(&t.name) else {
                continue;
            };
            let reliability = if q.is_reliable() {
                QosReliability::Reliable
            } else {
                QosReliability::BestEffort
            };
            let depth = q.keep_last_depth();
            t.qos = Qos {
                history: depth.map_or(QosHistory::KeepAll, |_| QosHistory::KeepLast),
                durability: if q.is_transient_local() {
                    QosDurability::TransientLocal
                } else {
                    QosDurability::Volatile
                },
                ..Qos::keep_last(depth.unwrap_or(0) as u32, reliability)
            };
        }
        o
    };
    let mut handles = Vec::new();
    if let Some(path) = &args.record {
        handles.push(Recorder::start(path, options())?);
        info!("recording into {}", path.display());
    }
    if let Some(dir) = &args.record_bag {
        let handle = Recorder::start_bag(dir, options())?;
        info!(
            "recording the bag {} ({})",
            dir.display(),
            handle.path().display()
        );
        handles.push(handle);
    }
    let tap = (!handles.is_empty()).then(|| {
        Box::new(RecordTap(handles.iter().map(|h| h.sender()).collect())) as Box<dyn PublishTap>
    });
    Ok((handles, tap))
}

#[cfg(not(feature = "record"))]
fn start_recorders(
    args: &NodeArgs,
    _fqn: &str,
    _publisher_qos: &QosOverrides,
) -> Result<(Recorders, Option<Box<dyn PublishTap>>), NodeRunError> {
    if args.record.is_some() || args.record_bag.is_some() {
        return Err(NodeRunError::NoRecordFeature);
    }
    Ok((Vec::new(), None))
}

#[cfg(feature = "record")]
fn finish_recorders(recorders: Recorders) -> Result<(), NodeRunError> {
    let mut first_error = None;
    for r in recorders {
        let path = r.path().display().to_string();
        match r.finish() {
            Ok(s) => info!(
                "recording {path} closed: {} messages in {} chunks, {} dropped",
                s.messages.iter().map(|m| m.1).sum::<u64>(),
                s.chunks,
                s.dropped
            ),
            Err(e) => {
                error!("{e}");
                first_error.get_or_insert(NodeRunError::from(e));
            }
        }
    }
    first_error.map_or(Ok(()), Err)
}

#[cfg(not(feature = "record"))]
fn finish_recorders(_recorders: Recorders) -> Result<(), NodeRunError> {
    Ok(())
}

/// Runs `silo-dem node` until it is stopped.
pub fn run_node(args: &NodeArgs) -> Result<NodeRunSummary, NodeRunError> {
    run_node_among(args, None)
}

/// The solver's configuration of `args`: the node's, then the ROS arguments (every `-p` and
/// params file), then the preset; with the ROS arguments and the node's own parameters.
fn solver_config(args: &NodeArgs) -> Result<(Config, RosArgs, NodeParameters), NodeRunError> {
    let mut argv = vec!["--ros-args".to_string()];
    argv.extend(args.ros_args.iter().cloned());
    let (rest, ros) = RosArgs::split(&argv)?;
    if !rest.is_empty() {
        return Err(NodeRunError::ExtraArguments(rest));
    }
    if !ros.log_levels.is_empty() {
        info!(
            "--log-level {:?}: ignored, set RUST_LOG instead",
            ros.log_levels
        );
    }
    let mut config = node_config(args)?;
    let node_parameters = ros.apply(&mut config)?;
    // After every -p and params file: the parameters the node serves are the solver's values.
    let config = config.with_preset_applied()?;
    Ok((config, ros, node_parameters))
}

/// The configuration every MPI rank runs (alike on every rank, from the same arguments), or
/// what the ranks refuse of it, before any work.
pub fn ranks_config(args: &NodeArgs, among: &Among) -> Result<Config, NodeRunError> {
    for_ranks(solver_config(args)?.0, among)
}

fn for_ranks(mut config: Config, among: &Among) -> Result<Config, NodeRunError> {
    if config.solver.threads == 0 {
        // "All cores" is one thread per rank: the ranks are the workers.
        config.solver.threads = 1;
    }
    (among.check)(&config).map_err(NodeRunError::Ranks)?;
    Ok(config)
}

/// [`run_node`], the silo stepped over MPI ranks when `among` is given (this process is
/// rank 0; the others run `domain::node::follow`).
pub fn run_node_among(
    args: &NodeArgs,
    among: Option<Among>,
) -> Result<NodeRunSummary, NodeRunError> {
    let (config, ros, node_parameters) = solver_config(args)?;
    let config = match &among {
        Some(among) => for_ranks(config, among)?,
        None => config,
    };
    let mut options = RosNodeOptions::from_ros_args(&ros, &node_parameters);
    options.service_mapping = args.service_mapping;
    options.allow_duplicate_name = args.allow_duplicate_name;
    options.lifecycle = config.lifecycle;
    options.config_check = among.map(|a| a.check);
    options.qos_overrides = ros
        .parameter_overrides()?
        .into_iter()
        .filter(|o| is_qos_override(&o.key))
        .collect();
    // An invalid override is refused here, before the recorders, the node and the fill.
    let publisher_qos = options.publisher_qos().map_err(RosNodeError::from)?;
    let fqn = options.fully_qualified_name();

    // Signals first: a SIGINT during start-up still stops cleanly. A second one terminates
    // at once (exit code 130 / 143) in case the clean stop hangs.
    // The process-wide flag, which the fill's settling loop checks too (crate::interrupt).
    let stop = crate::interrupt::install().map_err(NodeRunError::Signals)?;

    let (recorders, tap) = start_recorders(args, &fqn, &publisher_qos)?;
    let (telemetry_tx, telemetry_rx) = telemetry_channel(8);
    let (command_tx, command_rx) = command_channel(64);
    let solver_options = SolverOptions {
        shm_service: shm_service(&options.node_name),
        among,
    };
    // A managed node starts its solver at configure; otherwise it starts now.
    let managed = config.lifecycle.then(|| {
        ManagedSolver::new(
            solver_options.clone(),
            telemetry_tx.clone(),
            command_rx.clone(),
        )
    });
    let node = RosNode::start(
        config.clone(),
        options.clone(),
        telemetry_rx,
        command_tx.clone(),
        tap,
        managed.clone().map(|m| Box::new(m) as Box<dyn SolverHost>),
    )?;
    info!(
        "ROS 2 node {fqn} up; publish rate {} Hz (simulation time), real-time factor {}{}",
        config.publish_rate_hz,
        config.real_time_factor,
        if managed.is_some() {
            "; managed node, unconfigured"
        } else {
            ""
        }
    );
    let solver = match managed {
        Some(_) => None,
        None => Some(
            solver::spawn(config, solver_options, telemetry_tx, command_rx)
                .map_err(NodeRunError::Thread)?,
        ),
    };
    let solver_failed = || match (&solver, &managed) {
        (Some(s), _) => s.is_finished(),
        (None, Some(m)) => m.failed(),
        (None, None) => false,
    };

    let stopped_by = loop {
        if stop.load(Ordering::Relaxed) {
            break "signal";
        }
        if node.status().quit_requested() {
            break if managed.is_some() {
                "a quit request (lifecycle shutdown or SetSimulationState(STATE_QUITTING))"
            } else {
                "SetSimulationState(STATE_QUITTING)"
            };
        }
        if solver_failed() {
            break "the solver";
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    info!("stopping ({stopped_by})");
    if let Some(failure) = node.status().solver_health().failure {
        // /diagnostics (once per wall second) carries the ERROR before the node goes.
        error!("solver stopped: {failure}");
        std::thread::sleep(Duration::from_millis(2500));
    }
    // The queue may be full: make room rather than wait (the run is ending anyway).
    let _ = command_tx.force_send(Command::Stop);
    let solver_result = join_solver(solver, managed.as_ref());
    let published = node.status().published();
    let dropped_telemetry = node.status().dropped_telemetry();
    node.stop();
    let recorded = finish_recorders(recorders);
    info!(
        "node {fqn} stopped: {published} telemetry samples published, {dropped_telemetry} dropped"
    );
    let report = match solver_result {
        Some(joined) => {
            let report = joined??;
            if let (Some(among), Some(_)) = (&among, &managed) {
                // The followers of a managed node wait for a configure until told the end.
                (among.shutdown)();
            }
            report
        }
        // The other ranks wait for a stop that a stuck solver does not send.
        None if among.is_some() => {
            recorded?;
            return Err(NodeRunError::Ranks(
                "the solver did not stop: ending every rank".into(),
            ));
        }
        None => SolverReport::default(),
    };
    recorded?;
    Ok(NodeRunSummary {
        solver: report,
        published,
        dropped_telemetry,
        stopped_by,
    })
}

/// The solver's end, waiting up to 10 s for it: `None` if it did not stop in time.
fn join_solver(
    solver: Option<std::thread::JoinHandle<Result<SolverReport, SolverError>>>,
    managed: Option<&ManagedSolver>,
) -> Option<Result<Result<SolverReport, SolverError>, NodeRunError>> {
    match (solver, managed) {
        (Some(solver), _) => {
            let deadline = Instant::now() + Duration::from_secs(10);
            while !solver.is_finished() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            if solver.is_finished() {
                Some(solver.join().map_err(|_| NodeRunError::SolverPanicked))
            } else {
                // A fill stops at the signal (crate::interrupt); a stop by a quit request does not.
                warn!("the solver did not stop within 10 s (still filling?); leaving it");
                None
            }
        }
        (None, Some(m)) => match m.finish(Duration::from_secs(10)) {
            Some(end) => Some(end.map_err(|_| NodeRunError::SolverPanicked)),
            // Unconfigured (never configured, or cleaned up): no solver to stop.
            None if m.idle() => Some(Ok(Ok(SolverReport::default()))),
            None => None,
        },
        (None, None) => None,
    }
}

#[cfg(feature = "shm")]
fn shm_service(node_name: &str) -> Option<String> {
    Some(crate::shm::particles_service_name(node_name))
}

#[cfg(not(feature = "shm"))]
fn shm_service(_node_name: &str) -> Option<String> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ros(args: &[&str]) -> RosArgs {
        let mut argv = vec!["--ros-args".to_string()];
        argv.extend(args.iter().map(|s| s.to_string()));
        RosArgs::split(&argv).unwrap().1
    }

    #[test]
    fn node_mode_recirculates_unless_told_otherwise() {
        let args = NodeArgs::default();
        assert!(node_config(&args).unwrap().discharge.recirculate);
        let args = NodeArgs {
            set: vec!["discharge.recirculate=false".into()],
            ..Default::default()
        };
        assert!(!node_config(&args).unwrap().discharge.recirculate);
        let dir = std::env::temp_dir().join(format!("silo-dem-node-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("c.yaml");
        std::fs::write(
            &file,
            "discharge:\n  recirculate: false\nparticles:\n  count: 900\n",
        )
        .unwrap();
        let args = NodeArgs {
            config: Some(file.clone()),
            ..Default::default()
        };
        let c = node_config(&args).unwrap();
        assert!(!c.discharge.recirculate);
        assert_eq!(c.particles.count, 900);
        std::fs::write(&file, "particles:\n  count: 900\n").unwrap();
        let args = NodeArgs {
            config: Some(file),
            lock_parameters: true,
            ..Default::default()
        };
        let c = node_config(&args).unwrap();
        assert!(c.discharge.recirculate && c.lock_parameters);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn lifecycle_from_the_flag_or_the_key() {
        assert!(!node_config(&NodeArgs::default()).unwrap().lifecycle);
        let flag = NodeArgs {
            lifecycle: true,
            ..Default::default()
        };
        assert!(node_config(&flag).unwrap().lifecycle);
        let key = NodeArgs {
            set: vec!["lifecycle=true".into()],
            ..Default::default()
        };
        assert!(node_config(&key).unwrap().lifecycle);
    }

    /// launch_config/params.yaml is the paper's configuration (recirculating, as node mode).
    #[test]
    fn launch_params_file_is_the_paper_default() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/launch_config/params.yaml");
        let r = ros(&["--params-file", file]);
        let mut c = Config::paper();
        let node = r.apply(&mut c).unwrap();
        assert!(!node.use_sim_time);
        let mut expected = Config::paper();
        expected.discharge.recirculate = true;
        assert_eq!(c, expected);
    }

    #[test]
    fn ros_parameters_override_the_default() {
        let r = ros(&["-p", "discharge.recirculate:=false"]);
        let mut c = node_config(&NodeArgs::default()).unwrap();
        r.apply(&mut c).unwrap();
        assert!(!c.discharge.recirculate);
    }
}
