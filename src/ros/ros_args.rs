//! `--ros-args … [--]` parsing, as rcl does it (ros2-client parses none of it).
//!
//! Supported: `-r/--remap [node:]from:=to` (with `__node`/`__name` and `__ns`), `-p/--param
//! key:=value` (YAML scalar syntax), `--params-file FILE` (several; later files win, `-p` wins
//! over every file), `--log-level [logger:=]LEVEL`, the rosout/stdout/external-lib log switches,
//! `-e/--enclave NAME` (the SROS2 enclave, [`super::security`]). Anything else inside `--ros-args` is an error, as in rcl.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::config::{Config, ParameterValue};
use crate::error::ConfigError;

/// Default node name and namespace of `silo-dem node`.
pub const DEFAULT_NODE_NAME: &str = "silo_dem";
pub const DEFAULT_NAMESPACE: &str = "/";

/// The node-level parameter that is not a configuration key.
pub const USE_SIM_TIME: &str = "use_sim_time";

#[derive(Debug, Error, Clone, PartialEq)]
pub enum RosArgsError {
    #[error("--ros-args: '{flag}' needs an argument")]
    MissingArgument { flag: String },
    #[error("--ros-args: unknown argument '{arg}'")]
    UnknownArgument { arg: String },
    #[error("--ros-args: '{rule}' is not a valid {what} (expected {expected})")]
    BadRule {
        rule: String,
        what: &'static str,
        expected: &'static str,
    },
    #[error("--ros-args: invalid {what} '{name}': {reason}")]
    BadName {
        what: &'static str,
        name: String,
        reason: &'static str,
    },
    #[error("params file {path}: {message}")]
    ParamsFile { path: String, message: String },
    #[error("parameter override from {origin}: {source}")]
    Parameter {
        origin: String,
        #[source]
        source: ConfigError,
    },
}

/// One `-p` or params-file entry, still untyped (the type comes from the parameter table).
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterOverride {
    pub key: String,
    pub value: serde_yaml::Value,
    /// `-p` or `FILE [section]`, for error messages.
    pub origin: String,
    /// From a section that names this node explicitly (not only `/**`): unknown keys are errors
    /// there, while a wildcard section shared by several nodes may carry keys meant for others.
    pub strict: bool,
}

/// Everything found between `--ros-args` and `--` (several such blocks are allowed).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    /// Topic/service remaps `from → to`, in the order given (first match wins, as in rcl).
    pub remaps: Vec<(String, String)>,
    /// `-p key:=value`, in order (later wins).
    pub params: Vec<(String, String)>,
    pub params_files: Vec<PathBuf>,
    pub log_levels: Vec<String>,
    pub enable_rosout: Option<bool>,
    /// `-e/--enclave`: the SROS2 enclave (checked when the node starts).
    pub enclave: Option<String>,
}

/// The node-level values that are not configuration keys.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeParameters {
    pub use_sim_time: bool,
}

impl RosArgs {
    /// Splits the command line into the arguments that are not ROS arguments and the parsed
    /// ROS arguments. `args` excludes the program name.
    pub fn split(args: &[String]) -> Result<(Vec<String>, RosArgs), RosArgsError> {
        let mut rest = Vec::new();
        let mut ros = RosArgs::default();
        let mut iter = args.iter();
        while let Some(arg) = iter.next() {
            if arg != "--ros-args" {
                rest.push(arg.clone());
                continue;
            }
            while let Some(flag) = iter.next() {
                let mut value = |flag: &str| {
                    iter.next()
                        .cloned()
                        .ok_or_else(|| RosArgsError::MissingArgument {
                            flag: flag.to_string(),
                        })
                };
                match flag.as_str() {
                    "--" => break,
                    // A new `--ros-args` just continues the block (rcl allows repeating it).
                    "--ros-args" => {}
                    "-r" | "--remap" => ros.add_remap(&value(flag)?)?,
                    "-p" | "--param" => {
                        let rule = value(flag)?;
                        let (key, text) =
                            rule.split_once(":=").ok_or_else(|| RosArgsError::BadRule {
                                rule: rule.clone(),
                                what: "parameter rule",
                                expected: "name:=value",
                            })?;
                        if key.is_empty() {
                            return Err(RosArgsError::BadRule {
                                rule: rule.clone(),
                                what: "parameter rule",
                                expected: "name:=value",
                            });
                        }
                        ros.params.push((key.to_string(), text.to_string()));
                    }
                    "--params-file" => ros.params_files.push(PathBuf::from(value(flag)?)),
                    "--log-level" => ros.log_levels.push(value(flag)?),
                    "-e" | "--enclave" => ros.enclave = Some(value(flag)?),
                    "--log-file-name" => {
                        value(flag)?;
                    }
                    "--enable-rosout-logs" => ros.enable_rosout = Some(true),
                    "--disable-rosout-logs" => ros.enable_rosout = Some(false),
                    "--enable-stdout-logs"
                    | "--disable-stdout-logs"
                    | "--enable-external-lib-logs"
                    | "--disable-external-lib-logs" => {}
                    other => {
                        return Err(RosArgsError::UnknownArgument {
                            arg: other.to_string(),
                        })
                    }
                }
            }
        }
        Ok((rest, ros))
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let bad = || RosArgsError::BadRule {
            rule: rule.to_string(),
            what: "remap rule",
            expected: "[node:]from:=to",
        };
        let (from, to) = rule.split_once(":=").ok_or_else(bad)?;
        // `node:from:=to` applies to one node only; this process has one node, and node-targeted
        // rules are resolved in `remaps_for`.
        if from.is_empty() || to.is_empty() {
            return Err(bad());
        }
        match from {
            "__node" | "__name" => {
                validate_base_name(to)?;
                self.node_name = Some(to.to_string());
            }
            "__ns" => {
                validate_namespace(to)?;
                self.namespace = Some(normalise_namespace(to));
            }
            _ => self.remaps.push((from.to_string(), to.to_string())),
        }
        Ok(())
    }

