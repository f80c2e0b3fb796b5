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
//!
//! # Over MPI ranks
//! Under `mpirun` (feature `mpi`) the solver of rank 0 steps the silo with the other ranks
//! ([`SiloRanks`], `domain::node`): before anything changes the silo it tells every rank the
//! same [`Order`], and the followers (ranks ≥ 1, [`Solver::follow`]) run the same methods on
//! their part. A managed node's solver first tells them the configuration it fills with
//! ([`Order::Configure`]). One process steps with [`OneProcess`], which tells nobody.

use std::time::{Duration, Instant};

use log::{error, info, warn};
use thiserror::Error;

use crate::config::{Config, ParameterValue};
use crate::math::Real;
use crate::measure;
use crate::ros::node::{CommandReceiver, TelemetrySender};
use crate::scenario::silo::{FillCache, InsertShape, Silo, SiloError};
use crate::simulate::Run;
use crate::snapshot::{Command, Telemetry};

#[derive(Debug, Error)]
pub enum SolverError {
    #[error("solver: {0}")]
    Silo(#[from] SiloError),
    /// A failure of the decomposed step (MPI ranks).
    #[error("solver: {0}")]
    Ranks(String),
}

/// What rank 0's solver tells every rank before it changes the silo (MPI ranks).
#[derive(Clone, Debug, PartialEq)]
pub enum Order {
    /// One step; `gather`: the outputs after it read the whole state (telemetry, a
    /// shared-memory frame).
    Step {
        gather: bool,
    },
    /// Gather the state now (a telemetry sample between steps).
    Gather,
    /// Accepted parameter changes, applied before the next step.
    Set(Vec<(String, ParameterValue)>),
    Reset,
    /// The end of this solver (a managed node's cleanup, or the node's end).
    Stop,
    /// A managed node's configure: the configuration rank 0 fills with (parameters may have
    /// been set while unconfigured), for every rank to fill and decompose alike.
    Configure(Box<Config>),
    /// The end of a managed node, after its last solver stopped.
    Shutdown,
}

impl Order {
    /// Its kind, for a message (a configure order's configuration is long).
    pub fn kind(&self) -> &'static str {
        match self {
            Order::Step { .. } => "step",
            Order::Gather => "gather",
            Order::Set(_) => "set",
            Order::Reset => "reset",
            Order::Stop => "stop",
            Order::Configure(_) => "configure",
            Order::Shutdown => "shutdown",
        }
    }
}

/// Who steps the silo with this solver: nobody ([`OneProcess`]) or the other MPI ranks
/// (`domain::node`). Every method but [`SiloRanks::tell`] and [`SiloRanks::next_order`] is
/// called on every rank at the same point.
pub trait SiloRanks {
    /// How the fill may use `fill.cache_dir` here.
    fn fill_cache(&mut self, config: &Config) -> FillCache;
    /// After each fill (start-up and reset): shares the world out.
    fn decompose(&mut self, silo: &mut Silo) -> Result<(), SolverError>;
    /// Rank 0: tells every rank `order` (the others received it in `next_order`).
    fn tell(&mut self, order: &Order);
    /// Ranks ≥ 1: the next order of rank 0 (waits for it).
    fn next_order(&mut self) -> Result<Order, SolverError>;
    fn step(&mut self, silo: &mut Silo) -> Result<(), SolverError>;
    /// The whole state in rank 0's arrays until [`SiloRanks::release`]; returns the
    /// touching pairs (for `/diagnostics`).
    fn gather(&mut self, silo: &mut Silo) -> u64;
    fn release(&mut self, silo: &mut Silo);
    /// Particles in the world over all ranks.
    fn active(&self, silo: &Silo) -> u64;
}

/// One process: the silo's own step, the state all here.
#[derive(Clone, Copy, Debug, Default)]
pub struct OneProcess;

impl SiloRanks for OneProcess {
    fn fill_cache(&mut self, _config: &Config) -> FillCache {
        FillCache::READ_WRITE
    }

    fn decompose(&mut self, _silo: &mut Silo) -> Result<(), SolverError> {
        Ok(())
    }

    fn tell(&mut self, _order: &Order) {}

    fn next_order(&mut self) -> Result<Order, SolverError> {
        Ok(Order::Stop)
    }

    fn step(&mut self, silo: &mut Silo) -> Result<(), SolverError> {
        Ok(silo.step()?)
    }

