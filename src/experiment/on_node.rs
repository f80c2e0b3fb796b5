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

use super::plan::{Plan, Step};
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

/// The node's topics and parameter client, with the participant and node that hold them
/// (dropped in this order, as the locals they were).
struct Link {
    client: ParamClient,
    topics: Topics,
    _node: ros2_client::Node,
    _context: Context,
}

/// Joins `target`'s domain and opens the node's three topics and its parameter services.
fn connect(target: &NodeTarget, remote: &str) -> Result<Link, NodeExperimentError> {
    let middleware = |e: &dyn std::fmt::Debug| NodeExperimentError::Middleware {
        node: remote.to_string(),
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
    let client = ParamClient::new(&mut node, remote, ServiceMapping::Enhanced, target.timeout)?;
    Ok(Link {
        client,
        topics,
        _node: node,
        _context: context,
    })
}

/// Sets step `index`'s keys one by one; a refusal names the key and the node's reason.
fn apply_set(client: &ParamClient, index: usize, step: &Step) -> Result<(), NodeExperimentError> {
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
    Ok(())
}

/// What the topics said last, carried from step to step, and the time series.
#[derive(Default)]
struct Latest {
    rows: Vec<Row>,
    insert: InsertState,
    pressure: Option<WallPressure>,
}

/// Where the plan is, for the progress line.
struct PlanProgress {
    progress: Progress,
    total: Real,
    count: usize,
    /// Settle and hold time of the steps before this one.
    measured: Real,
}

/// What one step hears, from its set to the end of its window.
struct StepSamples<'a> {
    index: usize,
    step: &'a Step,
    t_set: Option<Real>,
    t_arrived: Option<Real>,
    counts: Vec<CountSample>,
    left: Vec<Vec<Real>>,
    right: Vec<Vec<Real>>,
    force: Vec<Real>,
}

impl<'a> StepSamples<'a> {
    fn new(index: usize, step: &'a Step) -> Self {
        Self {
            index,
            step,
            t_set: None,
            t_arrived: None,
            counts: Vec::new(),
            left: Vec::new(),
            right: Vec::new(),
            force: Vec::new(),
        }
    }

    /// Whether `t` is inside the window (the insert arrived and `settle_s` has passed).
    fn in_window(&self, t: Real) -> bool {
        self.t_arrived
            .is_some_and(|a| t >= a + self.step.settle_s - 1e-9)
    }

    fn on_insert(&mut self, m: &InsertState) {
        let t = seconds(m.header.stamp);
        self.t_set.get_or_insert(t);
        if self.t_arrived.is_none() && arrived(m, &self.step.set) {
            self.t_arrived = Some(t);
            log::info!("step {}: insert arrived at t = {t:.3} s", self.index);
        }
        if self.in_window(t) {
            self.force.push(m.force_n.z);
        }
    }

    fn on_pressure(&mut self, m: &WallPressure) {
        if self.in_window(seconds(m.header.stamp)) {
            self.left.push(m.left_pressure_pa.clone());
            self.right.push(m.right_pressure_pa.clone());
        }
    }

    /// A count sample once in the window, and the progress line; whether the window is full.
    fn on_rate(&mut self, m: &DischargeRate, plan: &mut PlanProgress) -> bool {
        let t = seconds(m.header.stamp);
        let Some(a) = self.t_arrived else {
            return false;
        };
        if self.in_window(t) {
            self.counts.push(CountSample {
                t_s: t,
                cumulative_particles: m.cumulative_particles as Real,
                cumulative_mass_kg: m.cumulative_mass_kg,
            });
        }
        let done = plan.measured + (t - a).max(0.0);
        let phase = if self.counts.is_empty() {
            "settling"
        } else {
            "measuring"
        };
        let detail = format!("step {}/{} {phase}", self.index + 1, plan.count);
        plan.progress
            .update("experiment", done, Some(plan.total), &detail);
        self.counts
            .first()
            .is_some_and(|c| t - c.t_s >= self.step.hold_s - 1e-9)
    }