    pub fn node_name(&self) -> &str {
        self.node_name.as_deref().unwrap_or(DEFAULT_NODE_NAME)
    }

    pub fn namespace(&self) -> &str {
        self.namespace.as_deref().unwrap_or(DEFAULT_NAMESPACE)
    }

    /// `/ns/node`.
    pub fn fully_qualified_name(&self) -> String {
        fully_qualified(self.namespace(), self.node_name())
    }

    /// Topic/service remaps that apply to this node, `node:from:=to` filtered by node name.
    pub fn remaps_for(&self, node_name: &str) -> Vec<(String, String)> {
        self.remaps
            .iter()
            .filter_map(|(from, to)| match from.split_once(':') {
                Some((node, from)) if node == node_name => Some((from.to_string(), to.clone())),
                Some(_) => None,
                None => Some((from.clone(), to.clone())),
            })
            .collect()
    }

    /// Every override in precedence order: params files in the order given, then `-p`.
    pub fn parameter_overrides(&self) -> Result<Vec<ParameterOverride>, RosArgsError> {
        let fqn = self.fully_qualified_name();
        let mut out = Vec::new();
        for path in &self.params_files {
            out.extend(read_params_file(path, &fqn)?);
        }
        for (key, text) in &self.params {
            let value = serde_yaml::from_str(text)
                .unwrap_or_else(|_| serde_yaml::Value::String(text.clone()));
            out.push(ParameterOverride {
                key: key.clone(),
                value,
                origin: format!("-p {key}:={text}"),
                strict: true,
            });
        }
        Ok(out)
    }

    /// Applies every override to `config` (all or nothing, validated as a whole) and returns
    /// the node-level parameters.
    pub fn apply(&self, config: &mut Config) -> Result<NodeParameters, RosArgsError> {
        let mut node = NodeParameters::default();
        let mut changes: Vec<(String, ParameterValue)> = Vec::new();
        for o in self.parameter_overrides()? {
            let err = |source| RosArgsError::Parameter {
                origin: o.origin.clone(),
                source,
            };
            if o.key == USE_SIM_TIME {
                node.use_sim_time = o.value.as_bool().ok_or_else(|| {
                    err(ConfigError::WrongType {
                        key: USE_SIM_TIME.into(),
                        expected: "bool",
                        got: yaml_text(&o.value),
                    })
                })?;
                continue;
            }
            // Node parameters of the writers, not configuration keys (see `qos_overrides`).
            if crate::ros::qos_overrides::is_qos_override(&o.key) {
                continue;
            }
            let Some(info) = Config::parameter_info(&o.key) else {
                if o.strict {
                    return Err(err(ConfigError::UnknownKey { key: o.key.clone() }));
                }
                log::warn!(
                    "{}: ignoring '{}', not a parameter of this node",
                    o.origin,
                    o.key
                );
                continue;
            };
            let value =
                ParameterValue::parse_for(&o.key, info.parameter_type, &yaml_text(&o.value))
                    .map_err(err)?;
            changes.push((o.key.clone(), value));
        }
        config
            .set_parameters(&changes)
            .map_err(|source| RosArgsError::Parameter {
                origin: "--ros-args".into(),
                source,
            })?;
        Ok(node)
    }
}

