//! `silo-dem simulate`: fill, discharge and measure the silo, then write the summary, the
//! time series and the figures. The node reuses [`Run`] step by step.

mod discharge_loop;
mod partners;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use thiserror::Error;

use crate::config::{Config, ParameterValue, SiloGeometry};
use crate::error::ConfigError;
use crate::math::Real;
use crate::measure::{self, VelocityField};
use crate::scenario::silo::{FillCache, FillSettling, InsertShape, Silo, SiloError};
use crate::silo_figures::{self as output, ParticleFrame};
use crate::snapshot::Telemetry;

#[derive(Debug, Error)]
pub enum SimulateError {
    #[error(transparent)]
    Silo(#[from] SiloError),
    #[error(transparent)]
    OutputPath(#[from] crate::output_path::OutputPathError),
    #[cfg(feature = "mpi")]
    #[error(transparent)]
    Domain(#[from] crate::domain::DomainError),
    #[error("cannot write {path}: {source}")]
    Output {
        path: String,
        source: std::io::Error,
    },
}

/// The error of an output file `path` that could not be written.
pub(crate) fn output_error(path: &Path) -> impl FnOnce(std::io::Error) -> SimulateError + '_ {
    move |source| SimulateError::Output {
        path: path.display().to_string(),
        source,
    }
}

#[derive(Clone, Debug)]
pub struct SimulateOptions {
    /// Simulated discharge time; `None`: until the silo is empty (or clogged), at most 30 s.
    pub duration: Option<Real>,
    pub out_dir: Option<PathBuf>,
    /// Write a VTK file every this many simulated seconds.
    pub vtk_every: Option<Real>,
    pub progress: bool,
    /// Publish the particle state on this iceoryx2 service every `shm.publish_every_steps`
    /// steps of the discharge (when `shm.enabled`); `None`: no shared memory.
    pub shm_service: Option<String>,
    /// Write the silo's checkpoint to `out_dir`/`checkpoint-step-N.ckpt` every this many
    /// simulated seconds of discharge (rounded to whole steps, at least one).
    pub checkpoint_every: Option<Real>,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        Self {
            duration: None,
            out_dir: None,
            vtk_every: None,
            progress: true,
            shm_service: None,
            checkpoint_every: None,
        }
    }
}

/// One output interval, as a CSV row.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub time_s: Real,
    pub discharged_particles: u64,
    pub discharged_mass_kg: Real,
    pub particles_per_s: Real,
    pub mass_kg_per_s: Real,
    pub particles_in_silo: u64,
    pub left_pressure_pa: Vec<Real>,
    pub right_pressure_pa: Vec<Real>,
    pub insert_force_z_n: Real,
    pub insert_vertex_angle_deg: Real,
    pub insert_height_m: Real,
}

