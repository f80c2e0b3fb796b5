//! The silo_dem messages. Their definitions are the files in `msg/` at the crate root, so the
//! schema written to recordings is the very text the mirror test checks these types against.

use serde::{Deserialize, Serialize};

use super::standard::{HEADER, VECTOR3};
use super::{Header, MsgDef, RosMessage, Time, Vector3};
use crate::snapshot::Telemetry;

/// `frame_id` of the headers we stamp: the silo's own frame.
pub const FRAME_ID: &str = "silo";

pub static WALL_PRESSURE: MsgDef = MsgDef {
    type_name: "silo_dem/msg/WallPressure",
    definition: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/WallPressure.msg")),
    fields: &[
        ("header", "std_msgs/Header"),
        ("segment_centre_m", "float64[]"),
        ("left_pressure_pa", "float64[]"),
        ("right_pressure_pa", "float64[]"),
        ("left_normal_force_n", "float64[]"),
        ("right_normal_force_n", "float64[]"),
        ("window_s", "float64"),
    ],
    deps: &[&HEADER],
};

pub static DISCHARGE_RATE: MsgDef = MsgDef {
    type_name: "silo_dem/msg/DischargeRate",
    definition: include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/msg/DischargeRate.msg"
    )),
    fields: &[
        ("header", "std_msgs/Header"),
        ("particles_per_s", "float64"),
        ("mass_kg_per_s", "float64"),
        ("cumulative_particles", "uint64"),
        ("cumulative_mass_kg", "float64"),
        ("particles_in_silo", "uint64"),
    ],
    deps: &[&HEADER],
};

pub static INSERT_STATE: MsgDef = MsgDef {
    type_name: "silo_dem/msg/InsertState",
    definition: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/InsertState.msg")),
    fields: &[
        ("header", "std_msgs/Header"),
        ("target_vertex_angle_deg", "float64"),
        ("vertex_angle_deg", "float64"),
        ("target_height_above_orifice_m", "float64"),
        ("height_above_orifice_m", "float64"),
        ("base_radius_m", "float64"),
        ("enabled", "bool"),
        ("moving", "bool"),
        ("force_n", "geometry_msgs/Vector3"),
    ],
    deps: &[&HEADER, &VECTOR3],
};

pub static FLOW_CONTROL: MsgDef = MsgDef {
    type_name: "silo_dem/msg/FlowControl",
    definition: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/FlowControl.msg")),
    fields: &[
        ("header", "std_msgs/Header"),
        ("setpoint_mass_kg_per_s", "float64"),
        ("mass_kg_per_s", "float64"),
        ("error_kg_per_s", "float64"),
        ("command_height_above_orifice_m", "float64"),
        ("height_above_orifice_m", "float64"),
        ("command_min_m", "float64"),
        ("command_max_m", "float64"),
        ("saturated", "bool"),
    ],
    deps: &[&HEADER],
};

/// silo_dem/msg/WallPressure (see msg/WallPressure.msg for units).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallPressure {
    pub header: Header,
    pub segment_centre_m: Vec<f64>,
    pub left_pressure_pa: Vec<f64>,
    pub right_pressure_pa: Vec<f64>,
    pub left_normal_force_n: Vec<f64>,
    pub right_normal_force_n: Vec<f64>,
    pub window_s: f64,
}

impl RosMessage for WallPressure {
    const DEF: &'static MsgDef = &WALL_PRESSURE;
}

/// silo_dem/msg/DischargeRate (see msg/DischargeRate.msg for units).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DischargeRate {
    pub header: Header,
    pub particles_per_s: f64,
    pub mass_kg_per_s: f64,
    pub cumulative_particles: u64,
    pub cumulative_mass_kg: f64,
    pub particles_in_silo: u64,
}

impl RosMessage for DischargeRate {
    const DEF: &'static MsgDef = &DISCHARGE_RATE;
}

/// silo_dem/msg/InsertState (see msg/InsertState.msg for units).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InsertState {
    pub header: Header,
    pub target_vertex_angle_deg: f64,
    pub vertex_angle_deg: f64,
    pub target_height_above_orifice_m: f64,
    pub height_above_orifice_m: f64,
    pub base_radius_m: f64,
    pub enabled: bool,
    pub moving: bool,
    pub force_n: Vector3,
}

impl RosMessage for InsertState {
    const DEF: &'static MsgDef = &INSERT_STATE;
}

/// silo_dem/msg/FlowControl (see msg/FlowControl.msg for units).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlowControl {
    pub header: Header,
    pub setpoint_mass_kg_per_s: f64,
    pub mass_kg_per_s: f64,
    pub error_kg_per_s: f64,
    pub command_height_above_orifice_m: f64,
    pub height_above_orifice_m: f64,
    pub command_min_m: f64,
    pub command_max_m: f64,
    pub saturated: bool,
}

impl RosMessage for FlowControl {
    const DEF: &'static MsgDef = &FLOW_CONTROL;
}

/// Header stamped in simulation time (the node's clock under use_sim_time).
fn sim_header(t: &Telemetry) -> Header {
    Header {
        stamp: Time::from_secs_f64(t.sim_time_s),
        frame_id: FRAME_ID.to_string(),
    }
}

impl From<&Telemetry> for WallPressure {
    fn from(t: &Telemetry) -> Self {
        let w = &t.wall_pressure;
        WallPressure {
            header: sim_header(t),
            segment_centre_m: w.segment_centre_m.clone(),
            left_pressure_pa: w.left_pressure_pa.clone(),
            right_pressure_pa: w.right_pressure_pa.clone(),
            left_normal_force_n: w.left_normal_force_n.clone(),
            right_normal_force_n: w.right_normal_force_n.clone(),
            window_s: w.window_s,
        }
    }
}

impl From<&Telemetry> for DischargeRate {
    fn from(t: &Telemetry) -> Self {
        let d = &t.discharge;
        DischargeRate {
            header: sim_header(t),
            particles_per_s: d.particles_per_s,
            mass_kg_per_s: d.mass_kg_per_s,
            cumulative_particles: d.cumulative_particles,
            cumulative_mass_kg: d.cumulative_mass_kg,
            particles_in_silo: d.particles_in_silo,
        }
    }
}

impl From<&Telemetry> for InsertState {
    fn from(t: &Telemetry) -> Self {
        let i = &t.insert;
        InsertState {
            header: sim_header(t),
            target_vertex_angle_deg: i.target_vertex_angle_deg,
            vertex_angle_deg: i.vertex_angle_deg,
            target_height_above_orifice_m: i.target_height_above_orifice_m,
            height_above_orifice_m: i.height_above_orifice_m,
            base_radius_m: i.base_radius_m,
            enabled: i.enabled,
            moving: i.moving,
            force_n: Vector3 {
                x: i.force_n[0],
                y: i.force_n[1],
                z: i.force_n[2],
            },
        }
    }
}
