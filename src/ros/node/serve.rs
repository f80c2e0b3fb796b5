//! The event loop: one `select!` over the solver's queues, the tickers and every service's
//! requests, each event handed to a handler of its own.

use std::sync::atomic::Ordering;
use std::time::Duration;

use futures::{pin_mut, select, FutureExt, StreamExt};
use log::{debug, info, warn};
use ros2_client::rosout::RosoutRaw;
use ros2_client::{Node, ReadResult, RmwRequestId, Server};

use super::entities::Servers;
use super::node_core::{Core, StepCaller};
use super::TelemetryReceiver;
use crate::msg::{
    ChangeStateRequest, ChangeStateResponse, GetAvailableStatesResponse,
    GetAvailableTransitionsResponse, GetStateResponse,
};
use crate::ros::interfaces::*;
use crate::ros::lifecycle::Lifecycle;
use crate::ros::simulate_steps::SimulateSteps;
use crate::snapshot::Telemetry;

/// What a request stream yields: the request and its id, or why it could not be read.
type Request<Req> = ReadResult<(RmwRequestId, Req)>;

fn reply_change_state(s: &Servers, id: RmwRequestId, success: bool) {
    if let Some(l) = &s.lifecycle {
        reply(
            &l.change_state,
            "change_state",
            id,
            ChangeStateResponse { success },
        );
    }
}

fn reply<Req: ros2_client::Message + Clone + 'static, Resp: ros2_client::Message + 'static>(
    server: &Server<Req, Resp>,
    what: &str,
    id: RmwRequestId,
    resp: Resp,
) {
    if let Err(e) = server.send_response(id, resp) {
        warn!("{what}: cannot send the response: {e:?}");
    }
}

/// The request, or `None` with the reason logged.
fn request<Req>(what: &str, r: Request<Req>) -> Option<(RmwRequestId, Req)> {
    r.map_err(|e| warn!("{what}: bad request: {e:?}")).ok()
}

/// Answers a request with `respond`'s response.
fn answer<Req: ros2_client::Message + Clone + 'static, Resp: ros2_client::Message + 'static>(
    server: &Server<Req, Resp>,
    what: &str,
    r: Request<Req>,
    respond: impl FnOnce(Req) -> Resp,
) {
    if let Some((id, req)) = request(what, r) {
        reply(server, what, id, respond(req));
    }
}

pub(super) async fn run(
    mut core: Core,
    servers: Servers,
    mut steps: SimulateSteps,
    node: Node,
    telemetry: TelemetryReceiver,
    stop: async_channel::Receiver<()>,
) {
    serve(&mut core, &servers, &mut steps, &node, &telemetry, &stop).await;
    info!("ROS 2 node {} stopped", core.fqn);
    // Servers and publishers go before the node whose participant they belong to.
    drop(steps);
    drop(servers);
    drop(core);
    drop(node);
}

/// A request stream of an optional server; ends at once when there is none.
fn optional<S: futures::Stream>(
    stream: Option<S>,
) -> impl futures::stream::FusedStream<Item = S::Item> {
    futures::stream::iter(stream).flatten().fuse()
}

/// One step of a StepSimulation / SimulateSteps: /clock (and the recorder), and feedback.
fn on_step_time(core: &mut Core, steps: &mut SimulateSteps, t: f64) {
    if core.publish_clock(t) {
        if let Some(tap) = &core.tap {
            tap.step_clock(t);
        }
    }
    steps.on_time(t, core.sim.time_step_s);
}

/// Answers a StepSimulation call or ends a SimulateSteps goal.
fn end_steps(s: &Servers, steps: &mut SimulateSteps, caller: StepCaller, result: SimResult) {
    match caller {
        StepCaller::Service(id) => reply(
            &s.step,
            "step_simulation",
            id,
            StepSimulationResponse { result },
        ),
        StepCaller::Action(goal) => {
            let status = if result.result == SimResult::RESULT_OK {
                ros2_client::action::GoalStatusEnum::Succeeded
            } else {
                ros2_client::action::GoalStatusEnum::Aborted
            };
            steps.finish(goal, status, result);
        }
    }
}

// ---------------------------------------------------------------- solver and tickers