#[derive(Clone, Debug, Serialize)]
pub struct MeanSegmentPressure {
    pub left: Vec<Real>,
    pub right: Vec<Real>,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub discharged_particles: u64,
    pub discharge_rate_particles_per_s: Real,
    pub mass_rate_kg_per_s: Real,
    /// Which part of the run the mean rate covers.
    pub rate_window: String,
    pub rate_window_s: [Real; 2],
    pub particles_remaining: u64,
    /// Below the orifice plane, not yet removed: with `particles_remaining` and
    /// `discharged_particles` this counts every particle (without recirculation the three add
    /// up to `initial_particles`).
    pub particles_in_transit: u64,
    pub initial_particles: u64,
    pub initial_mass_kg: Real,
    pub discharged_mass_kg: Real,
    pub remaining_mass_kg: Real,
    pub mean_segment_pressure_pa: MeanSegmentPressure,
    pub mean_bin_pressure_pa: MeanSegmentPressure,
    pub bin_segment_height_m: Vec<Real>,
    pub low_speed_area_fraction: Real,
    pub mean_outlet_speed_m_per_s: Real,
    pub mean_insert_force_n: Real,
    pub simulated_discharge_s: Real,
    pub time_to_empty_s: Option<Real>,
    pub clogged: bool,
    /// Stopped by SIGINT/SIGTERM ([`crate::interrupt`]): the fill or the discharge is partial.
    pub interrupted: bool,
    pub fill_wall_seconds: Real,
    pub fill_top_m: Real,
    /// How the fill was settled: the criterion, the background damping (off before the plug
    /// was removed) and the simulated settling time.
    pub fill_settling: FillSettling,
    pub steps: u64,
    pub wall_seconds: Real,
    pub ns_per_particle_step: Real,
    pub real_time_factor: Real,
    /// The `preset` the run used (its contact values are in `config`).
    pub preset: crate::config::Preset,
    /// A run resumed from a checkpoint: the discharge time it resumed at (its time series,
    /// figures, velocity field and pressure means cover the time after it; the counts and the
    /// rate, read from the discharge history in the checkpoint, the whole discharge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_at_s: Option<Real>,
    pub threads: usize,
    pub stage_seconds: Vec<(String, Real)>,
    /// Cylindrical silo only: the particle size scale factor (`particles.size_scale`, every
    /// diameter multiplied by it) and the scaled diameters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particle_size_scale: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particle_diameters_m: Option<Vec<Real>>,
    /// Cylindrical silo with `pressure.sectors` > 1: mean pressure per hopper ring sector,
    /// `[ring][sector]`, ring s1 at the outlet, sector k over azimuths [k, k+1)·360°/sectors
    /// from +x. (`mean_segment_pressure_pa.left` and `.right` both hold the ring means.)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_sector_pressure_pa: Option<Vec<Vec<Real>>>,
    pub config: Config,
}

/// A discharge in progress: the silo plus the measurements that follow it.
pub struct Run {
    pub silo: Silo,
    /// Velocity field over the steady part of the discharge, and over the whole run.
    pub velocity: VelocityField,
    pub velocity_all: VelocityField,
    pub rows: Vec<Row>,
    pub frames: Vec<ParticleFrame>,
    interval_steps: u64,
    steps_since_output: u64,
    bin_sums: (Vec<Real>, Vec<Real>, Vec<Real>, u64),
    /// Cylindrical silo: per output interval, the hopper ring-sector pressures (time, values).
    sector_rows: Vec<(Real, Vec<Vec<Real>>)>,
    frame_fractions: Vec<Real>,
    particle_steps: u64,
    solver_seconds: Real,
    pub fill_wall_seconds: Real,
    last_discharge_time: Real,
    /// The world's step count when the plug was removed.
    discharge_start_step: u64,
    /// Resumed from a checkpoint at this discharge time.
    resumed_at: Option<Real>,
}

/// The settling changes once two windows have been compared (the fill's progress).
pub fn settle_changes(s: &FillSettling) -> Option<(Real, Real)> {
    s.windows_compared
        .then_some((s.fill_height_change, s.bin_wall_force_change))
}

/// The fill's progress text: the settling rule's numbers so far.
pub fn settle_detail(s: &FillSettling) -> String {
    match settle_changes(s) {
        Some((dh, df)) => format!(
            "fill height change {dh:.1e}, bin-wall force change {df:.1e}, mean KE {:.2e} J",
            s.mean_kinetic_energy_j
        ),
        None => format!("mean KE {:.2e} J", s.mean_kinetic_energy_j),
    }
}

impl Run {
    /// [`Run::start`] with the fill shown on `progress`: its percent is how far the settling
    /// rule is from holding ([`crate::progress::SettleProgress`]), or the time toward the cap.
    pub fn start_showing(config: &Config, progress: &mut Progress) -> Result<Self, SiloError> {
        Self::start_showing_with_cache(config, progress, FillCache::READ_WRITE)
    }

