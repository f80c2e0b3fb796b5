//! The `silo-dem` command line: argument parsing and wiring only (each subcommand is in `cli/`).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cli;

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

#[derive(Subcommand)]
enum Command {
    /// Fill, discharge and measure the silo (default: the paper's, 60° insert at 0.06 m).
    Simulate(cli::simulate::SimulateArgs),
    /// Figures and a CSV table from an MCAP recording (a cut-off one is read up to its last
    /// complete chunk).
    Report {
        /// The .mcap file (of `simulate --record`, `node --record` or a rosbag2 directory).
        file: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/report")]
        out: PathBuf,
    },
    /// Rewrite a recording cut off by a kill into a finished one (indexes, summary, statistics,
    /// rosbag2 metadata), with every message of its complete chunks.
    Recover {
        /// The cut .mcap file, or a rosbag2 directory (then the output is a bag directory too).
        input: PathBuf,
        /// Output (default: IN.recovered.mcap, or DIR.recovered for a bag directory).
        #[arg(short = 'o', long = "out", value_name = "OUT")]
        out: Option<PathBuf>,
    },
    /// Solver speed on dense beds: ns per particle-step, particle-steps/s.
    Bench(cli::bench::BenchArgs),
    /// Reproduce a study: `study paper` runs the paper's section 3 (7 cases) and writes REPORT.md.
    Study(cli::study::StudyArgs),
    /// One recirculating run that visits a plan's insert settings and measures each one.
    Experiment(cli::experiment::ExperimentArgs),
    /// Print the resolved configuration, or every key with its range.
    Config(cli::config::ConfigCommandArgs),
    /// Run as a ROS 2 node: topics, live parameters and co-simulation services, until
    /// SIGINT/SIGTERM. discharge.recirculate defaults to true here.
    #[cfg(feature = "ros")]
    Node(cli::node::NodeCommandArgs),
}

fn main() -> Result<()> {
    silo_dem::log_noise::init("info,rustdds=warn,ros2_client=warn");
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(args) => cli::simulate::run(args),
        Command::Report { file, out } => cli::recording::report(&file, &out),
        Command::Recover { input, out } => cli::recording::recover(&input, out.as_deref()),
        Command::Bench(args) => cli::bench::run(args),
        Command::Study(args) => cli::study::run(args),
        Command::Config(args) => cli::config::run(args),
        Command::Experiment(args) => cli::experiment::run(args),
        #[cfg(feature = "ros")]
        Command::Node(args) => cli::node::run(args),
    }
}
