//! The state the event loop changes ([`Core`]): parameter changes (apply, refuse, announce),
//! the co-simulation's effects on the solver, and the publications (telemetry, /clock,
//! /diagnostics, /parameter_events).

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use log::{debug, info, warn};
use ros2_client::RmwRequestId;

use super::entities::Publishers;
use super::managed::Managed;
use super::{CommandSender, NodeStatus, PublishTap, RosNodeOptions};
use crate::config::{Config, ParameterValue};
use crate::msg::{
    self, Clock, DischargeRate, Header, InsertState, ParameterEvent, Time, WallPressure,
};
use crate::ros::diagnostics::{self, Reading};
use crate::ros::interfaces::*;
use crate::ros::lifecycle::Lifecycle;
use crate::ros::managed_solver::SolverHost;
use crate::ros::params::{ParameterStore, Prepared};
use crate::ros::sim_control::{Effects, RunState, SimControl};
use crate::snapshot::{Command, Telemetry};

fn wall_now() -> Time {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    Time::from_nanos(ns)
}

/// Who asked for the steps in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum StepCaller {
    /// A StepSimulation call, answered at the end.
    Service(RmwRequestId),
    /// A SimulateSteps goal.
    Action(ros2_client::action::GoalId),
}

/// Everything the event loop changes; the servers live outside it because their request
/// streams borrow them for the whole loop.
pub(super) struct Core {
    pub(super) fqn: String,
    pub(super) store: ParameterStore,
    pub(super) sim: SimControl<StepCaller>,
    pub(super) managed: Option<Managed>,
    /// Newest time published on /clock (telemetry and step times arrive on two queues: never
    /// publish an older one after a newer); reset with the simulation.
    pub(super) last_clock_s: f64,
    /// `step` of the newest telemetry sample (steps since the last reset).
    pub(super) last_telemetry_step: u64,
    pub(super) pubs: Publishers,
    pub(super) commands: CommandSender,
    pub(super) status: Arc<NodeStatus>,
    pub(super) last_diagnostics: Instant,
    /// What the previous `/diagnostics` was computed from.
    pub(super) last_reading: Reading,
    pub(super) tap: Option<Box<dyn PublishTap>>,
    /// [`super::RosNodeOptions::config_check`].
    pub(super) config_check: Option<super::options::ConfigCheck>,
}

impl Core {
    pub(super) fn new(
        config: Config,
        o: &RosNodeOptions,
        pubs: Publishers,
        commands: CommandSender,
        status: Arc<NodeStatus>,
        tap: Option<Box<dyn PublishTap>>,
        solver_host: Option<Box<dyn SolverHost>>,
    ) -> Self {
        let sim = SimControl::new(config.paused, config.time_step_s);
        let core = Core {
            fqn: o.fully_qualified_name(),
            // Entities::create, which ran first, refused invalid overrides.
            store: ParameterStore::new(config, o.use_sim_time).with_qos_parameters(
                o.publisher_qos()
                    .map(|q| q.parameters())
                    .unwrap_or_default(),
            ),
            sim,
            managed: solver_host.map(|host| Managed {
                machine: Lifecycle::new(),
                host,
                pending: None,
            }),
            last_clock_s: f64::NEG_INFINITY,
            last_telemetry_step: 0,
            pubs,
            commands,
            status,
            last_diagnostics: Instant::now(),
            last_reading: Reading::default(),
            tap,
            config_check: o.config_check,
        };
        // rclcpp announces every declared parameter as new at start-up.
        let event = ParameterEvent {
            stamp: core.stamp(),
            node: core.fqn.clone(),
            new_parameters: core
                .store
                .all()
                .iter()
                .map(|(k, v)| msg::Parameter {
                    name: k.clone(),
                    value: v.into(),
                })
                .collect(),
            ..Default::default()
        };
        core.publish_parameter_event(event);
        core
    }

    /// Stamp of the node's own messages: simulation time under use_sim_time, else wall time.
    pub(super) fn stamp(&self) -> Time {
        if self.store.use_sim_time() {
            Time::from_secs_f64(self.sim.sim_time_s)
        } else {
            wall_now()
        }
    }

