//! A key's value and type as ROS 2 knows them, and what a descriptor says of a key.

use serde_json::Value as Json;

use crate::error::ConfigError;

use super::keys::POS;
use super::value_check;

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

    pub(super) fn to_json(&self) -> Json {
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

    pub(super) fn from_json(
        key: &str,
        ty: ParameterType,
        json: &Json,
    ) -> Result<Self, ConfigError> {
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

pub(super) fn format_range(min: f64, max: f64) -> String {
    if max >= POS {
        format!("[{min}, ∞)")
    } else {
        format!("[{min}, {max}]")
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;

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
}
