//! The one configuration type. Its dotted key names (`silo.width_m`, `insert.vertex_angle_deg`,
//! ...) are also the ROS 2 parameter names and the `--set` names: they are an interface.
//!
//! The embedded default is the paper (Tables 1 and 2, 60° insert at 0.06 m).

use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use crate::error::ConfigError;
pub use crate::silo_geometry::Apex;

mod live_schedule;
mod pair_law;
mod preset;
mod silo_geometry;
mod value_check;

pub use live_schedule::LiveSchedule;
pub use preset::{Preset, PresetBase, LIVE_STEPS_PER_COLLISION, LIVE_STIFFNESS_FACTOR};
pub use value_check::{MAX_CONFIG_BYTES, MAX_LIST_LEN};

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
    fn paper_particle_particle() -> Self {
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

    fn paper_particle_wall() -> Self {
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

/// The whole configuration. Unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub silo: SiloConfig,
    pub insert: InsertConfig,
    pub particles: ParticlesConfig,
    pub contact: ContactConfig,
    /// `paper` (as configured) or `live` (softened for real time, [`Preset`]); read-only.
    pub preset: Preset,
    /// Set by softening ([`Config::softened`]): what the fill is made with. Not a key.
    #[serde(skip)]
    pub preset_base: Option<PresetBase>,
    pub time_step_s: f64,
    pub gravity_m_per_s2: f64,
    pub solver: SolverConfig,
    pub fill: FillConfig,
    pub discharge: DischargeConfig,
    pub pressure: PressureConfig,
    pub measure: MeasureConfig,
    pub seed: u64,
    /// Node: publish rate of the topics, in simulation time.
    pub publish_rate_hz: f64,
    /// Node: pacing; 0 = as fast as possible.
    pub real_time_factor: f64,
    pub paused: bool,
    /// Node: refuse every parameter change from the graph.
    pub lock_parameters: bool,
    /// Node: a managed (lifecycle) node, as `silo-dem node --lifecycle`.
    pub lifecycle: bool,
    pub shm: ShmConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            silo: SiloConfig::default(),
            insert: InsertConfig::default(),
            particles: ParticlesConfig::default(),
            contact: ContactConfig::default(),
            preset: Preset::Paper,
            preset_base: None,
            time_step_s: 5.2711e-6,
            gravity_m_per_s2: 9.81,
            solver: SolverConfig::default(),
            fill: FillConfig::default(),
            discharge: DischargeConfig::default(),
            pressure: PressureConfig::default(),
            measure: MeasureConfig::default(),
            seed: 1,
            publish_rate_hz: 20.0,
            real_time_factor: 0.0,
            paused: false,
            lock_parameters: false,
            lifecycle: false,
            shm: ShmConfig::default(),
        }
    }
}

/// A parameter value as ROS 2 knows it.
#[derive(Clone, Debug, PartialEq)]
pub enum ParameterValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    DoubleArray(Vec<f64>),
}

/// The ROS 2 parameter type of a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParameterType {
    Bool,
    Integer,
    Double,
    String,
    DoubleArray,
}

impl ParameterType {
    pub fn name(self) -> &'static str {
        match self {
            ParameterType::Bool => "bool",
            ParameterType::Integer => "integer",
            ParameterType::Double => "double",
            ParameterType::String => "string",
            ParameterType::DoubleArray => "double array",
        }
    }
}

impl ParameterValue {
    pub fn parameter_type(&self) -> ParameterType {
        match self {
            ParameterValue::Bool(_) => ParameterType::Bool,
            ParameterValue::Integer(_) => ParameterType::Integer,
            ParameterValue::Double(_) => ParameterType::Double,
            ParameterValue::String(_) => ParameterType::String,
            ParameterValue::DoubleArray(_) => ParameterType::DoubleArray,
        }
    }