/// YAML text of a value, for `ParameterValue::parse_for` (the one typed parser of the config).
fn yaml_text(value: &serde_yaml::Value) -> String {
    match value {
        serde_yaml::Value::String(s) => s.clone(),
        other => serde_yaml::to_string(other)
            .unwrap_or_default()
            .trim_end()
            .to_string(),
    }
}

pub fn fully_qualified(namespace: &str, node_name: &str) -> String {
    if namespace == "/" {
        format!("/{node_name}")
    } else {
        format!("{namespace}/{node_name}")
    }
}

fn normalise_namespace(ns: &str) -> String {
    let trimmed = ns.trim_end_matches('/');
    if trimmed.is_empty() {
        "/".into()
    } else {
        trimmed.to_string()
    }
}

fn is_name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

fn validate_base_name(name: &str) -> Result<(), RosArgsError> {
    let bad = |reason| RosArgsError::BadName {
        what: "node name",
        name: name.to_string(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if !name.chars().all(is_name_char) {
        return Err(bad("only letters, digits and '_' are allowed"));
    }
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(bad("must not start with a digit"));
    }
    Ok(())
}

fn validate_namespace(ns: &str) -> Result<(), RosArgsError> {
    let bad = |reason| RosArgsError::BadName {
        what: "namespace",
        name: ns.to_string(),
        reason,
    };
    if !ns.starts_with('/') {
        return Err(bad("must be absolute (start with '/')"));
    }
    for token in normalise_namespace(ns)
        .split('/')
        .skip(1)
        .filter(|t| !t.is_empty() || ns != "/")
    {
        if token.is_empty() {
            return Err(bad("must not contain '//'"));
        }
        if !token.chars().all(is_name_char) || token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(bad(
                "tokens are letters, digits and '_', not starting with a digit",
            ));
        }
    }
    Ok(())
}

/// rcl's node-name patterns in params files: a name without a leading '/' is taken as absolute
/// (rcl_yaml_param_parser prepends one), `*` matches one token and `**` any number of tokens.
pub fn node_pattern_matches(pattern: &str, fully_qualified_name: &str) -> bool {
    let pattern = if pattern.starts_with('/') {
        pattern.to_string()
    } else {
        format!("/{pattern}")
    };
    let pat: Vec<&str> = pattern.split('/').skip(1).collect();
    let name: Vec<&str> = fully_qualified_name.split('/').skip(1).collect();
    fn go(p: &[&str], n: &[&str]) -> bool {
        match p.split_first() {
            None => n.is_empty(),
            Some((&"**", rest)) => (0..=n.len()).any(|k| go(rest, &n[k..])),
            Some((&tok, rest)) => match n.split_first() {
                Some((&first, nrest)) => (tok == "*" || tok == first) && go(rest, nrest),
                None => false,
            },
        }
    }
    go(&pat, &name)
}

