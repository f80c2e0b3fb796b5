//! ROS 2 message types the node publishes and the recorder writes.
//!
//! Every type mirrors its `.msg` definition field for field, in the same order, so the
//! plain serde CDR encoding (what ros2-client sends and what the recorder writes) is the
//! ROS wire format. `tests/msg_mirror.rs` checks the mirrors against the definitions.

mod lifecycle;
mod silo;
mod standard;

pub use lifecycle::{
    ChangeStateRequest, ChangeStateResponse, GetAvailableStatesResponse,
    GetAvailableTransitionsResponse, GetStateResponse, LifecycleState, LifecycleTransition,
    TransitionDescription, TransitionEvent,
};
pub use silo::{DischargeRate, FlowControl, InsertState, WallPressure, FRAME_ID};
pub use standard::{
    Clock, Header, Parameter, ParameterEvent, ParameterType, ParameterValue, PointCloud2,
    PointField, Time, Vector3,
};

use serde::Serialize;
use thiserror::Error;

/// CDR encapsulation header: CDR_LE, options 0. MCAP `cdr` payloads and DDS samples start with it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

#[derive(Debug, Error)]
pub enum MsgError {
    #[error("cannot encode {type_name} as CDR: {message}")]
    Encode {
        type_name: &'static str,
        message: String,
    },
    #[error("cannot decode {type_name} from CDR: {message}")]
    Decode {
        type_name: &'static str,
        message: String,
    },
    #[error("point cloud: {what} has {got} entries, positions have {expected}")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}

/// One message definition: its ROS type name, its `.msg` text, its field list (the Rust
/// mirror's reflection, checked by the test) and the definitions it refers to.
#[derive(Debug)]
pub struct MsgDef {
    /// `pkg/msg/Type`.
    pub type_name: &'static str,
    pub definition: &'static str,
    /// (name, .msg type as written in the definition), in declaration order; constants excluded.
    pub fields: &'static [(&'static str, &'static str)],
    /// Definitions used directly by the fields.
    pub deps: &'static [&'static MsgDef],
}

impl MsgDef {
    /// The `ros2msg` schema text: the own definition, then every (transitive) dependency once,
    /// each after a line of 80 '=' and `MSG: pkg/msg/Type`, the layout rosbag2 writes.
    pub fn schema_text(&self) -> String {
        let mut seen: Vec<&'static str> = vec![self.type_name];
        let mut order: Vec<&'static MsgDef> = Vec::new();
        collect_deps(self, &mut seen, &mut order);
        let mut text = String::from(self.definition.trim_end());
        text.push('\n');
        for dep in order {
            text.push_str(&"=".repeat(80));
            text.push_str("\nMSG: ");
            text.push_str(dep.type_name);
            text.push('\n');
            text.push_str(dep.definition.trim_end());
            text.push('\n');
        }
        text
    }
}

fn collect_deps(def: &MsgDef, seen: &mut Vec<&'static str>, order: &mut Vec<&'static MsgDef>) {
    for &dep in def.deps {
        if !seen.contains(&dep.type_name) {
            seen.push(dep.type_name);
            order.push(dep);
            collect_deps(dep, seen, order);
        }
    }
}

/// A Rust type that is a ROS 2 message.
pub trait RosMessage: Serialize {
    const DEF: &'static MsgDef;

    fn type_name() -> &'static str {
        Self::DEF.type_name
    }

    fn schema_text() -> String {
        Self::DEF.schema_text()
    }
}

/// Serialises a message as CDR little endian, with the 4-byte encapsulation header.
pub fn encode_cdr<T: RosMessage>(msg: &T) -> Result<Vec<u8>, MsgError> {
    let mut buf = Vec::with_capacity(128);
    encode_cdr_into(msg, &mut buf)?;
    Ok(buf)
}

/// As [`encode_cdr`], appending to `buf` (cleared first) so a caller can reuse its allocation.
pub fn encode_cdr_into<T: RosMessage>(msg: &T, buf: &mut Vec<u8>) -> Result<(), MsgError> {
    buf.clear();
    buf.extend_from_slice(&CDR_LE_HEADER);
    // Alignment in CDR counts from after the encapsulation header; the serializer counts
    // from its own start, which is exactly that.
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut *buf, msg).map_err(|e| {
        MsgError::Encode {
            type_name: T::DEF.type_name,
            message: e.to_string(),
        }
    })
}

/// Deserialises a CDR little-endian payload (with its encapsulation header) as `T`.
pub fn decode_cdr<T: RosMessage + serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, MsgError> {
    let error = |message: String| MsgError::Decode {
        type_name: T::DEF.type_name,
        message,
    };
    match data.get(..4) {
        Some(header) if header == CDR_LE_HEADER => {}
        Some(header) => {
            return Err(error(format!(
                "encapsulation header {header:02x?} is not CDR_LE"
            )))
        }
        None => return Err(error(format!("{} bytes are no CDR payload", data.len()))),
    }
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&data[4..])
        .map(|(msg, _)| msg)
        .map_err(|e| error(e.to_string()))
}

/// Every message definition this crate knows, silo_dem ones first.
pub fn all_definitions() -> &'static [&'static MsgDef] {
    static ALL: [&MsgDef; 17] = [
        &silo::WALL_PRESSURE,
        &silo::DISCHARGE_RATE,
        &silo::INSERT_STATE,
        &silo::FLOW_CONTROL,
        &standard::TIME,
        &standard::HEADER,
        &standard::CLOCK,
        &standard::VECTOR3,
        &standard::PARAMETER_EVENT,
        &standard::PARAMETER,
        &standard::PARAMETER_VALUE,
        &standard::POINT_CLOUD2,
        &standard::POINT_FIELD,
        &lifecycle::STATE,
        &lifecycle::TRANSITION,
        &lifecycle::TRANSITION_DESCRIPTION,
        &lifecycle::TRANSITION_EVENT,
    ];
    &ALL
}

/// Looks a definition up by `pkg/msg/Type`.
pub fn definition(type_name: &str) -> Option<&'static MsgDef> {
    all_definitions()
        .iter()
        .copied()
        .find(|d| d.type_name == type_name)
}
