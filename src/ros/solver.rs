//! The real solver behind `silo-dem node`, on a thread of its own.
//!
//! It owns the [`Silo`] and honours the solver contract of the node (see [`crate::ros`]):
//! it drains the node's [`Command`]s between steps and never blocks on the node, except while
//! paused, when it waits for the next command. Telemetry is measured here, at every publish
//! instant of `publish_rate_hz` (simulation time), with the `measure` functions: this thread
//! is their only caller, so their accumulators cover exactly one publish window.
//!
//! # Time
//! Topic stamps and `/clock` are the discharge time, counted in whole time steps since the
//! plug was removed: `t = k · time_step_s`. A StepSimulation of `n` steps advances `/clock` by
//! exactly `n · time_step_s`, and ResetSimulation brings it back to 0.
//!
//! # Live changes
//! * `insert.*`: a new kinematic target ([`Silo::set_insert_target`]); the insert moves there
//!   at the configured bounded speeds, with its wall velocity in the contact law.
//! * `discharge.recirculate`: applied to the silo at once.
//! * `publish_rate_hz`: the next publish instant is the next multiple of the new period.
//! * `real_time_factor`: pacing (sleeps to keep simulated / wall time at the factor; 0 = as
//!   fast as possible).
//!
//! Reset reloads the settled fill of the start-up configuration (`Run::start` again, from the
//! fill cache when `fill.cache_dir` is set), then sets the live insert geometry as the target,
//! so parameters keep their values and the insert moves to them.

use std::time::{Duration, Instant};

use log::{error, info, warn};
use thiserror::Error;

use crate::config::{Config, ParameterValue};
use crate::math::Real;
use crate::measure;
use crate::ros::node::{CommandReceiver, TelemetrySender};
use crate::scenario::silo::{InsertShape, Silo, SiloError};
use crate::simulate::Run;
use crate::snapshot::{Command, Telemetry};

#[derive(Debug, Error)]
pub enum SolverError {
    #[error("solver: {0}")]
    Silo(#[from] SiloError),
}

/// What the solver thread needs besides the configuration.
#[derive(Clone, Debug, Default)]
pub struct SolverOptions {
    /// iceoryx2 service of the particle state (`silo_dem/<node name>/particles`); `None` or
    /// `shm.enabled: false` publish nothing.
    pub shm_service: Option<String>,
}

/// Counters of one solver run, for the log and for measurements.
#[derive(Clone, Debug, Default)]
pub struct SolverReport {
    /// Time steps advanced (all resets together).
    pub steps: u64,
    /// Active particles summed over the steps.
    pub particle_steps: u64,
    /// Wall seconds inside `Silo::step`.
    pub step_seconds: f64,
    /// Wall seconds of the whole stepping loop except pacing sleeps and paused waits:
    /// steps, measurements, telemetry hand-over and shared-memory frames.
    pub busy_seconds: f64,
    pub telemetry_sent: u64,
    pub shm_frames: u64,
    /// Shared-memory frames that were due but could not be published.
    pub shm_dropped: u64,
    pub resets: u64,
    pub threads: usize,
    pub particles: usize,
}

impl SolverReport {
    /// ns per particle-step inside `Silo::step` (what `silo-dem simulate` reports).
    pub fn ns_per_particle_step(&self) -> f64 {
        1e9 * self.step_seconds / self.particle_steps.max(1) as f64
    }

    /// ns per particle-step of the whole loop (measurements, telemetry, shm included).
    pub fn busy_ns_per_particle_step(&self) -> f64 {
        1e9 * self.busy_seconds / self.particle_steps.max(1) as f64
    }
}

/// The particle publisher (not `Send`: it lives and dies on the solver thread).
#[cfg(feature = "shm")]
type Shm = crate::shm::ParticleStream;

#[cfg(not(feature = "shm"))]
struct Shm;

/// The solver state between steps.
pub struct Solver {
    /// The configuration the fill was made with (Reset reloads it).
    start_config: Config,
    /// The live configuration: `start_config` plus every accepted change.
    config: Config,
    silo: Silo,
    /// `world.step_count` when the plug was removed (t = 0).
    origin_step: u64,
    /// Step of the last measurement (start of the current averaging window).
    measured_step: u64,
    paused: bool,
    /// Steps left of a `Step` command.
    stepping: Option<u64>,
    /// Pacing reference: wall instant and step at the last (re)start of pacing.
    pace_origin: (Instant, u64),
    report: SolverReport,
}

/// Steps of the discharge history the solver keeps beyond the rate window before it trims
/// (recirculation would otherwise grow it for as long as the node runs).
const HISTORY_TRIM_SLACK: usize = 4096;

impl Solver {
    /// Fills (or loads the cached fill) and removes the plug.
    pub fn start(config: Config) -> Result<Solver, SolverError> {
        let silo = start_silo(&config)?;
        let origin_step = silo.world.step_count;
        let report = SolverReport {
            threads: silo.world.threads(),
            particles: silo.world.particles.len(),
            ..Default::default()
        };
        Ok(Solver {
            paused: config.paused,
            start_config: config.clone(),
            config,
            silo,
            origin_step,
            measured_step: origin_step,
            stepping: None,
            pace_origin: (Instant::now(), origin_step),
            report,
        })
    }