    fn to_json(&self) -> Json {
        match self {
            ParameterValue::Bool(b) => Json::Bool(*b),
            ParameterValue::Integer(i) => Json::from(*i),
            ParameterValue::Double(d) => Json::from(*d),
            ParameterValue::String(s) => Json::String(s.clone()),
            ParameterValue::DoubleArray(v) => {
                Json::Array(v.iter().map(|d| Json::from(*d)).collect())
            }
        }
    }

    /// Parses a command-line value (`--set k=v`, `-p k:=v`) in YAML scalar syntax.
    pub fn parse_for(key: &str, ty: ParameterType, text: &str) -> Result<Self, ConfigError> {
        let yaml: serde_yaml::Value =
            serde_yaml::from_str(text).unwrap_or(serde_yaml::Value::String(text.to_string()));
        // `--set key=` means the empty string for a string key (YAML would read null).
        if ty == ParameterType::String && yaml.is_null() {
            return Ok(ParameterValue::String(String::new()));
        }
        value_check::walk(key.to_string(), &yaml)?;
        if let Some(x) = yaml.as_f64().filter(|x| !x.is_finite()) {
            if ty == ParameterType::Double {
                return Ok(ParameterValue::Double(x));
            }
        }
        let json = serde_json::to_value(yaml).map_err(|e| ConfigError::Parse {
            what: key.to_string(),
            message: e.to_string(),
        })?;
        Self::from_json(key, ty, &json)
    }

    fn from_json(key: &str, ty: ParameterType, json: &Json) -> Result<Self, ConfigError> {
        let wrong = || ConfigError::WrongType {
            key: key.to_string(),
            expected: ty.name(),
            got: json.to_string(),
        };
        Ok(match ty {
            ParameterType::Bool => ParameterValue::Bool(json.as_bool().ok_or_else(wrong)?),
            ParameterType::Integer => ParameterValue::Integer(json.as_i64().ok_or_else(wrong)?),
            ParameterType::Double => ParameterValue::Double(json.as_f64().ok_or_else(wrong)?),
            ParameterType::String => ParameterValue::String(match json {
                Json::String(s) => s.clone(),
                _ => return Err(wrong()),
            }),
            ParameterType::DoubleArray => ParameterValue::DoubleArray(
                json.as_array()
                    .ok_or_else(wrong)?
                    .iter()
                    .map(|v| v.as_f64().ok_or_else(wrong))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }
}

impl std::fmt::Display for ParameterValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            // JSON has no NaN or infinity: it would print null.
            ParameterValue::Double(d) if !d.is_finite() => write!(f, "{d}"),
            _ => write!(f, "{}", self.to_json()),
        }
    }
}

/// Everything a ROS 2 ParameterDescriptor says about a key.
#[derive(Clone, Debug)]
pub struct ParameterInfo {
    pub key: String,
    pub parameter_type: ParameterType,
    pub description: &'static str,
    /// Inclusive numeric range, for integers and doubles (and each element of an array).
    pub range: Option<(f64, f64)>,
    /// Allowed strings, for enumerations.
    pub choices: &'static [&'static str],
    /// Can be changed while the node runs.
    pub live: bool,
}

/// One line of `silo-dem config --keys`: key, type, range (an unbounded one as `[a, ∞)`),
/// choices, liveness and description.
impl std::fmt::Display for ParameterInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let range = self
            .range
            .map_or(String::new(), |(a, b)| format!(" {}", format_range(a, b)));
        let choices = if self.choices.is_empty() {
            String::new()
        } else {
            format!(" {{{}}}", self.choices.join("|"))
        };
        write!(
            f,
            "{} ({}{}{}){}: {}",
            self.key,
            self.parameter_type.name(),
            range,
            choices,
            if self.live { " live" } else { "" },
            self.description
        )
    }
}

struct KeySpec {
    key: &'static str,
    description: &'static str,
    range: Option<(f64, f64)>,
    choices: &'static [&'static str],
    live: bool,
}

