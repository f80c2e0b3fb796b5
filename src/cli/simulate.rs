//! `silo-dem simulate`: fill, discharge and measure, with recording and `--set-at` changes.

use std::path::PathBuf;

use anyhow::{Context, Result};

use silo_dem::config::ParameterValue;
use silo_dem::flag_values::positive_seconds;
use silo_dem::simulate::{simulate_with, SimulateOptions};

use super::{recording, ConfigArgs, RecordArgs};

#[derive(clap::Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Simulated discharge time (s); default: until empty (at most 30 s).
    #[arg(long, allow_hyphen_values = true, value_parser = positive_seconds)]
    pub duration: Option<f64>,
    /// Output directory.
    #[arg(long, default_value = "out/simulate")]
    pub out: PathBuf,
    /// Worker threads (0 = all cores); overrides solver.threads.
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<i64>,
    /// Write VTK particle files every this many simulated seconds.
    #[arg(long = "vtk-every", allow_hyphen_values = true, value_parser = positive_seconds)]
    pub vtk_every: Option<f64>,
    /// Publish the particle state over iceoryx2 shared memory during the discharge, every
    /// shm.publish_every_steps steps (see README, "Shared memory").
    #[arg(long)]
    pub shm: bool,
    /// The iceoryx2 service of --shm.
    #[arg(long = "shm-service", default_value = "silo_dem/simulate/particles")]
    pub shm_service: String,
    #[command(flatten)]
    pub record: RecordArgs,
}

pub fn run(args: SimulateArgs) -> Result<()> {
    let SimulateArgs {
        config,
        duration,
        out,
        threads,
        vtk_every,
        shm,
        shm_service,
        record,
    } = args;
    let mut config = config.resolve()?.with_preset_applied()?;
    if let Some(threads) = threads {
        // The same range check as the key solver.threads.
        config
            .set_parameter("solver.threads", &ParameterValue::Integer(threads))
            .with_context(|| format!("--threads {threads}"))?;
    }
    let options = SimulateOptions {
        duration,
        out_dir: Some(out.clone()),
        vtk_every,
        progress: true,
        shm_service: shm.then_some(shm_service),
    };
    let mut schedule = config.live_schedule(&record.set_at)?.into_iter().peekable();
    // Before the recorders: a bad --out must not leave an empty recording behind.
    silo_dem::output_path::check_dir(&out)?;
    let (recorder, mut tap, stop) = recording::start(&record)?;
    if let Some(tap) = &tap {
        tap.parameters(0.0, &config);
    }
    let events = tap.clone();
    let summary = simulate_with(
        &config,
        &options,
        |telemetry, run| {
            if let Some(tap) = tap.as_mut() {
                tap.telemetry(telemetry, run);
            }
        },
        |run| {
            while let Some((time, changes)) =
                schedule.next_if(|(time, _)| run.silo.discharge_time() >= *time)
            {
                match run.set_live_parameters(&changes) {
                    Ok(()) => {
                        log::info!("t = {time} s: set {changes:?}");
                        if let Some(tap) = &events {
                            tap.parameter_change(run.silo.world.time, &changes);
                        }
                    }
                    Err(e) => log::warn!("--set-at {time}: {e}"),
                }
            }
            !stop.load(std::sync::atomic::Ordering::Relaxed)
        },
    )?;
    recording::finish(recorder, tap.as_ref(), &summary)?;
    println!(
        "discharged {} of {} particles in {:.2} s: {:.1} particles/s ({:.4} kg/s, {}); low-speed zone {:.1} %; {:.1} ns/particle-step, real-time factor {:.4} (preset {})",
        summary.discharged_particles,
        summary.initial_particles,
        summary.simulated_discharge_s,
        summary.discharge_rate_particles_per_s,
        summary.mass_rate_kg_per_s,
        summary.rate_window,
        100.0 * summary.low_speed_area_fraction,
        summary.ns_per_particle_step,
        summary.real_time_factor,
        summary.preset
    );
    println!("outputs in {}", out.display());
    super::exit_if_interrupted();
    Ok(())
}
