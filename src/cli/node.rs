//! `silo-dem node`: the ROS 2 node until SIGINT/SIGTERM.

use std::path::PathBuf;

use anyhow::Result;

use super::ConfigArgs;

#[derive(clap::Args)]
pub struct NodeCommandArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Make every parameter read-only (plant monitoring: no reconfiguration from the graph).
    #[arg(long = "lock-parameters")]
    pub lock_parameters: bool,
    /// A managed (lifecycle) node: it waits unconfigured for configure/activate on
    /// ~/change_state (config key `lifecycle`).
    #[arg(long)]
    pub lifecycle: bool,
    /// RPC-over-DDS mapping of the services: enhanced (Fast DDS) or cyclone (rmw_cyclonedds).
    #[arg(long = "service-mapping", default_value = "enhanced")]
    pub service_mapping: String,
    /// Record every published message into this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Record them as a rosbag2 directory (MCAP + metadata.yaml).
    #[arg(long = "record-bag", value_name = "DIR")]
    pub record_bag: Option<PathBuf>,
    /// ROS arguments, up to an optional `--`: -r __node:=NAME, -r __ns:=/NS, -r FROM:=TO,
    /// -p KEY:=VALUE, --params-file FILE.
    #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true, value_terminator = "--", value_name = "ARGS")]
    pub ros_args: Option<Vec<String>>,
    /// Start even if another node of the same fully qualified name is on the ROS graph
    /// (by default the node reads the graph for 2 s at start and refuses).
    #[arg(long = "allow-duplicate-name")]
    pub allow_duplicate_name: bool,
}

pub fn run(args: NodeCommandArgs) -> Result<()> {
    let NodeCommandArgs {
        config,
        lock_parameters,
        lifecycle,
        service_mapping,
        record,
        record_bag,
        ros_args,
        allow_duplicate_name,
    } = args;
    let args = silo_dem::ros::app::NodeArgs {
        set: config.assignments(),
        config: config.config,
        lock_parameters,
        lifecycle,
        service_mapping: service_mapping.parse()?,
        record,
        record_bag,
        ros_args: ros_args.unwrap_or_default(),
        allow_duplicate_name,
    };
    #[cfg(feature = "mpi")]
    if silo_dem::domain::launched_by_mpirun() {
        return ranks::run(&args);
    }
    let summary = silo_dem::ros::app::run_node(&args)?;
    log::info!("node stopped by {}", summary.stopped_by);
    Ok(())
}

/// `node` over MPI ranks: the ROS 2 node on rank 0, followers on the others (docs/mpi.md).
#[cfg(feature = "mpi")]
mod ranks {
    use anyhow::{bail, Result};
    use mpi::environment::Threading;
    use mpi::traits::Communicator;
    use silo_dem::domain::node::{follow, AMONG};
    use silo_dem::ros::app::{ranks_config, run_node_among, NodeArgs, NodeRunError};

    pub fn run(args: &NodeArgs) -> Result<()> {
        // Rank 0's solver thread, not this one, calls MPI: one thread at a time.
        let Some((universe, threading)) = mpi::initialize_with_threading(Threading::Serialized)
        else {
            bail!("MPI was initialised already");
        };
        if matches!(threading, Threading::Single | Threading::Funneled) {
            bail!("this MPI library gives thread level {threading:?}; the node needs Serialized (rank 0's solver thread calls MPI)");
        }
        let world = universe.world();
        let (rank, size) = (world.rank(), world.size());
        let result = if rank == 0 {
            log::info!(
                "MPI rank 0 of {size} (pid {}): the ROS 2 node",
                std::process::id()
            );
            run_node_among(args, Some(AMONG)).map(|summary| {
                log::info!("node stopped by {}", summary.stopped_by);
            })
        } else {
            // Rank 0 stops the followers (SIGINT/SIGTERM from mpirun reach every rank).
            silo_dem::interrupt::install()?;
            ranks_config(args, &AMONG).and_then(|config| Ok(follow(config)?))
        };
        match result {
            Ok(()) => Ok(()),
            // Every rank refuses the same input alike, before any work.
            Err(
                error @ (NodeRunError::Ranks(_)
                | NodeRunError::Config(_)
                | NodeRunError::Set { .. }
                | NodeRunError::RosArgs(_)),
            ) => Err(error.into()),
            // A failure on one rank would leave the others waiting for it.
            Err(error) => {
                log::error!("rank {rank}: {error}");
                world.abort(1)
            }
        }
    }
}