const fn spec(
    key: &'static str,
    description: &'static str,
    range: Option<(f64, f64)>,
    live: bool,
) -> KeySpec {
    KeySpec {
        key,
        description,
        range,
        choices: &[],
        live,
    }
}

const fn choice(
    key: &'static str,
    description: &'static str,
    choices: &'static [&'static str],
) -> KeySpec {
    KeySpec {
        key,
        description,
        range: None,
        choices,
        live: false,
    }
}

const POS: f64 = f64::MAX;

/// Description, range and liveness of every key: the single source for validation, `--help`
/// output and the ROS 2 parameter descriptors. A key missing here fails a test.
const KEY_SPECS: &[KeySpec] = &[
    choice(
        "silo.geometry",
        "planar slab (enforce2d) or cylindrical silo with conical hopper",
        &["planar", "cylindrical"],
    ),
    spec(
        "silo.width_m",
        "bin width (planar) or diameter (cylindrical), m",
        Some((0.05, 20.0)),
        false,
    ),
    spec(
        "silo.height_m",
        "total height, hopper included, m",
        Some((0.05, 50.0)),
        false,
    ),
    spec(
        "silo.hopper_angle_deg",
        "hopper wall angle measured from the horizontal, deg",
        Some((5.0, 85.0)),
        false,
    ),
    spec(
        "silo.outlet_width_m",
        "outlet width (planar) or diameter (cylindrical), m",
        Some((0.001, 10.0)),
        false,
    ),
    spec(
        "silo.depth_m",
        "planar slab depth for pressure, m (0 = one largest diameter)",
        Some((0.0, 10.0)),
        false,
    ),
    spec("insert.enabled", "inverted-cone insert present", None, true),
    spec(
        "insert.vertex_angle_deg",
        "insert vertex angle, deg",
        Some((10.0, 170.0)),
        true,
    ),
    spec(
        "insert.base_radius_m",
        "insert base half-width (planar) or radius (3D), m",
        Some((0.001, 5.0)),
        true,
    ),
    spec(
        "insert.height_above_orifice_m",
        "height of the insert base above the orifice plane, m",
        Some((0.0, 50.0)),
        true,
    ),
    choice("insert.apex", "vertex pointing up or down", &["up", "down"]),
    spec(
        "insert.max_translation_speed_m_per_s",
        "speed bound of a live height change, m/s",
        Some((1e-6, 10.0)),
        false,
    ),
    spec(
        "insert.max_angle_rate_deg_per_s",
        "rate bound of a live vertex-angle change, deg/s",
        Some((1e-6, 1000.0)),
        false,
    ),
    spec(
        "particles.count",
        "number of spheres",
        Some((1.0, 1.0e8)),
        false,
    ),
    spec(
        "particles.diameters_m",
        "sphere diameters, equal numbers of each, m",
        Some((1e-5, 1.0)),
        false,
    ),
    spec(
        "particles.density_kg_m3",
        "particle density, kg/m³",
        Some((1.0, 30000.0)),
        false,
    ),
    spec(
        "particles.size_scale",
        "factor on every diameter",
        Some((0.01, 100.0)),
        false,
    ),
    choice("contact.model", "contact law", &["linear", "hertz_mindlin"]),
    spec(
        "contact.hertz_reference_speed_m_per_s",
        "impact speed for the Hertz time-step check, m/s",
        Some((1e-3, 1000.0)),
        false,
    ),
    spec(
        "contact.particle_particle.normal_stiffness_n_per_m",
        "particle-particle normal stiffness k_n, N/m",
        Some((1e-3, 1e12)),
        false,
    ),
    spec(
        "contact.particle_particle.normal_damping",
        "particle-particle normal damping (unit in normal_damping_unit)",
        Some((0.0, 1e9)),
        false,
    ),
    choice(
        "contact.particle_particle.normal_damping_unit",
        "per_s: force = γ m_eff v; n_s_per_m: force = c v; restitution",
        &["per_s", "n_s_per_m", "restitution"],
    ),
    spec(
        "contact.particle_particle.tangential_stiffness_n_per_m",
        "particle-particle tangential stiffness k_s, N/m",
        Some((0.0, 1e12)),
        false,
    ),
    spec(
        "contact.particle_particle.tangential_damping_ratio",
        "tangential dashpot / normal dashpot",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.friction",
        "particle-particle friction coefficient μ",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.rolling_friction",
        "particle-particle rolling resistance μ_r",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.youngs_modulus_pa",
        "Hertz–Mindlin Young's modulus, Pa",
        Some((1.0, 1e13)),
        false,
    ),
    spec(
        "contact.particle_particle.poisson_ratio",
        "Hertz–Mindlin Poisson ratio",
        Some((0.0, 0.5)),
        false,
    ),
    spec(
        "contact.particle_particle.restitution",
        "Hertz–Mindlin coefficient of restitution",
        Some((0.01, 1.0)),
        false,
    ),
    spec(
        "contact.particle_wall.normal_stiffness_n_per_m",
        "particle-wall normal stiffness k_n, N/m",
        Some((1e-3, 1e12)),
        false,
    ),
    spec(
        "contact.particle_wall.normal_damping",
        "particle-wall normal damping (unit in normal_damping_unit)",
        Some((0.0, 1e9)),
        false,
    ),
    choice(
        "contact.particle_wall.normal_damping_unit",
        "per_s: force = γ m_eff v; n_s_per_m: force = c v; restitution",
        &["per_s", "n_s_per_m", "restitution"],
    ),
    spec(
        "contact.particle_wall.tangential_stiffness_n_per_m",
        "particle-wall tangential stiffness k_s, N/m",
        Some((0.0, 1e12)),
        false,
    ),
    spec(
        "contact.particle_wall.tangential_damping_ratio",
        "tangential dashpot / normal dashpot",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.friction",
        "particle-wall friction coefficient μ",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.rolling_friction",
        "particle-wall rolling resistance μ_r",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.youngs_modulus_pa",
        "Hertz–Mindlin Young's modulus, Pa",
        Some((1.0, 1e13)),
        false,
    ),
    spec(
        "contact.particle_wall.poisson_ratio",
        "Hertz–Mindlin Poisson ratio",
        Some((0.0, 0.5)),
        false,
    ),
    spec(
        "contact.particle_wall.restitution",
        "Hertz–Mindlin coefficient of restitution",
        Some((0.01, 1.0)),
        false,
    ),
    choice(
        "preset",
        "paper: contacts as configured; live: stiffness softened by a validated factor, restitution kept, dt a fixed fraction of t_c (docs/preset_live.md)",
        &["paper", "live"],
    ),
    spec(
        "time_step_s",
        "integration time step, s (refused above t_c/10)",
        Some((1e-12, 1.0)),
        false,
    ),
    spec(
        "gravity_m_per_s2",
        "gravitational acceleration (downward), m/s²",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "solver.skin_fraction",
        "Verlet skin / smallest diameter",
        Some((0.01, 2.0)),
        false,
    ),
    spec(
        "solver.max_overlap_fraction",
        "overlap / smaller radius that stops the run as unstable",
        Some((0.01, 2.0)),
        false,
    ),
    spec(
        "solver.threads",
        "worker threads (0 = all cores)",
        Some((0.0, 1024.0)),
        false,
    ),
    spec(
        "fill.settle_kinetic_energy_j",
        "settled only when mean kinetic energy per particle is also below, J",
        Some((0.0, POS)),
        false,
    ),
    spec(
        "fill.min_settle_time_s",
        "settle at least this long before the criterion is judged, s (≤ max_settle_time_s)",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.max_settle_time_s",
        "upper bound of the settling phase, s",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.settle_window_s",
        "settled when the means over two consecutive windows of this length agree, s",
        Some((1e-3, 10.0)),
        false,
    ),
    spec(
        "fill.settle_height_tolerance",
        "largest relative change of the mean fill height between the two windows",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "fill.settle_wall_force_tolerance",
        "largest relative change of the bin walls' mean normal force between the two windows",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "fill.settle_damping_per_s",
        "mass-specific background damping γ while settling (F = −γ m v; off before discharge), 1/s",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.colour_layers",
        "alternating colour layers by initial height",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "fill.cache_dir",
        "directory of reusable settled fills ('' = off)",
        None,
        false,
    ),
    spec(
        "discharge.recirculate",
        "re-insert discharged particles at the top",
        None,
        true,
    ),
    spec(
        "discharge.removal_depth_m",
        "depth below the outlet at which a particle is discharged, m",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "discharge.rate_window_s",
        "sliding window of the discharge rate, s",
        Some((1e-3, 1000.0)),
        false,
    ),
    spec(
        "pressure.segments",
        "segments per hopper wall, s1 at the outlet",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "pressure.sectors",
        "angular sectors per hopper ring (cylindrical)",
        Some((1.0, 360.0)),
        false,
    ),
    spec(
        "pressure.bin_segments",
        "segments per bin wall",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "measure.grid_cell_m",
        "velocity-field grid cell, m",
        Some((1e-4, 10.0)),
        false,
    ),
    spec(
        "measure.low_speed_fraction",
        "low-speed threshold / mean outlet speed",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "measure.output_interval_s",
        "time-series output interval, s",
        Some((1e-5, 1000.0)),
        false,
    ),
    spec(
        "seed",
        "random seed of the fill",
        Some((0.0, 9.0e15)),
        false,
    ),
    spec(
        "publish_rate_hz",
        "topic publish rate in simulation time, Hz",
        Some((0.01, 10000.0)),
        true,
    ),
    spec(
        "real_time_factor",
        "pacing, simulated/wall seconds (0 = as fast as possible)",
        Some((0.0, 1000.0)),
        true,
    ),
    spec("paused", "solver paused", None, true),
    spec(
        "lock_parameters",
        "make every parameter read-only",
        None,
        false,
    ),
    spec(
        "lifecycle",
        "managed (lifecycle) node: configure/activate/deactivate/cleanup/shutdown",
        None,
        false,
    ),
    spec(
        "shm.enabled",
        "publish particle state over iceoryx2",
        None,
        false,
    ),
    spec(
        "shm.publish_every_steps",
        "shared-memory frame interval, steps",
        Some((1.0, 1.0e9)),
        false,
    ),
];

