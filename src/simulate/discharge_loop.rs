//! The discharge loop of `silo-dem simulate`: fill, discharge until the duration or empty,
//! outputs, with the telemetry, live changes and stop requests of the caller.

use crate::config::Config;
use crate::progress::Progress;
use crate::snapshot::Telemetry;

use super::{output_error, Alone, Partners, Run, SimulateError, SimulateOptions, Summary};

/// The shared-memory particle stream of a `simulate` run (`--shm`).
struct ShmStream {
    #[cfg(feature = "shm")]
    stream: Option<crate::shm::ParticleStream>,
}

impl ShmStream {
    fn open(config: &Config, options: &SimulateOptions, run: &Run) -> Self {
        #[cfg(feature = "shm")]
        {
            let stream = crate::shm::ParticleStream::open(
                options.shm_service.as_deref(),
                &config.shm,
                run.silo.world.particles.len(),
            );
            Self { stream }
        }
        #[cfg(not(feature = "shm"))]
        {
            let _ = run;
            if options.shm_service.is_some() && config.shm.enabled {
                log::warn!("shared memory: this build has no `shm` feature; the particle state is not published");
            }
            Self {}
        }
    }

    fn publish_if_due(&mut self, run: &Run) {
        #[cfg(feature = "shm")]
        if let Some(stream) = self.stream.as_mut() {
            let world = &run.silo.world;
            if stream.is_due(world.step_count) {
                let frame = crate::shm::silo_frame(&run.silo, world.step_count, world.time);
                if let Err(e) = stream.publish(&world.particles, &frame) {
                    log::warn!("shared memory: {e}");
                }
            }
        }
        #[cfg(not(feature = "shm"))]
        let _ = run;
    }
}

/// Runs the whole scenario: fill, discharge until `duration` or empty, outputs.
pub fn simulate(
    config: &Config,
    options: &SimulateOptions,
    on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
) -> Result<Summary, SimulateError> {
    simulate_with(config, options, on_telemetry, |_| true)
}

/// As [`simulate`], with `before_step` called before every discharge step: it may change the
/// run (live parameters, [`Run::set_live_parameters`]) and returns false to end the discharge
/// there (a stop request); the summary and outputs are written as for a run that ran out.
/// A SIGINT/SIGTERM ([`crate::interrupt`]) stops the fill or the discharge the same way, and
/// the summary says `"interrupted": true`.
pub fn simulate_with(
    config: &Config,
    options: &SimulateOptions,
    on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
    before_step: impl FnMut(&mut Run) -> bool + Send,
) -> Result<Summary, SimulateError> {
    simulate_among(
        config,
        options,
        &mut Alone::default(),
        on_telemetry,
        before_step,
    )
}

/// As [`simulate_with`], with `partners` (the other MPI ranks): only the process that
/// [`Partners::writes_outputs`] writes outputs, progress and telemetry; the others return
/// their own (partial) summary.
pub fn simulate_among<P: Partners>(
    config: &Config,
    options: &SimulateOptions,
    partners: &mut P,
    on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
    before_step: impl FnMut(&mut Run) -> bool + Send,
) -> Result<Summary, SimulateError> {
    simulate_from(None, config, options, partners, on_telemetry, before_step)
}

/// As [`simulate_among`], continuing `run` ([`Run::resume`]: a checkpoint loaded and checked
/// against `config`) instead of filling: the discharge goes on from the checkpoint's time to
/// the same end (`duration`, or empty), every output written from that time on.
pub fn simulate_resumed<P: Partners>(
    run: Run,
    config: &Config,
    options: &SimulateOptions,
    partners: &mut P,
    on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
    before_step: impl FnMut(&mut Run) -> bool + Send,
) -> Result<Summary, SimulateError> {
    simulate_from(
        Some(run),
        config,
        options,
        partners,
        on_telemetry,
        before_step,
    )
}

