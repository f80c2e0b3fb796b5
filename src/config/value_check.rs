//! The checks one value gets against its key (type, list length, range, choices), and the
//! checks a YAML document gets before it becomes configuration: its size, non-finite numbers
//! (which JSON cannot hold: they would arrive as `null`) and a scalar where a section belongs.

use serde_json::Value as Json;

use crate::error::ConfigError;

use super::parameter::format_range;
use super::{Config, ParameterInfo, ParameterType, ParameterValue};

/// The most entries a list-valued key (`particles.diameters_m`) takes.
pub const MAX_LIST_LEN: usize = 64;

/// The largest configuration or params file read, bytes: far above any real one, and small
/// enough that a runaway file is refused before it is parsed.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A value as stored for `info`'s key (an integer where a double is expected is converted, as
/// ROS users write `-p x:=1`), or why it is refused.
pub fn check_value(
    info: &ParameterInfo,
    value: &ParameterValue,
) -> Result<ParameterValue, ConfigError> {
    let key = info.key.as_str();
    let value = match (info.parameter_type, value) {
        (ParameterType::Double, ParameterValue::Integer(i)) => ParameterValue::Double(*i as f64),
        _ => value.clone(),
    };
    if value.parameter_type() != info.parameter_type {
        return Err(ConfigError::WrongType {
            key: key.to_string(),
            expected: info.parameter_type.name(),
            got: format!("{} {}", value.parameter_type().name(), value),
        });
    }
    if let ParameterValue::DoubleArray(v) = &value {
        check_list_len(key, v.len())?;
    }
    if let Some((min, max)) = info.range {
        let numbers: &[f64] = match &value {
            ParameterValue::Double(d) => std::slice::from_ref(d),
            ParameterValue::DoubleArray(v) => v,
            _ => &[],
        };
        let integer = match &value {
            ParameterValue::Integer(i) => Some(*i as f64),
            _ => None,
        };
        for &x in numbers.iter().chain(integer.iter()) {
            // NaN fails both comparisons: refused as out of range, by name.
            if !(x >= min && x <= max) {
                return Err(ConfigError::OutOfRange {
                    key: key.to_string(),
                    value: x.to_string(),
                    range: format_range(min, max),
                });
            }
        }
    }
    if let ParameterValue::String(s) = &value {
        if !info.choices.is_empty() && !info.choices.contains(&s.as_str()) {
            return Err(ConfigError::OutOfRange {
                key: key.to_string(),
                value: s.clone(),
                range: format!("one of {}", info.choices.join(", ")),
            });
        }
    }
    Ok(value)
}

pub fn check_list_len(key: &str, len: usize) -> Result<(), ConfigError> {
    if len > MAX_LIST_LEN {
        return Err(ConfigError::OutOfRange {
            key: key.to_string(),
            value: format!("a list of {len} entries"),
            range: format!("at most {MAX_LIST_LEN} entries"),
        });
    }
    Ok(())
}

/// Refuses a file larger than [`MAX_CONFIG_BYTES`] before reading it.
pub fn check_file_size(path: &std::path::Path) -> Result<(), ConfigError> {
    let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if len > MAX_CONFIG_BYTES {
        return Err(ConfigError::OutOfRange {
            key: path.display().to_string(),
            value: format!("{len} bytes"),
            range: format!("a configuration file of at most {MAX_CONFIG_BYTES} bytes"),
        });
    }
    Ok(())
}

/// The key of a configuration section (`insert`, `particles`): it takes a mapping, not a value.
fn is_section(key: &str) -> bool {
    Config::parameter_index_has_prefix(key)
}

/// A leaf of a configuration document that names a section rather than a key: "must be a
/// mapping" instead of "unknown key".
pub fn section_given_a_value(key: &str, value: &Json) -> Option<ConfigError> {
    is_section(key).then(|| ConfigError::WrongType {
        key: key.to_string(),
        expected: "mapping of its keys",
        got: value.to_string(),
    })
}