fn lookup<'a>(tree: &'a Json, key: &str) -> Option<&'a Json> {
    key.split('.').try_fold(tree, |node, part| node.get(part))
}

fn lookup_mut<'a>(tree: &'a mut Json, key: &str) -> Option<&'a mut Json> {
    key.split('.')
        .try_fold(tree, |node, part| node.get_mut(part))
}

fn flatten(prefix: &str, node: &Json, out: &mut Vec<(String, Json)>) {
    match node {
        Json::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        leaf => out.push((prefix.to_string(), leaf.clone())),
    }
}

fn json_type(value: &Json) -> ParameterType {
    match value {
        Json::Bool(_) => ParameterType::Bool,
        Json::Number(n) if n.is_f64() => ParameterType::Double,
        Json::Number(_) => ParameterType::Integer,
        Json::Array(_) => ParameterType::DoubleArray,
        _ => ParameterType::String,
    }
}

impl Config {
    /// The paper's configuration, embedded in the binary.
    pub fn paper() -> Self {
        Self::default()
    }

    /// Parses YAML onto the defaults; a partial file sets only the keys it names.
    pub fn from_yaml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut config = Self::default();
        config.merge_yaml_str(text, origin)?;
        config.validate()?;
        Ok(config)
    }

    /// Sets the keys a YAML document names (the size, non-finite numbers and list lengths are
    /// checked before the document is converted), without validating the whole.
    pub fn merge_yaml_str(&mut self, text: &str, origin: &str) -> Result<(), ConfigError> {
        if text.len() as u64 > MAX_CONFIG_BYTES {
            return Err(ConfigError::OutOfRange {
                key: origin.to_string(),
                value: format!("{} bytes", text.len()),
                range: format!("a configuration file of at most {MAX_CONFIG_BYTES} bytes"),
            });
        }
        let parse = |message: String| ConfigError::Parse {
            what: origin.to_string(),
            message,
        };
        let yaml: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| parse(e.to_string()))?;
        if yaml.is_null() {
            return Ok(());
        }
        value_check::check_yaml(&yaml)?;
        let json = serde_json::to_value(yaml).map_err(|e| parse(e.to_string()))?;
        self.merge_json(&json)
    }

    pub fn from_yaml_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let mut config = Self::default();
        config.merge_yaml_file(path)?;
        config.validate()?;
        Ok(config)
    }

    /// [`Config::merge_yaml_str`] of a file, refused by size before it is read.
    pub fn merge_yaml_file(&mut self, path: &std::path::Path) -> Result<(), ConfigError> {
        value_check::check_file_size(path)?;
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        self.merge_yaml_str(&text, &path.display().to_string())
    }

    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("config serialises")
    }

    fn to_json(&self) -> Json {
        serde_json::to_value(self).expect("config serialises")
    }

    /// Sets every leaf of `overlay` (nested objects), key by key, without validating the whole.
    pub fn merge_json(&mut self, overlay: &Json) -> Result<(), ConfigError> {
        let mut leaves = Vec::new();
        flatten("", overlay, &mut leaves);
        let mut changes = Vec::with_capacity(leaves.len());
        for (key, value) in leaves {
            let Some(info) = Self::parameter_info(&key) else {
                return Err(value_check::section_given_a_value(&key, &value)
                    .unwrap_or(ConfigError::UnknownKey { key }));
            };
            let value = ParameterValue::from_json(&key, info.parameter_type, &value)?;
            changes.push((key, value));
        }
        self.set_many_unchecked(&changes)
    }

    /// Every key with its type, description, range and liveness.
    pub fn parameter_table() -> Vec<ParameterInfo> {
        parameter_index().0.clone()
    }

    /// Built once: the table is the same for every configuration.
    fn build_parameter_table() -> Vec<ParameterInfo> {
        let defaults = Self::default().to_json();
        let mut leaves = Vec::new();
        flatten("", &defaults, &mut leaves);
        leaves
            .into_iter()
            .map(|(key, value)| {
                let spec = KEY_SPECS.iter().find(|s| s.key == key);
                ParameterInfo {
                    parameter_type: json_type(&value),
                    description: spec.map_or("", |s| s.description),
                    range: spec.and_then(|s| s.range),
                    choices: spec.map_or(&[], |s| s.choices),
                    live: spec.is_some_and(|s| s.live),
                    key,
                }
            })
            .collect()
    }

    pub fn parameter_info(key: &str) -> Option<ParameterInfo> {
        let (table, index) = parameter_index();
        index.get(key).map(|&i| table[i].clone())
    }

    /// Whether `prefix` is a section: some key starts with `prefix.`.
    fn parameter_index_has_prefix(prefix: &str) -> bool {
        let dotted = format!("{prefix}.");
        parameter_index()
            .0
            .iter()
            .any(|p| p.key.starts_with(&dotted))
    }

    /// The current value of a dotted key.
    pub fn get_parameter(&self, key: &str) -> Option<ParameterValue> {
        self.get_parameters(&[key]).pop().flatten()
    }

    /// The current values of many keys (`None` for an unknown one), from one serialisation.
    pub fn get_parameters(&self, keys: &[&str]) -> Vec<Option<ParameterValue>> {
        let json = self.to_json();
        keys.iter()
            .map(|key| {
                let info = Self::parameter_info(key)?;
                ParameterValue::from_json(key, info.parameter_type, lookup(&json, key)?).ok()
            })
            .collect()
    }

    /// All keys and values, in table order.
    pub fn parameters(&self) -> Vec<(String, ParameterValue)> {
        let table = &parameter_index().0;
        let keys: Vec<&str> = table.iter().map(|p| p.key.as_str()).collect();
        keys.iter()
            .zip(self.get_parameters(&keys))
            .filter_map(|(k, v)| v.map(|v| (k.to_string(), v)))
            .collect()
    }

    fn set_unchecked(&mut self, key: &str, value: &ParameterValue) -> Result<(), ConfigError> {
        self.set_many_unchecked(&[(key.to_string(), value.clone())])
    }

    /// Every change checked against its key, then one serialisation round trip for the lot
    /// (not one per key: a change set costs time linear in its size).
    fn set_many_unchecked(
        &mut self,
        changes: &[(String, ParameterValue)],
    ) -> Result<(), ConfigError> {
        let mut json = self.to_json();
        for (key, value) in changes {
            let info = Self::parameter_info(key).ok_or_else(|| ConfigError::UnknownKey {
                key: key.to_string(),
            })?;
            let value = value_check::check_value(&info, value)?;
            *lookup_mut(&mut json, key).ok_or_else(|| ConfigError::UnknownKey {
                key: key.to_string(),
            })? = value.to_json();
        }
        let preset_base = self.preset_base.clone();
        *self = serde_json::from_value(json).map_err(|e| ConfigError::Parse {
            what: changes
                .iter()
                .map(|(k, _)| k.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            message: e.to_string(),
        })?;
        // Not a key, so not in the JSON: carried over.
        self.preset_base = preset_base;
        Ok(())
    }

    /// Sets one key and checks the whole configuration (geometry included); on error the
    /// configuration is left as it was.
    pub fn set_parameter(&mut self, key: &str, value: &ParameterValue) -> Result<(), ConfigError> {
        self.set_parameters(&[(key.to_string(), value.clone())])
    }

    /// All or nothing.
    pub fn set_parameters(
        &mut self,
        changes: &[(String, ParameterValue)],
    ) -> Result<(), ConfigError> {
        let mut candidate = self.clone();
        candidate.set_many_unchecked(changes)?;
        candidate.validate()?;
        *self = candidate;
        Ok(())
    }

    /// `--set key=value`.
    pub fn apply_override(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (info, value) = Self::parse_assignment(assignment)?;
        self.set_unchecked(&info.key, &value)
    }

    /// `key=value` as the key's type, with the key's description (of `--set` and `--set-at`).
    pub fn parse_assignment(
        assignment: &str,
    ) -> Result<(ParameterInfo, ParameterValue), ConfigError> {
        let (key, text) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError::Parse {
                what: assignment.to_string(),
                message: "expected key=value".to_string(),
            })?;
        let key = key.trim();
        let info = Self::parameter_info(key).ok_or_else(|| ConfigError::UnknownKey {
            key: key.to_string(),
        })?;
        let value = ParameterValue::parse_for(key, info.parameter_type, text.trim())?;
        Ok((info, value))
    }

    /// Ranges of every key, then the cross-key checks (geometry, time step is checked by the world).
    pub fn validate(&self) -> Result<(), ConfigError> {
        // One pass over the stored values (no copy of the configuration per key).
        for (key, value) in self.parameters() {
            let info = Self::parameter_info(&key).ok_or(ConfigError::UnknownKey { key })?;
            value_check::check_value(&info, &value)?;
        }
        if self.particles.diameters_m.is_empty() {
            return Err(ConfigError::OutOfRange {
                key: "particles.diameters_m".into(),
                value: "[]".into(),
                range: "at least one diameter".into(),
            });
        }
        if self.fill.min_settle_time_s > self.fill.max_settle_time_s {
            return Err(ConfigError::OutOfRange {
                key: "fill.min_settle_time_s".into(),
                value: self.fill.min_settle_time_s.to_string(),
                range: format!(
                    "[0, fill.max_settle_time_s = {}]",
                    self.fill.max_settle_time_s
                ),
            });
        }
        silo_geometry::check_geometry(self)
    }

    /// The particle diameters after `particles.size_scale`.
    pub fn scaled_diameters_m(&self) -> Vec<f64> {
        self.particles
            .diameters_m
            .iter()
            .map(|d| d * self.particles.size_scale)
            .collect()
    }

    /// The largest particle diameter after scaling.
    pub fn max_diameter_m(&self) -> f64 {
        self.scaled_diameters_m().into_iter().fold(0.0, f64::max)
    }

    /// The smallest particle diameter after scaling.
    pub fn min_diameter_m(&self) -> f64 {
        self.scaled_diameters_m()
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    }

    /// Slab depth used for pressure in the planar silo.
    pub fn slab_depth_m(&self) -> f64 {
        if self.silo.depth_m > 0.0 {
            self.silo.depth_m
        } else {
            self.max_diameter_m()
        }
    }
}

