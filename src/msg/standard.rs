//! Standard ROS 2 (Jazzy) messages we publish, with their definitions: the upstream `.msg`
//! files (comments dropped) in `upstream/PKG/msg/`, as the recordings' schemas carry them.

use serde::{Deserialize, Serialize};

use super::{MsgDef, MsgError, RosMessage};

pub static TIME: MsgDef = MsgDef {
    type_name: "builtin_interfaces/msg/Time",
    definition: include_str!("upstream/builtin_interfaces/msg/Time.msg"),
    fields: &[("sec", "int32"), ("nanosec", "uint32")],
    deps: &[],
};

pub static HEADER: MsgDef = MsgDef {
    type_name: "std_msgs/msg/Header",
    definition: include_str!("upstream/std_msgs/msg/Header.msg"),
    fields: &[("stamp", "builtin_interfaces/Time"), ("frame_id", "string")],
    deps: &[&TIME],
};

pub static CLOCK: MsgDef = MsgDef {
    type_name: "rosgraph_msgs/msg/Clock",
    definition: include_str!("upstream/rosgraph_msgs/msg/Clock.msg"),
    fields: &[("clock", "builtin_interfaces/Time")],
    deps: &[&TIME],
};

pub static VECTOR3: MsgDef = MsgDef {
    type_name: "geometry_msgs/msg/Vector3",
    definition: include_str!("upstream/geometry_msgs/msg/Vector3.msg"),
    fields: &[("x", "float64"), ("y", "float64"), ("z", "float64")],
    deps: &[],
};

pub static PARAMETER_VALUE: MsgDef = MsgDef {
    type_name: "rcl_interfaces/msg/ParameterValue",
    definition: include_str!("upstream/rcl_interfaces/msg/ParameterValue.msg"),
    fields: &[
        ("type", "uint8"),
        ("bool_value", "bool"),
        ("integer_value", "int64"),
        ("double_value", "float64"),
        ("string_value", "string"),
        ("byte_array_value", "byte[]"),
        ("bool_array_value", "bool[]"),
        ("integer_array_value", "int64[]"),
        ("double_array_value", "float64[]"),
        ("string_array_value", "string[]"),
    ],
    deps: &[],
};

pub static PARAMETER: MsgDef = MsgDef {
    type_name: "rcl_interfaces/msg/Parameter",
    definition: include_str!("upstream/rcl_interfaces/msg/Parameter.msg"),
    fields: &[("name", "string"), ("value", "ParameterValue")],
    deps: &[&PARAMETER_VALUE],
};

pub static PARAMETER_EVENT: MsgDef = MsgDef {
    type_name: "rcl_interfaces/msg/ParameterEvent",
    definition: include_str!("upstream/rcl_interfaces/msg/ParameterEvent.msg"),
    fields: &[
        ("stamp", "builtin_interfaces/Time"),
        ("node", "string"),
        ("new_parameters", "Parameter[]"),
        ("changed_parameters", "Parameter[]"),
        ("deleted_parameters", "Parameter[]"),
    ],
    deps: &[&TIME, &PARAMETER],
};

pub static POINT_FIELD: MsgDef = MsgDef {
    type_name: "sensor_msgs/msg/PointField",
    definition: include_str!("upstream/sensor_msgs/msg/PointField.msg"),
    fields: &[
        ("name", "string"),
        ("offset", "uint32"),
        ("datatype", "uint8"),
        ("count", "uint32"),
    ],
    deps: &[],
};

pub static POINT_CLOUD2: MsgDef = MsgDef {
    type_name: "sensor_msgs/msg/PointCloud2",
    definition: include_str!("upstream/sensor_msgs/msg/PointCloud2.msg"),
    fields: &[
        ("header", "std_msgs/Header"),
        ("height", "uint32"),
        ("width", "uint32"),
        ("fields", "PointField[]"),
        ("is_bigendian", "bool"),
        ("point_step", "uint32"),
        ("row_step", "uint32"),
        ("data", "uint8[]"),
        ("is_dense", "bool"),
    ],
    deps: &[&HEADER, &POINT_FIELD],
};

