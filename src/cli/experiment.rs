//! `silo-dem experiment PLAN.yaml --out DIR [--record FILE.mcap]`: a one-run live sweep.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use silo_dem::config::ParameterValue;
use silo_dem::experiment::{output, run_experiment, ExperimentOptions, Plan, StepResult};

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
    /// Play the plan against this running node (fully qualified, e.g. /silo_dem) through its
    /// parameter services, measuring from its topics; ROS domain from ROS_DOMAIN_ID.
    #[arg(long, value_name = "NODE")]
    pub node: Option<String>,
}

pub fn run(args: ExperimentArgs) -> Result<()> {
    let mut plan = Plan::from_file(&args.plan)?;
    if let Some(node) = &args.node {
        return on_node(&args, &plan, node);
    }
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
    print_closing(
        &experiment.steps,
        plan.steps.len(),
        None,
        experiment.wall_seconds,
        &args.out,
    );
    super::exit_if_interrupted();
    Ok(())
}

/// `--node`: the plan's steps through the node's parameter services.
#[cfg(feature = "ros")]
fn on_node(args: &ExperimentArgs, plan: &Plan, node: &str) -> Result<()> {
    use silo_dem::experiment::on_node::{run_on_node, NodeTarget};
    if !node.starts_with('/') {
        anyhow::bail!("--node '{node}': give the fully qualified node name, e.g. /silo_dem");
    }
    if args.threads.is_some() || args.record.is_some() {
        anyhow::bail!("--threads and --record apply to the batch run, not to --node (record the node with its own --record)");
    }
    log::warn!(
        "--node {node}: the plan's config/set (start-up configuration) are ignored; the node runs its own"
    );
    let domain = match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .with_context(|| format!("ROS_DOMAIN_ID='{v}' is not a domain id (0..=232)"))?,
        _ => 0,
    };
    silo_dem::output_path::check_dir(&args.out)?;
    silo_dem::interrupt::install()?;
    let target = NodeTarget {
        node: node.to_string(),
        domain,
        timeout: std::time::Duration::from_secs(30),
        progress: true,
    };
    let experiment = run_on_node(plan, &target)?;
    let json = serde_json::json!({
        "steps": &experiment.steps,
        "interrupted": experiment.interrupted,
        "node": node,
        "wall_seconds": experiment.wall_seconds,
    });
    output::write_records(&args.out, &json, &experiment.steps, &experiment.rows)?;
    print_closing(
        &experiment.steps,
        plan.steps.len(),
        Some(node),
        experiment.wall_seconds,
        &args.out,
    );
    super::exit_if_interrupted();
    Ok(())
}

/// The closing lines of both paths: one a measured step, then how many of the plan's steps
/// ran (`on` the node, for `--node`), in what wall time, and where the outputs are. The node
/// publishes no velocity field, so its lines have no low-speed zone.
fn print_closing(
    steps: &[StepResult],
    planned: usize,
    on: Option<&str>,
    wall_seconds: f64,
    out: &Path,
) {
    for s in steps {
        let low_speed = match on {
            None => format!(
                "; low-speed zone {:.1} %",
                100.0 * s.low_speed_area_fraction
            ),
            Some(_) => String::new(),
        };
        println!(
            "step {}: {:.1} ± {:.1} particles/s ({:.4} kg/s) over t = {:.2}..{:.2} s; insert force {:.2} N{low_speed}",
            s.index,
            s.discharge_rate_particles_per_s,
            s.discharge_rate_se_particles_per_s,
            s.mass_rate_kg_per_s,
            s.t_start_s,
            s.t_end_s,
            s.insert_force_n,
        );
    }
    let on = on.map_or(String::new(), |node| format!(" on {node}"));
    println!(
        "{} of {planned} steps{on} in {wall_seconds:.0} s wall; outputs in {}",
        steps.len(),
        out.display()
    );
}

#[cfg(not(feature = "ros"))]
fn on_node(_: &ExperimentArgs, _: &Plan, node: &str) -> Result<()> {
    anyhow::bail!("--node {node} needs the ros feature (this build has none)")
}
