//! The node itself: DDS entities, the event loop, and the channels to the solver thread.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use futures::{pin_mut, select, FutureExt, StreamExt};
use log::{debug, info, warn};
use ros2_client::rosout::RosoutRaw;
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    RmwRequestId, Server, ServiceMapping, ServiceTypeName,
};
use thiserror::Error;

use crate::config::{Config, ParameterValue};
use crate::msg::{
    self, Clock, DischargeRate, Header, InsertState, ParameterEvent, Time, WallPressure,
};
use crate::msg::{
    ChangeStateRequest, ChangeStateResponse, GetAvailableStatesResponse,
    GetAvailableTransitionsResponse, GetStateResponse, TransitionEvent,
};
use crate::ros::diagnostics::{self, Reading, RecordingStats};
use crate::ros::interfaces::*;
use crate::ros::lifecycle::Lifecycle;
use crate::ros::managed_solver::SolverHost;
use crate::ros::params::{ParameterStore, Prepared};
use crate::ros::qos_overrides::{OverridableTopic, PublisherQos, QosOverrideError, QosOverrides};
use crate::ros::ros_args::{
    fully_qualified, NodeParameters, ParameterOverride, RosArgs, DEFAULT_NAMESPACE,
    DEFAULT_NODE_NAME,
};
use crate::ros::sim_control::{Effects, RunState, SimControl};
use crate::ros::simulate_steps::{SimulateSteps, StepsServer};
use crate::ros::solver_health::{HealthSample, SolverHealth};
use crate::snapshot::{Command, Telemetry};

mod managed;
use managed::Managed;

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

/// The RPC-over-DDS mapping of the services. `Basic` is left out on purpose: ros2-client's
/// implementation of it does not interoperate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ServiceMappingChoice {
    /// Fast DDS (the ROS 2 default rmw) and the RPC-over-DDS spec.
    #[default]
    Enhanced,
    /// rmw_cyclonedds.
    Cyclone,
}

impl std::str::FromStr for ServiceMappingChoice {
    type Err = RosNodeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "enhanced" => Ok(Self::Enhanced),
            "cyclone" | "cyclonedds" => Ok(Self::Cyclone),
            _ => Err(RosNodeError::ServiceMapping(s.to_string())),
        }
    }
}

impl From<ServiceMappingChoice> for ServiceMapping {
    fn from(c: ServiceMappingChoice) -> Self {
        match c {
            ServiceMappingChoice::Enhanced => ServiceMapping::Enhanced,
            ServiceMappingChoice::Cyclone => ServiceMapping::Cyclone,
        }
    }
}

#[derive(Clone, Debug)]
pub struct RosNodeOptions {
    pub node_name: String,
    pub namespace: String,
    /// Topic and service remaps (`from`, `to`), as given with `-r`.
    pub remaps: Vec<(String, String)>,
    pub service_mapping: ServiceMappingChoice,
    pub use_sim_time: bool,
    pub enable_rosout: bool,
    /// `None`: `ROS_DOMAIN_ID` from the environment, else 0.
    pub domain_id: Option<u16>,
    /// A managed node (lifecycle services; the solver runs from configure to cleanup).
    pub lifecycle: bool,
    /// `qos_overrides.*` entries from `-p` and params files, in precedence order.
    pub qos_overrides: Vec<ParameterOverride>,
    /// `--allow-duplicate-name`: start even if the name is on the graph already.
    pub allow_duplicate_name: bool,
    /// `--ros-args --enclave`: the SROS2 enclave (`None`: rcl's default `/`).
    pub enclave: Option<String>,
}

/// The publishers that take QoS overrides (unresolved names) and their QoS without any.
const OVERRIDABLE_PUBLISHERS: [(&str, PublisherQos); 5] = [
    ("~/wall_pressure", PublisherQos::keep_last(10)),
    ("~/discharge_rate", PublisherQos::keep_last(10)),
    ("~/insert", PublisherQos::keep_last(10)),
    ("/clock", PublisherQos::keep_last(1)),
    ("/diagnostics", PublisherQos::keep_last(10)),
];

impl Default for RosNodeOptions {
    fn default() -> Self {
        RosNodeOptions {
            node_name: DEFAULT_NODE_NAME.into(),
            namespace: DEFAULT_NAMESPACE.into(),
            remaps: Vec::new(),
            service_mapping: ServiceMappingChoice::Enhanced,
            use_sim_time: false,
            enable_rosout: true,
            domain_id: None,
            lifecycle: false,
            qos_overrides: Vec::new(),
            allow_duplicate_name: false,
            enclave: None,
        }
    }
}

impl RosNodeOptions {
    pub fn from_ros_args(args: &RosArgs, node: &NodeParameters) -> Self {
        RosNodeOptions {
            node_name: args.node_name().into(),
            namespace: args.namespace().into(),
            remaps: args.remaps_for(args.node_name()),
            use_sim_time: node.use_sim_time,
            enable_rosout: args.enable_rosout.unwrap_or(true),
            enclave: args.enclave.clone(),
            ..Default::default()
        }
    }

    pub fn fully_qualified_name(&self) -> String {
        fully_qualified(&self.namespace, &self.node_name)
    }

    /// The writers' QoS: the node's defaults under the resolved topic names, with the
    /// `qos_overrides.*` parameters applied, or the reason an override is refused.
    pub fn publisher_qos(&self) -> Result<QosOverrides, QosOverrideError> {
        let topics: Vec<OverridableTopic> = OVERRIDABLE_PUBLISHERS
            .iter()
            .map(|(name, default)| OverridableTopic {
                topic: self.resolve(name),
                default: *default,
            })
            .collect();
        QosOverrides::resolve(&topics, &self.qos_overrides)
    }