/// The fill (or the `resumed` run), the discharge and the outputs.
fn simulate_from<P: Partners>(
    resumed: Option<Run>,
    config: &Config,
    options: &SimulateOptions,
    partners: &mut P,
    mut on_telemetry: impl FnMut(&Telemetry, &Run) + Send,
    mut before_step: impl FnMut(&mut Run) -> bool + Send,
) -> Result<Summary, SimulateError> {
    let writer = partners.writes_outputs();
    let out_dir = options.out_dir.as_ref().filter(|_| writer);
    if let Some(dir) = out_dir {
        crate::output_path::check_dir(dir)?;
    }
    let mut progress = Progress::new(options.progress && writer);
    let mut run = match resumed {
        Some(run) => {
            log::info!(
                "resumed {} particles at t = {:.3} s of discharge (step {})",
                run.silo.world.particles.active_count(),
                run.silo.discharge_time(),
                run.silo.world.step_count
            );
            run
        }
        None => {
            let cache = partners.fill_cache(config);
            let run = Run::start_showing_with_cache(config, &mut progress, cache)?;
            log::info!(
                "filled {} particles in {:.1} s (fill top {:.3} m); discharging",
                run.silo.initial_count,
                run.fill_wall_seconds,
                run.silo.fill_top
            );
            run
        }
    };
    let limit = options.duration.unwrap_or(30.0);
    let vtk_interval = options
        .vtk_every
        .map(|s| ((s / config.time_step_s).round() as u64).max(1));
    if let (Some(dir), Some(_)) = (out_dir, vtk_interval) {
        std::fs::create_dir_all(dir.join("vtk")).map_err(output_error(dir))?;
    }
    // Every rank knows the checkpoint steps and the path (the gather is collective); the
    // writer alone writes.
    let checkpoints = options.out_dir.as_ref().zip(
        options
            .checkpoint_every
            .map(|s| ((s / config.time_step_s).round() as u64).max(1)),
    );
    // A run stopped as unstable leaves its last state beside its other outputs (the
    // writer's only: the other ranks' would race for the same file).
    run.silo.world.settings.failure_checkpoint_dir = match out_dir {
        Some(dir) => Some(dir.clone()),
        None if writer => run.silo.world.settings.failure_checkpoint_dir.take(),
        None => None,
    };
    partners.start(&mut run)?;
    let shm_every = (options.shm_service.is_some() && config.shm.enabled)
        .then_some(config.shm.publish_every_steps.max(1));
    let needs_state = move |step: u64| {
        vtk_interval.is_some_and(|every| step.is_multiple_of(every))
            || shm_every.is_some_and(|every| step.is_multiple_of(every))
    };
    let clogged = partners.enter(|partners| -> Result<bool, SimulateError> {
        // A resumed run numbers its VTK files on from those written before the checkpoint.
        let mut vtk_count = vtk_interval.map_or(0, |every| {
            let now = run.silo.world.step_count;
            now / every - (now - run.discharge_steps()) / every
        });
        // Created here, on the thread that runs the loop: the publisher is not `Send`.
        let mut particle_stream = writer.then(|| ShmStream::open(config, options, &run));
        while run.silo.discharge_time() < limit {
            // An interrupted fill skips the discharge: its outputs are written at once.
            let go_on = !crate::interrupt::requested() && before_step(&mut run);
            if !partners.all_go_on(go_on) {
                log::info!(
                    "stopped at t = {:.3} s of discharge",
                    run.silo.discharge_time()
                );
                return Ok(false);
            }
            let telemetry = partners.step(&mut run, &needs_state)?;
            if let Some(stream) = particle_stream.as_mut() {
                stream.publish_if_due(&run);
            }
            if let Some(telemetry) = telemetry {
                if writer {
                    on_telemetry(&telemetry, &run);
                    let detail = format!(
                        "{} discharged, {} in silo",
                        telemetry.discharge.cumulative_particles,
                        telemetry.discharge.particles_in_silo
                    );
                    let t = run.silo.discharge_time();
                    let until_empty = options.duration.is_none() && !config.discharge.recirculate;
                    let done = crate::progress::discharge_fraction(
                        t,
                        limit,
                        until_empty,
                        run.discharged_fraction(),
                    );
                    progress.update("discharge", t, Some(done), &detail);
                }
                let (done, jammed) = partners.writers_verdict(run.finished());
                if done && options.duration.is_none() {
                    partners.after_outputs(&mut run);
                    return Ok(jammed);
                }
            }
            if let (Some(dir), Some(every)) = (out_dir, vtk_interval) {
                if run.silo.world.step_count.is_multiple_of(every) {
                    run.write_vtk(
                        &dir.join("vtk")
                            .join(format!("particles_{vtk_count:05}.vtk")),
                    )?;
                    vtk_count += 1;
                }
            }
            partners.after_outputs(&mut run);
            if let Some((dir, every)) = checkpoints {
                if run.discharge_steps().is_multiple_of(every) {
                    let name = format!("checkpoint-step-{}.ckpt", run.silo.world.step_count);
                    partners.save_checkpoint(&mut run, &dir.join(name))?;
                }
            }
        }
        Ok(false)
    })?;
    progress.finish();
    partners.finish(&mut run);
    let summary = run.summary(clogged);
    if let Some(dir) = out_dir {
        run.write_outputs(dir, &summary)?;
    }
    Ok(summary)
}
