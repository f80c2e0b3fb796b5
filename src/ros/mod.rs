//! The ROS 2 node (`silo-dem node`), on ros2-client/RustDDS: no ROS installation needed.
//!
//! # Threads and channels
//! The solver runs on its own thread and never waits for the middleware:
//! * solver → node: [`TelemetrySender::send`] never blocks; when the bounded queue is full the
//!   *oldest* sample is dropped and counted ([`NodeStatus::dropped_telemetry`], also published on
//!   `/diagnostics`). The node publishes only the newest of what is queued.
//! * node → solver: [`Command`](crate::snapshot::Command)s on a bounded queue the solver drains
//!   between steps with `try_recv`. The node never blocks on it either: when it is full, the
//!   request is refused ("solver command queue full") and nothing changes.
//!
//! # Solver contract
//! * `Command::SetParameters` carries changes already validated against the whole configuration
//!   (never `paused` or `use_sim_time`: pausing is always `Command::Pause`).
//! * After processing `Pause(true)`, and when a `Step { duration_s }` has advanced by
//!   `duration_s` (rounded to whole time steps), the solver pauses and sends one `Telemetry` for
//!   that instant: StepSimulation is answered when it arrives, and `/clock` then shows the
//!   exact end of the step.
//! * `Reset` goes back to t = 0 keeping the pause state; `Stop` ends the run.
//! * While a `Step` runs, the solver hands over the time after every step
//!   ([`TelemetrySender::step_time`], a queue of its own that never blocks): `/clock` shows
//!   each step of a StepSimulation / SimulateSteps, and SimulateSteps reports feedback per step.
//!   The node publishes the queued step times before a telemetry sample (the solver queued
//!   them first) and never a /clock older than the last one out.
//!
//! # Managed node (`--lifecycle`, config key `lifecycle`)
//! The `lifecycle_msgs` services and `~/transition_event` ([`lifecycle`]: the design's state
//! machine, ids and labels). `silo-dem node` then starts no solver: configure starts one
//! ([`managed_solver::ManagedSolver`]) paused, and is answered when its fill is ready (its
//! first telemetry); activate resumes it if the co-simulation is playing; deactivate pauses it
//! (aborting a step in progress) and nothing but `/parameter_events` is published while not
//! active; cleanup sends `Stop` and is answered when the thread has ended; shutdown sets the
//! quit flag the owner watches. Simulation services refuse with RESULT_INCORRECT_STATE while
//! not active; a change to `paused` is kept and applied at activation.
//!
//! # SimulateSteps
//! [`simulate_steps`]: the action `~/simulate_steps` on ros2-client's synchronous
//! `ActionServer`, polled every 10 ms (a ticker thread wakes the event loop); the steps go
//! through [`sim_control`] like a StepSimulation call.
//!
//! # Pieces
//! * [`app`]: `silo-dem node` — configuration (node mode defaults to `discharge.recirculate:
//!   true`), `--ros-args`, the MCAP recorder(s), signals (SIGINT/SIGTERM stop cleanly: solver
//!   stopped, node stopped, recordings finished with their summary; a second signal exits at once).
//! * [`solver`]: the real solver thread ([`solver::Solver`]): fill, steps, telemetry at the
//!   publish instants, pacing, iceoryx2 particle frames (`shm.*`).
//! * [`node`]: DDS entities and the event loop; a [`PublishTap`] gets a copy of every published
//!   message (the recorder).
//! * [`params`], [`sim_control`], [`ros_args`], [`lifecycle`], [`qos_overrides`],
//!   [`diagnostics`]: parameter services, co-simulation state machine, ROS argument parsing,
//!   the lifecycle state machine, QoS override parameters and the `/diagnostics` status, without
//!   middleware (unit-tested directly).
//! * [`solver_health`]: the counters the solver shares with the node for `/diagnostics`
//!   (relaxed atomics, stored between steps and at telemetry instants).
//!
//! # Names, topics and QoS
//! Node `silo_dem` in `/` unless remapped (`-r __node:=`, `-r __ns:=`). All header stamps are
//! simulation time. QoS (all volatile: late joiners get the next sample, not old ones):
//! * `~/wall_pressure`, `~/discharge_rate`, `~/insert`: reliable, keep last 10 — rclcpp's
//!   default profile, so every default subscriber (reliable or best-effort) matches.
//! * `/clock`: reliable, keep last 1 — matches both rclcpp's `ClockQoS` (best effort) and
//!   reliable subscribers; only the newest time matters.
//! * `/parameter_events`: reliable, keep last 1000 (rclcpp's `ParameterEventsQoS`).
//! * `/diagnostics`: reliable, keep last 10; once per wall second (its own ticker, so also
//!   while paused or after the solver stopped): the solver's health ([`diagnostics`]).
//! * services (`~/get_parameters` …, `~/step_simulation` …): reliable, keep last 10 (rclcpp's
//!   services default).
//! * `~/wall_pressure`, `~/discharge_rate`, `~/insert`, `/clock` and `/diagnostics` take
//!   rclcpp's read-only QoS override parameters, `qos_overrides.<resolved
//!   topic>.publisher.<policy>` ([`qos_overrides`]), checked before anything starts;
//!   `/parameter_events` and `/rosout` take none, as in rclcpp. Mapping `Enhanced` (Fast DDS and most peers) or `Cyclone`
//!   (peers on rmw_cyclonedds), selected with [`ServiceMappingChoice`].

pub mod app;
pub mod diagnostics;
pub mod feasible_height;
pub mod flow_pi;
pub mod interfaces;
pub mod lifecycle;
pub mod managed_solver;
pub mod node;
pub mod param_client;
pub mod params;
pub mod qos_overrides;
pub mod ros_args;
pub mod sim_control;
pub mod simulate_steps;
pub mod solver;
pub mod solver_health;

pub use node::{
    command_channel, telemetry_channel, CommandReceiver, CommandSender, NodeStatus, PublishTap,
    RosNode, RosNodeError, RosNodeOptions, ServiceMappingChoice, TelemetryReceiver,
    TelemetrySender,
};
pub use ros_args::{RosArgs, RosArgsError};
