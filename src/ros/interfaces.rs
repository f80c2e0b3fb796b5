//! Wire types of the services the node serves, field for field as the ROS 2 Jazzy `.srv`/`.msg`
//! definitions (plain serde CDR is the ROS wire format when names, order and types match).
//!
//! * `rcl_interfaces` (srv ListParameters, GetParameters, GetParameterTypes, SetParameters,
//!   SetParametersAtomically, DescribeParameters; msg ParameterDescriptor, FloatingPointRange,
//!   IntegerRange, SetParametersResult, ListParametersResult). We define our own rather than
//!   use ros2-client's because its field names differ from the IDL (`parameter` for
//!   `parameters`, `values` for `types`/`descriptors`), which matters to readers of this code,
//!   not to the wire.
//! * `simulation_interfaces` 1.x/2.x (srv StepSimulation, GetSimulationState, SetSimulationState,
//!   ResetSimulation, GetSimulatorFeatures; msg Result, SimulationState, SimulatorFeatures).
//!   The field layouts of these have not changed since the package's first release (only
//!   constants were added), so they hold for every distribution that ships it.

use ros2_client::Message;
use serde::{Deserialize, Serialize};

use crate::msg::{Parameter, ParameterValue};

macro_rules! messages {
    ($($t:ty),* $(,)?) => { $(impl Message for $t {})* };
}

// ---------------------------------------------------------------- rcl_interfaces

/// rcl_interfaces/msg/FloatingPointRange.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FloatingPointRange {
    pub from_value: f64,
    pub to_value: f64,
    /// 0 = continuous.
    pub step: f64,
}

/// rcl_interfaces/msg/IntegerRange.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegerRange {
    pub from_value: i64,
    pub to_value: i64,
    /// 0 = every integer.
    pub step: u64,
}

/// rcl_interfaces/msg/ParameterDescriptor.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterDescriptor {
    pub name: String,
    pub r#type: u8,
    pub description: String,
    pub additional_constraints: String,
    pub read_only: bool,
    pub dynamic_typing: bool,
    /// Bounded sequence `[<=1]`: empty or one range.
    pub floating_point_range: Vec<FloatingPointRange>,
    pub integer_range: Vec<IntegerRange>,
}

/// rcl_interfaces/msg/SetParametersResult.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResult {
    pub successful: bool,
    pub reason: String,
}

