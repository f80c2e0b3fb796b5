//! What the solver hands to the edges (ROS 2, shared memory, MCAP, reports) and what the
//! edges send back. The edges never see the solver's internals, only these types.

use serde::{Deserialize, Serialize};

use crate::math::Real;

/// Normal pressure on the segments of both hopper walls, averaged over one output window.
/// Segment 0 is s1 (at the outlet), the last is s10 (at the hopper–bin junction).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallPressureSnapshot {
    /// Centre of each segment, measured along the wall from the outlet edge (m).
    pub segment_centre_m: Vec<Real>,
    pub left_pressure_pa: Vec<Real>,
    pub right_pressure_pa: Vec<Real>,
    pub left_normal_force_n: Vec<Real>,
    pub right_normal_force_n: Vec<Real>,
    /// Length of the averaging window (simulated seconds).
    pub window_s: Real,
}

/// Outflow through the orifice.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DischargeSnapshot {
    pub particles_per_s: Real,
    pub mass_kg_per_s: Real,
    pub cumulative_particles: u64,
    pub cumulative_mass_kg: Real,
    pub particles_in_silo: u64,
}

/// The insert as it is now and where it is heading (live reconfiguration).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InsertSnapshot {
    pub enabled: bool,
    pub target_vertex_angle_deg: Real,
    pub vertex_angle_deg: Real,
    pub target_height_above_orifice_m: Real,
    pub height_above_orifice_m: Real,
    pub base_radius_m: Real,
    pub moving: bool,
    /// Force the particles exert on the insert (N), x/y/z.
    pub force_n: [Real; 3],
}

/// One output interval's measurements, stamped in simulation time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub step: u64,
    pub sim_time_s: Real,
    pub wall_pressure: WallPressureSnapshot,
    pub discharge: DischargeSnapshot,
    pub insert: InsertSnapshot,
}

/// Requests the edges send to the solver; it drains them between steps.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Apply already-validated parameter changes (dotted key, new value).
    SetParameters(Vec<(String, crate::config::ParameterValue)>),
    Pause(bool),
    /// Advance by this much simulated time, then pause.
    Step {
        duration_s: Real,
    },
    /// Back to the filled state at t = 0.
    Reset,
    Stop,
}
