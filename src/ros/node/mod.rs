//! The node itself: the DDS entities (`entities`), the state the event loop changes
//! (`node_core`: parameters, simulation control, the publications), the event loop with one
//! handler per request (`serve`), a managed node's transitions (`managed`), the node's options
//! and name resolution ([`RosNodeOptions`]), and the channels to the solver thread
//! ([`telemetry_channel`], [`command_channel`]).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use thiserror::Error;

use crate::config::Config;
use crate::msg::ParameterEvent;
use crate::ros::diagnostics::RecordingStats;
use crate::ros::managed_solver::SolverHost;
use crate::ros::qos_overrides::QosOverrideError;
use crate::ros::simulate_steps::SimulateSteps;
use crate::ros::solver_health::{HealthSample, SolverHealth};
use crate::snapshot::Telemetry;

mod channels;
mod entities;
mod managed;
mod node_core;
mod options;
mod serve;

pub use channels::{
    command_channel, telemetry_channel, CommandReceiver, CommandSender, TelemetryReceiver,
    TelemetrySender,
};
use entities::Entities;
use node_core::Core;
pub use options::{ConfigCheck, RosNodeOptions, ServiceMappingChoice};

#[derive(Debug, Error)]
pub enum RosNodeError {
    #[error("ROS_DOMAIN_ID='{value}' is not a domain id (0..=232)")]
    DomainId { value: String },
    #[error("invalid ROS name '{name}': {message}")]
    Name { name: String, message: String },
    #[error("cannot create {what}: {message}")]
    Create { what: String, message: String },
    #[error("the node thread ended before it was ready")]
    ThreadDied,
    #[error("unknown service mapping '{0}' (expected enhanced or cyclone)")]
    ServiceMapping(String),
    #[error(transparent)]
    QosOverride(#[from] QosOverrideError),
    #[error("another node named {name} is already on the ROS graph: two nodes under one name both answer its parameter services and interleave /clock. Give this one another name, e.g. --ros-args -r __node:={node}_2 (or another namespace, -r __ns:=/NS), or pass --allow-duplicate-name to start anyway")]
    DuplicateName { name: String, node: String },
    #[error("SROS2: {0}")]
    Security(#[from] super::security::SecurityError),
}

fn create_err(what: impl Into<String>) -> impl FnOnce(ros2_client::CreateError) -> RosNodeError {
    let what = what.into();
    move |e| RosNodeError::Create {
        what,
        message: format!("{e:?}"),
    }
}

/// Gets a copy of every message the node publishes (wall_pressure, discharge_rate, insert,
/// /clock, /parameter_events), e.g. for recording. Called on the node thread right after each
/// publication: it must not block.
pub trait PublishTap: Send {
    /// One telemetry sample was published (the three topics and /clock).
    fn telemetry(&self, telemetry: &Telemetry);
    /// A /parameter_events message was published.
    fn parameter_event(&self, event: &ParameterEvent);
    /// A /clock message was published for one step of a StepSimulation / SimulateSteps.
    fn step_clock(&self, _sim_time_s: f64) {}
    /// The recorders' counters, for `/diagnostics` (`None`: not recording).
    fn recording(&self) -> Option<RecordingStats> {
        None
    }
}

/// Counters the node keeps, readable from any thread.
#[derive(Debug)]
pub struct NodeStatus {
    /// Samples lost because the node lagged (oldest dropped at the queue, or skipped when the
    /// node found several queued and published only the newest).
    dropped: Arc<AtomicU64>,
    skipped: AtomicU64,
    published: AtomicU64,
    quit_requested: AtomicBool,
    health: Arc<SolverHealth>,
}

impl NodeStatus {
    pub fn dropped_telemetry(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed) + self.skipped.load(Ordering::Relaxed)
    }

    pub fn published(&self) -> u64 {
        self.published.load(Ordering::Relaxed)
    }

    /// The solver's health counters, as `/diagnostics` reports them.
    pub fn solver_health(&self) -> HealthSample {
        self.health.sample()
    }

    /// SetSimulationState(STATE_QUITTING) was called: the caller should shut down.
    pub fn quit_requested(&self) -> bool {
        self.quit_requested.load(Ordering::Relaxed)
    }
}

// ---------------------------------------------------------------- the node

/// A running node. Dropping it stops the node thread (not the solver).
pub struct RosNode {
    stop: async_channel::Sender<()>,
    thread: Option<JoinHandle<()>>,
    status: Arc<NodeStatus>,
    fully_qualified_name: String,
}

impl RosNode {
    /// Creates every DDS entity on the node's own thread and returns once they exist (or
    /// with the reason they could not be made).
    pub fn start(
        config: Config,
        options: RosNodeOptions,
        telemetry: TelemetryReceiver,
        commands: CommandSender,
        tap: Option<Box<dyn PublishTap>>,
        solver_host: Option<Box<dyn SolverHost>>,
    ) -> Result<RosNode, RosNodeError> {
        let status = Arc::new(NodeStatus {
            dropped: telemetry.dropped.clone(),
            skipped: AtomicU64::new(0),
            published: AtomicU64::new(0),
            quit_requested: AtomicBool::new(false),
            health: telemetry.health.clone(),
        });
        let (stop_tx, stop_rx) = async_channel::bounded(1);
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let fully_qualified_name = options.fully_qualified_name();
        let thread_status = status.clone();
        let thread = std::thread::Builder::new()
            .name("ros-node".into())
            .spawn(move || {
                let built = Entities::create(&options, &config);
                match built {
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                    Ok(entities) => {
                        let _ = ready_tx.send(Ok(()));
                        let core = Core::new(
                            config,
                            &options,
                            entities.publishers,
                            commands,
                            thread_status,
                            tap,
                            solver_host,
                        );
                        futures::executor::block_on(serve::run(
                            core,
                            entities.servers,
                            SimulateSteps::new(entities.steps),
                            entities.node,
                            telemetry,
                            stop_rx,
                        ));
                    }
                }
            })
            .map_err(|e| RosNodeError::Create {
                what: "node thread".into(),
                message: e.to_string(),
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(RosNode {
                stop: stop_tx,
                thread: Some(thread),
                status,
                fully_qualified_name,
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(RosNodeError::ThreadDied),
        }
    }

    pub fn status(&self) -> &NodeStatus {
        &self.status
    }

    pub fn fully_qualified_name(&self) -> &str {
        &self.fully_qualified_name
    }

    /// Stops the node thread and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        let _ = self.stop.try_send(());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.shutdown();
    }
}
