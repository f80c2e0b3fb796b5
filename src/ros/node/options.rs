//! What a node is started with: its name, namespace, remaps, domain, service mapping and QoS
//! overrides, and rcl's name resolution (`~/x`, `x`, `/x`, then the remaps).

use ros2_client::{Name, ServiceMapping};

use super::RosNodeError;
use crate::ros::qos_overrides::{OverridableTopic, PublisherQos, QosOverrideError, QosOverrides};
use crate::ros::ros_args::{
    fully_qualified, NodeParameters, ParameterOverride, RosArgs, DEFAULT_NAMESPACE,
    DEFAULT_NODE_NAME,
};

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
    /// What else refuses a live change (the MPI ranks' limits): the changed configuration,
    /// `Err(reason)` to refuse.
    pub config_check: Option<ConfigCheck>,
}

/// A limit of the solver on the configuration: `Err(reason)` refuses it.
pub type ConfigCheck = fn(&crate::config::Config) -> Result<(), String>;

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
            config_check: None,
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

    pub(super) fn domain(&self) -> Result<u16, RosNodeError> {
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

    pub(super) fn name(&self, name: &str) -> Result<Name, RosNodeError> {
        let resolved = self.resolve(name);
        Name::parse(&resolved).map_err(|e| RosNodeError::Name {
            name: resolved,
            message: format!("{e:?}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::node::entities::publisher_profile;
    use ros2_client::qos::History;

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
    fn service_mapping_names() {
        assert_eq!(
            "Cyclone".parse::<ServiceMappingChoice>().unwrap(),
            ServiceMappingChoice::Cyclone
        );
        assert!("basic".parse::<ServiceMappingChoice>().is_err());
    }
}
