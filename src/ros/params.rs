//! The parameter side of the node, without any middleware: the six `rcl_interfaces` services
//! as functions of the node's copy of the configuration, so they can be tested directly.
//!
//! Every configuration key is a parameter under its dotted name, plus `use_sim_time`. Keys with
//! `live == true` in the configuration table are settable; all others are read-only, and with
//! `lock_parameters` every one is. Values are checked by `Config::set_parameters` (type, range,
//! geometric feasibility); a refused change leaves everything as it was.

use crate::config::{Config, ParameterInfo, ParameterType, ParameterValue};
use crate::msg::{self, ParameterType as Wire};
use crate::ros::feasible_height::feasible_height_range;
use crate::ros::interfaces::{
    FloatingPointRange, IntegerRange, ListParametersResult, ParameterDescriptor,
};
use crate::ros::qos_overrides::QosParameter;
use crate::ros::ros_args::USE_SIM_TIME;
use std::collections::HashMap;

const HEIGHT_KEY: &str = "insert.height_above_orifice_m";

/// One accepted change set, not yet committed: the node first hands the solver its commands,
/// and commits only when that succeeded.
#[derive(Clone, Debug)]
pub struct Prepared {
    config: Config,
    use_sim_time: bool,
    /// Every accepted change, typed as stored (for `/parameter_events`).
    pub changes: Vec<(String, ParameterValue)>,
}

impl Prepared {
    /// The configuration with the changes applied.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The changes the solver applies (everything but the node-level `use_sim_time`).
    pub fn solver_changes(&self) -> Vec<(String, ParameterValue)> {
        self.changes
            .iter()
            .filter(|(k, _)| k != USE_SIM_TIME)
            .cloned()
            .collect()
    }
}

pub struct ParameterStore {
    config: Config,
    use_sim_time: bool,
    table: Vec<ParameterInfo>,
    /// The read-only `qos_overrides.*` parameters, after the configuration keys.
    qos: Vec<QosParameter>,
    /// Name → position in `table` (`Ok`) or in `qos` (`Err`): every lookup is O(1), so a
    /// request costs time linear in its size.
    index: HashMap<String, Result<usize, usize>>,
}

fn use_sim_time_info() -> ParameterInfo {
    ParameterInfo {
        key: USE_SIM_TIME.to_string(),
        parameter_type: ParameterType::Bool,
        description: "stamp the node's own messages (parameter events, rosout) from /clock; topic header stamps are always simulation time",
        range: None,
        choices: &[],
        live: true,
    }
}

pub fn wire_type(t: ParameterType) -> u8 {
    match t {
        ParameterType::Bool => Wire::PARAMETER_BOOL,
        ParameterType::Integer => Wire::PARAMETER_INTEGER,
        ParameterType::Double => Wire::PARAMETER_DOUBLE,
        ParameterType::String => Wire::PARAMETER_STRING,
        ParameterType::DoubleArray => Wire::PARAMETER_DOUBLE_ARRAY,
    }
}

fn wire_type_name(t: u8) -> &'static str {
    match t {
        Wire::PARAMETER_NOT_SET => "not set",
        Wire::PARAMETER_BOOL => "bool",
        Wire::PARAMETER_INTEGER => "integer",
        Wire::PARAMETER_DOUBLE => "double",
        Wire::PARAMETER_STRING => "string",
        Wire::PARAMETER_BYTE_ARRAY => "byte array",
        Wire::PARAMETER_BOOL_ARRAY => "bool array",
        Wire::PARAMETER_INTEGER_ARRAY => "integer array",
        Wire::PARAMETER_DOUBLE_ARRAY => "double array",
        Wire::PARAMETER_STRING_ARRAY => "string array",
        _ => "unknown type",
    }
}