    /// Overlapping listed pairs of active particles (the neighbour list holds every pair
    /// that can touch): one pass over the listed pairs, at a telemetry instant.
    fn gather(&mut self, silo: &mut Silo) -> u64 {
        let (p, c) = (&silo.world.particles, &silo.world.contacts);
        c.first
            .iter()
            .zip(&c.second)
            .filter(|(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                let reach = p.radius[i] + p.radius[j];
                p.is_active(i)
                    && p.is_active(j)
                    && (p.position[i] - p.position[j]).norm_squared() < reach * reach
            })
            .count() as u64
    }

    fn release(&mut self, _silo: &mut Silo) {}

    fn active(&self, silo: &Silo) -> u64 {
        silo.world.particles.active_count() as u64
    }
}

/// How the node's silo runs over MPI ranks (feature `mpi`, `domain::node::AMONG`).
#[derive(Clone, Copy, Debug)]
pub struct Among {
    /// Makes this rank's partners, on the solver thread: an MPI communicator stays on the
    /// thread that uses it.
    pub ranks: fn() -> Box<dyn SiloRanks>,
    /// What the ranks refuse of a configuration, at start-up and in a live change.
    pub check: crate::ros::node::ConfigCheck,
    /// Rank 0 of a managed node, once its last solver has stopped: every rank ends.
    pub shutdown: fn(),
}

impl SiloRanks for Box<dyn SiloRanks> {
    fn fill_cache(&mut self, config: &Config) -> FillCache {
        (**self).fill_cache(config)
    }

    fn decompose(&mut self, silo: &mut Silo) -> Result<(), SolverError> {
        (**self).decompose(silo)
    }

    fn tell(&mut self, order: &Order) {
        (**self).tell(order)
    }

    fn next_order(&mut self) -> Result<Order, SolverError> {
        (**self).next_order()
    }

    fn step(&mut self, silo: &mut Silo) -> Result<(), SolverError> {
        (**self).step(silo)
    }

    fn gather(&mut self, silo: &mut Silo) -> u64 {
        (**self).gather(silo)
    }

    fn release(&mut self, silo: &mut Silo) {
        (**self).release(silo)
    }

    fn active(&self, silo: &Silo) -> u64 {
        (**self).active(silo)
    }
}