    /// As [`Run::start_showing`], reading and writing the fill cache as `cache` allows.
    pub fn start_showing_with_cache(
        config: &Config,
        progress: &mut Progress,
        cache: FillCache,
    ) -> Result<Self, SiloError> {
        let mut settle =
            crate::progress::SettleProgress::new(crate::progress::SettleRule::of(&config.fill));
        let run = Self::start_with_cache(config, cache, |t, s| {
            let done = settle.fraction(t, s.mean_kinetic_energy_j, settle_changes(s));
            progress.update("fill", t, Some(done), &settle_detail(s));
        });
        progress.finish();
        run
    }

    /// Fills (or loads the fill) and removes the plug.
    pub fn start(
        config: &Config,
        fill_progress: impl FnMut(Real, &FillSettling),
    ) -> Result<Self, SiloError> {
        Self::start_with_cache(config, FillCache::READ_WRITE, fill_progress)
    }

    pub(crate) fn start_with_cache(
        config: &Config,
        cache: FillCache,
        mut fill_progress: impl FnMut(Real, &FillSettling),
    ) -> Result<Self, SiloError> {
        let clock = Instant::now();
        let mut silo = Silo::filled_with_cache(config, &mut fill_progress, cache)?;
        let fill_wall_seconds = clock.elapsed().as_secs_f64();
        silo.world.reset_timings();
        // Discard what the walls saw while settling.
        let _ = measure::hopper_pressure(&mut silo, 0.0);
        let _ = measure::bin_pressure(&mut silo);
        let _ = measure::insert_state(&mut silo);
        silo.start_discharge();
        let interval_steps =
            ((config.measure.output_interval_s / config.time_step_s).round() as u64).max(1);
        let velocity = VelocityField::new(&silo);
        let mut run = Self {
            silo,
            velocity_all: velocity.clone(),
            velocity,
            rows: Vec::new(),
            frames: Vec::new(),
            interval_steps,
            steps_since_output: 0,
            bin_sums: (Vec::new(), Vec::new(), Vec::new(), 0),
            sector_rows: Vec::new(),
            frame_fractions: vec![0.0, 0.2, 0.4, 0.6, 0.8],
            particle_steps: 0,
            solver_seconds: 0.0,
            fill_wall_seconds,
            last_discharge_time: 0.0,
            discharge_start_step: 0,
            resumed_at: None,
        };
        run.discharge_start_step = run.silo.world.step_count;
        run.capture_frame("t = 0 s (plug removed)".to_string());
        run.frame_fractions.remove(0);
        Ok(run)
    }

    /// A discharge continued from the checkpoint `path` ([`Silo::resume`] checks it against
    /// `config`): the output intervals fall on the steps of the run that wrote it, the walls'
    /// sums since its last output go on from the file; the time series and the fields start
    /// over from the checkpoint's time.
    pub fn resume(config: &Config, path: &Path) -> Result<Self, SiloError> {
        let silo = Silo::resume(path, config)?;
        let interval_steps =
            ((config.measure.output_interval_s / config.time_step_s).round() as u64).max(1);
        // The time is a sum of whole steps: rounding recovers their count.
        let done = (silo.discharge_time() / silo.world.settings.time_step).round() as u64;
        let velocity = VelocityField::new(&silo);
        let last_discharge_time = match silo.discharge.history.last() {
            Some(h) if silo.discharge.particles > 0 => h.0,
            _ => 0.0,
        };
        let time = silo.discharge_time();
        let mut run = Self {
            velocity_all: velocity.clone(),
            velocity,
            rows: Vec::new(),
            frames: Vec::new(),
            interval_steps,
            steps_since_output: done % interval_steps,
            bin_sums: (Vec::new(), Vec::new(), Vec::new(), 0),
            sector_rows: Vec::new(),
            frame_fractions: vec![0.2, 0.4, 0.6, 0.8],
            particle_steps: 0,
            solver_seconds: 0.0,
            fill_wall_seconds: 0.0,
            last_discharge_time,
            discharge_start_step: silo.world.step_count.saturating_sub(done),
            resumed_at: Some(time),
            silo,
        };
        let fraction = run.discharged_fraction();
        run.frame_fractions.retain(|&f| f > fraction);
        run.capture_frame(format!("t = {time:.2} s (resumed)"));
        Ok(run)
    }

