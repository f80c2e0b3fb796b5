//! The experiment plan (`PLAN.yaml`): start-up configuration, default settle and hold times,
//! and the steps, given as a list or as a grid. Everything is checked before the fill: every
//! step against the configuration as the steps before it changed it, so a step the running
//! silo would refuse is refused here, naming the step and the key.

use std::path::Path;

use serde::Deserialize;
use serde_yaml::{Mapping, Value as Yaml};

use crate::config::{Config, ParameterValue};
use crate::error::ConfigError;
use crate::math::Real;

use super::ExperimentError;

/// The live parameters a step may set: the insert's shape and presence.
pub const STEP_KEYS: [&str; 4] = [
    "insert.vertex_angle_deg",
    "insert.height_above_orifice_m",
    "insert.base_radius_m",
    "insert.enabled",
];

/// Batches of the hold whose rates give the standard error (batch means).
pub const BATCHES: usize = 8;

/// The plan file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    settle_s: Real,
    hold_s: Real,
    #[serde(default)]
    config: Option<String>,
    #[serde(default)]
    set: Mapping,
    #[serde(default)]
    steps: Option<Vec<StepFile>>,
    #[serde(default)]
    grid: Option<Mapping>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StepFile {
    set: Mapping,
    #[serde(default)]
    settle_s: Option<Real>,
    #[serde(default)]
    hold_s: Option<Real>,
}

/// One checked step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub set: Vec<(String, ParameterValue)>,
    pub settle_s: Real,
    pub hold_s: Real,
}

/// A checked plan: the start-up configuration (recirculating) and the steps in run order.
#[derive(Clone, Debug)]
pub struct Plan {
    pub config: Config,
    pub steps: Vec<Step>,
}

fn refused(what: impl Into<String>, reason: impl Into<String>) -> ExperimentError {
    ExperimentError::Plan {
        what: what.into(),
        reason: reason.into(),
    }
}

/// A YAML scalar as `--set` text (YAML syntax; JSON's is a subset).
fn value_text(value: &Yaml) -> Result<String, String> {
    match value {
        Yaml::Bool(_) | Yaml::Number(_) | Yaml::String(_) => serde_json::to_value(value)
            .map(|json| json.to_string())
            .map_err(|e| e.to_string()),
        other => Err(format!("expected a single value, got {other:?}")),
    }
}

fn key_text(key: &Yaml) -> String {
    match key {
        Yaml::String(s) => s.clone(),
        other => format!("{other:?}"),
    }
}

/// The key a configuration error is about, when it names one.
fn error_key(error: &ConfigError) -> Option<&str> {
    match error {
        ConfigError::UnknownKey { key }
        | ConfigError::WrongType { key, .. }
        | ConfigError::OutOfRange { key, .. }
        | ConfigError::Infeasible { key, .. }
        | ConfigError::ReadOnly { key, .. } => Some(key),
        _ => None,
    }
}

/// Serpentine (boustrophedon) order over a grid of `sizes`: consecutive points differ in one
/// index by one, so the insert never jumps across a whole axis. The first key varies slowest.
pub fn serpentine(sizes: &[usize]) -> Vec<Vec<usize>> {
    let Some((&outer, rest)) = sizes.split_first() else {
        return vec![Vec::new()];
    };
    let inner = serpentine(rest);
    let mut order = Vec::with_capacity(outer * inner.len());
    for i in 0..outer {
        let sweep: Box<dyn Iterator<Item = &Vec<usize>>> = if i % 2 == 0 {
            Box::new(inner.iter())
        } else {
            Box::new(inner.iter().rev())
        };
        for point in sweep {
            let mut full = vec![i];
            full.extend_from_slice(point);
            order.push(full);
        }
    }
    order
}

/// A step's `set` (or a grid point) as (key, text) pairs.
type RawSet = Vec<(String, Yaml)>;

