//! The managed (lifecycle) side of the node's event loop: what each change_state transition
//! does (configure starts the solver's fill, activate lets it run, deactivate pauses it and
//! quiets the topics, cleanup stops it, shutdown asks the owner to end the process), and the
//! SimulateSteps goals. The state machine itself is [`crate::ros::lifecycle`].

use std::sync::atomic::Ordering;

use log::{debug, info, warn};
use ros2_client::RmwRequestId;

use super::node_core::{Core, StepCaller};
use crate::msg::{ChangeStateRequest, TransitionEvent};
use crate::ros::interfaces::SimResult;
use crate::ros::lifecycle::{self, Lifecycle, Outcome};
use crate::ros::managed_solver::SolverHost;
use crate::ros::sim_control::{RunState, SimControl};
use crate::snapshot::Command;

/// A managed node's lifecycle and the solver it starts and stops.
pub(super) struct Managed {
    pub(super) machine: Lifecycle,
    pub(super) host: Box<dyn SolverHost>,
    /// The change_state call whose transition is still doing its work (configure, cleanup).
    pub(super) pending: Option<RmwRequestId>,
}

/// What a change_state call asks of the event loop.
#[derive(Debug, Default)]
pub(super) struct ChangeOutcome {
    /// Answer now with this; `None`: answered when the transition's work ends.
    pub(super) reply: Option<bool>,
    /// Steps in progress that a deactivation aborted.
    pub(super) aborted: Option<StepCaller>,
}

impl Core {
    fn publish_transition(&self, mut event: TransitionEvent) {
        info!(
            "lifecycle: {} -> {} ({})",
            event.start_state.label, event.goal_state.label, event.transition.label
        );
        event.timestamp = self.stamp().as_nanos();
        if let Some(p) = &self.pubs.transition_event {
            if let Err(e) = p.publish(event) {
                warn!("~/transition_event: {e:?}");
            }
        }
    }

    /// Ends the transition in progress with `outcome` (error processing, which has no work
    /// here, succeeds at once).
    fn finish_transition(&mut self, outcome: Outcome) {
        let Some(m) = self.managed.as_mut() else {
            return;
        };
        let events: Vec<TransitionEvent> = m.machine.finish(outcome).into_iter().collect();
        let mut all = events;
        if m.machine.current() == lifecycle::state::ERRORPROCESSING {
            all.extend(m.machine.finish(Outcome::Success));
        }
        for e in all {
            self.publish_transition(e);
        }
    }

    /// A SimulateSteps goal: `Ok(start time)` when its steps were started. The standard's
    /// refusal when not paused is RESULT_OPERATION_FAILED.
    pub(super) fn start_simulate_steps(
        &mut self,
        n: u64,
        goal: ros2_client::action::GoalId,
    ) -> Result<f64, SimResult> {
        self.may_control()?;
        if self.sim.stepping() || self.sim.state != RunState::Paused {
            return Err(SimResult::err(
                SimResult::RESULT_OPERATION_FAILED,
                "SimulateSteps needs the simulation paused (SetSimulationState STATE_PAUSED or parameter paused:=true) and no steps in progress",
            ));
        }
        let start_s = self.sim.sim_time_s;
        if n == 0 {
            return Ok(start_s);
        }
        match self.sim.step(n, StepCaller::Action(goal)) {
            Ok(fx) => {
                debug!("SimulateSteps of {n} steps started");
                self.apply_effects(fx);
                Ok(start_s)
            }
            Err((result, _)) => Err(result),
        }
    }

    /// change_state.
    pub(super) fn change_state(
        &mut self,
        req: &ChangeStateRequest,
        caller: RmwRequestId,
    ) -> ChangeOutcome {
        use lifecycle::transition as t;
        let Some(m) = self.managed.as_mut() else {
            return ChangeOutcome::default();
        };
        let (id, event) = match m.machine.request(req.transition.id, &req.transition.label) {
            Ok(x) => x,
            Err(refused) => {
                info!("change_state refused: {}", refused.0);
                return ChangeOutcome {
                    reply: Some(false),
                    aborted: None,
                };
            }
        };
        self.publish_transition(event);
        let mut out = ChangeOutcome::default();
        let outcome = match id {
            t::CONFIGURE => {
                let mut config = self.store.config().clone();
                // The solver starts paused; activation lets it run.
                config.paused = true;
                let started = config
                    .validate()
                    .map_err(|e| e.to_string())
                    .and_then(|()| self.managed.as_mut().expect("managed").host.start(config));
                match started {
                    Ok(()) => {
                        // Answered when the fill is ready (the solver's first telemetry).
                        self.managed.as_mut().expect("managed").pending = Some(caller);
                        return out;
                    }
                    Err(e) => {
                        warn!("configure failed: {e}");
                        Outcome::Failure
                    }
                }
            }
            t::ACTIVATE => {
                let resume = self.sim.state == RunState::Playing;
                match self.room_for(1) {
                    Err(e) => {
                        warn!("activate failed: {e}");
                        Outcome::Failure
                    }
                    Ok(()) => {
                        if resume {
                            self.send(vec![Command::Pause(false)]);
                        }
                        Outcome::Success
                    }
                }
            }
            t::DEACTIVATE => match self.room_for(1) {
                Err(e) => {
                    warn!("deactivate failed: {e}");
                    Outcome::Failure
                }
                Ok(()) => {
                    out.aborted = self.sim.abort_step();
                    self.send(vec![Command::Pause(true)]);
                    Outcome::Success
                }
            },
            t::CLEANUP => {
                // The queue may be full: make room rather than fail (the solver is going).
                let _ = self.commands.force_send(Command::Stop);
                self.managed.as_mut().expect("managed").pending = Some(caller);
                return out;
            }
            // Shutdown: the owner of the node stops the solver and finishes the recordings.
            _ => {
                self.status.quit_requested.store(true, Ordering::Relaxed);
                Outcome::Success
            }
        };
        self.finish_transition(outcome);
        out.reply = Some(outcome == Outcome::Success);
        out
    }

    /// Configure or cleanup ended? Returns the change_state call to answer, with its success,
    /// and whether the solver went away (the caller drains what it left in the queues).
    pub(super) fn poll_transition(
        &mut self,
        telemetry_arrived: bool,
    ) -> Option<(RmwRequestId, bool, bool)> {
        use lifecycle::state as st;
        let m = self.managed.as_mut()?;
        m.pending?;
        let state = m.machine.current();
        let stopped = m.host.stopped();
        let (outcome, gone) = match state {
            st::CONFIGURING if telemetry_arrived => (Outcome::Success, false),
            st::CONFIGURING if stopped => (Outcome::Failure, true),
            st::CLEANINGUP if stopped => (Outcome::Success, true),
            _ => return None,
        };
        let caller = m.pending.take()?;
        if gone {
            let config = self.store.config();
            self.sim = SimControl::new(config.paused, config.time_step_s);
            self.last_clock_s = f64::NEG_INFINITY;
            self.last_telemetry_step = 0;
        }
        if outcome == Outcome::Failure {
            warn!("configure failed: the solver ended before its fill was ready");
        }
        self.finish_transition(outcome);
        Some((caller, outcome == Outcome::Success, gone))
    }
}