/// rcl_interfaces/msg/ListParametersResult.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResult {
    pub names: Vec<String>,
    pub prefixes: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersRequest {
    pub prefixes: Vec<String>,
    /// 0 = DEPTH_RECURSIVE.
    pub depth: u64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResponse {
    pub result: ListParametersResult,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParametersRequest {
    pub names: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParametersResponse {
    pub values: Vec<ParameterValue>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParameterTypesRequest {
    pub names: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetParameterTypesResponse {
    pub types: Vec<u8>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersRequest {
    pub parameters: Vec<Parameter>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResponse {
    pub results: Vec<SetParametersResult>,
}

/// Same layout as SetParameters_Request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersAtomicallyRequest {
    pub parameters: Vec<Parameter>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersAtomicallyResponse {
    pub result: SetParametersResult,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DescribeParametersRequest {
    pub names: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DescribeParametersResponse {
    pub descriptors: Vec<ParameterDescriptor>,
}

messages!(
    ListParametersRequest,
    ListParametersResponse,
    GetParametersRequest,
    GetParametersResponse,
    GetParameterTypesRequest,
    GetParameterTypesResponse,
    SetParametersRequest,
    SetParametersResponse,
    SetParametersAtomicallyRequest,
    SetParametersAtomicallyResponse,
    DescribeParametersRequest,
    DescribeParametersResponse,
);

// ---------------------------------------------------------------- simulation_interfaces

/// simulation_interfaces/msg/Result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    pub result: u8,
    pub error_message: String,
}

impl SimResult {
    pub const RESULT_FEATURE_UNSUPPORTED: u8 = 0;
    pub const RESULT_OK: u8 = 1;
    pub const RESULT_NOT_FOUND: u8 = 2;
    pub const RESULT_INCORRECT_STATE: u8 = 3;
    pub const RESULT_OPERATION_FAILED: u8 = 4;

    pub fn ok() -> Self {
        SimResult {
            result: Self::RESULT_OK,
            error_message: String::new(),
        }
    }

    pub fn err(result: u8, message: impl Into<String>) -> Self {
        SimResult {
            result,
            error_message: message.into(),
        }
    }
}

/// simulation_interfaces/msg/SimulationState.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SimulationState {
    pub state: u8,
}

impl SimulationState {
    pub const STATE_STOPPED: u8 = 0;
    pub const STATE_PLAYING: u8 = 1;
    pub const STATE_PAUSED: u8 = 2;
    pub const STATE_QUITTING: u8 = 3;
    pub const STATE_NO_WORLD: u8 = 4;
    pub const STATE_LOADING_WORLD: u8 = 5;
}

/// simulation_interfaces/msg/SimulatorFeatures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimulatorFeatures {
    pub features: Vec<u16>,
    pub spawn_formats: Vec<String>,
    pub custom_info: String,
}

impl SimulatorFeatures {
    pub const SIMULATION_RESET: u16 = 20;
    pub const SIMULATION_RESET_TIME: u16 = 21;
    pub const SIMULATION_RESET_STATE: u16 = 22;
    pub const SIMULATION_RESET_SPAWNED: u16 = 23;
    pub const SIMULATION_STATE_GETTING: u16 = 24;
    pub const SIMULATION_STATE_SETTING: u16 = 25;
    pub const SIMULATION_STATE_PAUSE: u16 = 26;
    pub const STEP_SIMULATION_SINGLE: u16 = 31;
    pub const STEP_SIMULATION_MULTIPLE: u16 = 32;
    pub const STEP_SIMULATION_ACTION: u16 = 33;
}

/// An IDL struct with no fields carries this one octet on the wire (rosidl adds it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EmptyRequest {
    pub structure_needs_at_least_one_member: u8,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSimulationRequest {
    /// Solver time steps (each `time_step_s` of simulated time).
    pub steps: u64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSimulationResponse {
    pub result: SimResult,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetSimulationStateResponse {
    pub state: SimulationState,
    pub result: SimResult,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetSimulationStateRequest {
    pub state: SimulationState,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetSimulationStateResponse {
    pub result: SimResult,
}

impl SetSimulationStateResponse {
    pub const ALREADY_IN_TARGET_STATE: u8 = 101;
    pub const STATE_TRANSITION_ERROR: u8 = 102;
    pub const INCORRECT_TRANSITION: u8 = 103;
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetSimulationRequest {
    pub scope: u8,
}

impl ResetSimulationRequest {
    pub const SCOPE_DEFAULT: u8 = 0;
    pub const SCOPE_TIME: u8 = 1;
    pub const SCOPE_STATE: u8 = 2;
    pub const SCOPE_SPAWNED: u8 = 4;
    pub const SCOPE_ALL: u8 = 255;
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetSimulationResponse {
    pub result: SimResult,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetSimulatorFeaturesResponse {
    pub features: SimulatorFeatures,
}

messages!(
    EmptyRequest,
    StepSimulationRequest,
    StepSimulationResponse,
    GetSimulationStateResponse,
    SetSimulationStateRequest,
    SetSimulationStateResponse,
    ResetSimulationRequest,
    ResetSimulationResponse,
    GetSimulatorFeaturesResponse,
);

// ---------------------------------------------------------------- diagnostic_msgs

/// diagnostic_msgs/msg/KeyValue.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// diagnostic_msgs/msg/DiagnosticStatus.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// diagnostic_msgs/msg/DiagnosticArray.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: crate::msg::Header,
    pub status: Vec<DiagnosticStatus>,
}
