//! `silo-dem experiment PLAN.yaml --node /silo_dem`: the plan played against a running node.
//! Each step's keys are set through the node's `set_parameters` ([`ParamClient`]); the step
//! waits until `~/insert` reports the new target reached (`moving` false, current = target),
//! discards `settle_s` and measures `hold_s`, all in simulated time from the stamps of
//! `~/discharge_rate` (cumulative counts), `~/wall_pressure` and `~/insert`. The window's
//! numbers come from [`samples::step_from_samples`]; the low-speed-zone fraction is not
//! published by the node and is NaN (`null` in experiment.json).

use std::time::{Duration, Instant};

use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
    ServiceMapping, Subscription,
};
use serde::de::DeserializeOwned;
use thiserror::Error;

use crate::config::ParameterValue;
use crate::math::Real;
use crate::msg::{DischargeRate, InsertState, WallPressure};
use crate::ros::param_client::{ParamClient, ParamClientError};
use crate::simulate::{Progress, Row};

use super::plan::Plan;
use super::samples::{step_from_samples, CountSample, InsertReached};
use super::StepResult;

#[derive(Debug, Error)]
pub enum NodeExperimentError {
    #[error("cannot reach {node}: {message}")]
    Middleware { node: String, message: String },
    #[error(transparent)]
    Client(#[from] ParamClientError),
    /// The node refused a step's set: its reason.
    #[error("step {index}, {key}: the node refused the set: {reason}")]
    Refused {
        index: usize,
        key: String,
        reason: String,
    },
    #[error("step {index}: {what}")]
    Step { index: usize, what: String },
}

/// How to reach the node.
#[derive(Clone, Debug)]
pub struct NodeTarget {
    /// Fully qualified, e.g. `/silo_dem`.
    pub node: String,
    pub domain: u16,
    /// Longest wait for a service reply, or for the next message while a step runs.
    pub timeout: Duration,
    pub progress: bool,
}

/// The steps measured on the node, and its rate per output interval (the time series).
pub struct NodeExperiment {
    pub steps: Vec<StepResult>,
    pub interrupted: bool,
    pub rows: Vec<Row>,
    pub wall_seconds: Real,
}

fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 200 })
}

fn seconds(stamp: crate::msg::Time) -> Real {
    stamp.as_nanos() as Real * 1e-9
}