    pub(super) fn room_for(&self, n: usize) -> Result<(), String> {
        let cap = self.commands.capacity().unwrap_or(usize::MAX);
        if self.commands.is_closed() {
            Err("the solver has stopped".into())
        } else if cap.saturating_sub(self.commands.len()) < n {
            Err("solver command queue full; try again".into())
        } else {
            Ok(())
        }
    }

    /// Only called after `room_for`: the node is the only sender, so this cannot fail for
    /// lack of room.
    pub(super) fn send(&self, commands: Vec<Command>) {
        for c in commands {
            if let Err(e) = self.commands.try_send(c) {
                warn!("command to the solver lost: {e}");
            }
        }
    }

    pub(super) fn announce(&self, changes: &[(String, ParameterValue)]) {
        if changes.is_empty() {
            return;
        }
        let event = ParameterEvent::changed(self.stamp(), &self.fqn, changes);
        self.publish_parameter_event(event);
    }

    pub(super) fn publish_parameter_event(&self, event: ParameterEvent) {
        if let Some(tap) = &self.tap {
            tap.parameter_event(&event);
        }
        if let Err(e) = self.pubs.parameter_events.publish(event) {
            warn!("/parameter_events: {e:?}");
        }
    }

    /// Validates, sends to the solver, commits and announces one change set (all or nothing).
    pub(super) fn apply_parameters(&mut self, params: &[msg::Parameter]) -> SetParametersResult {
        match self.try_apply(params) {
            Ok(()) => SetParametersResult {
                successful: true,
                reason: String::new(),
            },
            Err(reason) => {
                info!("parameter change refused: {reason}");
                SetParametersResult {
                    successful: false,
                    reason,
                }
            }
        }
    }

    /// A set request refused as a whole: `n` results with the reason, logged once.
    pub(super) fn refuse_request(&self, n: usize, reason: String) -> Vec<SetParametersResult> {
        info!("parameter request refused: {reason}");
        vec![
            SetParametersResult {
                successful: false,
                reason,
            };
            n
        ]
    }

    pub(super) fn try_apply(&mut self, params: &[msg::Parameter]) -> Result<(), String> {
        let prepared: Prepared = self.store.prepare(params)?;
        if let Some(check) = self.config_check {
            check(prepared.config())?;
        }
        let mut solver = prepared.solver_changes();
        let paused = solver
            .iter()
            .rev()
            .find(|(k, _)| k == "paused")
            .map(|(_, v)| matches!(v, ParameterValue::Bool(true)));
        solver.retain(|(k, _)| k != "paused");
        if paused.is_some() {
            self.sim.check_paused_parameter()?;
        }
        let mut commands = Vec::new();
        if !solver.is_empty() {
            commands.push(Command::SetParameters(solver));
        }
        if let Some(p) = paused {
            // Outside the active state the solver stays paused; activation applies it.
            if self.active() {
                commands.push(Command::Pause(p));
            }
        }
        self.room_for(commands.len())?;
        self.send(commands);
        if let Some(p) = paused {
            self.sim.on_paused_parameter(p);
        }
        let changes = prepared.changes.clone();
        self.store.commit(prepared);
        self.announce(&changes);
        Ok(())
    }

    pub(super) fn apply_effects(&mut self, fx: Effects) {
        if fx.commands.contains(&Command::Reset) {
            self.last_clock_s = f64::NEG_INFINITY;
        }
        self.send(fx.commands);
        if let Some(p) = fx.paused_parameter {
            if let Some(change) = self
                .store
                .record_internal("paused", ParameterValue::Bool(p))
            {
                self.announce(&[change]);
            }
        }
    }

    /// Not a managed node, or an active one: the solver may step and the topics flow.
    pub(super) fn active(&self) -> bool {
        self.managed.as_ref().is_none_or(|m| m.machine.is_active())
    }

    /// Publishes /clock unless a newer time is already out.
    pub(super) fn publish_clock(&mut self, sim_time_s: f64) -> bool {
        if sim_time_s <= self.last_clock_s || !self.active() {
            return false;
        }
        self.last_clock_s = sim_time_s;
        if let Err(e) = self.pubs.clock.publish(Clock {
            clock: Time::from_secs_f64(sim_time_s),
        }) {
            warn!("publish failed: {e:?}");
        }
        true
    }