    /// Discharge steps taken so far (those before a checkpoint included).
    pub fn discharge_steps(&self) -> u64 {
        self.silo.world.step_count - self.discharge_start_step
    }

    /// Writes the silo's checkpoint to `path` (write, then rename), without this run's
    /// failure directory: the file is the silo's state, whatever the run's `--out`.
    pub fn save_checkpoint(&mut self, path: &Path) -> Result<(), SimulateError> {
        let settings = &mut self.silo.world.settings;
        let failure_dir = settings.failure_checkpoint_dir.take();
        let saved = self.silo.save(path);
        self.silo.world.settings.failure_checkpoint_dir = failure_dir;
        Ok(saved.map_err(SiloError::from)?)
    }

    fn capture_frame(&mut self, label: String) {
        let p = &self.silo.world.particles;
        let mut frame = ParticleFrame {
            time: self.silo.discharge_time(),
            label,
            insert: self
                .silo
                .insert
                .map(|_| self.silo.insert_kinematics.current),
            ..ParticleFrame::default()
        };
        // Cylindrical silo: the vertical mid-plane slice, one largest diameter thick.
        let slice = if self.silo.config.silo.geometry == SiloGeometry::Cylindrical {
            0.5 * self.silo.config.max_diameter_m()
        } else {
            Real::INFINITY
        };
        for i in 0..p.len() {
            if p.is_active(i) && p.position[i].z > -0.02 && p.position[i].y.abs() < slice {
                frame.x.push(p.position[i].x);
                frame.z.push(p.position[i].z);
                frame.radius.push(p.radius[i]);
                frame.layer.push(p.layer[i] as usize);
            }
        }
        self.frames.push(frame);
    }

    /// Applies live parameter changes the way the node does: only keys marked live, checked
    /// all or nothing against the whole configuration ([`Config::set_parameters`]); an insert
    /// change becomes the insert's new target, reached at the bounded rates.
    pub fn set_live_parameters(
        &mut self,
        changes: &[(String, ParameterValue)],
    ) -> Result<(), ConfigError> {
        for (key, _) in changes {
            let info = Config::parameter_info(key)
                .ok_or_else(|| ConfigError::UnknownKey { key: key.clone() })?;
            if !info.live {
                return Err(ConfigError::ReadOnly {
                    key: key.clone(),
                    reason: "it cannot be changed while the silo runs".to_string(),
                });
            }
        }
        let mut config = self.silo.config.clone();
        config.set_parameters(changes)?;
        if changes.iter().any(|(key, _)| key.starts_with("insert.")) {
            self.silo
                .set_insert_target(InsertShape::from_config(&config), config.insert.enabled);
        }
        self.silo.config = config;
        Ok(())
    }

    /// Discharged mass fraction.
    pub fn discharged_fraction(&self) -> Real {
        self.silo.discharge.mass / self.silo.initial_mass
    }

    /// Advances one step; returns the telemetry when an output interval closed.
    pub fn step(&mut self) -> Result<Option<Telemetry>, SiloError> {
        let active = self.silo.world.particles.active_count() as u64;
        Ok(self.advance(active, Silo::step)?.then(|| self.output()))
    }