/// Walks a YAML document before its conversion to JSON: a non-finite number (`.nan`, `.inf`)
/// is checked as the float it is against its key (refused by range, or as the wrong type),
/// and an oversized list is refused by length before it is copied.
pub fn check_yaml(yaml: &serde_yaml::Value) -> Result<(), ConfigError> {
    walk(String::new(), yaml)
}

pub(super) fn walk(key: String, node: &serde_yaml::Value) -> Result<(), ConfigError> {
    use serde_yaml::Value as Y;
    match node {
        Y::Mapping(m) => {
            for (k, v) in m {
                let name = match k {
                    Y::String(s) => s.clone(),
                    other => serde_yaml::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                };
                let child = if key.is_empty() {
                    name
                } else {
                    format!("{key}.{name}")
                };
                walk(child, v)?;
            }
            Ok(())
        }
        Y::Sequence(items) => {
            check_list_len(&key, items.len())?;
            items.iter().try_for_each(|v| non_finite(&key, v))
        }
        leaf => non_finite(&key, leaf),
    }
}

fn non_finite(key: &str, node: &serde_yaml::Value) -> Result<(), ConfigError> {
    let Some(x) = node.as_f64().filter(|x| !x.is_finite()) else {
        return Ok(());
    };
    // An unknown key or a section is named by the ordinary checks after the conversion.
    let Some(info) = Config::parameter_info(key) else {
        return Ok(());
    };
    let value = match info.parameter_type {
        ParameterType::DoubleArray => ParameterValue::DoubleArray(vec![x]),
        _ => ParameterValue::Double(x),
    };
    check_value(&info, &value).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaml_error(text: &str) -> String {
        Config::from_yaml_str(text, "test.yaml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn non_finite_yaml_numbers_are_refused_by_range_with_the_key() {
        let e = yaml_error("insert:\n  vertex_angle_deg: .nan\n");
        assert!(
            e.contains("'insert.vertex_angle_deg' = NaN is out of range")
                && e.contains("[10, 170]"),
            "{e}"
        );
        let e = yaml_error("silo:\n  width_m: .inf\n");
        assert!(e.contains("'silo.width_m' = inf is out of range"), "{e}");
        let e = yaml_error("particles:\n  diameters_m: [0.006, -.inf]\n");
        assert!(e.contains("'particles.diameters_m' = -inf"), "{e}");
        let e = yaml_error("particles:\n  count: .nan\n");
        assert!(
            e.contains("'particles.count' must be an integer, got double NaN"),
            "{e}"
        );
        // --set takes the same path.
        let mut c = Config::paper();
        let e = c
            .apply_override("insert.vertex_angle_deg=.nan")
            .unwrap_err()
            .to_string();
        assert!(e.contains("= NaN is out of range"), "{e}");
    }

    #[test]
    fn a_section_given_a_value_must_be_a_mapping() {
        let e = yaml_error("insert: 5\n");
        assert!(e.contains("'insert' must be a mapping"), "{e}");
        let e = yaml_error("insrt: 5\n");
        assert!(e.contains("unknown configuration key 'insrt'"), "{e}");
    }

    #[test]
    fn lists_are_bounded_by_a_stated_length() {
        let long = vec!["0.006"; MAX_LIST_LEN + 1].join(", ");
        let e = yaml_error(&format!("particles:\n  diameters_m: [{long}]\n"));
        assert!(
            e.contains("'particles.diameters_m' = a list of 65 entries")
                && e.contains("at most 64 entries"),
            "{e}"
        );
        let mut c = Config::paper();
        let e = c
            .apply_override(&format!("particles.diameters_m=[{long}]"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("at most 64 entries"), "{e}");
        let ok = vec!["0.006"; MAX_LIST_LEN].join(", ");
        assert!(
            Config::from_yaml_str(&format!("particles:\n  diameters_m: [{ok}]\n"), "t").is_ok()
        );
    }
}