/// builtin_interfaces/msg/Time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From seconds; negative or non-finite input gives 0 and values beyond i32 saturate,
    /// because a stamp must never make the publisher fail.
    pub fn from_secs_f64(t: f64) -> Self {
        if !t.is_finite() || t <= 0.0 {
            return Time::default();
        }
        if t >= i32::MAX as f64 {
            return Time {
                sec: i32::MAX,
                nanosec: 999_999_999,
            };
        }
        let mut sec = t.floor();
        let mut nanosec = ((t - sec) * 1e9).round();
        if nanosec >= 1e9 {
            sec += 1.0;
            nanosec -= 1e9;
        }
        Time {
            sec: sec as i32,
            nanosec: nanosec as u32,
        }
    }

    pub fn from_nanos(ns: u64) -> Self {
        let sec = (ns / 1_000_000_000).min(i32::MAX as u64) as i32;
        Time {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    pub fn as_nanos(&self) -> u64 {
        (self.sec.max(0) as u64) * 1_000_000_000 + self.nanosec as u64
    }
}

impl RosMessage for Time {
    const DEF: &'static MsgDef = &TIME;
}

/// std_msgs/msg/Header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl RosMessage for Header {
    const DEF: &'static MsgDef = &HEADER;
}

/// rosgraph_msgs/msg/Clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

impl RosMessage for Clock {
    const DEF: &'static MsgDef = &CLOCK;
}

/// geometry_msgs/msg/Vector3.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl RosMessage for Vector3 {
    const DEF: &'static MsgDef = &VECTOR3;
}

/// The constants of rcl_interfaces/msg/ParameterType (the `type` of a ParameterValue).
pub struct ParameterType;

impl ParameterType {
    pub const PARAMETER_NOT_SET: u8 = 0;
    pub const PARAMETER_BOOL: u8 = 1;
    pub const PARAMETER_INTEGER: u8 = 2;
    pub const PARAMETER_DOUBLE: u8 = 3;
    pub const PARAMETER_STRING: u8 = 4;
    pub const PARAMETER_BYTE_ARRAY: u8 = 5;
    pub const PARAMETER_BOOL_ARRAY: u8 = 6;
    pub const PARAMETER_INTEGER_ARRAY: u8 = 7;
    pub const PARAMETER_DOUBLE_ARRAY: u8 = 8;
    pub const PARAMETER_STRING_ARRAY: u8 = 9;
}

/// rcl_interfaces/msg/ParameterValue.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterValue {
    pub r#type: u8,
    pub bool_value: bool,
    pub integer_value: i64,
    pub double_value: f64,
    pub string_value: String,
    pub byte_array_value: Vec<u8>,
    pub bool_array_value: Vec<bool>,
    pub integer_array_value: Vec<i64>,
    pub double_array_value: Vec<f64>,
    pub string_array_value: Vec<String>,
}

impl RosMessage for ParameterValue {
    const DEF: &'static MsgDef = &PARAMETER_VALUE;
}

impl From<&crate::config::ParameterValue> for ParameterValue {
    fn from(v: &crate::config::ParameterValue) -> Self {
        use crate::config::ParameterValue as C;
        let mut out = ParameterValue::default();
        match v {
            C::Bool(b) => {
                out.r#type = ParameterType::PARAMETER_BOOL;
                out.bool_value = *b;
            }
            C::Integer(i) => {
                out.r#type = ParameterType::PARAMETER_INTEGER;
                out.integer_value = *i;
            }
            C::Double(d) => {
                out.r#type = ParameterType::PARAMETER_DOUBLE;
                out.double_value = *d;
            }
            C::String(s) => {
                out.r#type = ParameterType::PARAMETER_STRING;
                out.string_value = s.clone();
            }
            C::DoubleArray(a) => {
                out.r#type = ParameterType::PARAMETER_DOUBLE_ARRAY;
                out.double_array_value = a.clone();
            }
        }
        out
    }
}