/// A wire value as the configuration's type for `key`, or why not. An integer is accepted
/// where a double is expected (as `-p x:=1` is); everything else must match exactly, as in rclcpp.
pub fn from_wire(
    key: &str,
    expected: ParameterType,
    v: &msg::ParameterValue,
) -> Result<ParameterValue, String> {
    let value = match (expected, v.r#type) {
        (ParameterType::Bool, Wire::PARAMETER_BOOL) => ParameterValue::Bool(v.bool_value),
        (ParameterType::Integer, Wire::PARAMETER_INTEGER) => ParameterValue::Integer(v.integer_value),
        (ParameterType::Double, Wire::PARAMETER_DOUBLE) => ParameterValue::Double(v.double_value),
        (ParameterType::Double, Wire::PARAMETER_INTEGER) => ParameterValue::Double(v.integer_value as f64),
        (ParameterType::String, Wire::PARAMETER_STRING) => ParameterValue::String(v.string_value.clone()),
        (ParameterType::DoubleArray, Wire::PARAMETER_DOUBLE_ARRAY) => {
            ParameterValue::DoubleArray(v.double_array_value.clone())
        }
        (_, Wire::PARAMETER_NOT_SET) => {
            return Err(format!("parameter '{key}' cannot be undeclared: it is statically typed"))
        }
        (_, got) => {
            return Err(format!(
                "wrong parameter type: parameter '{key}' is of type {}, setting it to {} is not allowed",
                expected.name(),
                wire_type_name(got)
            ))
        }
    };
    Ok(value)
}

impl ParameterStore {
    pub fn new(config: Config, use_sim_time: bool) -> Self {
        let mut table = Config::parameter_table();
        table.push(use_sim_time_info());
        let mut store = ParameterStore {
            config,
            use_sim_time,
            table,
            qos: Vec::new(),
            index: HashMap::new(),
        };
        store.reindex();
        store
    }

    /// Declares the writers' QoS override parameters (read-only, as rclcpp's).
    pub fn with_qos_parameters(mut self, qos: Vec<QosParameter>) -> Self {
        self.qos = qos;
        self.reindex();
        self
    }

    fn reindex(&mut self) {
        let table = self
            .table
            .iter()
            .enumerate()
            .map(|(i, p)| (p.key.clone(), Ok(i)));
        let qos = self
            .qos
            .iter()
            .enumerate()
            .map(|(i, q)| (q.name.clone(), Err(i)));
        self.index = table.chain(qos).collect();
    }

    /// How many parameters are declared.
    pub fn declared(&self) -> usize {
        self.table.len() + self.qos.len()
    }

    /// The checks on a set request as a whole, before any entry is looked at: no more entries
    /// than declared parameters, no name twice. O(entries).
    pub fn check_request(&self, params: &[msg::Parameter]) -> Result<(), String> {
        if params.len() > self.declared() {
            return Err(format!(
                "request refused: {} entries, more than the {} declared parameters",
                params.len(),
                self.declared()
            ));
        }
        let mut seen: HashMap<&str, usize> = HashMap::with_capacity(params.len());
        for (i, p) in params.iter().enumerate() {
            if let Some(first) = seen.insert(p.name.as_str(), i) {
                return Err(format!(
                    "request refused: parameter '{}' is named twice (entries {first} and {i})",
                    p.name
                ));
            }
        }
        Ok(())
    }