/// What the solver thread needs besides the configuration.
#[derive(Clone, Debug, Default)]
pub struct SolverOptions {
    /// iceoryx2 service of the particle state (`silo_dem/<node name>/particles`); `None` or
    /// `shm.enabled: false` publish nothing.
    pub shm_service: Option<String>,
    /// The silo over MPI ranks (this process is rank 0); `None`: one process.
    pub among: Option<Among>,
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
pub struct Solver<R: SiloRanks = OneProcess> {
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
    ranks: R,
}

/// Steps of the discharge history the solver keeps beyond the rate window before it trims
/// (recirculation would otherwise grow it for as long as the node runs).
const HISTORY_TRIM_SLACK: usize = 4096;

impl Solver {
    /// Fills (or loads the cached fill) and removes the plug.
    pub fn start(config: Config) -> Result<Solver, SolverError> {
        Solver::start_among(config, OneProcess)
    }
}

impl<R: SiloRanks> Solver<R> {
    /// As [`Solver::start`], the silo stepped with `ranks`; collective.
    pub fn start_among(config: Config, mut ranks: R) -> Result<Solver<R>, SolverError> {
        let silo = start_silo(&config, &mut ranks)?;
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
            ranks,
        })
    }

    /// Ranks ≥ 1: does what rank 0 orders, with the methods rank 0 runs, until `Stop`.
    pub fn follow(&mut self) -> Result<(), SolverError> {
        loop {
            match self.ranks.next_order()? {
                Order::Step { gather } => {
                    self.ranks.step(&mut self.silo)?;
                    if gather {
                        self.ranks.gather(&mut self.silo);
                        self.ranks.release(&mut self.silo);
                    }
                }
                Order::Gather => {
                    self.ranks.gather(&mut self.silo);
                    self.ranks.release(&mut self.silo);
                }
                Order::Set(changes) => self.set_parameters(&changes),
                Order::Reset => self.reset()?,
                Order::Stop => return Ok(()),
                order @ (Order::Configure(_) | Order::Shutdown) => {
                    return Err(SolverError::Ranks(format!(
                        "a {} order while a silo runs: out of step with rank 0",
                        order.kind()
                    )))
                }
            }
        }
    }

    /// Rank 0: every rank leaves its loop (after the last step).
    pub fn stop_ranks(&mut self) {
        self.ranks.tell(&Order::Stop);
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
        // Before the next step on every rank: the insert moves alike everywhere.
        self.ranks.tell(&Order::Set(changes.to_vec()));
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
        self.ranks.tell(&Order::Reset);
        // The reloaded world keeps the worker pool the solver loop runs in.
        let pool = self.silo.world.pool();
        self.silo = start_silo(&self.start_config, &mut self.ranks)?;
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

    /// The telemetry between steps (every rank gathers the state for it).
    fn send(&mut self, tx: &TelemetrySender) -> bool {
        self.ranks.tell(&Order::Gather);
        let contacts = self.ranks.gather(&mut self.silo);
        let alive = self.send_gathered(tx, contacts);
        self.ranks.release(&mut self.silo);
        alive
    }

    /// The telemetry of the gathered state, with its `contacts` (touching pairs).
    fn send_gathered(&mut self, tx: &TelemetrySender, contacts: u64) -> bool {
        let t = self.telemetry();
        self.report.telemetry_sent += 1;
        self.record_state(tx, t.discharge.particles_in_silo, contacts);
        tx.send(t)
    }

    /// The bed's state for `/diagnostics`: one pass over the particles, at a telemetry
    /// instant (not in the step).
    fn record_state(&self, tx: &TelemetrySender, particles_in_silo: u64, contacts: u64) {
        let world = &self.silo.world;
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
        let active = self.ranks.active(&self.silo);
        // Known before the step, so that every rank gathers after it when an output reads
        // the whole state.
        let k = self.steps_since_origin() + 1;
        let last = self.stepping == Some(1);
        let publish = last || k.is_multiple_of(self.steps_per_publish());
        let gather = publish || shm_due(shm, k);
        self.ranks.tell(&Order::Step { gather });
        self.ranks.step(&mut self.silo)?;
        let contacts = gather.then(|| self.ranks.gather(&mut self.silo));
        self.report.step_seconds += busy.elapsed().as_secs_f64();
        self.report.steps += 1;
        self.report.particle_steps += active;
        tx.health().record_steps(
            self.report.steps,
            self.report.particle_steps,
            self.report.step_seconds,
        );
        if self.publish_shm(shm, k) {
            tx.health()
                .record_shm(self.report.shm_frames, self.report.shm_dropped);
        }
        if self.stepping.is_some() {
            // Co-simulation steps: /clock shows every one of them.
            tx.step_time(self.sim_time_s());
        }
        if let Some(left) = self.stepping.as_mut() {
            *left -= 1;
            if *left == 0 {
                self.stepping = None;
                self.paused = true;
            }
        }
        let alive = match contacts {
            Some(contacts) => {
                let alive = !publish || self.send_gathered(tx, contacts);
                self.ranks.release(&mut self.silo);
                alive
            }
            None => true,
        };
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
/// node measures at its own publish instants. Then shares it out among `ranks`.
fn start_silo(config: &Config, ranks: &mut impl SiloRanks) -> Result<Silo, SolverError> {
    let clock = Instant::now();
    let mut last_log = Instant::now();
    let cache = ranks.fill_cache(config);
    let mut run = Run::start_with_cache(config, cache, |t, s| {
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
    ranks.decompose(&mut run.silo)?;
    Ok(run.silo)
}

/// Whether a shared-memory frame is due after step `k`.
#[cfg(feature = "shm")]
fn shm_due(shm: &Option<Shm>, k: u64) -> bool {
    shm.as_ref().is_some_and(|shm| shm.is_due(k))
}

#[cfg(not(feature = "shm"))]
fn shm_due(_shm: &Option<Shm>, _k: u64) -> bool {
    false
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
    if let Some(among) = options.among {
        let mut ranks = (among.ranks)();
        if config.lifecycle {
            // A managed node's followers wait, unconfigured, for what to fill.
            ranks.tell(&Order::Configure(Box::new(config.clone())));
        }
        // One thread per rank: no worker pool to enter.
        let mut solver = Solver::start_among(config, ranks)?;
        let mut shm = create_shm(&solver.config, &options, &solver.silo);
        let result = solver.run(tx, rx, &mut shm);
        if result.is_ok() {
            solver.stop_ranks();
        }
        log_report(solver.report());
        return result;
    }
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
    log_report(solver.report());
    result
}

fn log_report(report: &SolverReport) {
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
}