    fn domain(&self) -> Result<u16, RosNodeError> {
        if let Some(d) = self.domain_id {
            return Ok(d);
        }
        match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if v.trim().is_empty() => Ok(0),
            Ok(v) => v
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or(RosNodeError::DomainId { value: v }),
            Err(_) => Ok(0),
        }
    }

    /// rcl name expansion (`~/x`, `x`, `/x`) followed by the first matching remap.
    pub fn resolve(&self, name: &str) -> String {
        let fqn = self.fully_qualified_name();
        let expand = |n: &str| -> String {
            if let Some(rest) = n.strip_prefix("~/") {
                format!("{fqn}/{rest}")
            } else if n == "~" {
                fqn.clone()
            } else if n.starts_with('/') {
                n.to_string()
            } else if self.namespace == "/" {
                format!("/{n}")
            } else {
                format!("{}/{n}", self.namespace)
            }
        };
        let resolved = expand(name);
        for (from, to) in &self.remaps {
            if expand(from) == resolved {
                return expand(to);
            }
        }
        resolved
    }

    fn name(&self, name: &str) -> Result<Name, RosNodeError> {
        let resolved = self.resolve(name);
        Name::parse(&resolved).map_err(|e| RosNodeError::Name {
            name: resolved,
            message: format!("{e:?}"),
        })
    }
}

// ---------------------------------------------------------------- channels

/// Solver side of the telemetry queue.
#[derive(Clone)]
pub struct TelemetrySender {
    tx: async_channel::Sender<Telemetry>,
    dropped: Arc<AtomicU64>,
    step_times: async_channel::Sender<f64>,
    health: Arc<SolverHealth>,
}

