//! The node's DDS entities: the participant and node, its publishers, its parameter,
//! simulation and lifecycle services, and the SimulateSteps action server.

use log::info;
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, Message, MessageTypeName, Node, NodeName, NodeOptions, Publisher, QosProfile, Server,
    ServiceMapping, ServiceTypeName,
};

use super::{create_err, RosNodeError, RosNodeOptions};
use crate::config::Config;
use crate::msg::{
    ChangeStateRequest, ChangeStateResponse, Clock, DischargeRate, GetAvailableStatesResponse,
    GetAvailableTransitionsResponse, GetStateResponse, InsertState, ParameterEvent,
    TransitionEvent, WallPressure,
};
use crate::ros::interfaces::*;
use crate::ros::qos_overrides::{PublisherQos, QosOverrides};
use crate::ros::security;
use crate::ros::simulate_steps::StepsServer;

pub(super) struct Publishers {
    pub(super) wall_pressure: Publisher<WallPressure>,
    pub(super) discharge_rate: Publisher<DischargeRate>,
    pub(super) insert: Publisher<InsertState>,
    pub(super) clock: Publisher<Clock>,
    pub(super) parameter_events: Publisher<ParameterEvent>,
    pub(super) diagnostics: Publisher<DiagnosticArray>,
    /// `~/transition_event` of a managed node.
    pub(super) transition_event: Option<Publisher<TransitionEvent>>,
}

/// The lifecycle services of a managed node.
pub(super) struct LifecycleServers {
    pub(super) change_state: Server<ChangeStateRequest, ChangeStateResponse>,
    pub(super) get_state: Server<EmptyRequest, GetStateResponse>,
    pub(super) get_available_states: Server<EmptyRequest, GetAvailableStatesResponse>,
    pub(super) get_available_transitions: Server<EmptyRequest, GetAvailableTransitionsResponse>,
    pub(super) get_transition_graph: Server<EmptyRequest, GetAvailableTransitionsResponse>,
}

pub(super) struct Servers {
    pub(super) list: Server<ListParametersRequest, ListParametersResponse>,
    pub(super) get: Server<GetParametersRequest, GetParametersResponse>,
    pub(super) get_types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    pub(super) set: Server<SetParametersRequest, SetParametersResponse>,
    pub(super) set_atomically:
        Server<SetParametersAtomicallyRequest, SetParametersAtomicallyResponse>,
    pub(super) describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
    pub(super) step: Server<StepSimulationRequest, StepSimulationResponse>,
    pub(super) get_state: Server<EmptyRequest, GetSimulationStateResponse>,
    pub(super) set_state: Server<SetSimulationStateRequest, SetSimulationStateResponse>,
    pub(super) reset: Server<ResetSimulationRequest, ResetSimulationResponse>,
    pub(super) features: Server<EmptyRequest, GetSimulatorFeaturesResponse>,
    pub(super) lifecycle: Option<LifecycleServers>,
}

pub(super) struct Entities {
    pub(super) node: Node,
    pub(super) publishers: Publishers,
    pub(super) servers: Servers,
    pub(super) steps: StepsServer,
}

