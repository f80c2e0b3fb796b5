//! `lifecycle_msgs` (ROS 2 Jazzy): the messages and service payloads of a managed node, field
//! for field as the upstream definitions, whose text (constants kept, comments dropped) is in
//! `upstream/lifecycle_msgs/msg/`.

use serde::{Deserialize, Serialize};

use super::{MsgDef, RosMessage};

pub static STATE: MsgDef = MsgDef {
    type_name: "lifecycle_msgs/msg/State",
    definition: include_str!("upstream/lifecycle_msgs/msg/State.msg"),
    fields: &[("id", "uint8"), ("label", "string")],
    deps: &[],
};

pub static TRANSITION: MsgDef = MsgDef {
    type_name: "lifecycle_msgs/msg/Transition",
    definition: include_str!("upstream/lifecycle_msgs/msg/Transition.msg"),
    fields: &[("id", "uint8"), ("label", "string")],
    deps: &[],
};

pub static TRANSITION_DESCRIPTION: MsgDef = MsgDef {
    type_name: "lifecycle_msgs/msg/TransitionDescription",
    definition: include_str!("upstream/lifecycle_msgs/msg/TransitionDescription.msg"),
    fields: &[
        ("transition", "Transition"),
        ("start_state", "State"),
        ("goal_state", "State"),
    ],
    deps: &[&TRANSITION, &STATE],
};

pub static TRANSITION_EVENT: MsgDef = MsgDef {
    type_name: "lifecycle_msgs/msg/TransitionEvent",
    definition: include_str!("upstream/lifecycle_msgs/msg/TransitionEvent.msg"),
    fields: &[
        ("timestamp", "uint64"),
        ("transition", "Transition"),
        ("start_state", "State"),
        ("goal_state", "State"),
    ],
    deps: &[&TRANSITION, &STATE],
};

/// lifecycle_msgs/msg/State (constants: [`crate::ros::lifecycle::state`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LifecycleState {
    pub id: u8,
    pub label: String,
}

impl RosMessage for LifecycleState {
    const DEF: &'static MsgDef = &STATE;
}

/// lifecycle_msgs/msg/Transition (constants: [`crate::ros::lifecycle::transition`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LifecycleTransition {
    pub id: u8,
    pub label: String,
}

impl RosMessage for LifecycleTransition {
    const DEF: &'static MsgDef = &TRANSITION;
}

/// lifecycle_msgs/msg/TransitionDescription.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionDescription {
    pub transition: LifecycleTransition,
    pub start_state: LifecycleState,
    pub goal_state: LifecycleState,
}

impl RosMessage for TransitionDescription {
    const DEF: &'static MsgDef = &TRANSITION_DESCRIPTION;
}

/// lifecycle_msgs/msg/TransitionEvent.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionEvent {
    /// Nanoseconds, in the node's time (simulation time under use_sim_time).
    pub timestamp: u64,
    pub transition: LifecycleTransition,
    pub start_state: LifecycleState,
    pub goal_state: LifecycleState,
}

impl RosMessage for TransitionEvent {
    const DEF: &'static MsgDef = &TRANSITION_EVENT;
}

// Service payloads (srv ChangeState, GetState, GetAvailableStates, GetAvailableTransitions;
// `~/get_transition_graph` is GetAvailableTransitions too, as in rcl_lifecycle).

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChangeStateRequest {
    pub transition: LifecycleTransition,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChangeStateResponse {
    pub success: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetStateResponse {
    pub current_state: LifecycleState,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<LifecycleState>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}