    /// One step taken by `step` (the silo's own, or an MPI rank's part of it) over `active`
    /// particles; returns whether an output interval closed (then [`Run::output`] closes it).
    pub(crate) fn advance<E>(
        &mut self,
        active: u64,
        step: impl FnOnce(&mut Silo) -> Result<(), E>,
    ) -> Result<bool, E> {
        let clock = Instant::now();
        step(&mut self.silo)?;
        self.solver_seconds += clock.elapsed().as_secs_f64();
        self.particle_steps += active;
        if self.silo.discharge.particles > 0
            && self
                .silo
                .discharge
                .history
                .last()
                .is_some_and(|h| h.0 > self.last_discharge_time)
        {
            self.last_discharge_time = self.silo.discharge.history.last().unwrap().0;
        }
        self.steps_since_output += 1;
        if self.steps_since_output < self.interval_steps {
            return Ok(false);
        }
        self.steps_since_output = 0;
        Ok(true)
    }

    /// Closes an output interval: pressures, discharge, insert, velocity sample, frames.
    pub(crate) fn output(&mut self) -> Telemetry {
        let window = self.silo.config.measure.output_interval_s;
        let wall_pressure = if self.silo.config.silo.geometry == SiloGeometry::Cylindrical {
            let (snapshot, sectors) = measure::hopper_ring_pressure(&mut self.silo, window);
            self.sector_rows.push((self.silo.discharge_time(), sectors));
            snapshot
        } else {
            measure::hopper_pressure(&mut self.silo, window)
        };
        let (centres, bin_left, bin_right) = measure::bin_pressure(&mut self.silo);
        if self.bin_sums.3 == 0 {
            self.bin_sums = (
                centres,
                vec![0.0; bin_left.len()],
                vec![0.0; bin_right.len()],
                0,
            );
        }
        self.bin_sums
            .1
            .iter_mut()
            .zip(&bin_left)
            .for_each(|(s, p)| *s += p);
        self.bin_sums
            .2
            .iter_mut()
            .zip(&bin_right)
            .for_each(|(s, p)| *s += p);
        self.bin_sums.3 += 1;
        let insert = measure::insert_state(&mut self.silo);
        let discharge =
            measure::discharge_state(&self.silo, self.silo.config.discharge.rate_window_s);
        let fraction = self.discharged_fraction();
        let steady = self.silo.config.discharge.recirculate || (0.15..=0.60).contains(&fraction);
        if steady {
            self.velocity.sample(&self.silo);
        }
        self.velocity_all.sample(&self.silo);
        if let Some(&next) = self.frame_fractions.first() {
            if !self.silo.config.discharge.recirculate && fraction >= next {
                self.capture_frame(format!(
                    "t = {:.2} s, {:.0} % discharged",
                    self.silo.discharge_time(),
                    100.0 * fraction
                ));
                self.frame_fractions.remove(0);
            }
        }
        let time = self.silo.discharge_time();
        self.rows.push(Row {
            time_s: time,
            discharged_particles: discharge.cumulative_particles,
            discharged_mass_kg: discharge.cumulative_mass_kg,
            particles_per_s: discharge.particles_per_s,
            mass_kg_per_s: discharge.mass_kg_per_s,
            particles_in_silo: discharge.particles_in_silo,
            left_pressure_pa: wall_pressure.left_pressure_pa.clone(),
            right_pressure_pa: wall_pressure.right_pressure_pa.clone(),
            insert_force_z_n: insert.force_n[2],
            insert_vertex_angle_deg: insert.vertex_angle_deg,
            insert_height_m: insert.height_above_orifice_m,
        });
        Telemetry {
            step: self.silo.world.step_count,
            sim_time_s: self.silo.world.time,
            wall_pressure,
            discharge,
            insert,
        }
    }

    /// The silo is empty, or nothing has come out for 2 s (a stable arch).
    pub fn finished(&self) -> (bool, bool) {
        if self.silo.config.discharge.recirculate {
            return (false, false);
        }
        let empty = self.silo.particles_in_silo() == 0;
        let clogged = !empty && self.silo.discharge_time() - self.last_discharge_time > 2.0;
        (empty || clogged, clogged)
    }

    /// Wall-clock seconds the solver spent, and ns per particle-step.
    pub fn speed(&self) -> (Real, Real) {
        (
            self.solver_seconds,
            1e9 * self.solver_seconds / self.particle_steps.max(1) as Real,
        )
    }