/// The parameter table and its index by key, built on first use.
fn parameter_index() -> &'static (Vec<ParameterInfo>, std::collections::HashMap<String, usize>) {
    static INDEX: std::sync::OnceLock<(
        Vec<ParameterInfo>,
        std::collections::HashMap<String, usize>,
    )> = std::sync::OnceLock::new();
    INDEX.get_or_init(|| {
        let table = Config::build_parameter_table();
        let index = table
            .iter()
            .enumerate()
            .map(|(i, p)| (p.key.clone(), i))
            .collect();
        (table, index)
    })
}

fn format_range(min: f64, max: f64) -> String {
    if max >= POS {
        format!("[{min}, ∞)")
    } else {
        format!("[{min}, {max}]")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_keys_table_prints_unbounded_ranges_as_such() {
        let line = |key: &str| {
            Config::parameter_table()
                .into_iter()
                .find(|info| info.key == key)
                .unwrap_or_else(|| panic!("no key {key}"))
                .to_string()
        };
        let energy = line("fill.settle_kinetic_energy_j");
        assert!(energy.contains("(double [0, ∞))"), "{energy}");
        assert!(energy.len() < 200, "{energy}");
        let angle = line("insert.vertex_angle_deg");
        assert!(angle.contains("[") && !angle.contains("∞"), "{angle}");
    }

    #[test]
    fn every_key_has_a_spec_and_every_spec_a_key() {
        let table = Config::parameter_table();
        for info in &table {
            assert!(
                KEY_SPECS.iter().any(|s| s.key == info.key),
                "no KeySpec for {}",
                info.key
            );
        }
        for spec in KEY_SPECS {
            assert!(
                table.iter().any(|p| p.key == spec.key),
                "KeySpec {} names no key",
                spec.key
            );
        }
    }

    #[test]
    fn fixed_names_exist() {
        for key in [
            "silo.width_m",
            "silo.height_m",
            "silo.hopper_angle_deg",
            "silo.outlet_width_m",
            "silo.depth_m",
            "insert.enabled",
            "insert.vertex_angle_deg",
            "insert.base_radius_m",
            "insert.height_above_orifice_m",
            "insert.apex",
            "particles.count",
            "particles.diameters_m",
            "particles.density_kg_m3",
            "time_step_s",
            "pressure.segments",
            "discharge.recirculate",
            "seed",
        ] {
            assert!(Config::parameter_info(key).is_some(), "{key}");
        }
    }
}