    fn qos_parameter(&self, name: &str) -> Option<&QosParameter> {
        match self.index.get(name) {
            Some(Err(i)) => self.qos.get(*i),
            _ => None,
        }
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn use_sim_time(&self) -> bool {
        self.use_sim_time
    }

    pub fn locked(&self) -> bool {
        self.config.lock_parameters
    }

    fn info(&self, name: &str) -> Option<&ParameterInfo> {
        match self.index.get(name) {
            Some(Ok(i)) => self.table.get(*i),
            _ => None,
        }
    }

    /// Every parameter name, in table order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.table
            .iter()
            .map(|p| p.key.as_str())
            .chain(self.qos.iter().map(|q| q.name.as_str()))
    }

    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        if let Some(q) = self.qos_parameter(name) {
            Some(q.value.clone())
        } else if name == USE_SIM_TIME {
            Some(ParameterValue::Bool(self.use_sim_time))
        } else {
            self.config.get_parameter(name)
        }
    }

    /// Many values from one read of the configuration (`None` for an unknown name).
    fn get_values(&self, names: &[&str]) -> Vec<Option<ParameterValue>> {
        let config_keys: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| *n != USE_SIM_TIME && self.qos_parameter(n).is_none())
            .collect();
        let mut from_config = self.config.get_parameters(&config_keys).into_iter();
        names
            .iter()
            .map(|n| match self.qos_parameter(n) {
                Some(q) => Some(q.value.clone()),
                None if *n == USE_SIM_TIME => Some(ParameterValue::Bool(self.use_sim_time)),
                None => from_config.next().flatten(),
            })
            .collect()
    }

    /// All current values, for the start-up `/parameter_events` (`new_parameters`).
    pub fn all(&self) -> Vec<(String, ParameterValue)> {
        let names: Vec<&str> = self.names().collect();
        names
            .iter()
            .zip(self.get_values(&names))
            .filter_map(|(n, v)| v.map(|v| (n.to_string(), v)))
            .collect()
    }

    /// GetParameters: one value per name, NOT_SET for unknown names (index-aligned, as rclpy).
    pub fn get_many(&self, names: &[String]) -> Vec<msg::ParameterValue> {
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        self.get_values(&names)
            .into_iter()
            .map(|v| v.map(|v| msg::ParameterValue::from(&v)).unwrap_or_default())
            .collect()
    }

    /// GetParameterTypes: NOT_SET (0) for unknown names.
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        names
            .iter()
            .map(|n| match self.qos_parameter(n) {
                Some(q) => q.descriptor.r#type,
                None => self
                    .info(n)
                    .map_or(Wire::PARAMETER_NOT_SET, |i| wire_type(i.parameter_type)),
            })
            .collect()
    }

    /// ListParameters with rclcpp's semantics for prefixes and depth (0 = recursive).
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
        let mut result = ListParametersResult::default();
        for name in self.names() {
            let all = prefixes.is_empty() && within(name);
            let by_prefix = prefixes.iter().any(|p| {
                name == p
                    || (name.len() > p.len()
                        && name.starts_with(p.as_str())
                        && name[p.len()..].starts_with('.')
                        && within(&name[p.len()..]))
            });
            if all || by_prefix {
                result.names.push(name.to_string());
                if let Some((ns, _)) = name.rsplit_once('.') {
                    if !result.prefixes.iter().any(|p| p == ns) {
                        result.prefixes.push(ns.to_string());
                    }
                }
            }
        }
        result
    }

    /// DescribeParameters with real descriptors; an unknown name gets a descriptor of type
    /// NOT_SET (index-aligned).
    pub fn describe(&self, names: &[String]) -> Vec<ParameterDescriptor> {
        names
            .iter()
            .map(|n| match (self.qos_parameter(n), self.info(n)) {
                (Some(q), _) => q.descriptor.clone(),
                (None, Some(info)) => self.descriptor(info),
                (None, None) => ParameterDescriptor {
                    name: n.clone(),
                    description: "no such parameter".into(),
                    ..Default::default()
                },
            })
            .collect()
    }

    fn descriptor(&self, info: &ParameterInfo) -> ParameterDescriptor {
        let mut constraints: Vec<String> = Vec::new();
        let mut d = ParameterDescriptor {
            name: info.key.clone(),
            r#type: wire_type(info.parameter_type),
            description: info.description.to_string(),
            read_only: self.locked() || !info.live,
            dynamic_typing: false,
            ..Default::default()
        };
        match (info.parameter_type, info.range) {
            (ParameterType::Double, Some((from, to))) => {
                d.floating_point_range.push(FloatingPointRange {
                    from_value: from,
                    to_value: to,
                    step: 0.0,
                })
            }
            (ParameterType::Integer, Some((from, to))) => d.integer_range.push(IntegerRange {
                // Saturating casts: the table's open upper bound is f64::MAX.
                from_value: from as i64,
                to_value: to as i64,
                step: 0,
            }),
            // ROS descriptors carry ranges only for scalars.
            (ParameterType::DoubleArray, Some((from, to))) => {
                constraints.push(format!("each element in [{from}, {to}]"))
            }
            _ => {}
        }
        // The table's range is loose; a client sizing its moves wants the geometric one.
        if info.key == HEIGHT_KEY {
            if let (Some((from, to)), Some(r)) = (
                feasible_height_range(&self.config),
                d.floating_point_range.first_mut(),
            ) {
                (r.from_value, r.to_value) = (from, to);
                constraints
                    .push("range: the feasible heights at the current angle and radius".into());
            }
        }
        if !info.choices.is_empty() {
            constraints.push(format!("one of: {}", info.choices.join(", ")));
        }
        if info.key.starts_with("insert.") && info.live {
            constraints.push(
                "must leave the insert clear of the hopper walls and the outlet (checked on set); applied kinematically at bounded speed".into(),
            );
        }
        if info.parameter_type == ParameterType::Double && info.range.is_some() {
            constraints.push("an integer value is accepted and converted".into());
        }
        if self.locked() {
            constraints.push("parameters are locked (lock_parameters)".into());
        } else if !info.live {
            constraints.push("set at start-up only (--config, --set, -p, --params-file)".into());
        }
        d.additional_constraints = constraints.join("; ");
        d
    }

    /// Checks a change set against the current state; all or nothing.
    pub fn prepare(&self, params: &[msg::Parameter]) -> Result<Prepared, String> {
        let mut config_changes = Vec::new();
        let mut use_sim_time = self.use_sim_time;
        let mut changes = Vec::new();
        for p in params {
            if self.qos_parameter(&p.name).is_some() {
                return Err(format!(
                    "parameter '{}' is read-only: QoS overrides are fixed when the writers are made (-p or --params-file at start-up)",
                    p.name
                ));
            }
            let info = self
                .info(&p.name)
                .ok_or_else(|| format!("parameter '{}' is not declared", p.name))?;
            if self.locked() {
                return Err(format!(
                    "parameter '{}' is read-only: parameters are locked (--lock-parameters / lock_parameters: true)",
                    p.name
                ));
            }
            if !info.live {
                return Err(format!(
                    "parameter '{}' is read-only: it is fixed at start-up (--config, --set, -p or --params-file)",
                    p.name
                ));
            }
            let value = from_wire(&p.name, info.parameter_type, &p.value)?;
            if p.name == USE_SIM_TIME {
                use_sim_time = matches!(value, ParameterValue::Bool(true));
            } else {
                config_changes.push((p.name.clone(), value.clone()));
            }
            changes.push((p.name.clone(), value));
        }
        let mut config = self.config.clone();
        config
            .set_parameters(&config_changes)
            .map_err(|e| e.to_string())?;
        // Report what is stored (an integer given for a double is a double from now on).
        let keys: Vec<&str> = changes.iter().map(|(k, _)| k.as_str()).collect();
        let stored = config.get_parameters(&keys);
        let changes = changes
            .iter()
            .zip(stored)
            .map(|((k, v), stored)| {
                let stored = if k == USE_SIM_TIME {
                    v.clone()
                } else {
                    stored.unwrap_or_else(|| v.clone())
                };
                (k.clone(), stored)
            })
            .collect();
        Ok(Prepared {
            config,
            use_sim_time,
            changes,
        })
    }

    pub fn commit(&mut self, prepared: Prepared) {
        self.config = prepared.config;
        self.use_sim_time = prepared.use_sim_time;
    }

    /// Records a change that did not come from the parameter services (the `paused` state set
    /// through SetSimulationState), bypassing `live`/lock checks: returns the stored change.
    pub fn record_internal(
        &mut self,
        key: &str,
        value: ParameterValue,
    ) -> Option<(String, ParameterValue)> {
        if self.get(key).as_ref() == Some(&value) {
            return None;
        }
        self.config.set_parameter(key, &value).ok()?;
        Some((key.to_string(), value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str, v: ParameterValue) -> msg::Parameter {
        msg::Parameter {
            name: name.into(),
            value: (&v).into(),
        }
    }

    fn store() -> ParameterStore {
        ParameterStore::new(Config::paper(), false)
    }

    #[test]
    fn every_key_is_listed_with_use_sim_time() {
        let s = store();
        let all = s.list(&[], 0);
        assert_eq!(all.names.len(), Config::parameter_table().len() + 1);
        assert!(all.names.iter().any(|n| n == "use_sim_time"));
        assert!(all.prefixes.iter().any(|n| n == "insert"));
        // depth 1: only names without a dot.
        assert!(s.list(&[], 1).names.iter().all(|n| !n.contains('.')));
        // rclcpp counts the dot after the prefix: depth 2 = names directly under it.
        let ins = s.list(&["insert".into()], 2);
        assert!(ins.names.iter().all(|n| n.starts_with("insert.")) && !ins.names.is_empty());
        let contact = s.list(&["contact".into()], 2);
        assert!(
            contact.names.iter().all(|n| n.matches('.').count() == 1),
            "{:?}",
            contact.names
        );
    }

    #[test]
    fn descriptors_are_real() {
        let s = store();
        let d = &s.describe(&["insert.vertex_angle_deg".into()])[0];
        assert_eq!(d.r#type, Wire::PARAMETER_DOUBLE);
        assert!(!d.read_only);
        assert!(!d.description.is_empty());
        assert_eq!(d.floating_point_range[0].from_value, 10.0);
        assert_eq!(d.floating_point_range[0].to_value, 170.0);
        let d = &s.describe(&["particles.count".into()])[0];
        assert!(d.read_only);
        assert_eq!(d.integer_range[0].from_value, 1);
        let d = &s.describe(&["silo.geometry".into()])[0];
        assert!(d.additional_constraints.contains("planar, cylindrical"));
        let d = &s.describe(&[HEIGHT_KEY.into()])[0];
        let r = &d.floating_point_range[0];
        assert!(
            r.from_value > 0.01 && r.to_value < s.config().silo.height_m,
            "{r:?}"
        );
        let d = &s.describe(&["nope".into()])[0];
        assert_eq!(d.r#type, Wire::PARAMETER_NOT_SET);
    }

    #[test]
    fn set_checks_type_range_liveness_and_geometry() {
        let mut s = store();
        let ok = s
            .prepare(&[p("insert.vertex_angle_deg", ParameterValue::Double(90.0))])
            .unwrap();
        assert_eq!(ok.solver_changes().len(), 1);
        s.commit(ok);
        assert_eq!(s.config().insert.vertex_angle_deg, 90.0);
        let e = s
            .prepare(&[p("insert.vertex_angle_deg", ParameterValue::Double(500.0))])
            .unwrap_err();
        assert!(e.contains("out of range") && e.contains("170"), "{e}");
        let e = s
            .prepare(&[p(
                "insert.vertex_angle_deg",
                ParameterValue::String("x".into()),
            )])
            .unwrap_err();
        assert!(e.contains("wrong parameter type"), "{e}");
        let e = s
            .prepare(&[p("silo.width_m", ParameterValue::Double(0.5))])
            .unwrap_err();
        assert!(e.contains("read-only") && e.contains("start-up"), "{e}");
        let e = s
            .prepare(&[p(
                "insert.height_above_orifice_m",
                ParameterValue::Double(0.0),
            )])
            .unwrap_err();
        assert!(e.contains("infeasible"), "{e}");
        // Integer for a double is converted, and reported as stored.
        let ok = s
            .prepare(&[p("insert.vertex_angle_deg", ParameterValue::Integer(45))])
            .unwrap();
        assert_eq!(ok.changes[0].1, ParameterValue::Double(45.0));
    }

    #[test]
    fn prepare_is_all_or_nothing() {
        let s = store();
        let e = s
            .prepare(&[
                p("insert.vertex_angle_deg", ParameterValue::Double(30.0)),
                p("insert.base_radius_m", ParameterValue::Double(99.0)),
            ])
            .unwrap_err();
        assert!(e.contains("insert.base_radius_m"), "{e}");
        assert_eq!(s.config().insert.vertex_angle_deg, 60.0);
    }

    #[test]
    fn oversized_and_repeated_requests_are_refused_whole_and_fast() {
        let s = store();
        let many: Vec<_> = (0..10_000)
            .map(|i| p(&format!("no.such_{i}"), ParameterValue::Double(1.0)))
            .collect();
        let t = std::time::Instant::now();
        let e = s.check_request(&many).unwrap_err();
        assert!(
            e.contains("10000 entries") && e.contains(&format!("{} declared", s.declared())),
            "{e}"
        );
        let twice = [
            p("insert.vertex_angle_deg", ParameterValue::Double(30.0)),
            p("publish_rate_hz", ParameterValue::Double(30.0)),
            p("insert.vertex_angle_deg", ParameterValue::Double(40.0)),
        ];
        let e = s.check_request(&twice).unwrap_err();
        assert!(
            e.contains("'insert.vertex_angle_deg' is named twice (entries 0 and 2)"),
            "{e}"
        );
        // Every declared parameter once: accepted by the request check, and each entry
        // answered (most refused as read-only) without a full-configuration round trip each.
        let all: Vec<_> = s.all().into_iter().map(|(k, v)| p(&k, v)).collect();
        assert_eq!(all.len(), s.declared());
        s.check_request(&all).unwrap();
        for one in &all {
            let _ = s.prepare(std::slice::from_ref(one));
        }
        let names: Vec<String> = (0..10_000).map(|i| format!("k{i}")).collect();
        assert_eq!(s.get_many(&names).len(), 10_000);
        // Generous: the quadratic path took seconds for a thousand entries.
        assert!(t.elapsed().as_secs_f64() < 2.0, "{:?}", t.elapsed());
    }

    #[test]
    fn lock_makes_everything_read_only() {
        let mut config = Config::paper();
        config.lock_parameters = true;
        let s = ParameterStore::new(config, false);
        let e = s
            .prepare(&[p("publish_rate_hz", ParameterValue::Double(10.0))])
            .unwrap_err();
        assert!(e.contains("locked"), "{e}");
        assert!(s.describe(&["publish_rate_hz".into()])[0].read_only);
    }

    #[test]
    fn use_sim_time_is_node_level() {
        let mut s = store();
        let ok = s
            .prepare(&[p(USE_SIM_TIME, ParameterValue::Bool(true))])
            .unwrap();
        assert!(ok.solver_changes().is_empty());
        s.commit(ok);
        assert!(s.use_sim_time());
        assert_eq!(
            s.types(&[USE_SIM_TIME.into(), "x".into()]),
            vec![Wire::PARAMETER_BOOL, 0]
        );
    }

    #[test]
    fn qos_overrides_are_listed_read_only_parameters() {
        use crate::ros::qos_overrides::{OverridableTopic, PublisherQos, QosOverrides};
        let qos = QosOverrides::resolve(
            &[OverridableTopic {
                topic: "/silo_dem/wall_pressure".into(),
                default: PublisherQos::keep_last(10),
            }],
            &[],
        )
        .unwrap();
        let s = store().with_qos_parameters(qos.parameters());
        let name = "qos_overrides./silo_dem/wall_pressure.publisher.reliability";
        assert!(s.list(&[], 0).names.iter().any(|n| n == name));
        let under = s.list(
            &["qos_overrides./silo_dem/wall_pressure.publisher".into()],
            0,
        );
        assert_eq!(under.names.len(), 4, "{:?}", under.names);
        assert_eq!(
            s.get_many(&[name.into()])[0].string_value,
            "reliable".to_string()
        );
        assert_eq!(s.types(&[name.into()]), vec![Wire::PARAMETER_STRING]);
        let d = &s.describe(&[name.into()])[0];
        assert!(d.read_only && d.description.contains("reliability"));
        assert!(s.all().iter().any(|(k, _)| k == name));
        let e = s
            .prepare(&[p(name, ParameterValue::String("best_effort".into()))])
            .unwrap_err();
        assert!(e.contains("read-only") && e.contains(name), "{e}");
    }
}
