//! The `silo-dem` command line: argument parsing and wiring only.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use silo_dem::config::Config;
use silo_dem::simulate::{simulate, SimulateOptions};

#[derive(Parser)]
#[command(
    name = "silo-dem",
    version,
    about = "DEM simulation of granular silo discharge with an inverted-cone insert"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct ConfigArgs {
    /// YAML configuration file (keys not given keep the paper's defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one key, e.g. --set insert.vertex_angle_deg=90 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ConfigArgs {
    fn resolve(&self) -> Result<Config> {
        let mut config = match &self.config {
            Some(path) => Config::from_yaml_file(path)?,
            None => Config::paper(),
        };
        for assignment in &self.set {
            config
                .apply_override(assignment)
                .with_context(|| format!("--set {assignment}"))?;
        }
        config.validate()?;
        Ok(config)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Fill, discharge and measure the silo (default: the paper's, 60° insert at 0.06 m).
    Simulate {
        #[command(flatten)]
        config: ConfigArgs,
        /// Simulated discharge time (s); default: until empty (at most 30 s).
        #[arg(long)]
        duration: Option<f64>,
        /// Output directory.
        #[arg(long, default_value = "out/simulate")]
        out: PathBuf,
        /// Worker threads (0 = all cores); overrides solver.threads.
        #[arg(long)]
        threads: Option<u64>,
        /// Write VTK particle files every this many simulated seconds.
        #[arg(long = "vtk-every")]
        vtk_every: Option<f64>,
    },
    /// Solver speed on dense beds: ns per particle-step, particle-steps/s.
    Bench {
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// The last line is one JSON object.
        #[arg(long)]
        json: bool,
        /// Timed steps per case.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Particles in the 3D box case.
        #[arg(long = "box-particles", default_value_t = 32000)]
        box_particles: usize,
    },
    /// Print the resolved configuration, or every key with its range.
    Config {
        #[command(flatten)]
        config: ConfigArgs,
        /// List every key, its type, range and whether it can be changed live.
        #[arg(long)]
        keys: bool,
    },
}

fn main() -> Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate {
            config,
            duration,
            out,
            threads,
            vtk_every,
        } => {
            let mut config = config.resolve()?;
            if let Some(threads) = threads {
                config.solver.threads = threads;
            }
            let options = SimulateOptions {
                duration,
                out_dir: Some(out.clone()),
                vtk_every,
                progress: true,
            };
            let summary = simulate(&config, &options, |_, _| {})?;
            println!(
                "discharged {} of {} particles in {:.2} s: {:.1} particles/s ({:.4} kg/s, {}); low-speed zone {:.1} %; {:.1} ns/particle-step, real-time factor {:.4}",
                summary.discharged_particles,
                summary.initial_particles,
                summary.simulated_discharge_s,
                summary.discharge_rate_particles_per_s,
                summary.mass_rate_kg_per_s,
                summary.rate_window,
                100.0 * summary.low_speed_area_fraction,
                summary.ns_per_particle_step,
                summary.real_time_factor
            );
            println!("outputs in {}", out.display());
        }
        Command::Bench {
            threads,
            json,
            steps,
            box_particles,
        } => {
            let cases = [
                silo_dem::bench::paper_planar(threads, steps * 5)?,
                silo_dem::bench::box_3d(box_particles, threads, steps)?,
            ];
            for case in &cases {
                println!(
                    "{}: {} particles, {} threads: ns_per_particle_step {:.1}, particle_steps_per_s {:.3e} ({} neighbour rebuilds in {} steps)",
                    case.case, case.particles, case.threads, case.ns_per_particle_step, case.particle_steps_per_s, case.neighbor_rebuilds, case.steps
                );
                for (stage, seconds) in &case.stage_seconds {
                    println!(
                        "    {stage:>16}: {:5.1} %",
                        100.0 * seconds
                            / case
                                .stage_seconds
                                .iter()
                                .map(|s| s.1)
                                .sum::<f64>()
                                .max(1e-12)
                    );
                }
            }
            if json {
                let value = serde_json::json!({
                    "threads": threads,
                    "ns_per_particle_step": cases[0].ns_per_particle_step,
                    "particle_steps_per_s": cases[0].particle_steps_per_s,
                    "cases": cases,
                });
                println!("{value}");
            }
        }
        Command::Config { config, keys } => {
            if keys {
                for info in Config::parameter_table() {
                    let range = info
                        .range
                        .map_or(String::new(), |(a, b)| format!(" [{a}, {b}]"));
                    let choices = if info.choices.is_empty() {
                        String::new()
                    } else {
                        format!(" {{{}}}", info.choices.join("|"))
                    };
                    println!(
                        "{} ({}{}{}){}: {}",
                        info.key,
                        info.parameter_type.name(),
                        range,
                        choices,
                        if info.live { " live" } else { "" },
                        info.description
                    );
                }
            } else {
                print!("{}", config.resolve()?.to_yaml());
            }
        }
    }
    Ok(())
}