/// rcl_interfaces/msg/Parameter.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    pub name: String,
    pub value: ParameterValue,
}

impl RosMessage for Parameter {
    const DEF: &'static MsgDef = &PARAMETER;
}

/// rcl_interfaces/msg/ParameterEvent.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterEvent {
    pub stamp: Time,
    /// Fully qualified name of the node, e.g. `/silo_dem`.
    pub node: String,
    pub new_parameters: Vec<Parameter>,
    pub changed_parameters: Vec<Parameter>,
    pub deleted_parameters: Vec<Parameter>,
}

impl ParameterEvent {
    /// The event for accepted changes of existing parameters.
    pub fn changed(
        stamp: Time,
        node: &str,
        changes: &[(String, crate::config::ParameterValue)],
    ) -> Self {
        ParameterEvent {
            stamp,
            node: node.to_string(),
            changed_parameters: changes
                .iter()
                .map(|(k, v)| Parameter {
                    name: k.clone(),
                    value: v.into(),
                })
                .collect(),
            ..Default::default()
        }
    }
}

impl RosMessage for ParameterEvent {
    const DEF: &'static MsgDef = &PARAMETER_EVENT;
}

/// sensor_msgs/msg/PointField.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

impl PointField {
    pub const INT8: u8 = 1;
    pub const UINT8: u8 = 2;
    pub const INT16: u8 = 3;
    pub const UINT16: u8 = 4;
    pub const INT32: u8 = 5;
    pub const UINT32: u8 = 6;
    pub const FLOAT32: u8 = 7;
    pub const FLOAT64: u8 = 8;
}

impl RosMessage for PointField {
    const DEF: &'static MsgDef = &POINT_FIELD;
}

/// sensor_msgs/msg/PointCloud2.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: Vec<u8>,
    pub is_dense: bool,
}

impl PointCloud2 {
    /// Bytes per point of [`PointCloud2::from_particles`]: x, y, z, speed, layer as float32.
    pub const PARTICLE_POINT_STEP: u32 = 20;

    /// An unordered cloud (height 1) with float32 fields x, y, z (m), speed (m/s) and
    /// layer (the colour layer index, as a float so Foxglove can colour by it).
    pub fn from_particles(
        header: Header,
        positions: &[[f64; 3]],
        speeds: &[f64],
        layers: &[u32],
    ) -> Result<Self, MsgError> {
        let n = positions.len();
        for (what, got) in [("speeds", speeds.len()), ("layers", layers.len())] {
            if got != n {
                return Err(MsgError::LengthMismatch {
                    what,
                    got,
                    expected: n,
                });
            }
        }
        let width = u32::try_from(n)
            .ok()
            .filter(|w| w.checked_mul(Self::PARTICLE_POINT_STEP).is_some())
            .ok_or(MsgError::LengthMismatch {
                what: "positions",
                got: n,
                expected: u32::MAX as usize,
            })?;
        let field = |name: &str, offset: u32| PointField {
            name: name.to_string(),
            offset,
            datatype: PointField::FLOAT32,
            count: 1,
        };
        let mut data = Vec::with_capacity(n * Self::PARTICLE_POINT_STEP as usize);
        for ((p, s), l) in positions.iter().zip(speeds).zip(layers) {
            for v in [p[0] as f32, p[1] as f32, p[2] as f32, *s as f32, *l as f32] {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        Ok(PointCloud2 {
            header,
            height: 1,
            width,
            fields: vec![
                field("x", 0),
                field("y", 4),
                field("z", 8),
                field("speed", 12),
                field("layer", 16),
            ],
            is_bigendian: false,
            point_step: Self::PARTICLE_POINT_STEP,
            row_step: Self::PARTICLE_POINT_STEP * width,
            data,
            is_dense: true,
        })
    }
}

impl RosMessage for PointCloud2 {
    const DEF: &'static MsgDef = &POINT_CLOUD2;
}