/// A telemetry sample: the newest of those queued, after the step times queued before it.
fn on_telemetry_sample(
    core: &mut Core,
    s: &Servers,
    steps: &mut SimulateSteps,
    telemetry: &TelemetryReceiver,
    t: Telemetry,
) {
    let mut t = t;
    // Publish only the newest of what has queued up.
    while let Ok(newer) = telemetry.rx.try_recv() {
        core.status.skipped.fetch_add(1, Ordering::Relaxed);
        t = newer;
    }
    // The solver queued the step times before this sample: publish them first, or the newer
    // clock of the sample would hide them.
    while let Ok(st) = telemetry.step_times.try_recv() {
        on_step_time(core, steps, st);
    }
    steps.on_time(t.sim_time_s, core.sim.time_step_s);
    if let Some(caller) = core.on_telemetry(&t) {
        end_steps(s, steps, caller, SimResult::ok());
    }
    if let Some((id, success, _)) = core.poll_transition(true) {
        reply_change_state(s, id, success);
    }
}

/// The 10 ms tick: SimulateSteps goals, and a lifecycle transition waiting for the solver.
fn on_tick(core: &mut Core, s: &Servers, steps: &mut SimulateSteps, telemetry: &TelemetryReceiver) {
    steps.poll(|n, goal| core.start_simulate_steps(n, goal));
    if let Some((id, success, gone)) = core.poll_transition(false) {
        if gone {
            // What the ended solver left queued is not the next one's.
            while telemetry.rx.try_recv().is_ok() {}
            while telemetry.step_times.try_recv().is_ok() {}
        }
        reply_change_state(s, id, success);
    }
}

// ---------------------------------------------------------------- lifecycle services

fn on_change_state(
    core: &mut Core,
    s: &Servers,
    steps: &mut SimulateSteps,
    r: Request<ChangeStateRequest>,
) {
    let Some((id, req)) = request("change_state", r) else {
        return;
    };
    let out = core.change_state(&req, id);
    if let Some(caller) = out.aborted {
        end_steps(
            s,
            steps,
            caller,
            SimResult::err(
                SimResult::RESULT_OPERATION_FAILED,
                "aborted by the lifecycle deactivation",
            ),
        );
    }
    if let Some(success) = out.reply {
        reply_change_state(s, id, success);
    }
}

fn on_get_lifecycle_state(core: &Core, s: &Servers, r: Request<EmptyRequest>) {
    let Some((id, _)) = request("get_state", r) else {
        return;
    };
    if let (Some(l), Some(m)) = (&s.lifecycle, &core.managed) {
        reply(
            &l.get_state,
            "get_state",
            id,
            GetStateResponse {
                current_state: m.machine.current_state(),
            },
        );
    }
}

fn on_get_available_states(s: &Servers, r: Request<EmptyRequest>) {
    let Some((id, _)) = request("get_available_states", r) else {
        return;
    };
    if let Some(l) = &s.lifecycle {
        reply(
            &l.get_available_states,
            "get_available_states",
            id,
            GetAvailableStatesResponse {
                available_states: Lifecycle::available_states(),
            },
        );
    }
}

fn on_get_available_transitions(core: &Core, s: &Servers, r: Request<EmptyRequest>) {
    let Some((id, _)) = request("get_available_transitions", r) else {
        return;
    };
    if let (Some(l), Some(m)) = (&s.lifecycle, &core.managed) {
        reply(
            &l.get_available_transitions,
            "get_available_transitions",
            id,
            GetAvailableTransitionsResponse {
                available_transitions: m.machine.available_transitions(),
            },
        );
    }
}

fn on_get_transition_graph(s: &Servers, r: Request<EmptyRequest>) {
    let Some((id, _)) = request("get_transition_graph", r) else {
        return;
    };
    if let Some(l) = &s.lifecycle {
        reply(
            &l.get_transition_graph,
            "get_transition_graph",
            id,
            GetAvailableTransitionsResponse {
                available_transitions: Lifecycle::transition_graph(),
            },
        );
    }
}

// ---------------------------------------------------------------- parameter services

fn on_list_parameters(core: &Core, s: &Servers, r: Request<ListParametersRequest>) {
    answer(&s.list, "list_parameters", r, |req| {
        ListParametersResponse {
            result: core.store.list(&req.prefixes, req.depth),
        }
    });
}

fn on_get_parameters(core: &Core, s: &Servers, r: Request<GetParametersRequest>) {
    answer(&s.get, "get_parameters", r, |req| GetParametersResponse {
        values: core.store.get_many(&req.names),
    });
}

fn on_get_parameter_types(core: &Core, s: &Servers, r: Request<GetParameterTypesRequest>) {
    answer(&s.get_types, "get_parameter_types", r, |req| {
        GetParameterTypesResponse {
            types: core.store.types(&req.names),
        }
    });
}

fn on_describe_parameters(core: &Core, s: &Servers, r: Request<DescribeParametersRequest>) {
    answer(&s.describe, "describe_parameters", r, |req| {
        DescribeParametersResponse {
            descriptors: core.store.describe(&req.names),
        }
    });
}