    pub fn silo(&self) -> &Silo {
        &self.silo
    }

    pub fn report(&self) -> &SolverReport {
        &self.report
    }

    /// Whole time steps since the plug was removed.
    fn steps_since_origin(&self) -> u64 {
        self.silo.world.step_count - self.origin_step
    }

    /// Simulation time of the topics: `k · time_step_s`, exact for StepSimulation.
    pub fn sim_time_s(&self) -> Real {
        self.steps_since_origin() as Real * self.config.time_step_s
    }

    fn steps_per_publish(&self) -> u64 {
        ((1.0 / (self.config.publish_rate_hz * self.config.time_step_s)).round() as u64).max(1)
    }

    /// Measures the window since the last measurement (the `measure` accumulators reset).
    pub fn telemetry(&mut self) -> Telemetry {
        let k = self.silo.world.step_count;
        let window = (k - self.measured_step) as Real * self.config.time_step_s;
        self.measured_step = k;
        let wall_pressure = measure::hopper_pressure(&mut self.silo, window);
        // Not published; read so the bin walls' accumulators cover one window too.
        let _ = measure::bin_pressure(&mut self.silo);
        let insert = measure::insert_state(&mut self.silo);
        let discharge = measure::discharge_state(&self.silo, self.config.discharge.rate_window_s);
        self.trim_history();
        Telemetry {
            step: self.steps_since_origin(),
            sim_time_s: self.sim_time_s(),
            wall_pressure,
            discharge,
            insert,
        }
    }

    /// Drops discharge events older than the rate window, keeping the last one before it
    /// (`measure::discharge_state` reads the cumulative count there).
    fn trim_history(&mut self) {
        let start = self.silo.discharge_time() - self.config.discharge.rate_window_s;
        let history = &mut self.silo.discharge.history;
        if history.len() < 2 * HISTORY_TRIM_SLACK {
            return;
        }
        let keep_from = history.partition_point(|(t, _, _)| *t <= start);
        if keep_from > HISTORY_TRIM_SLACK {
            history.drain(..keep_from - 1);
        }
    }

    /// Applies one command. Returns false on `Stop`.
    pub fn handle(&mut self, command: Command, tx: &TelemetrySender) -> Result<bool, SolverError> {
        match command {
            Command::SetParameters(changes) => self.set_parameters(&changes),
            Command::Pause(paused) => {
                self.paused = paused;
                if paused {
                    self.stepping = None;
                    self.send(tx);
                }
            }
            Command::Step { duration_s } => {
                let steps = (duration_s / self.config.time_step_s).round() as u64;
                if steps == 0 {
                    self.paused = true;
                    self.send(tx);
                } else {
                    self.stepping = Some(steps);
                }
            }
            Command::Reset => {
                self.reset()?;
                self.send(tx);
            }
            Command::Stop => return Ok(false),
        }
        self.pace_origin = (Instant::now(), self.silo.world.step_count);
        Ok(true)
    }

    fn set_parameters(&mut self, changes: &[(String, ParameterValue)]) {
        if let Err(e) = self.config.set_parameters(changes) {
            // The node validated the change against the same configuration: not expected.
            error!("solver: refusing an already validated change {changes:?}: {e}");
            return;
        }
        if changes.iter().any(|(k, _)| k.starts_with("insert.")) {
            self.silo.set_insert_target(
                InsertShape::from_config(&self.config),
                self.config.insert.enabled,
            );
        }
        self.sync_silo_config();
    }

    /// The silo reads its live keys (recirculation) from its own copy.
    fn sync_silo_config(&mut self) {
        let threads = self.silo.config.solver.threads;
        self.silo.config = self.config.clone();
        self.silo.config.solver.threads = threads;
    }

