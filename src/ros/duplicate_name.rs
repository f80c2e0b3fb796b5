//! Refusing a second node under a name already on the graph.
//!
//! Two nodes with one fully qualified name both answer the parameter services (two replies to
//! every request) and both publish `/clock`, interleaved so that it goes backwards. Before the
//! node is created, its participant reads `ros_discovery_info` (rmw_dds_common's
//! `ParticipantEntitiesInfo`: which nodes each participant holds, what rclcpp, rclpy and
//! ros2-client nodes all publish, transient-local) for [`GRAPH_LOOK`] and refuses to start if
//! another participant holds the name. `--allow-duplicate-name` skips the look.

use std::time::{Duration, Instant};

use ros2_client::builtin_topics::ros_discovery;
use ros2_client::dds::rustdds;
use ros2_client::entities_info::ParticipantEntitiesInfo;
use ros2_client::Context;
use rustdds::no_key::DataReader;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{CDRDeserializerAdapter, QosPolicyBuilder, RTPSEntity, TopicKind};

use super::node::RosNodeError;

/// How long the graph is read: discovery on one machine or a LAN takes a fraction of this.
pub const GRAPH_LOOK: Duration = Duration::from_millis(2000);

/// `Err(RosNodeError::DuplicateName)` if another participant on the domain holds a node named
/// `fully_qualified_name`, after reading the graph for `look`.
pub fn refuse_if_taken(
    context: &Context,
    fully_qualified_name: &str,
    look: Duration,
) -> Result<(), RosNodeError> {
    let create = |what: &str, e: String| RosNodeError::Create {
        what: format!("{what} (graph check for duplicate node names)"),
        message: e,
    };
    let participant = context.domain_participant();
    let own = participant.guid().prefix;
    // Transient-local, unlike ros2-client's own reader: the others' last samples arrive on
    // matching instead of at their next change.
    let qos = QosPolicyBuilder::new()
        .durability(Durability::TransientLocal)
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::ZERO,
        })
        .history(History::KeepLast { depth: 256 })
        .build();
    let topic = participant
        .create_topic(
            ros_discovery::TOPIC_NAME.to_string(),
            ros_discovery::TYPE_NAME.to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| create("topic ros_discovery_info", format!("{e:?}")))?;
    let subscriber = participant
        .create_subscriber(&qos)
        .map_err(|e| create("subscriber", format!("{e:?}")))?;
    let mut reader: DataReader<ParticipantEntitiesInfo, CDRDeserializerAdapter<_>> = subscriber
        .create_datareader_no_key(&topic, Some(qos.clone()))
        .map_err(|e| create("reader ros_discovery_info", format!("{e:?}")))?;
    let end = Instant::now() + look;
    while Instant::now() < end {
        while let Ok(Some(sample)) = reader.take_next_sample() {
            let info = sample.into_value();
            let theirs = rustdds::GUID::from(info.gid()).prefix;
            if theirs == own {
                continue;
            }
            if let Some(node) = info
                .nodes()
                .iter()
                .find(|n| n.fully_qualified_name() == fully_qualified_name)
            {
                return Err(RosNodeError::DuplicateName {
                    name: node.fully_qualified_name(),
                    node: node.name().to_string(),
                });
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}