    /// The steady-window field, or the whole run's when the run never reached the window.
    pub fn velocity_field(&self) -> &VelocityField {
        if self.velocity.samples > 0 {
            &self.velocity
        } else {
            &self.velocity_all
        }
    }

    pub fn summary(&self, clogged: bool) -> Summary {
        let silo = &self.silo;
        let recirculating = silo.config.discharge.recirculate;
        let total_time = silo.discharge_time();
        // Steady window: 15–60 % of the mass out, or the whole run when recirculating.
        let (from, to, label) = if recirculating {
            (0.0, total_time, "whole run (recirculating)".to_string())
        } else {
            let time_at = |fraction: Real| {
                silo.discharge
                    .history
                    .iter()
                    .find(|(_, _, m)| *m >= fraction * silo.initial_mass)
                    .map(|h| h.0)
            };
            match (time_at(0.15), time_at(0.60)) {
                (Some(a), Some(b)) if b > a => (a, b, "15-60 % of the mass discharged".to_string()),
                _ => (
                    0.0,
                    total_time,
                    "whole run (less than 60 % discharged)".to_string(),
                ),
            }
        };
        let (rate, mass_rate) = measure::mean_rate(silo, from, to);
        let rows: Vec<&Row> = self
            .rows
            .iter()
            .filter(|r| r.time_s > from && r.time_s <= to.max(from + 1e-9))
            .collect();
        let rows = if rows.is_empty() {
            self.rows.iter().collect()
        } else {
            rows
        };
        let mean_of = |pick: &dyn Fn(&Row) -> &Vec<Real>| -> Vec<Real> {
            let n = rows.len().max(1) as Real;
            let len = rows.first().map_or(0, |r| pick(r).len());
            (0..len)
                .map(|k| rows.iter().map(|r| pick(r)[k]).sum::<Real>() / n)
                .collect()
        };
        let bins = self.bin_sums.3.max(1) as Real;
        let (seconds, ns) = self.speed();
        let cylindrical = silo.config.silo.geometry == SiloGeometry::Cylindrical;
        let ring_sector_pressure_pa =
            (cylindrical && silo.config.pressure.sectors > 1).then(|| {
                let chosen: Vec<&Vec<Vec<Real>>> = self
                    .sector_rows
                    .iter()
                    .filter(|(t, _)| *t > from && *t <= to.max(from + 1e-9))
                    .map(|(_, v)| v)
                    .collect();
                let chosen = if chosen.is_empty() {
                    self.sector_rows.iter().map(|(_, v)| v).collect()
                } else {
                    chosen
                };
                let n = chosen.len().max(1) as Real;
                chosen.first().map_or(Vec::new(), |first| {
                    (0..first.len())
                        .map(|r| {
                            (0..first[r].len())
                                .map(|k| chosen.iter().map(|v| v[r][k]).sum::<Real>() / n)
                                .collect()
                        })
                        .collect()
                })
            });
        Summary {
            discharged_particles: silo.discharge.particles,
            discharge_rate_particles_per_s: rate,
            mass_rate_kg_per_s: mass_rate,
            rate_window: label,
            rate_window_s: [from, to],
            particles_remaining: silo.particles_in_silo(),
            particles_in_transit: silo.particles_in_transit(),
            initial_particles: silo.initial_count,
            initial_mass_kg: silo.initial_mass,
            discharged_mass_kg: silo.discharge.mass,
            remaining_mass_kg: silo.world.particles.active_mass(),
            mean_segment_pressure_pa: MeanSegmentPressure {
                left: mean_of(&|r| &r.left_pressure_pa),
                right: mean_of(&|r| &r.right_pressure_pa),
            },
            mean_bin_pressure_pa: MeanSegmentPressure {
                left: self.bin_sums.1.iter().map(|s| s / bins).collect(),
                right: self.bin_sums.2.iter().map(|s| s / bins).collect(),
            },
            bin_segment_height_m: self.bin_sums.0.clone(),
            low_speed_area_fraction: self
                .velocity_field()
                .low_speed_area_fraction(silo.config.measure.low_speed_fraction),
            mean_outlet_speed_m_per_s: self.velocity_field().mean_outlet_speed(),
            mean_insert_force_n: rows.iter().map(|r| r.insert_force_z_n).sum::<Real>()
                / rows.len().max(1) as Real,
            simulated_discharge_s: total_time,
            time_to_empty_s: (silo.particles_in_silo() == 0 && !recirculating)
                .then_some(self.last_discharge_time),
            clogged,
            interrupted: crate::interrupt::requested(),
            fill_wall_seconds: self.fill_wall_seconds,
            fill_top_m: silo.fill_top,
            fill_settling: silo.settling.clone(),
            steps: silo.world.step_count,
            wall_seconds: seconds,
            ns_per_particle_step: ns,
            real_time_factor: if seconds > 0.0 {
                total_time / seconds
            } else {
                0.0
            },
            preset: silo.config.preset,
            resumed_at_s: self.resumed_at,
            threads: silo.world.threads(),
            stage_seconds: silo
                .world
                .timings()
                .report()
                .into_iter()
                .map(|(n, s)| (n.to_string(), s))
                .collect(),
            particle_size_scale: cylindrical.then_some(silo.config.particles.size_scale),
            particle_diameters_m: cylindrical.then(|| silo.config.scaled_diameters_m()),
            ring_sector_pressure_pa,
            config: silo.config.clone(),
        }
    }