    fn reset(&mut self) -> Result<(), SolverError> {
        info!("solver: reset, reloading the settled fill");
        // The reloaded world keeps the worker pool the solver loop runs in.
        let pool = self.silo.world.pool();
        self.silo = start_silo(&self.start_config)?;
        self.silo.world.set_pool(pool);
        self.sync_silo_config();
        if InsertShape::from_config(&self.config) != InsertShape::from_config(&self.start_config)
            || self.config.insert.enabled != self.start_config.insert.enabled
        {
            self.silo.set_insert_target(
                InsertShape::from_config(&self.config),
                self.config.insert.enabled,
            );
        }
        self.origin_step = self.silo.world.step_count;
        self.measured_step = self.origin_step;
        self.stepping = None;
        self.report.resets += 1;
        Ok(())
    }

    fn send(&mut self, tx: &TelemetrySender) -> bool {
        let t = self.telemetry();
        self.report.telemetry_sent += 1;
        self.record_state(tx, t.discharge.particles_in_silo);
        tx.send(t)
    }

    /// The bed's state for `/diagnostics`: one pass over the particles and one over the
    /// listed pairs, at a telemetry instant (not in the step).
    fn record_state(&self, tx: &TelemetrySender, particles_in_silo: u64) {
        let world = &self.silo.world;
        let (p, c) = (&world.particles, &world.contacts);
        // Overlapping listed pairs of active particles (the neighbour list holds every pair
        // that can touch).
        let contacts = c
            .first
            .iter()
            .zip(&c.second)
            .filter(|(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                let reach = p.radius[i] + p.radius[j];
                p.is_active(i)
                    && p.is_active(j)
                    && (p.position[i] - p.position[j]).norm_squared() < reach * reach
            })
            .count() as u64;
        tx.health().record_state(
            world.particles.len() as u64,
            particles_in_silo,
            contacts,
            world.particles.kinetic_energy(),
        );
    }

    /// One time step, then the shared-memory frame and the telemetry when due.
    /// Returns false when the node has gone away.
    fn advance(
        &mut self,
        tx: &TelemetrySender,
        shm: &mut Option<Shm>,
    ) -> Result<bool, SolverError> {
        let busy = Instant::now();
        let active = self.silo.world.particles.active_count() as u64;
        self.silo.step()?;
        self.report.step_seconds += busy.elapsed().as_secs_f64();
        self.report.steps += 1;
        self.report.particle_steps += active;
        tx.health().record_steps(
            self.report.steps,
            self.report.particle_steps,
            self.report.step_seconds,
        );
        let k = self.steps_since_origin();
        if self.publish_shm(shm, k) {
            tx.health()
                .record_shm(self.report.shm_frames, self.report.shm_dropped);
        }
        let mut publish = k.is_multiple_of(self.steps_per_publish());
        if self.stepping.is_some() {
            // Co-simulation steps: /clock shows every one of them.
            tx.step_time(self.sim_time_s());
        }
        if let Some(left) = self.stepping.as_mut() {
            *left -= 1;
            if *left == 0 {
                self.stepping = None;
                self.paused = true;
                publish = true;
            }
        }
        let alive = !publish || self.send(tx);
        self.report.busy_seconds += busy.elapsed().as_secs_f64();
        Ok(alive)
    }

    /// Publishes the frame when one is due; returns whether one was.
    #[cfg(feature = "shm")]
    fn publish_shm(&mut self, shm: &mut Option<Shm>, k: u64) -> bool {
        let Some(shm) = shm.as_mut() else {
            return false;
        };
        if !shm.is_due(k) {
            return false;
        }
        let frame = crate::shm::silo_frame(&self.silo, k, k as f64 * self.config.time_step_s);
        match shm.publish(&self.silo.world.particles, &frame) {
            Ok(_) => self.report.shm_frames += 1,
            Err(e) => {
                self.report.shm_dropped += 1;
                warn!("shared memory: {e}");
            }
        }
        true
    }

    #[cfg(not(feature = "shm"))]
    fn publish_shm(&mut self, _shm: &mut Option<Shm>, _k: u64) -> bool {
        false
    }

    /// Sleeps while the simulation is ahead of `real_time_factor` (by more than 2 ms, so the
    /// solver does not sleep every step).
    fn pace(&mut self) {
        let rtf = self.config.real_time_factor;
        if rtf <= 0.0 {
            return;
        }
        let (wall0, step0) = self.pace_origin;
        let sim = (self.silo.world.step_count - step0) as f64 * self.config.time_step_s;
        let due = wall0 + Duration::from_secs_f64(sim / rtf);
        if let Some(ahead) = due.checked_duration_since(Instant::now()) {
            if ahead >= Duration::from_millis(2) {
                std::thread::sleep(ahead);
            }
        }
    }