/// Reads one params file: every top-level section whose node pattern matches, in file order,
/// its `ros__parameters` flattened to dotted keys.
pub fn read_params_file(
    path: &Path,
    fully_qualified_name: &str,
) -> Result<Vec<ParameterOverride>, RosArgsError> {
    let text = std::fs::read_to_string(path).map_err(|e| RosArgsError::ParamsFile {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    parse_params_file(&text, &path.display().to_string(), fully_qualified_name)
}

pub fn parse_params_file(
    text: &str,
    origin: &str,
    fully_qualified_name: &str,
) -> Result<Vec<ParameterOverride>, RosArgsError> {
    let err = |message: String| RosArgsError::ParamsFile {
        path: origin.to_string(),
        message,
    };
    if text.len() as u64 > crate::config::MAX_CONFIG_BYTES {
        return Err(err(format!(
            "{} bytes: a params file takes at most {} bytes",
            text.len(),
            crate::config::MAX_CONFIG_BYTES
        )));
    }
    let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| err(e.to_string()))?;
    let top = match doc {
        serde_yaml::Value::Null => return Ok(Vec::new()),
        serde_yaml::Value::Mapping(m) => m,
        _ => return Err(err("top level must be a mapping of node names".into())),
    };
    let mut out = Vec::new();
    for (section, body) in top {
        let section = section
            .as_str()
            .ok_or_else(|| err("node names must be strings".into()))?
            .to_string();
        let params = body
            .as_mapping()
            .and_then(|m| m.get("ros__parameters"))
            .ok_or_else(|| err(format!("section '{section}' has no 'ros__parameters'")))?;
        if !node_pattern_matches(&section, fully_qualified_name) {
            continue;
        }
        let strict = !section.contains('*');
        let mut leaves = Vec::new();
        flatten("", params, &mut leaves).map_err(|m| err(format!("section '{section}': {m}")))?;
        out.extend(leaves.into_iter().map(|(key, value)| ParameterOverride {
            key,
            value,
            origin: format!("{origin} [{section}]"),
            strict,
        }));
    }
    Ok(out)
}

fn flatten(
    prefix: &str,
    node: &serde_yaml::Value,
    out: &mut Vec<(String, serde_yaml::Value)>,
) -> Result<(), String> {
    match node {
        serde_yaml::Value::Mapping(map) => {
            for (k, v) in map {
                let k = match k {
                    serde_yaml::Value::String(s) => s.clone(),
                    other => yaml_text(other),
                };
                let key = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out)?;
            }
            Ok(())
        }
        serde_yaml::Value::Null if prefix.is_empty() => Ok(()),
        serde_yaml::Value::Null => Err(format!("'{prefix}' has no value")),
        leaf => {
            out.push((prefix.to_string(), leaf.clone()));
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn splits_ros_args_from_the_rest() {
        let (rest, ros) = RosArgs::split(&args(
            "node --config a.yaml --ros-args -r __node:=silo_a -r __ns:=/plant1 -p insert.vertex_angle_deg:=90 --log-level debug -- --set seed=3",
        ))
        .unwrap();
        assert_eq!(rest, args("node --config a.yaml --set seed=3"));
        assert_eq!(ros.node_name(), "silo_a");
        assert_eq!(ros.namespace(), "/plant1");
        assert_eq!(ros.fully_qualified_name(), "/plant1/silo_a");
        assert_eq!(
            ros.params,
            vec![("insert.vertex_angle_deg".to_string(), "90".to_string())]
        );
        assert_eq!(ros.log_levels, vec!["debug".to_string()]);
    }

    #[test]
    fn defaults_and_unterminated_block() {
        let (rest, ros) = RosArgs::split(&args("node --ros-args --params-file p.yaml")).unwrap();
        assert_eq!(rest, args("node"));
        assert_eq!(ros.fully_qualified_name(), "/silo_dem");
        assert_eq!(ros.params_files, vec![PathBuf::from("p.yaml")]);
    }

    #[test]
    fn enclave_long_and_short() {
        let (rest, ros) =
            RosArgs::split(&args("node --ros-args --enclave /silo_dem -- x")).unwrap();
        assert_eq!(rest, args("node x"));
        assert_eq!(ros.enclave.as_deref(), Some("/silo_dem"));
        let (_, ros) = RosArgs::split(&args("--ros-args -e /plant/a")).unwrap();
        assert_eq!(ros.enclave.as_deref(), Some("/plant/a"));
        let (_, ros) = RosArgs::split(&args("--ros-args --log-file-name f")).unwrap();
        assert_eq!(ros.enclave, None);
        assert!(matches!(
            RosArgs::split(&args("--ros-args --enclave")),
            Err(RosArgsError::MissingArgument { .. })
        ));
    }

    #[test]
    fn refuses_bad_arguments() {
        assert!(matches!(
            RosArgs::split(&args("--ros-args --bogus")),
            Err(RosArgsError::UnknownArgument { .. })
        ));
        assert!(matches!(
            RosArgs::split(&args("--ros-args -p")),
            Err(RosArgsError::MissingArgument { .. })
        ));
        assert!(matches!(
            RosArgs::split(&args("--ros-args -p novalue")),
            Err(RosArgsError::BadRule { .. })
        ));
        assert!(matches!(
            RosArgs::split(&args("--ros-args -r __ns:=plant")),
            Err(RosArgsError::BadName { .. })
        ));
        assert!(matches!(
            RosArgs::split(&args("--ros-args -r __node:=a-b")),
            Err(RosArgsError::BadName { .. })
        ));
    }

    #[test]
    fn topic_remaps_with_node_prefix() {
        let (_, ros) = RosArgs::split(&args(
            "--ros-args -r ~/wall_pressure:=/plant/pressure -r other:x:=y -r silo_dem:/clock:=/sim_clock",
        ))
        .unwrap();
        assert_eq!(
            ros.remaps_for("silo_dem"),
            vec![
                ("~/wall_pressure".to_string(), "/plant/pressure".to_string()),
                ("/clock".to_string(), "/sim_clock".to_string())
            ]
        );
    }

    #[test]
    fn node_patterns() {
        assert!(node_pattern_matches("/**", "/silo_dem"));
        assert!(node_pattern_matches("/**", "/a/b/silo_dem"));
        assert!(node_pattern_matches("silo_dem", "/silo_dem"));
        assert!(!node_pattern_matches("silo_dem", "/plant1/silo_dem"));
        assert!(node_pattern_matches("/plant1/silo_dem", "/plant1/silo_dem"));
        assert!(node_pattern_matches("/plant1/*", "/plant1/silo_dem"));
        assert!(node_pattern_matches("/**/silo_dem", "/plant1/silo_dem"));
        assert!(!node_pattern_matches(
            "/plant2/silo_dem",
            "/plant1/silo_dem"
        ));
    }

    const FILE: &str = r#"
/**:
  ros__parameters:
    use_sim_time: false
    publish_rate_hz: 10.0
    some_other_nodes_key: 3
/plant1/silo_a:
  ros__parameters:
    insert:
      vertex_angle_deg: 30.0
      height_above_orifice_m: 0.08
    particles:
      diameters_m: [0.005, 0.006]
other_node:
  ros__parameters:
    insert:
      vertex_angle_deg: 120.0
"#;

    #[test]
    fn params_file_sections_and_flattening() {
        let o = parse_params_file(FILE, "p.yaml", "/plant1/silo_a").unwrap();
        let keys: Vec<&str> = o.iter().map(|o| o.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "use_sim_time",
                "publish_rate_hz",
                "some_other_nodes_key",
                "insert.vertex_angle_deg",
                "insert.height_above_orifice_m",
                "particles.diameters_m"
            ]
        );
        assert!(!o[0].strict && o[3].strict);
    }

    #[test]
    fn precedence_files_in_order_then_p() {
        let dir = std::env::temp_dir().join(format!("silo-dem-rosargs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("a.yaml");
        let b = dir.join("b.yaml");
        std::fs::write(&a, FILE).unwrap();
        std::fs::write(&b, "/plant1/silo_a:\n  ros__parameters:\n    insert.vertex_angle_deg: 45.0\n    publish_rate_hz: 50\n")
            .unwrap();
        let cmd = format!(
            "--ros-args -r __node:=silo_a -r __ns:=/plant1 --params-file {} --params-file {} -p publish_rate_hz:=25 -p use_sim_time:=true",
            a.display(),
            b.display()
        );
        let (_, ros) = RosArgs::split(&args(&cmd)).unwrap();
        let mut config = Config::paper();
        let node = ros.apply(&mut config).unwrap();
        assert!(node.use_sim_time);
        assert_eq!(config.insert.vertex_angle_deg, 45.0, "later file wins");
        assert_eq!(config.insert.height_above_orifice_m, 0.08);
        assert_eq!(config.particles.diameters_m, vec![0.005, 0.006]);
        assert_eq!(config.publish_rate_hz, 25.0, "-p wins over files");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_values_are_refused_with_origin() {
        let (_, ros) = RosArgs::split(&args("--ros-args -p insert.vertex_angle_deg:=500")).unwrap();
        let e = ros.apply(&mut Config::paper()).unwrap_err();
        assert!(e.to_string().contains("insert.vertex_angle_deg"), "{e}");
        let (_, ros) = RosArgs::split(&args("--ros-args -p insert.enabled:=maybe")).unwrap();
        assert!(ros.apply(&mut Config::paper()).is_err());
        let (_, ros) = RosArgs::split(&args("--ros-args -p no.such_key:=1")).unwrap();
        assert!(matches!(
            ros.apply(&mut Config::paper()),
            Err(RosArgsError::Parameter {
                source: ConfigError::UnknownKey { .. },
                ..
            })
        ));
        // A wildcard section may carry other nodes' keys: ignored, not an error.
        assert!(parse_params_file(FILE, "p", "/silo_dem")
            .unwrap()
            .iter()
            .all(|o| !o.strict));
    }

    #[test]
    fn yaml_scalar_syntax() {
        let (_, ros) = RosArgs::split(&args(
            "--ros-args -p insert.enabled:=false -p silo.geometry:=cylindrical -p seed:=7 -p particles.diameters_m:=[0.005,0.007]",
        ))
        .unwrap();
        let mut config = Config::paper();
        ros.apply(&mut config).unwrap();
        assert!(!config.insert.enabled);
        assert_eq!(config.seed, 7);
        assert_eq!(config.particles.diameters_m, vec![0.005, 0.007]);
    }
}