fn number(v: &ParameterValue) -> Option<f64> {
    match v {
        ParameterValue::Double(v) => Some(*v),
        ParameterValue::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Whether `m` shows the step's targets reached.
fn arrived(m: &InsertState, set: &[(String, ParameterValue)]) -> bool {
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    let matches = set.iter().all(|(key, value)| match (key.as_str(), value) {
        ("insert.vertex_angle_deg", v) => number(v)
            .is_some_and(|v| close(m.target_vertex_angle_deg, v) && close(m.vertex_angle_deg, v)),
        ("insert.height_above_orifice_m", v) => number(v).is_some_and(|v| {
            close(m.target_height_above_orifice_m, v) && close(m.height_above_orifice_m, v)
        }),
        ("insert.base_radius_m", v) => number(v).is_some_and(|v| close(m.base_radius_m, v)),
        ("insert.enabled", ParameterValue::Bool(b)) => m.enabled == *b,
        _ => true,
    });
    matches && !m.moving
}

struct Topics {
    rates: Subscription<DischargeRate>,
    pressures: Subscription<WallPressure>,
    inserts: Subscription<InsertState>,
}

fn drain<M: DeserializeOwned + 'static>(sub: &Subscription<M>) -> Vec<M> {
    let mut out = Vec::new();
    while let Ok(Some((m, _))) = sub.take() {
        out.push(m);
    }
    out
}

/// Plays `plan`'s steps on the node. The plan's `config`/`set` are not applied: the node
/// already runs its own configuration (the caller warns).
pub fn run_on_node(
    plan: &Plan,
    target: &NodeTarget,
) -> Result<NodeExperiment, NodeExperimentError> {
    let clock = Instant::now();
    let remote = target.node.trim_end_matches('/').to_string();
    let middleware = |e: &dyn std::fmt::Debug| NodeExperimentError::Middleware {
        node: remote.clone(),
        message: format!("{e:?}"),
    };
    let context = Context::with_options(ContextOptions::new().domain_id(target.domain))
        .map_err(|e| middleware(&e))?;
    let mut node = context
        .new_node(
            NodeName::new("/", &format!("silo_dem_experiment_{}", std::process::id()))
                .map_err(|e| middleware(&e))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| middleware(&e))?;
    let topic = |name: &str, ty: &str| {
        let full = Name::parse(&format!("{remote}/{name}")).map_err(|e| middleware(&e))?;
        node.create_topic(&full, MessageTypeName::new("silo_dem", ty), &qos())
            .map_err(|e| middleware(&e))
    };
    let (rate_topic, pressure_topic, insert_topic) = (
        topic("discharge_rate", "DischargeRate")?,
        topic("wall_pressure", "WallPressure")?,
        topic("insert", "InsertState")?,
    );
    let topics = Topics {
        rates: node
            .create_subscription(&rate_topic, None)
            .map_err(|e| middleware(&e))?,
        pressures: node
            .create_subscription(&pressure_topic, None)
            .map_err(|e| middleware(&e))?,
        inserts: node
            .create_subscription(&insert_topic, None)
            .map_err(|e| middleware(&e))?,
    };
    let client = ParamClient::new(&mut node, &remote, ServiceMapping::Enhanced, target.timeout)?;

    let mut progress = Progress::new(target.progress);
    let total: Real = plan.steps.iter().map(|s| s.settle_s + s.hold_s).sum();
    let count = plan.steps.len();
    let mut rows: Vec<Row> = Vec::new();
    let mut results = Vec::with_capacity(count);
    let mut measured = 0.0;
    let mut last_insert = InsertState::default();
    let mut last_pressure: Option<WallPressure> = None;
    for (index, step) in plan.steps.iter().enumerate() {
        if crate::interrupt::requested() {
            return Ok(finish(results, true, rows, clock));
        }
        for (key, value) in &step.set {
            match client.set_one(key, value.clone()) {
                Ok(()) => {}
                Err(ParamClientError::Refused { reason, .. }) => {
                    return Err(NodeExperimentError::Refused {
                        index,
                        key: key.clone(),
                        reason,
                    })
                }
                Err(e) => return Err(e.into()),
            }
        }
        log::info!("step {index}: set {:?} on {remote}", step.set);
        let mut t_set: Option<Real> = None;
        let mut t_arrived: Option<Real> = None;
        let mut counts: Vec<CountSample> = Vec::new();
        let (mut left, mut right, mut force) = (Vec::new(), Vec::new(), Vec::new());
        let mut heard = Instant::now();
        let t_start = |arrived: Real| arrived + step.settle_s;
        'step: loop {
            if crate::interrupt::requested() {
                return Ok(finish(results, true, rows, clock));
            }
            let inserts = drain(&topics.inserts);
            let pressures = drain(&topics.pressures);
            let rates = drain(&topics.rates);
            if inserts.is_empty() && rates.is_empty() {
                if heard.elapsed() > target.timeout {
                    return Err(NodeExperimentError::Step {
                        index,
                        what: format!(
                            "no message on {remote}/discharge_rate or {remote}/insert within {:?} (is the node discharging?)",
                            target.timeout
                        ),
                    });
                }
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            heard = Instant::now();
            for m in inserts {
                let t = seconds(m.header.stamp);
                t_set.get_or_insert(t);
                if t_arrived.is_none() && arrived(&m, &step.set) {
                    t_arrived = Some(t);
                    log::info!("step {index}: insert arrived at t = {t:.3} s");
                }
                if t_arrived.is_some_and(|a| t >= t_start(a) - 1e-9) {
                    force.push(m.force_n.z);
                }
                last_insert = m;
            }
            for m in pressures {
                if t_arrived.is_some_and(|a| seconds(m.header.stamp) >= t_start(a) - 1e-9) {
                    left.push(m.left_pressure_pa.clone());
                    right.push(m.right_pressure_pa.clone());
                }
                last_pressure = Some(m);
            }
            for m in rates {
                let t = seconds(m.header.stamp);
                let p = last_pressure.as_ref();
                rows.push(Row {
                    time_s: t,
                    discharged_particles: m.cumulative_particles,
                    discharged_mass_kg: m.cumulative_mass_kg,
                    particles_per_s: m.particles_per_s,
                    mass_kg_per_s: m.mass_kg_per_s,
                    particles_in_silo: m.particles_in_silo,
                    left_pressure_pa: p.map(|p| p.left_pressure_pa.clone()).unwrap_or_default(),
                    right_pressure_pa: p.map(|p| p.right_pressure_pa.clone()).unwrap_or_default(),
                    insert_force_z_n: last_insert.force_n.z,
                    insert_vertex_angle_deg: last_insert.vertex_angle_deg,
                    insert_height_m: last_insert.height_above_orifice_m,
                });
                let Some(a) = t_arrived else { continue };
                if t >= t_start(a) - 1e-9 {
                    counts.push(CountSample {
                        t_s: t,
                        cumulative_particles: m.cumulative_particles as Real,
                        cumulative_mass_kg: m.cumulative_mass_kg,
                    });
                }
                let done = measured + (t - a).max(0.0);
                let phase = if counts.is_empty() {
                    "settling"
                } else {
                    "measuring"
                };
                let detail = format!("step {}/{count} {phase}", index + 1);
                progress.update("experiment", done, Some(total), &detail);
                if counts
                    .first()
                    .is_some_and(|c| t - c.t_s >= step.hold_s - 1e-9)
                {
                    break 'step;
                }
            }
        }
        let reached = InsertReached {
            vertex_angle_deg: last_insert.vertex_angle_deg,
            height_above_orifice_m: last_insert.height_above_orifice_m,
            base_radius_m: last_insert.base_radius_m,
            enabled: last_insert.enabled,
        };
        let times = (t_set.unwrap_or(Real::NAN), t_arrived.unwrap_or(Real::NAN));
        let result = step_from_samples(
            index,
            &step.set,
            times,
            &counts,
            (&left, &right),
            &force,
            reached,
        )
        .ok_or_else(|| NodeExperimentError::Step {
            index,
            what: "fewer than two discharge_rate messages in the window".into(),
        })?;
        log::info!(
            "step {index}: {:.1} ± {:.1} particles/s over t = {:.3}..{:.3} s",
            result.discharge_rate_particles_per_s,
            result.discharge_rate_se_particles_per_s,
            result.t_start_s,
            result.t_end_s
        );
        results.push(result);
        measured += step.settle_s + step.hold_s;
    }
    progress.finish();
    Ok(finish(results, false, rows, clock))
}

fn finish(
    steps: Vec<StepResult>,
    interrupted: bool,
    rows: Vec<Row>,
    clock: Instant,
) -> NodeExperiment {
    NodeExperiment {
        steps,
        interrupted,
        rows,
        wall_seconds: clock.elapsed().as_secs_f64(),
    }
}