impl TelemetrySender {
    /// Never blocks: a full queue loses its oldest sample (counted). Returns false once the
    /// node has gone away.
    pub fn send(&self, telemetry: Telemetry) -> bool {
        match self.tx.force_send(telemetry) {
            Ok(None) => true,
            Ok(Some(_old)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(_) => false,
        }
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The simulation time after one step of a StepSimulation / SimulateSteps (published on
    /// /clock, and SimulateSteps feedback). Never blocks; a full queue loses its oldest.
    pub fn step_time(&self, sim_time_s: f64) {
        let _ = self.step_times.force_send(sim_time_s);
    }

    /// The health counters the node publishes on `/diagnostics`.
    pub fn health(&self) -> &SolverHealth {
        &self.health
    }
}

/// Node side of the telemetry queue.
pub struct TelemetryReceiver {
    rx: async_channel::Receiver<Telemetry>,
    dropped: Arc<AtomicU64>,
    step_times: async_channel::Receiver<f64>,
    health: Arc<SolverHealth>,
}

/// Node → solver. The solver drains it with `try_recv` (or `recv_blocking` while paused).
pub type CommandSender = async_channel::Sender<Command>;
pub type CommandReceiver = async_channel::Receiver<Command>;

/// Step times queued for /clock: a few milliseconds of the fastest stepping.
const STEP_TIMES_QUEUE: usize = 4096;

pub fn telemetry_channel(capacity: usize) -> (TelemetrySender, TelemetryReceiver) {
    let (tx, rx) = async_channel::bounded(capacity.max(1));
    let (step_tx, step_rx) = async_channel::bounded(STEP_TIMES_QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let health = Arc::new(SolverHealth::default());
    (
        TelemetrySender {
            tx,
            dropped: dropped.clone(),
            step_times: step_tx,
            health: health.clone(),
        },
        TelemetryReceiver {
            rx,
            dropped,
            step_times: step_rx,
            health,
        },
    )
}

pub fn command_channel(capacity: usize) -> (CommandSender, CommandReceiver) {
    async_channel::bounded(capacity.max(SimControl::<()>::MAX_COMMANDS))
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
                        futures::executor::block_on(run(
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

struct Publishers {
    wall_pressure: Publisher<WallPressure>,
    discharge_rate: Publisher<DischargeRate>,
    insert: Publisher<InsertState>,
    clock: Publisher<Clock>,
    parameter_events: Publisher<ParameterEvent>,
    diagnostics: Publisher<DiagnosticArray>,
    /// `~/transition_event` of a managed node.
    transition_event: Option<Publisher<TransitionEvent>>,
}

/// The lifecycle services of a managed node.
struct LifecycleServers {
    change_state: Server<ChangeStateRequest, ChangeStateResponse>,
    get_state: Server<EmptyRequest, GetStateResponse>,
    get_available_states: Server<EmptyRequest, GetAvailableStatesResponse>,
    get_available_transitions: Server<EmptyRequest, GetAvailableTransitionsResponse>,
    get_transition_graph: Server<EmptyRequest, GetAvailableTransitionsResponse>,
}

struct Servers {
    list: Server<ListParametersRequest, ListParametersResponse>,
    get: Server<GetParametersRequest, GetParametersResponse>,
    get_types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersAtomicallyRequest, SetParametersAtomicallyResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
    step: Server<StepSimulationRequest, StepSimulationResponse>,
    get_state: Server<EmptyRequest, GetSimulationStateResponse>,
    set_state: Server<SetSimulationStateRequest, SetSimulationStateResponse>,
    reset: Server<ResetSimulationRequest, ResetSimulationResponse>,
    features: Server<EmptyRequest, GetSimulatorFeaturesResponse>,
    lifecycle: Option<LifecycleServers>,
}

struct Entities {
    node: Node,
    publishers: Publishers,
    servers: Servers,
    steps: StepsServer,
}

fn qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// A writer's profile from its (possibly overridden) policies.
fn publisher_profile(q: PublisherQos) -> QosProfile {
    let profile = QosProfile::publisher_default()
        .durability(if q.is_transient_local() {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(match q.keep_last_depth() {
            Some(depth) => History::KeepLast { depth },
            None => History::KeepAll,
        });
    if q.is_reliable() {
        profile.reliability_reliable(WhenFull::DEFAULT)
    } else {
        profile.reliability_best_effort()
    }
}

impl Entities {
    fn create(o: &RosNodeOptions, _config: &Config) -> Result<Entities, RosNodeError> {
        let domain = o.domain()?;
        let publisher_qos = o.publisher_qos()?;
        let security = super::security::resolve(
            &super::security::SecurityEnv::from_process(),
            o.enclave.as_deref(),
        )?;
        let context = Context::with_options(super::security::context_options(domain, &security))
            .map_err(create_err(match &security {
                super::security::Security::Off => "DDS participant".to_string(),
                super::security::Security::Enclave(dir) => {
                    format!("secured DDS participant (enclave {})", dir.display())
                }
            }))?;
        if !o.allow_duplicate_name {
            super::duplicate_name::refuse_if_taken(
                &context,
                &o.fully_qualified_name(),
                super::duplicate_name::GRAPH_LOOK,
            )?;
        }
        let node_name =
            NodeName::new(&o.namespace, &o.node_name).map_err(|e| RosNodeError::Name {
                name: o.fully_qualified_name(),
                message: format!("{e:?}"),
            })?;
        // The crate's own parameter services answer without descriptors and with a fixed
        // mapping; ours replace them.
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(o.enable_rosout)
                    .start_parameter_services(false),
            )
            .map_err(|e| RosNodeError::Create {
                what: "node".into(),
                message: format!("{e:?}"),
            })?;

        macro_rules! publisher {
            ($name:expr, $pkg:expr, $ty:expr) => {{
                let resolved = o.resolve($name);
                let policies =
                    publisher_qos
                        .qos_for(&resolved)
                        .ok_or_else(|| RosNodeError::Create {
                            what: format!("publisher {resolved}"),
                            message: "not among the publishers that take QoS overrides".into(),
                        })?;
                if o.qos_overrides
                    .iter()
                    .any(|q| q.key.contains(&format!(".{resolved}.")))
                {
                    info!("{resolved}: QoS {policies:?} (qos_overrides)");
                }
                let topic = node
                    .create_topic(
                        &o.name($name)?,
                        MessageTypeName::new($pkg, $ty),
                        &publisher_profile(policies),
                    )
                    .map_err(create_err(format!("topic {}", $name)))?;
                node.create_publisher(&topic, None)
                    .map_err(create_err(format!("publisher {}", $name)))?
            }};
        }
        let parameter_events = {
            let topic = context.get_parameter_events_topic();
            node.create_publisher(&topic, None)
                .map_err(create_err("publisher /parameter_events"))?
        };
        let publishers = Publishers {
            wall_pressure: publisher!("~/wall_pressure", "silo_dem", "WallPressure"),
            discharge_rate: publisher!("~/discharge_rate", "silo_dem", "DischargeRate"),
            insert: publisher!("~/insert", "silo_dem", "InsertState"),
            clock: publisher!("/clock", "rosgraph_msgs", "Clock"),
            diagnostics: publisher!("/diagnostics", "diagnostic_msgs", "DiagnosticArray"),
            parameter_events,
            // rcl_lifecycle's default publisher QoS; not among the overridable publishers.
            transition_event: if o.lifecycle {
                let topic = node
                    .create_topic(
                        &o.name("~/transition_event")?,
                        MessageTypeName::new("lifecycle_msgs", "TransitionEvent"),
                        &qos(10),
                    )
                    .map_err(create_err("topic ~/transition_event"))?;
                Some(
                    node.create_publisher(&topic, None)
                        .map_err(create_err("publisher ~/transition_event"))?,
                )
            } else {
                None
            },
        };

        let mapping: ServiceMapping = o.service_mapping.into();
        macro_rules! server {
            ($name:expr, $pkg:expr, $ty:expr) => {{
                node.create_server(
                    mapping,
                    &o.name($name)?,
                    &ServiceTypeName::new($pkg, $ty),
                    qos(10),
                    qos(10),
                )
                .map_err(create_err(format!("service {}", $name)))?
            }};
        }
        let servers = Servers {
            list: server!("~/list_parameters", "rcl_interfaces", "ListParameters"),
            get: server!("~/get_parameters", "rcl_interfaces", "GetParameters"),
            get_types: server!(
                "~/get_parameter_types",
                "rcl_interfaces",
                "GetParameterTypes"
            ),
            set: server!("~/set_parameters", "rcl_interfaces", "SetParameters"),
            set_atomically: server!(
                "~/set_parameters_atomically",
                "rcl_interfaces",
                "SetParametersAtomically"
            ),
            describe: server!(
                "~/describe_parameters",
                "rcl_interfaces",
                "DescribeParameters"
            ),
            step: server!(
                "~/step_simulation",
                "simulation_interfaces",
                "StepSimulation"
            ),
            get_state: server!(
                "~/get_simulation_state",
                "simulation_interfaces",
                "GetSimulationState"
            ),
            set_state: server!(
                "~/set_simulation_state",
                "simulation_interfaces",
                "SetSimulationState"
            ),
            reset: server!(
                "~/reset_simulation",
                "simulation_interfaces",
                "ResetSimulation"
            ),
            features: server!(
                "~/get_simulator_features",
                "simulation_interfaces",
                "GetSimulatorFeatures"
            ),
            lifecycle: if o.lifecycle {
                Some(LifecycleServers {
                    change_state: server!("~/change_state", "lifecycle_msgs", "ChangeState"),
                    get_state: server!("~/get_state", "lifecycle_msgs", "GetState"),
                    get_available_states: server!(
                        "~/get_available_states",
                        "lifecycle_msgs",
                        "GetAvailableStates"
                    ),
                    get_available_transitions: server!(
                        "~/get_available_transitions",
                        "lifecycle_msgs",
                        "GetAvailableTransitions"
                    ),
                    // rcl_lifecycle serves the graph with the GetAvailableTransitions type.
                    get_transition_graph: server!(
                        "~/get_transition_graph",
                        "lifecycle_msgs",
                        "GetAvailableTransitions"
                    ),
                })
            } else {
                None
            },
        };
        // rcl_action's defaults: services and feedback as services, status transient local.
        let steps = node
            .create_action_server(
                mapping,
                &o.name("~/simulate_steps")?,
                &ros2_client::ActionTypeName::new("simulation_interfaces", "SimulateSteps"),
                ros2_client::action::ActionServerQosPolicies {
                    goal_service: qos(10),
                    result_service: qos(10),
                    cancel_service: qos(10),
                    feedback_publisher: qos(10),
                    status_publisher: qos(1).durability(Durability::TransientLocal),
                },
            )
            .map_err(create_err("action ~/simulate_steps"))?;
        info!(
            "ROS 2 node {} on domain {domain}, service mapping {:?}",
            o.fully_qualified_name(),
            o.service_mapping
        );
        Ok(Entities {
            node,
            publishers,
            servers,
            steps,
        })
    }
}

fn wall_now() -> Time {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    Time::from_nanos(ns)
}

/// Who asked for the steps in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
enum StepCaller {
    /// A StepSimulation call, answered at the end.
    Service(RmwRequestId),
    /// A SimulateSteps goal.
    Action(ros2_client::action::GoalId),
}

/// Everything the event loop changes; the servers live outside it because their request
/// streams borrow them for the whole loop.
struct Core {
    fqn: String,
    store: ParameterStore,
    sim: SimControl<StepCaller>,
    managed: Option<Managed>,
    /// Newest time published on /clock (telemetry and step times arrive on two queues: never
    /// publish an older one after a newer); reset with the simulation.
    last_clock_s: f64,
    /// `step` of the newest telemetry sample (steps since the last reset).
    last_telemetry_step: u64,
    pubs: Publishers,
    commands: CommandSender,
    status: Arc<NodeStatus>,
    last_diagnostics: Instant,
    /// What the previous `/diagnostics` was computed from.
    last_reading: Reading,
    tap: Option<Box<dyn PublishTap>>,
}

impl Core {
    fn new(
        config: Config,
        o: &RosNodeOptions,
        pubs: Publishers,
        commands: CommandSender,
        status: Arc<NodeStatus>,
        tap: Option<Box<dyn PublishTap>>,
        solver_host: Option<Box<dyn SolverHost>>,
    ) -> Self {
        let sim = SimControl::new(config.paused, config.time_step_s);
        let core = Core {
            fqn: o.fully_qualified_name(),
            // Entities::create, which ran first, refused invalid overrides.
            store: ParameterStore::new(config, o.use_sim_time).with_qos_parameters(
                o.publisher_qos()
                    .map(|q| q.parameters())
                    .unwrap_or_default(),
            ),
            sim,
            managed: solver_host.map(|host| Managed {
                machine: Lifecycle::new(),
                host,
                pending: None,
            }),
            last_clock_s: f64::NEG_INFINITY,
            last_telemetry_step: 0,
            pubs,
            commands,
            status,
            last_diagnostics: Instant::now(),
            last_reading: Reading::default(),
            tap,
        };
        // rclcpp announces every declared parameter as new at start-up.
        let event = ParameterEvent {
            stamp: core.stamp(),
            node: core.fqn.clone(),
            new_parameters: core
                .store
                .all()
                .iter()
                .map(|(k, v)| msg::Parameter {
                    name: k.clone(),
                    value: v.into(),
                })
                .collect(),
            ..Default::default()
        };
        core.publish_parameter_event(event);
        core
    }

    /// Stamp of the node's own messages: simulation time under use_sim_time, else wall time.
    fn stamp(&self) -> Time {
        if self.store.use_sim_time() {
            Time::from_secs_f64(self.sim.sim_time_s)
        } else {
            wall_now()
        }
    }

    fn room_for(&self, n: usize) -> Result<(), String> {
        let cap = self.commands.capacity().unwrap_or(usize::MAX);
        if self.commands.is_closed() {
            Err("the solver has stopped".into())
        } else if cap.saturating_sub(self.commands.len()) < n {
            Err("solver command queue full; try again".into())
        } else {
            Ok(())
        }
    }

    /// Only called after `room_for`: the node is the only sender, so this cannot fail for
    /// lack of room.
    fn send(&self, commands: Vec<Command>) {
        for c in commands {
            if let Err(e) = self.commands.try_send(c) {
                warn!("command to the solver lost: {e}");
            }
        }
    }

    fn announce(&self, changes: &[(String, ParameterValue)]) {
        if changes.is_empty() {
            return;
        }
        let event = ParameterEvent::changed(self.stamp(), &self.fqn, changes);
        self.publish_parameter_event(event);
    }

    fn publish_parameter_event(&self, event: ParameterEvent) {
        if let Some(tap) = &self.tap {
            tap.parameter_event(&event);
        }
        if let Err(e) = self.pubs.parameter_events.publish(event) {
            warn!("/parameter_events: {e:?}");
        }
    }

    /// Validates, sends to the solver, commits and announces one change set (all or nothing).
    fn apply_parameters(&mut self, params: &[msg::Parameter]) -> SetParametersResult {
        match self.try_apply(params) {
            Ok(()) => SetParametersResult {
                successful: true,
                reason: String::new(),
            },
            Err(reason) => {
                info!("parameter change refused: {reason}");
                SetParametersResult {
                    successful: false,
                    reason,
                }
            }
        }
    }

    /// A set request refused as a whole: `n` results with the reason, logged once.
    fn refuse_request(&self, n: usize, reason: String) -> Vec<SetParametersResult> {
        info!("parameter request refused: {reason}");
        vec![
            SetParametersResult {
                successful: false,
                reason,
            };
            n
        ]
    }

    fn try_apply(&mut self, params: &[msg::Parameter]) -> Result<(), String> {
        let prepared: Prepared = self.store.prepare(params)?;
        let mut solver = prepared.solver_changes();
        let paused = solver
            .iter()
            .rev()
            .find(|(k, _)| k == "paused")
            .map(|(_, v)| matches!(v, ParameterValue::Bool(true)));
        solver.retain(|(k, _)| k != "paused");
        if paused.is_some() {
            self.sim.check_paused_parameter()?;
        }
        let mut commands = Vec::new();
        if !solver.is_empty() {
            commands.push(Command::SetParameters(solver));
        }
        if let Some(p) = paused {
            // Outside the active state the solver stays paused; activation applies it.
            if self.active() {
                commands.push(Command::Pause(p));
            }
        }
        self.room_for(commands.len())?;
        self.send(commands);
        if let Some(p) = paused {
            self.sim.on_paused_parameter(p);
        }
        let changes = prepared.changes.clone();
        self.store.commit(prepared);
        self.announce(&changes);
        Ok(())
    }

    fn apply_effects(&mut self, fx: Effects) {
        if fx.commands.contains(&Command::Reset) {
            self.last_clock_s = f64::NEG_INFINITY;
        }
        self.send(fx.commands);
        if let Some(p) = fx.paused_parameter {
            if let Some(change) = self
                .store
                .record_internal("paused", ParameterValue::Bool(p))
            {
                self.announce(&[change]);
            }
        }
    }

    /// Not a managed node, or an active one: the solver may step and the topics flow.
    fn active(&self) -> bool {
        self.managed.as_ref().is_none_or(|m| m.machine.is_active())
    }

    /// Publishes /clock unless a newer time is already out.
    fn publish_clock(&mut self, sim_time_s: f64) -> bool {
        if sim_time_s <= self.last_clock_s || !self.active() {
            return false;
        }
        self.last_clock_s = sim_time_s;
        if let Err(e) = self.pubs.clock.publish(Clock {
            clock: Time::from_secs_f64(sim_time_s),
        }) {
            warn!("publish failed: {e:?}");
        }
        true
    }

    /// Publishes the newest telemetry (only while active); returns the steps it completes.
    fn on_telemetry(&mut self, t: &Telemetry) -> Option<StepCaller> {
        // Steps count from the last reset: fewer than before means the solver went back to
        // t = 0, and older samples it sent before the reset may have raised the clock guard
        // after the reset request cleared it.
        if t.step < self.last_telemetry_step {
            self.last_clock_s = f64::NEG_INFINITY;
        }
        self.last_telemetry_step = t.step;
        if !self.active() {
            return self.sim.on_telemetry(t.sim_time_s);
        }
        let results = [
            self.pubs
                .wall_pressure
                .publish(WallPressure::from(t))
                .err()
                .map(|e| format!("{e:?}")),
            self.pubs
                .discharge_rate
                .publish(DischargeRate::from(t))
                .err()
                .map(|e| format!("{e:?}")),
            self.pubs
                .insert
                .publish(InsertState::from(t))
                .err()
                .map(|e| format!("{e:?}")),
        ];
        for e in results.into_iter().flatten() {
            warn!("publish failed: {e}");
        }
        self.publish_clock(t.sim_time_s);
        if let Some(tap) = &self.tap {
            tap.telemetry(t);
        }
        self.status.published.fetch_add(1, Ordering::Relaxed);
        self.sim.on_telemetry(t.sim_time_s)
    }

    /// The solver's health since the previous call (once per wall second, on the ticker).
    fn publish_diagnostics(&mut self) {
        let now = Reading {
            health: self.status.solver_health(),
            telemetry_dropped: self.status.dropped_telemetry(),
            recording: self.tap.as_ref().and_then(|t| t.recording()),
        };
        let window = diagnostics::Window {
            wall_s: self.last_diagnostics.elapsed().as_secs_f64(),
            time_step_s: self.store.config().time_step_s,
            preset: self.store.config().preset,
            target_real_time_factor: self.store.config().real_time_factor,
            // An inactive managed node does not step either.
            paused: !self.active() || (self.sim.state != RunState::Playing && !self.sim.stepping()),
        };
        self.last_diagnostics = Instant::now();
        let status = diagnostics::solver_status(
            &format!("{}: solver", self.fqn.trim_start_matches('/')),
            &self.fqn,
            &self.last_reading,
            &now,
            &window,
        );
        if status.level != DiagnosticStatus::OK {
            debug!("/diagnostics: {}", status.message);
        }
        self.last_reading = now;
        let header = Header {
            stamp: self.stamp(),
            frame_id: String::new(),
        };
        if let Err(e) = self.pubs.diagnostics.publish(DiagnosticArray {
            header,
            status: vec![status],
        }) {
            warn!("/diagnostics: {e:?}");
        }
    }

    fn features(&self) -> SimulatorFeatures {
        use SimulatorFeatures as F;
        SimulatorFeatures {
            features: vec![
                F::SIMULATION_RESET,
                F::SIMULATION_STATE_GETTING,
                F::SIMULATION_STATE_SETTING,
                F::SIMULATION_STATE_PAUSE,
                F::STEP_SIMULATION_SINGLE,
                F::STEP_SIMULATION_MULTIPLE,
                F::STEP_SIMULATION_ACTION,
            ],
            spawn_formats: vec![],
            custom_info: format!(
                "silo-dem granular silo discharge (DEM). StepSimulation steps are solver time steps of {} s (parameter time_step_s); reset scopes SCOPE_DEFAULT/SCOPE_ALL only; state changes are refused while parameters are locked.",
                self.store.config().time_step_s
            ),
        }
    }

    /// State-changing simulation services obey the parameter lock (a monitored plant must not
    /// be driven from the graph), and need room in the command queue.
    fn may_control(&self) -> Result<(), SimResult> {
        if let Some(m) = self.managed.as_ref().filter(|m| !m.machine.is_active()) {
            return Err(SimResult::err(
                SimResult::RESULT_INCORRECT_STATE,
                format!(
                    "the node is not active (lifecycle state {}): activate it first",
                    m.machine.current_state().label
                ),
            ));
        }
        if self.store.locked() {
            return Err(SimResult::err(
                SimResult::RESULT_OPERATION_FAILED,
                "refused: parameters are locked (--lock-parameters / lock_parameters: true)",
            ));
        }
        self.room_for(SimControl::<()>::MAX_COMMANDS)
            .map_err(|m| SimResult::err(SimResult::RESULT_OPERATION_FAILED, m))
    }
}

fn reply_change_state(s: &Servers, id: RmwRequestId, success: bool) {
    if let Some(l) = &s.lifecycle {
        reply(
            &l.change_state,
            "change_state",
            id,
            ChangeStateResponse { success },
        );
    }
}

fn reply<Req: ros2_client::Message + Clone + 'static, Resp: ros2_client::Message + 'static>(
    server: &Server<Req, Resp>,
    what: &str,
    id: RmwRequestId,
    resp: Resp,
) {
    if let Err(e) = server.send_response(id, resp) {
        warn!("{what}: cannot send the response: {e:?}");
    }
}

async fn run(
    mut core: Core,
    servers: Servers,
    mut steps: SimulateSteps,
    node: Node,
    telemetry: TelemetryReceiver,
    stop: async_channel::Receiver<()>,
) {
    serve(&mut core, &servers, &mut steps, &node, &telemetry, &stop).await;
    info!("ROS 2 node {} stopped", core.fqn);
    // Servers and publishers go before the node whose participant they belong to.
    drop(steps);
    drop(servers);
    drop(core);
    drop(node);
}

/// A request stream of an optional server; ends at once when there is none.
fn optional<S: futures::Stream>(
    stream: Option<S>,
) -> impl futures::stream::FusedStream<Item = S::Item> {
    futures::stream::iter(stream).flatten().fuse()
}

/// One step of a StepSimulation / SimulateSteps: /clock (and the recorder), and feedback.
fn on_step_time(core: &mut Core, steps: &mut SimulateSteps, t: f64) {
    if core.publish_clock(t) {
        if let Some(tap) = &core.tap {
            tap.step_clock(t);
        }
    }
    steps.on_time(t, core.sim.time_step_s);
}

/// Answers a StepSimulation call or ends a SimulateSteps goal.
fn end_steps(s: &Servers, steps: &mut SimulateSteps, caller: StepCaller, result: SimResult) {
    match caller {
        StepCaller::Service(id) => reply(
            &s.step,
            "step_simulation",
            id,
            StepSimulationResponse { result },
        ),
        StepCaller::Action(goal) => {
            let status = if result.result == SimResult::RESULT_OK {
                ros2_client::action::GoalStatusEnum::Succeeded
            } else {
                ros2_client::action::GoalStatusEnum::Aborted
            };
            steps.finish(goal, status, result);
        }
    }
}

async fn serve(
    core: &mut Core,
    s: &Servers,
    steps: &mut SimulateSteps,
    node: &Node,
    telemetry: &TelemetryReceiver,
    stop: &async_channel::Receiver<()>,
) {
    node.rosout_raw(
        ros2_client::builtin_interfaces::Time::now(),
        ros2_client::ros2::LogLevel::Info,
        node.base_name(),
        &format!("silo_dem node {} up", core.fqn),
        file!(),
        "run",
        line!(),
    );
    let list = s.list.receive_request_stream();
    let get = s.get.receive_request_stream();
    let get_types = s.get_types.receive_request_stream();
    let set = s.set.receive_request_stream();
    let set_atomically = s.set_atomically.receive_request_stream();
    let describe = s.describe.receive_request_stream();
    let step = s.step.receive_request_stream();
    let get_state = s.get_state.receive_request_stream();
    let set_state = s.set_state.receive_request_stream();
    let reset = s.reset.receive_request_stream();
    let features = s.features.receive_request_stream();
    let lc = s.lifecycle.as_ref();
    let change_state = optional(lc.map(|l| l.change_state.receive_request_stream()));
    let lc_get_state = optional(lc.map(|l| l.get_state.receive_request_stream()));
    let lc_states = optional(lc.map(|l| l.get_available_states.receive_request_stream()));
    let lc_transitions = optional(lc.map(|l| l.get_available_transitions.receive_request_stream()));
    let lc_graph = optional(lc.map(|l| l.get_transition_graph.receive_request_stream()));
    pin_mut!(
        change_state,
        lc_get_state,
        lc_states,
        lc_transitions,
        lc_graph
    );
    // The action server is polled, and a cleanup waits for the solver thread to end.
    let ticks = ticker(
        "ros-node-tick",
        Duration::from_millis(10),
        "SimulateSteps and lifecycle cleanup answer only when other events arrive",
    );
    let step_times = telemetry.step_times.clone();
    pin_mut!(ticks, step_times);
    pin_mut!(
        list,
        get,
        get_types,
        set,
        set_atomically,
        describe,
        step,
        get_state,
        set_state,
        reset,
        features
    );
    // A clone to select on: once the solver has closed the channel and it is drained, the
    // stream is terminated and `select!` skips it (the node keeps answering until stopped).
    let telemetry_stream = telemetry.rx.clone();
    pin_mut!(telemetry_stream);
    let diagnostics_ticks = ticker(
        "diagnostics-tick",
        Duration::from_secs(1),
        "/diagnostics stays silent",
    );
    pin_mut!(diagnostics_ticks);
    let mut closed_reported = false;

    loop {
        if !closed_reported && telemetry.rx.is_closed() && telemetry.rx.is_empty() {
            closed_reported = true;
            warn!("the solver closed the telemetry channel");
        }
        select! {
            _ = stop.recv().fuse() => break,
            _ = diagnostics_ticks.select_next_some() => core.publish_diagnostics(),
            t = telemetry_stream.select_next_some() => {
                let mut t = t;
                // Publish only the newest of what has queued up.
                while let Ok(newer) = telemetry.rx.try_recv() {
                    core.status.skipped.fetch_add(1, Ordering::Relaxed);
                    t = newer;
                }
                // The solver queued the step times before this sample: publish them first, or
                // the newer clock of the sample would hide them.
                while let Ok(st) = telemetry.step_times.try_recv() {
                    on_step_time(core, steps, st);
                }
                steps.on_time(t.sim_time_s, core.sim.time_step_s);
                if let Some(caller) = core.on_telemetry(&t) {
                    end_steps(s, steps, caller, SimResult::ok());
                }
                if let Some((id, success, _)) = core.poll_transition(true) {
                    reply_change_state(s, id, success);
                }
            },
            t = step_times.select_next_some() => on_step_time(core, steps, t),
            _ = ticks.select_next_some() => {
                steps.poll(|n, goal| core.start_simulate_steps(n, goal));
                if let Some((id, success, gone)) = core.poll_transition(false) {
                    if gone {
                        // What the ended solver left queued is not the next one's.
                        while telemetry.rx.try_recv().is_ok() {}
                        while telemetry.step_times.try_recv().is_ok() {}
                    }
                    reply_change_state(s, id, success);
                }
            },
            r = change_state.select_next_some() => match r {
                Ok((id, req)) => {
                    let out = core.change_state(&req, id);
                    if let Some(caller) = out.aborted {
                        end_steps(s, steps, caller, SimResult::err(SimResult::RESULT_OPERATION_FAILED, "aborted by the lifecycle deactivation"));
                    }
                    if let Some(success) = out.reply {
                        reply_change_state(s, id, success);
                    }
                }
                Err(e) => warn!("change_state: bad request: {e:?}"),
            },
            r = lc_get_state.select_next_some() => match r {
                Ok((id, _)) => if let (Some(l), Some(m)) = (&s.lifecycle, &core.managed) {
                    reply(&l.get_state, "get_state", id, GetStateResponse { current_state: m.machine.current_state() });
                },
                Err(e) => warn!("get_state: bad request: {e:?}"),
            },
            r = lc_states.select_next_some() => match r {
                Ok((id, _)) => if let Some(l) = &s.lifecycle {
                    reply(&l.get_available_states, "get_available_states", id,
                        GetAvailableStatesResponse { available_states: Lifecycle::available_states() });
                },
                Err(e) => warn!("get_available_states: bad request: {e:?}"),
            },
            r = lc_transitions.select_next_some() => match r {
                Ok((id, _)) => if let (Some(l), Some(m)) = (&s.lifecycle, &core.managed) {
                    reply(&l.get_available_transitions, "get_available_transitions", id,
                        GetAvailableTransitionsResponse { available_transitions: m.machine.available_transitions() });
                },
                Err(e) => warn!("get_available_transitions: bad request: {e:?}"),
            },
            r = lc_graph.select_next_some() => match r {
                Ok((id, _)) => if let Some(l) = &s.lifecycle {
                    reply(&l.get_transition_graph, "get_transition_graph", id,
                        GetAvailableTransitionsResponse { available_transitions: Lifecycle::transition_graph() });
                },
                Err(e) => warn!("get_transition_graph: bad request: {e:?}"),
            },
            r = list.select_next_some() => match r {
                Ok((id, req)) => reply(&s.list, "list_parameters", id,
                    ListParametersResponse { result: core.store.list(&req.prefixes, req.depth) }),
                Err(e) => warn!("list_parameters: bad request: {e:?}"),
            },
            r = get.select_next_some() => match r {
                Ok((id, req)) => reply(&s.get, "get_parameters", id,
                    GetParametersResponse { values: core.store.get_many(&req.names) }),
                Err(e) => warn!("get_parameters: bad request: {e:?}"),
            },
            r = get_types.select_next_some() => match r {
                Ok((id, req)) => reply(&s.get_types, "get_parameter_types", id,
                    GetParameterTypesResponse { types: core.store.types(&req.names) }),
                Err(e) => warn!("get_parameter_types: bad request: {e:?}"),
            },
            r = describe.select_next_some() => match r {
                Ok((id, req)) => reply(&s.describe, "describe_parameters", id,
                    DescribeParametersResponse { descriptors: core.store.describe(&req.names) }),
                Err(e) => warn!("describe_parameters: bad request: {e:?}"),
            },
            r = set.select_next_some() => match r {
                Ok((id, req)) => {
                    // Each parameter on its own, in order, as rclcpp's set_parameters; an
                    // oversized or repeating request is refused whole, every entry with the reason.
                    let results = match core.store.check_request(&req.parameters) {
                        Ok(()) => req.parameters.iter().map(|p| core.apply_parameters(std::slice::from_ref(p))).collect(),
                        Err(reason) => core.refuse_request(req.parameters.len(), reason),
                    };
                    reply(&s.set, "set_parameters", id, SetParametersResponse { results });
                }
                Err(e) => warn!("set_parameters: bad request: {e:?}"),
            },
            r = set_atomically.select_next_some() => match r {
                Ok((id, req)) => {
                    let result = match core.store.check_request(&req.parameters) {
                        Ok(()) => core.apply_parameters(&req.parameters),
                        Err(reason) => core.refuse_request(1, reason).remove(0),
                    };
                    reply(&s.set_atomically, "set_parameters_atomically", id, SetParametersAtomicallyResponse { result });
                }
                Err(e) => warn!("set_parameters_atomically: bad request: {e:?}"),
            },
            r = step.select_next_some() => match r {
                Ok((id, req)) => {
                    let caller = StepCaller::Service(id);
                    let outcome = core.may_control().map_err(|e| (e, caller)).and_then(|()| core.sim.step(req.steps, caller));
                    match outcome {
                        // Answered when the solver reports the end of the step.
                        Ok(fx) => { debug!("step of {} steps started", req.steps); core.apply_effects(fx) }
                        Err((result, _)) => reply(&s.step, "step_simulation", id, StepSimulationResponse { result }),
                    }
                }
                Err(e) => warn!("step_simulation: bad request: {e:?}"),
            },
            r = get_state.select_next_some() => match r {
                Ok((id, _)) => reply(&s.get_state, "get_simulation_state", id, GetSimulationStateResponse {
                    state: SimulationState { state: core.sim.wire_state() },
                    result: SimResult::ok(),
                }),
                Err(e) => warn!("get_simulation_state: bad request: {e:?}"),
            },
            r = set_state.select_next_some() => match r {
                Ok((id, req)) => {
                    let result = match core.may_control().and_then(|()| core.sim.set_state(req.state.state)) {
                        Ok(fx) => {
                            core.apply_effects(fx);
                            if req.state.state == SimulationState::STATE_QUITTING {
                                core.status.quit_requested.store(true, Ordering::Relaxed);
                            }
                            SimResult::ok()
                        }
                        Err(r) => r,
                    };
                    reply(&s.set_state, "set_simulation_state", id, SetSimulationStateResponse { result });
                }
                Err(e) => warn!("set_simulation_state: bad request: {e:?}"),
            },
            r = reset.select_next_some() => match r {
                Ok((id, req)) => {
                    let result = match core.may_control().and_then(|()| core.sim.reset(req.scope)) {
                        Ok((fx, aborted)) => {
                            core.apply_effects(fx);
                            if let Some(caller) = aborted {
                                end_steps(s, steps, caller, SimResult::err(SimResult::RESULT_OPERATION_FAILED, "aborted by ResetSimulation"));
                            }
                            SimResult::ok()
                        }
                        Err(r) => r,
                    };
                    reply(&s.reset, "reset_simulation", id, ResetSimulationResponse { result });
                }
                Err(e) => warn!("reset_simulation: bad request: {e:?}"),
            },
            r = features.select_next_some() => match r {
                Ok((id, _)) => reply(&s.features, "get_simulator_features", id,
                    GetSimulatorFeaturesResponse { features: core.features() }),
                Err(e) => warn!("get_simulator_features: bad request: {e:?}"),
            },
        }
    }
}

/// A tick every `period` of wall time, from a small thread of its own (the executor has no
/// timer); the thread ends at the first tick after the node has gone. A tick the node has not
/// taken yet is enough: it skips rather than queues. `without` says what goes missing when the
/// thread cannot start.
fn ticker(name: &str, period: Duration, without: &'static str) -> async_channel::Receiver<()> {
    let (tx, rx) = async_channel::bounded(1);
    let spawned = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || loop {
            std::thread::sleep(period);
            if let Err(async_channel::TrySendError::Closed(_)) = tx.try_send(()) {
                break;
            }
        });
    if let Err(e) = spawned {
        warn!("cannot start the {name} thread ({e}): {without}");
    }
    rx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn name_resolution_and_remaps() {
        let mut o = RosNodeOptions {
            node_name: "silo_a".into(),
            namespace: "/plant1".into(),
            ..Default::default()
        };
        assert_eq!(o.resolve("~/wall_pressure"), "/plant1/silo_a/wall_pressure");
        assert_eq!(o.resolve("/clock"), "/clock");
        assert_eq!(o.resolve("foo"), "/plant1/foo");
        o.remaps = vec![
            ("~/wall_pressure".into(), "/plant/pressure".into()),
            ("/clock".into(), "sim_clock".into()),
        ];
        assert_eq!(o.resolve("~/wall_pressure"), "/plant/pressure");
        assert_eq!(o.resolve("/clock"), "/plant1/sim_clock");
        assert_eq!(
            RosNodeOptions::default().resolve("~/insert"),
            "/silo_dem/insert"
        );
    }

    #[test]
    fn qos_overrides_use_the_resolved_names() {
        let mut o = RosNodeOptions {
            node_name: "silo_a".into(),
            namespace: "/plant1".into(),
            remaps: vec![("/clock".into(), "sim_clock".into())],
            ..Default::default()
        };
        let q = o.publisher_qos().unwrap();
        assert_eq!(
            q.qos_for("/plant1/silo_a/wall_pressure"),
            Some(PublisherQos::keep_last(10))
        );
        assert_eq!(
            q.qos_for("/plant1/sim_clock"),
            Some(PublisherQos::keep_last(1))
        );
        assert_eq!(q.parameters().len(), 5 * 4);
        let (_, ros) = RosArgs::split(&[
            "--ros-args".into(),
            "-p".into(),
            "qos_overrides./plant1/sim_clock.publisher.reliability:=best_effort".into(),
        ])
        .unwrap();
        o.qos_overrides = ros.parameter_overrides().unwrap();
        let clock = o
            .publisher_qos()
            .unwrap()
            .qos_for("/plant1/sim_clock")
            .unwrap();
        let profile = publisher_profile(clock);
        assert_eq!(
            profile.reliability,
            ros2_client::qos::Reliability::BestEffort
        );
        assert_eq!(profile.history, History::KeepLast { depth: 1 });
        // The name before the remap is not a topic of this node.
        o.qos_overrides[0].key = "qos_overrides./clock.publisher.reliability".into();
        assert!(o.publisher_qos().is_err());
    }

    #[test]
    fn telemetry_queue_drops_the_oldest_and_counts() {
        let (tx, rx) = telemetry_channel(2);
        for step in 0..5 {
            assert!(tx.send(Telemetry {
                step,
                ..Default::default()
            }));
        }
        assert_eq!(tx.dropped(), 3);
        assert_eq!(rx.rx.try_recv().unwrap().step, 3);
        assert_eq!(rx.rx.try_recv().unwrap().step, 4);
        drop(rx);
        assert!(!tx.send(Telemetry::default()));
    }

    #[test]
    fn service_mapping_names() {
        assert_eq!(
            "Cyclone".parse::<ServiceMappingChoice>().unwrap(),
            ServiceMappingChoice::Cyclone
        );
        assert!("basic".parse::<ServiceMappingChoice>().is_err());
    }
}