    /// Writes summary.json, timeseries.csv, the figures and the velocity field.
    pub fn write_outputs(&self, dir: &Path, summary: &Summary) -> Result<(), SimulateError> {
        std::fs::create_dir_all(dir).map_err(output_error(dir))?;
        let path = dir.join("summary.json");
        std::fs::write(
            &path,
            serde_json::to_string_pretty(summary).expect("summary serialises"),
        )
        .map_err(output_error(&path))?;
        self.write_csv(&dir.join("timeseries.csv"))?;
        let layout = &self.silo.layout;
        let insert = self
            .silo
            .insert
            .map(|_| self.silo.insert_kinematics.current);
        let png = |name: &str, result: std::io::Result<()>| -> Result<(), SimulateError> {
            let path = dir.join(name);
            result.map_err(output_error(&path))
        };
        png(
            "silo.png",
            output::silo_drawing_png(&dir.join("silo.png"), layout, insert),
        )?;
        for (k, frame) in self.frames.iter().enumerate() {
            let name = format!("flow_pattern_{k}.png");
            png(
                &name,
                output::flow_pattern_png(&dir.join(&name), layout, frame),
            )?;
        }
        let field = self.velocity_field();
        let velocity_png = |name: &str, title: &str, u: &[Real], w: &[Real]| {
            let grid = (field.nx, field.nz);
            let path = dir.join(name);
            let drawn = output::velocity_field_png(
                &path,
                title,
                layout,
                insert,
                grid,
                field.origin,
                field.cell,
                u,
                w,
            );
            png(name, drawn)
        };
        let (u, w) = field.mean_velocity();
        let title = format!("mean velocity over {} samples", field.samples);
        velocity_png("velocity_field.png", &title, &u, &w)?;
        if let Some((u, w)) = field.azimuthal_mirrored() {
            let title = format!(
                "azimuthal mean velocity (rho, z), mirrored, over {} samples",
                field.samples
            );
            velocity_png("velocity_field_azimuthal.png", &title, &u, &w)?;
        }
        let times: Vec<Real> = self.rows.iter().map(|r| r.time_s).collect();
        let segments = self.rows.first().map_or(0, |r| r.left_pressure_pa.len());
        let per_segment: Vec<(String, Vec<Real>)> = (0..segments)
            .map(|k| {
                (
                    format!("s{}", k + 1),
                    self.rows
                        .iter()
                        .map(|r| 0.5 * (r.left_pressure_pa[k] + r.right_pressure_pa[k]))
                        .collect(),
                )
            })
            .collect();
        png(
            "pressure_segments.png",
            output::lines_png(
                &dir.join("pressure_segments.png"),
                "normal pressure per hopper segment (mean of both walls)",
                "time (s)",
                "pressure (Pa)",
                &times,
                &per_segment,
                false,
            ),
        )?;
        let index: Vec<Real> = (1..=segments).map(|k| k as Real).collect();
        let mean = &summary.mean_segment_pressure_pa;
        let profile = vec![
            ("left wall".to_string(), mean.left.clone()),
            ("right wall".to_string(), mean.right.clone()),
            (
                "mean".to_string(),
                mean.left
                    .iter()
                    .zip(&mean.right)
                    .map(|(a, b)| 0.5 * (a + b))
                    .collect(),
            ),
        ];
        png(
            "pressure_profile.png",
            output::lines_png(
                &dir.join("pressure_profile.png"),
                "average normal pressure along the hopper wall",
                "segment (s1 at the outlet)",
                "pressure (Pa)",
                &index,
                &profile,
                true,
            ),
        )?;
        let rate = vec![(
            "particles/s".to_string(),
            self.rows.iter().map(|r| r.particles_per_s).collect(),
        )];
        png(
            "discharge_rate.png",
            output::lines_png(
                &dir.join("discharge_rate.png"),
                "discharge rate",
                "time (s)",
                "particles/s",
                &times,
                &rate,
                false,
            ),
        )?;
        Ok(())
    }