    /// The step's record from what it heard, the insert as last reported.
    fn result(&self, insert: &InsertState) -> Result<StepResult, NodeExperimentError> {
        let reached = InsertReached {
            vertex_angle_deg: insert.vertex_angle_deg,
            height_above_orifice_m: insert.height_above_orifice_m,
            base_radius_m: insert.base_radius_m,
            enabled: insert.enabled,
        };
        let times = (
            self.t_set.unwrap_or(Real::NAN),
            self.t_arrived.unwrap_or(Real::NAN),
        );
        step_from_samples(
            self.index,
            &self.step.set,
            times,
            &self.counts,
            (&self.left, &self.right),
            &self.force,
            reached,
        )
        .ok_or_else(|| NodeExperimentError::Step {
            index: self.index,
            what: "fewer than two discharge_rate messages in the window".into(),
        })
    }
}

/// A row of the time series from a `~/discharge_rate` message and the latest pressure and
/// insert state.
fn row(m: &DischargeRate, latest: &Latest) -> Row {
    let p = latest.pressure.as_ref();
    Row {
        time_s: seconds(m.header.stamp),
        discharged_particles: m.cumulative_particles,
        discharged_mass_kg: m.cumulative_mass_kg,
        particles_per_s: m.particles_per_s,
        mass_kg_per_s: m.mass_kg_per_s,
        particles_in_silo: m.particles_in_silo,
        left_pressure_pa: p.map(|p| p.left_pressure_pa.clone()).unwrap_or_default(),
        right_pressure_pa: p.map(|p| p.right_pressure_pa.clone()).unwrap_or_default(),
        insert_force_z_n: latest.insert.force_n.z,
        insert_vertex_angle_deg: latest.insert.vertex_angle_deg,
        insert_height_m: latest.insert.height_above_orifice_m,
    }
}

/// Listens to the topics until step `samples` has its window full (true) or a stop is
/// requested (false); a silence longer than the timeout is an error.
fn listen(
    link: &Link,
    target: &NodeTarget,
    remote: &str,
    samples: &mut StepSamples<'_>,
    latest: &mut Latest,
    plan: &mut PlanProgress,
) -> Result<bool, NodeExperimentError> {
    let mut heard = Instant::now();
    loop {
        if crate::interrupt::requested() {
            return Ok(false);
        }
        let inserts = drain(&link.topics.inserts);
        let pressures = drain(&link.topics.pressures);
        let rates = drain(&link.topics.rates);
        if inserts.is_empty() && rates.is_empty() {
            if heard.elapsed() > target.timeout {
                return Err(NodeExperimentError::Step {
                    index: samples.index,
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
            samples.on_insert(&m);
            latest.insert = m;
        }
        for m in pressures {
            samples.on_pressure(&m);
            latest.pressure = Some(m);
        }
        for m in rates {
            latest.rows.push(row(&m, latest));
            if samples.on_rate(&m, plan) {
                return Ok(true);
            }
        }
    }
}

/// Plays `plan`'s steps on the node. The plan's `config`/`set` are not applied: the node
/// already runs its own configuration (the caller warns).
pub fn run_on_node(
    plan: &Plan,
    target: &NodeTarget,
) -> Result<NodeExperiment, NodeExperimentError> {
    let clock = Instant::now();
    let remote = target.node.trim_end_matches('/').to_string();
    let link = connect(target, &remote)?;
    let mut progress = PlanProgress {
        progress: Progress::new(target.progress),
        total: plan.steps.iter().map(|s| s.settle_s + s.hold_s).sum(),
        count: plan.steps.len(),
        measured: 0.0,
    };
    let mut latest = Latest::default();
    let mut results = Vec::with_capacity(plan.steps.len());
    for (index, step) in plan.steps.iter().enumerate() {
        if crate::interrupt::requested() {
            return Ok(finish(results, true, latest.rows, clock));
        }
        apply_set(&link.client, index, step)?;
        log::info!("step {index}: set {:?} on {remote}", step.set);
        let mut samples = StepSamples::new(index, step);
        let full = listen(
            &link,
            target,
            &remote,
            &mut samples,
            &mut latest,
            &mut progress,
        )?;
        if !full {
            return Ok(finish(results, true, latest.rows, clock));
        }
        let result = samples.result(&latest.insert)?;
        result.log_measured();
        results.push(result);
        progress.measured += step.settle_s + step.hold_s;
    }
    progress.progress.finish();
    Ok(finish(results, false, latest.rows, clock))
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