    /// The solver loop: until `Stop`, a closed channel, or a solver error. `shm`: the
    /// particle publisher (not `Send`: made on the thread that runs the loop).
    fn run(
        &mut self,
        tx: &TelemetrySender,
        rx: &CommandReceiver,
        shm: &mut Option<Shm>,
    ) -> Result<SolverReport, SolverError> {
        // The node learns the state at t = 0 (and, when starting paused, that it is paused).
        if !self.send(tx) {
            return Ok(self.report.clone());
        }
        self.pace_origin = (Instant::now(), self.silo.world.step_count);
        loop {
            loop {
                let command = if self.paused && self.stepping.is_none() {
                    match rx.recv_blocking() {
                        Ok(c) => c,
                        Err(_) => return Ok(self.report.clone()),
                    }
                } else {
                    match rx.try_recv() {
                        Ok(c) => c,
                        Err(async_channel::TryRecvError::Empty) => break,
                        Err(async_channel::TryRecvError::Closed) => return Ok(self.report.clone()),
                    }
                };
                if !self.handle(command, tx)? {
                    return Ok(self.report.clone());
                }
            }
            if !self.advance(tx, shm)? {
                return Ok(self.report.clone());
            }
            self.pace();
        }
    }
}

/// `Run::start` (fill from the cache or settle, plug removed), keeping only the silo: the
/// node measures at its own publish instants.
fn start_silo(config: &Config) -> Result<Silo, SolverError> {
    let clock = Instant::now();
    let mut last_log = Instant::now();
    let run = Run::start(config, |t, s| {
        if last_log.elapsed() >= Duration::from_secs(5) {
            last_log = Instant::now();
            let ke = s.mean_kinetic_energy_j;
            info!("filling: settle time {t:.3} s, mean kinetic energy {ke:.2e} J");
        }
    })?;
    info!(
        "solver: {} particles filled in {:.1} s (fill top {:.3} m); discharging",
        run.silo.initial_count,
        clock.elapsed().as_secs_f64(),
        run.silo.fill_top
    );
    Ok(run.silo)
}

#[cfg(feature = "shm")]
fn create_shm(config: &Config, options: &SolverOptions, silo: &Silo) -> Option<Shm> {
    Shm::open(
        options.shm_service.as_deref(),
        &config.shm,
        silo.world.particles.len(),
    )
}

#[cfg(not(feature = "shm"))]
fn create_shm(config: &Config, options: &SolverOptions, _silo: &Silo) -> Option<Shm> {
    if options.shm_service.is_some() && config.shm.enabled {
        warn!(
            "shared memory: this build has no `shm` feature; the particle state is not published"
        );
    }
    None
}

/// Starts the solver thread: it fills, then runs until `Stop` or until the node closes the
/// channels. The particle publisher is created on that thread.
pub fn spawn(
    config: Config,
    options: SolverOptions,
    tx: TelemetrySender,
    rx: CommandReceiver,
) -> std::io::Result<std::thread::JoinHandle<Result<SolverReport, SolverError>>> {
    std::thread::Builder::new()
        .name("solver".into())
        .spawn(move || {
            let result = run_solver(config, options, &tx, &rx);
            if let Err(e) = &result {
                // /diagnostics turns ERROR with the reason.
                tx.health().fail(e.to_string());
            }
            result
        })
}

/// Fills, then runs the loop until `Stop`, closed channels or an error.
fn run_solver(
    config: Config,
    options: SolverOptions,
    tx: &TelemetrySender,
    rx: &CommandReceiver,
) -> Result<SolverReport, SolverError> {
    let solver = Solver::start(config)?;
    // The loop runs inside the solver's worker pool, entered once: with two or more
    // workers that saves a thread hand-off on every step.
    let pool = solver.silo.world.pool();
    let (result, solver) = pool.install(move || {
        let mut solver = solver;
        let mut shm = create_shm(&solver.config, &options, &solver.silo);
        let result = solver.run(tx, rx, &mut shm);
        (result, solver)
    });
    let report = solver.report();
    info!(
                "solver: {} steps, {:.1} ns/particle-step in the solver ({:.1} with measurements, telemetry and shm), {} threads, {} telemetry samples, {} shm frames, {} resets",
                report.steps,
                report.ns_per_particle_step(),
                report.busy_ns_per_particle_step(),
                report.threads,
                report.telemetry_sent,
                report.shm_frames,
                report.resets
            );
    result
}