fn on_set_parameters(core: &mut Core, s: &Servers, r: Request<SetParametersRequest>) {
    answer(&s.set, "set_parameters", r, |req| {
        // Each parameter on its own, in order, as rclcpp's set_parameters; an oversized or
        // repeating request is refused whole, every entry with the reason.
        let results = match core.store.check_request(&req.parameters) {
            Ok(()) => req
                .parameters
                .iter()
                .map(|p| core.apply_parameters(std::slice::from_ref(p)))
                .collect(),
            Err(reason) => core.refuse_request(req.parameters.len(), reason),
        };
        SetParametersResponse { results }
    });
}

fn on_set_parameters_atomically(
    core: &mut Core,
    s: &Servers,
    r: Request<SetParametersAtomicallyRequest>,
) {
    answer(&s.set_atomically, "set_parameters_atomically", r, |req| {
        let result = match core.store.check_request(&req.parameters) {
            Ok(()) => core.apply_parameters(&req.parameters),
            Err(reason) => core.refuse_request(1, reason).remove(0),
        };
        SetParametersAtomicallyResponse { result }
    });
}

// ---------------------------------------------------------------- simulation services

fn on_step_simulation(core: &mut Core, s: &Servers, r: Request<StepSimulationRequest>) {
    let Some((id, req)) = request("step_simulation", r) else {
        return;
    };
    let caller = StepCaller::Service(id);
    let outcome = core
        .may_control()
        .map_err(|e| (e, caller))
        .and_then(|()| core.sim.step(req.steps, caller));
    match outcome {
        // Answered when the solver reports the end of the step.
        Ok(fx) => {
            debug!("step of {} steps started", req.steps);
            core.apply_effects(fx)
        }
        Err((result, _)) => reply(
            &s.step,
            "step_simulation",
            id,
            StepSimulationResponse { result },
        ),
    }
}

fn on_get_simulation_state(core: &Core, s: &Servers, r: Request<EmptyRequest>) {
    answer(&s.get_state, "get_simulation_state", r, |_| {
        GetSimulationStateResponse {
            state: SimulationState {
                state: core.sim.wire_state(),
            },
            result: SimResult::ok(),
        }
    });
}

fn on_set_simulation_state(core: &mut Core, s: &Servers, r: Request<SetSimulationStateRequest>) {
    answer(&s.set_state, "set_simulation_state", r, |req| {
        let result = match core
            .may_control()
            .and_then(|()| core.sim.set_state(req.state.state))
        {
            Ok(fx) => {
                core.apply_effects(fx);
                if req.state.state == SimulationState::STATE_QUITTING {
                    core.status.quit_requested.store(true, Ordering::Relaxed);
                }
                SimResult::ok()
            }
            Err(r) => r,
        };
        SetSimulationStateResponse { result }
    });
}

fn on_reset_simulation(
    core: &mut Core,
    s: &Servers,
    steps: &mut SimulateSteps,
    r: Request<ResetSimulationRequest>,
) {
    answer(&s.reset, "reset_simulation", r, |req| {
        let result = match core.may_control().and_then(|()| core.sim.reset(req.scope)) {
            Ok((fx, aborted)) => {
                core.apply_effects(fx);
                if let Some(caller) = aborted {
                    end_steps(
                        s,
                        steps,
                        caller,
                        SimResult::err(
                            SimResult::RESULT_OPERATION_FAILED,
                            "aborted by ResetSimulation",
                        ),
                    );
                }
                SimResult::ok()
            }
            Err(r) => r,
        };
        ResetSimulationResponse { result }
    });
}

fn on_get_simulator_features(core: &Core, s: &Servers, r: Request<EmptyRequest>) {
    answer(&s.features, "get_simulator_features", r, |_| {
        GetSimulatorFeaturesResponse {
            features: core.features(),
        }
    });
}

// ---------------------------------------------------------------- the loop

/// The node's "up" line on /rosout.
fn announce_up(node: &Node, fqn: &str) {
    node.rosout_raw(
        ros2_client::builtin_interfaces::Time::now(),
        ros2_client::ros2::LogLevel::Info,
        node.base_name(),
        &format!("silo_dem node {fqn} up"),
        file!(),
        "run",
        line!(),
    );
}

