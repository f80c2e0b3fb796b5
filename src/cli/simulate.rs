//! `silo-dem simulate`: fill, discharge and measure, with recording and `--set-at` changes.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use silo_dem::config::Config;
use silo_dem::config::ParameterValue;
use silo_dem::flag_values::positive_seconds;
use silo_dem::simulate::{simulate_among, simulate_resumed, Alone, Partners, Run, SimulateOptions};
use silo_dem::snapshot::Telemetry;

use super::{recording, ConfigArgs, RecordArgs};

#[derive(clap::Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Simulated discharge time (s); default: until empty (at most 30 s).
    #[arg(long, allow_hyphen_values = true, value_parser = positive_seconds)]
    pub duration: Option<f64>,
    /// Output directory [default: out/simulate].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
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
    /// Write the silo's state to DIR/checkpoint-step-N.ckpt every this many simulated seconds
    /// of discharge (needs --out DIR); --resume continues from one, at any rank count.
    #[arg(long = "checkpoint-every", alias = "checkpoint-every-s", value_name = "S",
          allow_hyphen_values = true, value_parser = positive_seconds)]
    pub checkpoint_every: Option<f64>,
    /// Continue the discharge saved in this checkpoint (of --checkpoint-every, written with
    /// this configuration) to the run's end instead of filling; outputs from its time on.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
}

/// The output directory when --out is not given.
const DEFAULT_OUT: &str = "out/simulate";

pub fn run(args: SimulateArgs) -> Result<()> {
    if args.checkpoint_every.is_some() && args.out.is_none() {
        bail!("--checkpoint-every needs --out DIR: the directory the checkpoints are written to");
    }
    #[cfg(feature = "mpi")]
    if silo_dem::domain::launched_by_mpirun() {
        return ranks::run(args);
    }
    let config = resolve(&args.config, args.threads)?;
    let resumed = resume(args.resume.as_deref(), &config)?;
    simulate_as(args, config, resumed, &mut Alone::default())
}

/// The checkpoint of `--resume`, loaded and checked against `config` (before any work).
fn resume(path: Option<&Path>, config: &Config) -> Result<Option<Run>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let run = Run::resume(config, path).with_context(|| format!("--resume {}", path.display()))?;
    Ok(Some(run))
}

/// The configuration with the presets applied and `--threads` as `solver.threads`.
fn resolve(config: &ConfigArgs, threads: Option<i64>) -> Result<Config> {
    let mut config = config.resolve()?.with_preset_applied()?;
    if let Some(threads) = threads {
        // The same range check as the key solver.threads.
        config
            .set_parameter("solver.threads", &ParameterValue::Integer(threads))
            .with_context(|| format!("--threads {threads}"))?;
    }
    Ok(config)
}

/// The run with `partners` (the other MPI ranks, or none): only the writer (rank 0) records
/// and prints.
fn simulate_as<P: Partners>(
    args: SimulateArgs,
    config: Config,
    resumed: Option<Run>,
    partners: &mut P,
) -> Result<()> {
    let SimulateArgs {
        duration,
        out,
        vtk_every,
        shm,
        shm_service,
        record,
        checkpoint_every,
        ..
    } = args;
    let out = out.unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    let writer = partners.writes_outputs();
    let options = SimulateOptions {
        duration,
        out_dir: Some(out.clone()),
        vtk_every,
        progress: true,
        shm_service: shm.then_some(shm_service),
        checkpoint_every,
    };
    let mut schedule = config.live_schedule(&record.set_at)?.into_iter().peekable();
    // Before the recorders: a bad --out must not leave an empty recording behind.
    silo_dem::output_path::check_dir(&out)?;
    // The other ranks record nothing; they keep the stop flag of SIGINT/SIGTERM.
    let quiet = RecordArgs {
        record: None,
        record_bag: None,
        ..record.clone()
    };
    let (recorder, mut tap, stop) = recording::start(if writer { &record } else { &quiet })?;
    if let Some(tap) = &tap {
        tap.parameters(0.0, &config);
    }
    let events = tap.clone();
    let on_telemetry = |telemetry: &Telemetry, run: &Run| {
        if let Some(tap) = tap.as_mut() {
            tap.telemetry(telemetry, run);
        }
    };
    let before_step = |run: &mut Run| {
        // Every rank reads the same schedule and the same discharge time: the change
        // acts at the same step on all of them.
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
    };
    let summary = match resumed {
        Some(run) => simulate_resumed(run, &config, &options, partners, on_telemetry, before_step),
        None => simulate_among(&config, &options, partners, on_telemetry, before_step),
    }?;
    if !writer {
        // Every rank exits with the code of an interrupted run (mpirun reports the first).
        super::exit_if_interrupted();
        return Ok(());
    }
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
    if let Some(time) = summary.resumed_at_s {
        println!("resumed at t = {time:.3} s of discharge: the time series and fields cover the time after it");
    }
    println!("outputs in {}", out.display());
    super::exit_if_interrupted();
    Ok(())
}

/// `simulate` over MPI ranks: the cylindrical silo only, one thread per rank; rank 0 writes.
#[cfg(feature = "mpi")]
mod ranks {
    use anyhow::{bail, Result};
    use mpi::traits::Communicator;
    use silo_dem::domain::simulate::{check, Ranks};
    use silo_dem::domain::DomainError;
    use silo_dem::simulate::SimulateError;

    use super::SimulateArgs;

    pub fn run(args: SimulateArgs) -> Result<()> {
        let Some(universe) = mpi::initialize() else {
            bail!("MPI was initialised already");
        };
        if let Some(threads) = args.threads.filter(|&t| t != 1) {
            bail!(
                "--threads = {threads} is out of range [1, 1] under mpirun: each rank runs one thread (start more ranks instead)"
            );
        }
        let mut config = super::resolve(&args.config, args.threads)?;
        if config.solver.threads == 0 {
            // "All cores" is one thread per rank: the ranks are the workers.
            config.solver.threads = 1;
        }
        check(&config)?;
        // Every rank reads the checkpoint and refuses a bad one alike, before any work.
        let resumed = super::resume(args.resume.as_deref(), &config)?;
        let mut ranks = Ranks::new(universe.world());
        match super::simulate_as(args, config, resumed, &mut ranks) {
            Ok(()) => {
                if let Some(line) = ranks.report() {
                    println!("{line}");
                }
                Ok(())
            }
            // Every rank refuses the same input alike (a slab thinner than the halo).
            Err(error)
                if matches!(
                    error.downcast_ref::<SimulateError>(),
                    Some(SimulateError::Domain(DomainError::OutOfRange { .. }))
                ) =>
            {
                Err(error)
            }
            // A failure on one rank would leave the others waiting for it.
            Err(error) => {
                log::error!("{error:#}");
                universe.world().abort(1)
            }
        }
    }
}