fn grid_steps(grid: &Mapping) -> Result<Vec<RawSet>, ExperimentError> {
    let mut axes: Vec<(String, Vec<Yaml>)> = Vec::new();
    for (key, values) in grid {
        let key = key_text(key);
        let values = match values {
            Yaml::Sequence(v) if !v.is_empty() => v.clone(),
            _ => {
                return Err(refused(
                    format!("grid, {key}"),
                    "expected a non-empty list of values",
                ))
            }
        };
        axes.push((key, values));
    }
    if axes.is_empty() {
        return Err(refused("grid", "expected at least one key"));
    }
    let sizes: Vec<usize> = axes.iter().map(|a| a.1.len()).collect();
    Ok(serpentine(&sizes)
        .into_iter()
        .map(|point| {
            point
                .iter()
                .zip(&axes)
                .map(|(&i, (key, values))| (key.clone(), values[i].clone()))
                .collect()
        })
        .collect())
}

/// The shortest hold the rate needs: the rate window, and [`BATCHES`] output intervals.
pub fn minimum_hold_s(config: &Config) -> Real {
    config
        .discharge
        .rate_window_s
        .max(BATCHES as Real * config.measure.output_interval_s)
}

impl Plan {
    /// Reads and checks a plan file; `config:` is relative to the plan's directory.
    pub fn from_file(path: &Path) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            refused(
                format!("plan {}", path.display()),
                format!("cannot read it: {e}"),
            )
        })?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        Self::from_yaml_str(&text, base)
    }

    /// Parses and checks a plan; a relative `config:` path is taken from `base`.
    pub fn from_yaml_str(text: &str, base: &Path) -> Result<Self, ExperimentError> {
        let file: PlanFile =
            serde_yaml::from_str(text).map_err(|e| refused("plan", e.to_string()))?;
        let mut config = match &file.config {
            Some(path) => Config::from_yaml_file(&base.join(path))
                .map_err(|e| refused("plan config", e.to_string()))?,
            None => Config::paper(),
        };
        for (key, value) in &file.set {
            let key = key_text(key);
            let what = format!("plan set, {key}");
            let text = value_text(value).map_err(|e| refused(&what, e))?;
            config
                .apply_override(&format!("{key}={text}"))
                .map_err(|e| refused(&what, e.to_string()))?;
        }
        if !config.discharge.recirculate {
            if file.set.contains_key("discharge.recirculate") {
                return Err(refused(
                    "plan set, discharge.recirculate",
                    "an experiment runs on a steady, recirculating flow: allowed true",
                ));
            }
            config.discharge.recirculate = true;
        }
        config
            .validate()
            .map_err(|e| refused("plan set", e.to_string()))?;
        let defaults = (file.settle_s, file.hold_s);
        let raw: Vec<(RawSet, Option<Real>, Option<Real>)> = match (&file.steps, &file.grid) {
            (Some(_), Some(_)) => {
                return Err(refused("plan", "give either steps or grid, not both"))
            }
            (None, None) => return Err(refused("plan", "no steps: give steps or grid")),
            (Some(steps), None) => steps
                .iter()
                .map(|s| {
                    let set = s
                        .set
                        .iter()
                        .map(|(k, v)| (key_text(k), v.clone()))
                        .collect();
                    (set, s.settle_s, s.hold_s)
                })
                .collect(),
            (None, Some(grid)) => grid_steps(grid)?
                .into_iter()
                .map(|set| (set, None, None))
                .collect(),
        };
        if raw.is_empty() {
            return Err(refused("plan steps", "the list is empty"));
        }
        check_time("plan settle_s", defaults.0, 0.0, false)?;
        check_time("plan hold_s", defaults.1, minimum_hold_s(&config), true)?;
        let mut state = config.clone();
        let mut steps = Vec::with_capacity(raw.len());
        for (index, (set, settle, hold)) in raw.into_iter().enumerate() {
            let step = check_step(&mut state, index, &set, settle, hold, defaults)?;
            steps.push(step);
        }
        Ok(Plan { config, steps })
    }
}

/// A time in seconds: finite and ≥ `minimum` (> 0 when `positive`).
fn check_time(
    what: &str,
    value: Real,
    minimum: Real,
    positive: bool,
) -> Result<(), ExperimentError> {
    let ok = value.is_finite() && value >= minimum && (!positive || value > 0.0);
    if ok {
        return Ok(());
    }
    let range = if positive && minimum > 0.0 {
        format!(
            "allowed ≥ {minimum} s (the longer of discharge.rate_window_s and {BATCHES} batches of measure.output_interval_s)"
        )
    } else if positive {
        "allowed finite and > 0".to_string()
    } else {
        "allowed finite and ≥ 0".to_string()
    };
    Err(refused(what, format!("{value} s is out of range: {range}")))
}