async fn serve(
    core: &mut Core,
    s: &Servers,
    steps: &mut SimulateSteps,
    node: &Node,
    telemetry: &TelemetryReceiver,
    stop: &async_channel::Receiver<()>,
) {
    announce_up(node, &core.fqn);
    let list = s.list.receive_request_stream();
    let get = s.get.receive_request_stream();
    let get_types = s.get_types.receive_request_stream();
    let set = s.set.receive_request_stream();
    let set_atomically = s.set_atomically.receive_request_stream();
    let describe = s.describe.receive_request_stream();
    let step = s.step.receive_request_stream();
    let get_state = s.get_state.receive_request_stream();
    let set_state = s.set_state.receive_request_stream();
    let reset = s.reset.receive_request_stream();
    let features = s.features.receive_request_stream();
    let lc = s.lifecycle.as_ref();
    let change_state = optional(lc.map(|l| l.change_state.receive_request_stream()));
    let lc_get_state = optional(lc.map(|l| l.get_state.receive_request_stream()));
    let lc_states = optional(lc.map(|l| l.get_available_states.receive_request_stream()));
    let lc_transitions = optional(lc.map(|l| l.get_available_transitions.receive_request_stream()));
    let lc_graph = optional(lc.map(|l| l.get_transition_graph.receive_request_stream()));
    pin_mut!(
        change_state,
        lc_get_state,
        lc_states,
        lc_transitions,
        lc_graph
    );
    // The action server is polled, and a cleanup waits for the solver thread to end.
    let ticks = ticker(
        "ros-node-tick",
        Duration::from_millis(10),
        "SimulateSteps and lifecycle cleanup answer only when other events arrive",
    );
    let step_times = telemetry.step_times.clone();
    pin_mut!(ticks, step_times);
    pin_mut!(
        list,
        get,
        get_types,
        set,
        set_atomically,
        describe,
        step,
        get_state,
        set_state,
        reset,
        features
    );
    // A clone to select on: once the solver has closed the channel and it is drained, the
    // stream is terminated and `select!` skips it (the node keeps answering until stopped).
    let telemetry_stream = telemetry.rx.clone();
    pin_mut!(telemetry_stream);
    let diagnostics_ticks = ticker(
        "diagnostics-tick",
        Duration::from_secs(1),
        "/diagnostics stays silent",
    );
    pin_mut!(diagnostics_ticks);
    let mut closed_reported = false;

    loop {
        if !closed_reported && telemetry.rx.is_closed() && telemetry.rx.is_empty() {
            closed_reported = true;
            warn!("the solver closed the telemetry channel");
        }
        select! {
            _ = stop.recv().fuse() => break,
            _ = diagnostics_ticks.select_next_some() => core.publish_diagnostics(),
            t = telemetry_stream.select_next_some() => on_telemetry_sample(core, s, steps, telemetry, t),
            t = step_times.select_next_some() => on_step_time(core, steps, t),
            _ = ticks.select_next_some() => on_tick(core, s, steps, telemetry),
            r = change_state.select_next_some() => on_change_state(core, s, steps, r),
            r = lc_get_state.select_next_some() => on_get_lifecycle_state(core, s, r),
            r = lc_states.select_next_some() => on_get_available_states(s, r),
            r = lc_transitions.select_next_some() => on_get_available_transitions(core, s, r),
            r = lc_graph.select_next_some() => on_get_transition_graph(s, r),
            r = list.select_next_some() => on_list_parameters(core, s, r),
            r = get.select_next_some() => on_get_parameters(core, s, r),
            r = get_types.select_next_some() => on_get_parameter_types(core, s, r),
            r = describe.select_next_some() => on_describe_parameters(core, s, r),
            r = set.select_next_some() => on_set_parameters(core, s, r),
            r = set_atomically.select_next_some() => on_set_parameters_atomically(core, s, r),
            r = step.select_next_some() => on_step_simulation(core, s, r),
            r = get_state.select_next_some() => on_get_simulation_state(core, s, r),
            r = set_state.select_next_some() => on_set_simulation_state(core, s, r),
            r = reset.select_next_some() => on_reset_simulation(core, s, steps, r),
            r = features.select_next_some() => on_get_simulator_features(core, s, r),
        }
    }
}

/// A tick every `period` of wall time, from a small thread of its own (the executor has no
/// timer); the thread ends at the first tick after the node has gone. A tick the node has not
/// taken yet is enough: it skips rather than queues. `without` says what goes missing when the
/// thread cannot start.
fn ticker(name: &str, period: Duration, without: &'static str) -> async_channel::Receiver<()> {
    let (tx, rx) = async_channel::bounded(1);
    let spawned = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || loop {
            std::thread::sleep(period);
            if let Err(async_channel::TrySendError::Closed(_)) = tx.try_send(()) {
                break;
            }
        });
    if let Err(e) = spawned {
        warn!("cannot start the {name} thread ({e}): {without}");
    }
    rx
}
