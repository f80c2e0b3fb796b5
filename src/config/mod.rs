//! The one configuration type. Its dotted key names (`silo.width_m`, `insert.vertex_angle_deg`,
//! ...) are also the ROS 2 parameter names and the `--set` names: they are an interface.
//!
//! The embedded default is the paper (Tables 1 and 2, 60° insert at 0.06 m).

use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use crate::error::ConfigError;
pub use crate::silo_geometry::Apex;

mod keys;
mod live_schedule;
mod pair_law;
mod parameter;
mod preset;
mod sections;
mod silo_geometry;
mod value_check;

use keys::{flatten, lookup, lookup_mut, parameter_index};
pub use live_schedule::LiveSchedule;
pub use parameter::{ParameterInfo, ParameterType, ParameterValue};
pub use preset::{Preset, PresetBase, LIVE_STEPS_PER_COLLISION, LIVE_STIFFNESS_FACTOR};
pub use sections::{
    ContactConfig, ContactModelKind, ContactPairConfig, DampingUnit, DischargeConfig, FillConfig,
    InsertConfig, MeasureConfig, ParticlesConfig, PressureConfig, ShmConfig, SiloConfig,
    SiloGeometry, SolverConfig,
};
pub use value_check::{MAX_CONFIG_BYTES, MAX_LIST_LEN};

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
