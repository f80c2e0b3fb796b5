//! The sections of the configuration, one struct each, with the paper's values as defaults.

use serde::{Deserialize, Serialize};

use super::Apex;

/// Planar slab (as LAMMPS `enforce2d`) or a cylindrical silo with a conical hopper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SiloGeometry {
    Planar,
    Cylindrical,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SiloConfig {
    pub geometry: SiloGeometry,
    pub width_m: f64,
    pub height_m: f64,
    /// Measured from the horizontal (see README: the only reading that puts level D in the bin).
    pub hopper_angle_deg: f64,
    pub outlet_width_m: f64,
    /// Slab depth of the planar silo, used to turn wall force into pressure. 0 = one largest diameter.
    pub depth_m: f64,
}

impl Default for SiloConfig {
    fn default() -> Self {
        Self {
            geometry: SiloGeometry::Planar,
            width_m: 0.4,
            height_m: 0.7,
            hopper_angle_deg: 30.0,
            outlet_width_m: 0.08,
            depth_m: 0.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InsertConfig {
    pub enabled: bool,
    pub vertex_angle_deg: f64,
    /// Half-width of the base in planar mode, base radius of the cone in 3D.
    pub base_radius_m: f64,
    /// Height of the base above the orifice plane.
    pub height_above_orifice_m: f64,
    pub apex: Apex,
    /// Bounded speed of a live change of height (m/s) and of vertex angle (deg/s).
    pub max_translation_speed_m_per_s: f64,
    pub max_angle_rate_deg_per_s: f64,
}

impl Default for InsertConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            vertex_angle_deg: 60.0,
            base_radius_m: 0.04,
            height_above_orifice_m: 0.06,
            apex: Apex::Up,
            max_translation_speed_m_per_s: 0.02,
            max_angle_rate_deg_per_s: 20.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesConfig {
    pub count: u64,
    /// Equal numbers of each diameter.
    pub diameters_m: Vec<f64>,
    pub density_kg_m3: f64,
    /// Multiplies every diameter (trade resolution for speed, mainly in 3D).
    pub size_scale: f64,
}

impl Default for ParticlesConfig {
    fn default() -> Self {
        Self {
            count: 4000,
            diameters_m: vec![0.006, 0.0075],
            density_kg_m3: 1033.0,
            size_scale: 1.0,
        }
    }
}

/// How `normal_damping` is to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DampingUnit {
    /// Mass-specific, force = γ·m_eff·v (LAMMPS gran/hooke). The paper preset.
    PerS,
    /// Absolute, force = c·v.
    NSPerM,
    /// `normal_damping` is a coefficient of restitution in (0, 1].
    Restitution,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModelKind {
    /// Linear spring–dashpot with tangential spring and Coulomb limit (paper eq. 3–6).
    Linear,
    /// Hertz–Mindlin (no-slip), as in EDEM and LIGGGHTS.
    HertzMindlin,
}

/// One material pair's contact parameters (Table 2 columns).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactPairConfig {
    pub normal_stiffness_n_per_m: f64,
    pub normal_damping: f64,
    pub normal_damping_unit: DampingUnit,
    pub tangential_stiffness_n_per_m: f64,
    /// Tangential dashpot as a fraction of the normal one (0 = none, the paper).
    pub tangential_damping_ratio: f64,
    pub friction: f64,
    /// Constant rolling resistance coefficient μ_r (0 = off).
    pub rolling_friction: f64,
    /// Hertz–Mindlin only.
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub restitution: f64,
}

impl ContactPairConfig {
    pub(super) fn paper_particle_particle() -> Self {
        Self {
            normal_stiffness_n_per_m: 2.8322e4,
            normal_damping: 130.48,
            normal_damping_unit: DampingUnit::PerS,
            tangential_stiffness_n_per_m: 2.5740e4,
            tangential_damping_ratio: 0.0,
            friction: 0.33,
            rolling_friction: 0.0,
            youngs_modulus_pa: 5.0e6,
            poisson_ratio: 0.3,
            restitution: 0.9,
        }
    }

    pub(super) fn paper_particle_wall() -> Self {
        Self {
            normal_stiffness_n_per_m: 5.6645e4,
            normal_damping: 139.62,
            normal_damping_unit: DampingUnit::PerS,
            tangential_stiffness_n_per_m: 4.5314e4,
            tangential_damping_ratio: 0.0,
            friction: 0.35,
            rolling_friction: 0.0,
            youngs_modulus_pa: 5.0e6,
            poisson_ratio: 0.3,
            restitution: 0.9,
        }
    }
}

impl Default for ContactPairConfig {
    fn default() -> Self {
        Self::paper_particle_particle()
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    pub model: ContactModelKind,
    pub particle_particle: ContactPairConfig,
    pub particle_wall: ContactPairConfig,
    /// Impact speed used to estimate the Hertzian collision time for the time-step check.
    pub hertz_reference_speed_m_per_s: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            model: ContactModelKind::Linear,
            particle_particle: ContactPairConfig::paper_particle_particle(),
            particle_wall: ContactPairConfig::paper_particle_wall(),
            hertz_reference_speed_m_per_s: 2.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Verlet skin as a fraction of the smallest diameter.
    pub skin_fraction: f64,
    /// Stop with a diagnostic when an overlap exceeds this fraction of the smaller radius.
    pub max_overlap_fraction: f64,
    pub threads: u64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            skin_fraction: 0.25,
            max_overlap_fraction: 0.5,
            threads: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FillConfig {
    /// Settled only when the mean kinetic energy per particle is also below this (J).
    pub settle_kinetic_energy_j: f64,
    /// Settling runs at least this long (s), then until the bed has stopped compacting.
    pub min_settle_time_s: f64,
    pub max_settle_time_s: f64,
    /// Length of the windows whose means of fill height and bin-wall force are compared (s).
    pub settle_window_s: f64,
    /// Settled when the mean fill height changes by less than this fraction between two
    /// consecutive windows...
    pub settle_height_tolerance: f64,
    /// ... and the mean bin-wall normal force by less than this fraction.
    pub settle_wall_force_tolerance: f64,
    /// Mass-specific background damping γ while settling, F = −γ m v (1/s; 0 = off), as
    /// LAMMPS `fix viscous`: off before the plug is removed.
    pub settle_damping_per_s: f64,
    /// Number of alternating colour layers by initial height (paper Fig. 2a).
    pub colour_layers: u64,
    /// Reuse the settled fill from this directory when the configuration that shaped it matches.
    pub cache_dir: String,
}

impl Default for FillConfig {
    fn default() -> Self {
        Self {
            settle_kinetic_energy_j: 1.0e-7,
            min_settle_time_s: 0.3,
            max_settle_time_s: 4.0,
            settle_window_s: 0.1,
            settle_height_tolerance: 1.0e-3,
            settle_wall_force_tolerance: 0.02,
            settle_damping_per_s: 10.0,
            colour_layers: 8,
            cache_dir: "target/silo-dem-fills".to_string(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DischargeConfig {
    /// Re-insert discharged particles at the top of the fill (endless steady flow).
    pub recirculate: bool,
    /// Particles this far below the outlet count as discharged (m).
    pub removal_depth_m: f64,
    /// Sliding window for the discharge rate (s).
    pub rate_window_s: f64,
}

impl Default for DischargeConfig {
    fn default() -> Self {
        Self {
            recirculate: false,
            removal_depth_m: 0.05,
            rate_window_s: 0.5,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PressureConfig {
    /// Equal segments per hopper wall, s1 at the outlet.
    pub segments: u64,
    /// Angular sectors per ring (3D only).
    pub sectors: u64,
    /// Segments per bin wall (Janssen profile).
    pub bin_segments: u64,
}

impl Default for PressureConfig {
    fn default() -> Self {
        Self {
            segments: 10,
            sectors: 1,
            bin_segments: 14,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasureConfig {
    /// Velocity-field grid cell size (m).
    pub grid_cell_m: f64,
    /// Low-speed zone: speed below this fraction of the mean speed through the outlet.
    pub low_speed_fraction: f64,
    /// Output interval of the time series (s).
    pub output_interval_s: f64,
}

impl Default for MeasureConfig {
    fn default() -> Self {
        Self {
            grid_cell_m: 0.02,
            low_speed_fraction: 0.1,
            output_interval_s: 0.05,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShmConfig {
    pub enabled: bool,
    pub publish_every_steps: u64,
}

impl Default for ShmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            publish_every_steps: 190,
        }
    }
}
