//! `silo-dem experiment PLAN.yaml`: one recirculating run that visits the plan's insert
//! settings in turn and measures each one. Per step: apply the live change
//! ([`Run::set_live_parameters`], as the node does), step until the insert has arrived,
//! discard `settle_s`, measure for `hold_s` ([`measure::Window`]). The plan is checked whole
//! before the fill ([`plan::Plan`]); outputs are written by [`output`].

pub mod measure;
#[cfg(feature = "ros")]
pub mod on_node;
pub mod output;
pub mod plan;
pub mod samples;

use std::path::PathBuf;
use std::time::Instant;

use thiserror::Error;

use crate::config::ParameterValue;
use crate::error::ConfigError;
use crate::math::Real;
use crate::simulate::{Progress, Run, SimulateError};
use crate::snapshot::Telemetry;

pub use measure::StepResult;
pub use plan::{Plan, Step};

#[derive(Debug, Error)]
pub enum ExperimentError {
    /// A plan refused before anything runs: `what` names the step and the key.
    #[error("{what}: {reason}")]
    Plan { what: String, reason: String },
    #[error("step {index}: {source}")]
    Set { index: usize, source: ConfigError },
    /// The run itself (the silo, its output paths and files) failed, as in `simulate`.
    #[error(transparent)]
    Simulate(#[from] SimulateError),
}

#[derive(Clone, Debug, Default)]
pub struct ExperimentOptions {
    /// Checked (created and probe-written) before the fill.
    pub out_dir: Option<PathBuf>,
    pub progress: bool,
}

/// A finished (or interrupted) experiment: the step records and the run behind them.
pub struct Experiment {
    pub steps: Vec<StepResult>,
    /// Stopped by SIGINT/SIGTERM: `steps` holds the steps measured in full.
    pub interrupted: bool,
    pub run: Run,
    pub wall_seconds: Real,
}

/// Where a step is.
#[derive(Clone, Copy, PartialEq)]
enum Phase {
    Moving,
    Settling,
    Measuring,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Moving => "moving",
            Phase::Settling => "settling",
            Phase::Measuring => "measuring",
        }
    }
}

/// Runs the plan. `on_telemetry` sees every closed output interval (a recorder's tap),
/// `on_change` every step's change as it is applied.
pub fn run_experiment(
    plan: &Plan,
    options: &ExperimentOptions,
    mut on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
    mut on_change: impl FnMut(&Run, &[(String, ParameterValue)]) + Send,
) -> Result<Experiment, ExperimentError> {
    if let Some(dir) = &options.out_dir {
        crate::output_path::check_dir(dir).map_err(SimulateError::from)?;
    }
    let clock = Instant::now();
    let mut progress = Progress::new(options.progress);
    let mut run = Run::start_showing(&plan.config, &mut progress).map_err(SimulateError::from)?;
    if let Some(dir) = &options.out_dir {
        run.silo.world.settings.failure_checkpoint_dir = Some(dir.clone());
    }
    let total: Real = plan.steps.iter().map(|s| s.settle_s + s.hold_s).sum();
    let count = plan.steps.len();
    let pool = run.silo.world.pool();
    let (steps, interrupted) = pool.install(|| -> Result<_, ExperimentError> {
        let mut results = Vec::with_capacity(count);
        let mut measured = 0.0;
        for (index, step) in plan.steps.iter().enumerate() {
            if crate::interrupt::requested() {
                return Ok((results, true));
            }
            run.set_live_parameters(&step.set)
                .map_err(|source| ExperimentError::Set { index, source })?;
            on_change(&run, &step.set);
            let t_set = run.silo.discharge_time();
            log::info!("step {index}: set {:?} at t = {t_set:.3} s", step.set);
            let mut phase = Phase::Moving;
            let mut t_arrived = t_set;
            let mut window: Option<measure::Window> = None;
            loop {
                let now = run.silo.discharge_time();
                match phase {
                    Phase::Moving if !run.silo.insert_kinematics.moving() => {
                        t_arrived = now;
                        phase = Phase::Settling;
                        continue;
                    }
                    Phase::Settling if now - t_arrived >= step.settle_s - 1e-12 => {
                        window = Some(measure::Window::open(&run));
                        phase = Phase::Measuring;
                        continue;
                    }
                    Phase::Measuring
                        if now - window.as_ref().map_or(now, |w| w.t_start)
                            >= step.hold_s - 1e-12 =>
                    {
                        break;
                    }
                    _ => {}
                }
                if crate::interrupt::requested() {
                    log::info!("stopped at t = {now:.3} s, in step {index}");
                    return Ok((results, true));
                }
                let telemetry = run.step().map_err(SimulateError::from)?;
                if let Some(telemetry) = telemetry {
                    on_telemetry(&telemetry, &run);
                    if let (Some(w), Some(row)) = (window.as_mut(), run.rows.last()) {
                        w.add(&run, row);
                    }
                    // Settling and measuring count towards the plan's total; moves do not.
                    let done = measured
                        + match phase {
                            Phase::Moving => 0.0,
                            _ => now - t_arrived,
                        };
                    let detail = format!("step {}/{count} {}", index + 1, phase.name());
                    progress.update("experiment", done, Some(total), &detail);
                }
            }
            let result = window.expect("the measuring phase opened a window").close(
                &run,
                index,
                &step.set,
                (t_set, t_arrived),
            );
            result.log_measured();
            results.push(result);
            measured += step.settle_s + step.hold_s;
        }
        Ok((results, false))
    })?;
    progress.finish();
    Ok(Experiment {
        steps,
        interrupted,
        run,
        wall_seconds: clock.elapsed().as_secs_f64(),
    })
}