/// Checks one step against `state` (the configuration after the steps before it) and applies it.
fn check_step(
    state: &mut Config,
    index: usize,
    set: &[(String, Yaml)],
    settle: Option<Real>,
    hold: Option<Real>,
    defaults: (Real, Real),
) -> Result<Step, ExperimentError> {
    if set.is_empty() {
        return Err(refused(format!("step {index}"), "set names no key"));
    }
    let mut changes = Vec::with_capacity(set.len());
    for (key, value) in set {
        let what = format!("step {index}, {key}");
        if !STEP_KEYS.contains(&key.as_str()) {
            let reason = match Config::parameter_info(key) {
                None => format!("unknown configuration key '{key}'"),
                Some(_) => format!("a step may set only {}", STEP_KEYS.join(", ")),
            };
            return Err(refused(what, reason));
        }
        let text = value_text(value).map_err(|e| refused(&what, e))?;
        let (info, value) = Config::parse_assignment(&format!("{key}={text}"))
            .map_err(|e| refused(&what, e.to_string()))?;
        if !info.live {
            return Err(refused(&what, "it cannot be changed while the silo runs"));
        }
        changes.push((info.key, value));
    }
    state.set_parameters(&changes).map_err(|e| {
        // A cross-key check names its keys as `a/b/c`: name the ones this step set.
        let named: Vec<&str> = changes
            .iter()
            .map(|c| c.0.as_str())
            .filter(|c| error_key(&e).is_some_and(|k| k.split('/').any(|k| k == *c)))
            .collect();
        let key = if named.is_empty() {
            changes
                .iter()
                .map(|c| c.0.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        } else {
            named.join(", ")
        };
        refused(format!("step {index}, {key}"), e.to_string())
    })?;
    let settle_s = settle.unwrap_or(defaults.0);
    let hold_s = hold.unwrap_or(defaults.1);
    check_time(&format!("step {index}, settle_s"), settle_s, 0.0, false)?;
    check_time(
        &format!("step {index}, hold_s"),
        hold_s,
        minimum_hold_s(state),
        true,
    )?;
    Ok(Step {
        set: changes,
        settle_s,
        hold_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan, ExperimentError> {
        Plan::from_yaml_str(text, Path::new("."))
    }

    fn refusal(text: &str) -> String {
        plan(text).unwrap_err().to_string()
    }

    #[test]
    fn the_shipped_example_plan_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_config/experiment_plan.yaml");
        let p = Plan::from_file(&path).unwrap();
        assert_eq!(p.steps.len(), 12);
    }

    #[test]
    fn serpentine_order_moves_one_index_at_a_time() {
        let order = serpentine(&[2, 3]);
        assert_eq!(
            order,
            [[0, 0], [0, 1], [0, 2], [1, 2], [1, 1], [1, 0]].map(|p| p.to_vec())
        );
        let order = serpentine(&[2, 2, 3]);
        assert_eq!(order.len(), 12);
        for pair in order.windows(2) {
            let moved: usize = (0..3).map(|k| pair[0][k].abs_diff(pair[1][k])).sum();
            assert_eq!(moved, 1, "{pair:?}");
        }
    }

    #[test]
    fn a_grid_expands_to_serpentine_steps_with_the_default_times() {
        let p = plan(
            "settle_s: 0.5\nhold_s: 2.0\ngrid:\n  insert.vertex_angle_deg: [30, 60]\n  insert.height_above_orifice_m: [0.04, 0.06, 0.08]\n",
        )
        .unwrap();
        let points: Vec<(f64, f64)> = p
            .steps
            .iter()
            .map(|s| {
                let get = |k: &str| match s.set.iter().find(|c| c.0 == k).unwrap().1 {
                    ParameterValue::Double(v) => v,
                    ref other => panic!("{other:?}"),
                };
                (
                    get("insert.vertex_angle_deg"),
                    get("insert.height_above_orifice_m"),
                )
            })
            .collect();
        assert_eq!(
            points,
            [
                (30.0, 0.04),
                (30.0, 0.06),
                (30.0, 0.08),
                (60.0, 0.08),
                (60.0, 0.06),
                (60.0, 0.04)
            ]
        );
        assert!(p.steps.iter().all(|s| s.settle_s == 0.5 && s.hold_s == 2.0));
        assert!(
            p.config.discharge.recirculate,
            "recirculation is switched on"
        );
    }

    #[test]
    fn steps_take_their_own_times_and_the_start_up_set() {
        let p = plan(
            "settle_s: 0.5\nhold_s: 2.0\nset: {particles.count: 1500}\nsteps:\n  - set: {insert.height_above_orifice_m: 0.04}\n  - set: {insert.enabled: false}\n    settle_s: 0.1\n    hold_s: 1.0\n",
        )
        .unwrap();
        assert_eq!(p.config.particles.count, 1500);
        assert_eq!(p.steps.len(), 2);
        assert_eq!((p.steps[0].settle_s, p.steps[0].hold_s), (0.5, 2.0));
        assert_eq!((p.steps[1].settle_s, p.steps[1].hold_s), (0.1, 1.0));
        assert_eq!(
            p.steps[1].set,
            [("insert.enabled".to_string(), ParameterValue::Bool(false))]
        );
    }

    #[test]
    fn every_refusal_names_the_step_and_the_key() {
        let head = "settle_s: 0.5\nhold_s: 2.0\n";
        for (body, what, why) in [
            ("steps:\n  - set: {insert.vertex_angle_deg: 60}\n  - set: {insert.vertex_angle_deg: 500}\n",
             "step 1, insert.vertex_angle_deg", "out of range"),
            ("steps:\n  - set: {particles.count: 10}\n", "step 0, particles.count", "a step may set only"),
            ("steps:\n  - set: {no.such_key: 1}\n", "step 0, no.such_key", "unknown configuration key"),
            ("steps:\n  - set: {insert.enabled: maybe}\n", "step 0, insert.enabled", "must be a bool"),
            // Feasible alone, infeasible after the step before widened the insert.
            ("steps:\n  - set: {insert.base_radius_m: 0.09}\n  - set: {insert.height_above_orifice_m: 0.02}\n",
             "step 1, insert.height_above_orifice_m", "infeasible"),
            ("steps:\n  - set: {insert.vertex_angle_deg: 60}\n    hold_s: 0.1\n", "step 0, hold_s", "allowed ≥ 0.5 s"),
            ("steps:\n  - set: {insert.vertex_angle_deg: 60}\n    settle_s: -1\n", "step 0, settle_s", "allowed finite and ≥ 0"),
            ("grid:\n  insert.vertex_angle_deg: [60, 90]\n  insert.height_above_orifice_m: [0.06, 60]\n",
             "step 1, insert.height_above_orifice_m", "out of range"),
            ("grid:\n  insert.vertex_angle_deg: []\n", "grid, insert.vertex_angle_deg", "non-empty list"),
        ] {
            let e = refusal(&format!("{head}{body}"));
            assert!(e.contains(what) && e.contains(why), "{body}: {e}");
        }
    }

    #[test]
    fn bad_plans_are_refused_before_anything_runs() {
        for (text, why) in [
            ("settle_s: 0.5\nhold_s: 2.0\nbogus: 1\nsteps: []\n", "unknown field `bogus`"),
            ("settle_s: 0.5\nhold_s: 2.0\nsteps:\n  - set: {insert.vertex_angle_deg: 60}\n    hold: 2\n", "unknown field `hold`"),
            ("settle_s: 0.5\nhold_s: 2.0\n", "no steps"),
            ("settle_s: 0.5\nhold_s: 2.0\nsteps: []\n", "the list is empty"),
            ("settle_s: 0.5\nhold_s: 0.2\nsteps:\n  - set: {insert.enabled: true}\n", "plan hold_s: 0.2 s is out of range"),
            ("settle_s: 0.5\nhold_s: 2.0\nset: {discharge.recirculate: false}\nsteps:\n  - set: {insert.enabled: true}\n", "plan set, discharge.recirculate"),
            ("settle_s: 0.5\nhold_s: 2.0\nset: {particles.count: -5}\nsteps:\n  - set: {insert.enabled: true}\n", "plan set, particles.count"),
            ("settle_s: 0.5\nhold_s: 2.0\nconfig: no/such/file.yaml\nsteps:\n  - set: {insert.enabled: true}\n", "plan config"),
        ] {
            let e = refusal(text);
            assert!(e.contains(why), "{text}: {e}");
        }
    }
}