    /// Publishes the newest telemetry (only while active); returns the steps it completes.
    pub(super) fn on_telemetry(&mut self, t: &Telemetry) -> Option<StepCaller> {
        // Steps count from the last reset: fewer than before means the solver went back to
        // t = 0, and older samples it sent before the reset may have raised the clock guard
        // after the reset request cleared it.
        if t.step < self.last_telemetry_step {
            self.last_clock_s = f64::NEG_INFINITY;
        }
        self.last_telemetry_step = t.step;
        if !self.active() {
            return self.sim.on_telemetry(t.sim_time_s);
        }
        let results = [
            self.pubs
                .wall_pressure
                .publish(WallPressure::from(t))
                .err()
                .map(|e| format!("{e:?}")),
            self.pubs
                .discharge_rate
                .publish(DischargeRate::from(t))
                .err()
                .map(|e| format!("{e:?}")),
            self.pubs
                .insert
                .publish(InsertState::from(t))
                .err()
                .map(|e| format!("{e:?}")),
        ];
        for e in results.into_iter().flatten() {
            warn!("publish failed: {e}");
        }
        self.publish_clock(t.sim_time_s);
        if let Some(tap) = &self.tap {
            tap.telemetry(t);
        }
        self.status.published.fetch_add(1, Ordering::Relaxed);
        self.sim.on_telemetry(t.sim_time_s)
    }

    /// The solver's health since the previous call (once per wall second, on the ticker).
    pub(super) fn publish_diagnostics(&mut self) {
        let now = Reading {
            health: self.status.solver_health(),
            telemetry_dropped: self.status.dropped_telemetry(),
            recording: self.tap.as_ref().and_then(|t| t.recording()),
        };
        let window = diagnostics::Window {
            wall_s: self.last_diagnostics.elapsed().as_secs_f64(),
            time_step_s: self.store.config().time_step_s,
            preset: self.store.config().preset,
            target_real_time_factor: self.store.config().real_time_factor,
            // An inactive managed node does not step either.
            paused: !self.active() || (self.sim.state != RunState::Playing && !self.sim.stepping()),
        };
        self.last_diagnostics = Instant::now();
        let status = diagnostics::solver_status(
            &format!("{}: solver", self.fqn.trim_start_matches('/')),
            &self.fqn,
            &self.last_reading,
            &now,
            &window,
        );
        if status.level != DiagnosticStatus::OK {
            debug!("/diagnostics: {}", status.message);
        }
        self.last_reading = now;
        let header = Header {
            stamp: self.stamp(),
            frame_id: String::new(),
        };
        if let Err(e) = self.pubs.diagnostics.publish(DiagnosticArray {
            header,
            status: vec![status],
        }) {
            warn!("/diagnostics: {e:?}");
        }
    }

    pub(super) fn features(&self) -> SimulatorFeatures {
        use SimulatorFeatures as F;
        SimulatorFeatures {
            features: vec![
                F::SIMULATION_RESET,
                F::SIMULATION_STATE_GETTING,
                F::SIMULATION_STATE_SETTING,
                F::SIMULATION_STATE_PAUSE,
                F::STEP_SIMULATION_SINGLE,
                F::STEP_SIMULATION_MULTIPLE,
                F::STEP_SIMULATION_ACTION,
            ],
            spawn_formats: vec![],
            custom_info: format!(
                "silo-dem granular silo discharge (DEM). StepSimulation steps are solver time steps of {} s (parameter time_step_s); reset scopes SCOPE_DEFAULT/SCOPE_ALL only; state changes are refused while parameters are locked.",
                self.store.config().time_step_s
            ),
        }
    }

    /// State-changing simulation services obey the parameter lock (a monitored plant must not
    /// be driven from the graph), and need room in the command queue.
    pub(super) fn may_control(&self) -> Result<(), SimResult> {
        if let Some(m) = self.managed.as_ref().filter(|m| !m.machine.is_active()) {
            return Err(SimResult::err(
                SimResult::RESULT_INCORRECT_STATE,
                format!(
                    "the node is not active (lifecycle state {}): activate it first",
                    m.machine.current_state().label
                ),
            ));
        }
        if self.store.locked() {
            return Err(SimResult::err(
                SimResult::RESULT_OPERATION_FAILED,
                "refused: parameters are locked (--lock-parameters / lock_parameters: true)",
            ));
        }
        self.room_for(SimControl::<()>::MAX_COMMANDS)
            .map_err(|m| SimResult::err(SimResult::RESULT_OPERATION_FAILED, m))
    }
}
