//! `silo-dem experiment PLAN.yaml --out DIR [--record FILE.mcap]`: a one-run live sweep.

use std::path::PathBuf;

use anyhow::{Context, Result};

use silo_dem::config::ParameterValue;
use silo_dem::experiment::{output, run_experiment, ExperimentOptions, Plan};

use super::{recording, RecordArgs};

#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// The plan: settle_s, hold_s, optional config/set, and steps or grid (README, "Experiments").
    pub plan: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/experiment")]
    pub out: PathBuf,
    /// Worker threads (0 = all cores); overrides solver.threads.
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<i64>,
    /// Record the run's topics into this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
}

pub fn run(args: ExperimentArgs) -> Result<()> {
    let mut plan = Plan::from_file(&args.plan)?;
    if let Some(threads) = args.threads {
        plan.config
            .set_parameter("solver.threads", &ParameterValue::Integer(threads))
            .with_context(|| format!("--threads {threads}"))?;
    }
    // Before the recorder: a bad --out must not leave an empty recording behind.
    silo_dem::output_path::check_dir(&args.out)?;
    let record = RecordArgs {
        record: args.record.clone(),
        record_bag: None,
        record_particles_every: None,
        set_at: Vec::new(),
    };
    #[cfg(any(feature = "record", feature = "ros"))]
    silo_dem::interrupt::install()?;
    let (recorder, mut tap, _stop) = recording::start(&record)?;
    if let Some(tap) = &tap {
        tap.parameters(0.0, &plan.config);
    }
    let events = tap.clone();
    let options = ExperimentOptions {
        out_dir: Some(args.out.clone()),
        progress: true,
    };
    let experiment = run_experiment(
        &plan,
        &options,
        |telemetry, run| {
            if let Some(tap) = tap.as_mut() {
                tap.telemetry(telemetry, run);
            }
        },
        |run, changes| {
            if let Some(tap) = &events {
                tap.parameter_change(run.silo.world.time, changes);
            }
        },
    )?;
    output::write_outputs(&args.out, &experiment)?;
    let summary = experiment.run.summary(false);
    recording::finish(recorder, tap.as_ref(), &summary)?;
    for s in &experiment.steps {
        println!(
            "step {}: {:.1} ± {:.1} particles/s ({:.4} kg/s) over t = {:.2}..{:.2} s; insert force {:.2} N; low-speed zone {:.1} %",
            s.index,
            s.discharge_rate_particles_per_s,
            s.discharge_rate_se_particles_per_s,
            s.mass_rate_kg_per_s,
            s.t_start_s,
            s.t_end_s,
            s.insert_force_n,
            100.0 * s.low_speed_area_fraction
        );
    }
    println!(
        "{} of {} steps in {:.0} s wall; outputs in {}",
        experiment.steps.len(),
        plan.steps.len(),
        experiment.wall_seconds,
        args.out.display()
    );
    super::exit_if_interrupted();
    Ok(())
}
