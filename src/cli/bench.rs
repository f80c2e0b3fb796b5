//! `silo-dem bench`: solver speed on dense beds.

use anyhow::Result;

#[derive(clap::Args)]
pub struct BenchArgs {
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// The last line is one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Timed steps per case.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Particles in the 3D box case.
    #[arg(long = "box-particles", default_value_t = 32000)]
    pub box_particles: usize,
    /// `default`: the planar silo and the 3D box; `box`: only the 3D box; `cylinder`: only
    /// the cylindrical silo at industrial particle counts (with memory per particle). Under
    /// `mpirun`, `box` and `cylinder` run over the ranks.
    #[arg(long, default_value = "default", value_parser = ["default", "box", "cylinder"])]
    pub case: String,
    /// Particles in the cylinder case.
    #[arg(long = "cylinder-particles", default_value_t = 100_000)]
    pub cylinder_particles: usize,
}

pub fn run(args: BenchArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if silo_dem::domain::launched_by_mpirun() {
        return ranks::run(args);
    }
    let BenchArgs {
        threads,
        json,
        steps,
        box_particles,
        case,
        cylinder_particles,
    } = args;
    let mut cases = Vec::new();
    if case == "cylinder" {
        cases.push(silo_dem::bench::cylinder(
            cylinder_particles,
            threads,
            steps,
            steps,
        )?);
    } else if case == "default" {
        cases.push(silo_dem::bench::paper_planar(threads, steps * 5)?);
    }
    // --box-particles 0 skips the 3D case (e.g. for an instruction count of the planar one).
    if box_particles > 0 && case != "cylinder" {
        cases.push(silo_dem::bench::box_3d(box_particles, threads, steps)?);
    }
    for case in &cases {
        println!("{case}");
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
    Ok(())
}

/// The 3D cases over MPI ranks: one thread per rank; rank 0 prints.
#[cfg(feature = "mpi")]
mod ranks {
    use anyhow::{bail, Result};
    use mpi::traits::Communicator;
    use silo_dem::bench;
    use silo_dem::domain::bench::run as run_ranks;
    use silo_dem::domain::DomainError;

    use super::BenchArgs;

    pub fn run(args: BenchArgs) -> Result<()> {
        let Some(universe) = mpi::initialize() else {
            bail!("MPI was initialised already");
        };
        let comm = universe.world();
        let root = comm.rank() == 0;
        if args.threads != 1 {
            bail!(
                "--threads = {} is out of range [1, 1] under mpirun: each rank runs one thread (start more ranks instead)",
                args.threads
            );
        }
        let (case, world, untimed) = match args.case.as_str() {
            "box" if args.box_particles > 0 => (
                bench::box_case(args.box_particles),
                bench::box_world(args.box_particles, 1)?,
                bench::BOX_SETTLE_STEPS,
            ),
            "cylinder" => (
                bench::cylinder_case(args.cylinder_particles, args.steps),
                bench::cylinder_silo(args.cylinder_particles, 1)?.world,
                args.steps,
            ),
            other => bail!(
                "--case = {other} is out of range {{box, cylinder}} under mpirun (with --box-particles ≥ 1 for box): the 3D cases run over ranks"
            ),
        };
        let result = match run_ranks(&case, world, comm, untimed, args.steps) {
            Ok(result) => result,
            // Every rank refuses the same input alike; a step that fails on one rank would
            // leave the others waiting for it.
            Err(error @ DomainError::OutOfRange { .. }) => return Err(error.into()),
            Err(error) => {
                log::error!("{error}");
                universe.world().abort(1)
            }
        };
        if root {
            println!("{result}");
            if args.json {
                let value = serde_json::json!({
                    "threads": 1,
                    "ns_per_particle_step": result.result.ns_per_particle_step,
                    "particle_steps_per_s": result.result.particle_steps_per_s,
                    "cases": [result],
                });
                println!("{value}");
            }
        }
        Ok(())
    }
}