pub(super) fn qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// A writer's profile from its (possibly overridden) policies.
pub(super) fn publisher_profile(q: PublisherQos) -> QosProfile {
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
    pub(super) fn create(o: &RosNodeOptions, _config: &Config) -> Result<Entities, RosNodeError> {
        let domain = o.domain()?;
        let publisher_qos = o.publisher_qos()?;
        let (context, mut node) = participant_and_node(o, domain)?;
        let publishers = Publishers::create(o, &context, &mut node, &publisher_qos)?;
        let mapping: ServiceMapping = o.service_mapping.into();
        let servers = Servers::create(o, &mut node, mapping)?;
        let steps = simulate_steps_server(o, &mut node, mapping)?;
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

/// The DDS participant (secured when an enclave is found) and the node on it, once no other
/// node has the name (unless allowed).
fn participant_and_node(o: &RosNodeOptions, domain: u16) -> Result<(Context, Node), RosNodeError> {
    let security = security::resolve(&security::SecurityEnv::from_process(), o.enclave.as_deref())?;
    let context = Context::with_options(security::context_options(domain, &security)).map_err(
        create_err(match &security {
            security::Security::Off => "DDS participant".to_string(),
            security::Security::Enclave(dir) => {
                format!("secured DDS participant (enclave {})", dir.display())
            }
        }),
    )?;
    if !o.allow_duplicate_name {
        crate::ros::duplicate_name::refuse_if_taken(
            &context,
            &o.fully_qualified_name(),
            crate::ros::duplicate_name::GRAPH_LOOK,
        )?;
    }
    let node_name = NodeName::new(&o.namespace, &o.node_name).map_err(|e| RosNodeError::Name {
        name: o.fully_qualified_name(),
        message: format!("{e:?}"),
    })?;
    // The crate's own parameter services answer without descriptors and with a fixed
    // mapping; ours replace them.
    let node = context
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
    Ok((context, node))
}

impl Publishers {
    /// The overridable writers with their (possibly overridden) QoS, `/parameter_events`, and
    /// a managed node's `~/transition_event`.
    fn create(
        o: &RosNodeOptions,
        context: &Context,
        node: &mut Node,
        publisher_qos: &QosOverrides,
    ) -> Result<Publishers, RosNodeError> {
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
        Ok(Publishers {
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
        })
    }
}

impl Servers {
    /// The parameter and simulation services, and a managed node's lifecycle services.
    fn create(
        o: &RosNodeOptions,
        node: &mut Node,
        mapping: ServiceMapping,
    ) -> Result<Servers, RosNodeError> {
        macro_rules! server {
            ($name:expr, $pkg:expr, $ty:expr) => {
                create_server(o, node, mapping, $name, $pkg, $ty)?
            };
        }
        Ok(Servers {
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
                Some(LifecycleServers::create(o, node, mapping)?)
            } else {
                None
            },
        })
    }
}

impl LifecycleServers {
    /// A managed node's services: rcl_lifecycle's names, lifecycle_msgs' types.
    fn create(
        o: &RosNodeOptions,
        node: &mut Node,
        mapping: ServiceMapping,
    ) -> Result<LifecycleServers, RosNodeError> {
        macro_rules! server {
            ($name:expr, $ty:expr) => {
                create_server(o, node, mapping, $name, "lifecycle_msgs", $ty)?
            };
        }
        Ok(LifecycleServers {
            change_state: server!("~/change_state", "ChangeState"),
            get_state: server!("~/get_state", "GetState"),
            get_available_states: server!("~/get_available_states", "GetAvailableStates"),
            get_available_transitions: server!(
                "~/get_available_transitions",
                "GetAvailableTransitions"
            ),
            // rcl_lifecycle serves the graph with the GetAvailableTransitions type.
            get_transition_graph: server!("~/get_transition_graph", "GetAvailableTransitions"),
        })
    }
}

/// The server `name` of the service type `package`/`ty`, with the default service QoS.
fn create_server<Request, Response>(
    o: &RosNodeOptions,
    node: &mut Node,
    mapping: ServiceMapping,
    name: &str,
    package: &str,
    ty: &str,
) -> Result<Server<Request, Response>, RosNodeError>
where
    Request: Message + Clone + 'static,
    Response: Message + 'static,
{
    node.create_server(
        mapping,
        &o.name(name)?,
        &ServiceTypeName::new(package, ty),
        qos(10),
        qos(10),
    )
    .map_err(create_err(format!("service {name}")))
}

/// `~/simulate_steps`, with rcl_action's default QoS.
fn simulate_steps_server(
    o: &RosNodeOptions,
    node: &mut Node,
    mapping: ServiceMapping,
) -> Result<StepsServer, RosNodeError> {
    // rcl_action's defaults: services and feedback as services, status transient local.
    node.create_action_server(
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
    .map_err(create_err("action ~/simulate_steps"))
}