    /// `timeseries.csv`: one row per output interval.
    pub fn write_csv(&self, path: &Path) -> Result<(), SimulateError> {
        let segments = self.rows.first().map_or(0, |r| r.left_pressure_pa.len());
        let mut text = String::from("time_s,discharged_particles,discharged_mass_kg,particles_per_s,mass_kg_per_s,particles_in_silo,insert_force_z_n,insert_vertex_angle_deg,insert_height_m");
        for side in ["left", "right"] {
            for k in 1..=segments {
                text.push_str(&format!(",{side}_s{k}_pa"));
            }
        }
        text.push('\n');
        for r in &self.rows {
            text.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}",
                r.time_s,
                r.discharged_particles,
                r.discharged_mass_kg,
                r.particles_per_s,
                r.mass_kg_per_s,
                r.particles_in_silo,
                r.insert_force_z_n,
                r.insert_vertex_angle_deg,
                r.insert_height_m
            ));
            for p in r.left_pressure_pa.iter().chain(&r.right_pressure_pa) {
                text.push_str(&format!(",{p}"));
            }
            text.push('\n');
        }
        std::fs::write(path, text).map_err(output_error(path))
    }

    /// A VTK file of the particles in the silo now.
    pub fn write_vtk(&self, path: &Path) -> Result<(), SimulateError> {
        let p = &self.silo.world.particles;
        let active: Vec<usize> = (0..p.len()).filter(|&i| p.is_active(i)).collect();
        let positions: Vec<[Real; 3]> = active
            .iter()
            .map(|&i| [p.position[i].x, p.position[i].y, p.position[i].z])
            .collect();
        let velocities: Vec<[Real; 3]> = active
            .iter()
            .map(|&i| [p.velocity[i].x, p.velocity[i].y, p.velocity[i].z])
            .collect();
        let radius: Vec<Real> = active.iter().map(|&i| p.radius[i]).collect();
        let layer: Vec<u8> = active.iter().map(|&i| p.layer[i]).collect();
        output::write_vtk(path, &positions, &velocities, &radius, &layer)
            .map_err(output_error(path))
    }
}

pub use crate::progress::Progress;
pub use discharge_loop::{simulate, simulate_among, simulate_resumed, simulate_with};
pub use partners::{Alone, Partners};
