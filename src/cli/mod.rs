//! The subcommands of the `silo-dem` binary: each one's flags and the one function that runs it.

use std::path::PathBuf;

use anyhow::{Context, Result};

use silo_dem::config::Config;
use silo_dem::flag_values::positive_seconds;

pub mod bench;
pub mod config;
pub mod experiment;
#[cfg(feature = "ros")]
pub mod node;
pub mod recording;
pub mod simulate;
pub mod study;

/// A run stopped by SIGINT/SIGTERM has written its outputs: exit 130 / 143 as the shell expects.
pub fn exit_if_interrupted() {
    if let Some(code) = silo_dem::interrupt::exit_code() {
        log::warn!("interrupted: exiting with {code}");
        std::process::exit(code);
    }
}

#[derive(clap::Args, Clone)]
pub struct ConfigArgs {
    /// YAML configuration file (keys not given keep the paper's defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set insert.vertex_angle_deg=90 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// paper (default) or live: the config key `preset` (docs/preset_live.md).
    #[arg(long, value_name = "PRESET")]
    pub preset: Option<String>,
}

impl ConfigArgs {
    pub fn resolve(&self) -> Result<Config> {
        let mut config = match &self.config {
            Some(path) => Config::from_yaml_file(path)?,
            None => Config::paper(),
        };
        for assignment in &self.assignments() {
            config
                .apply_override(assignment)
                .with_context(|| format!("--set {assignment}"))?;
        }
        config.validate()?;
        Ok(config)
    }

    /// `--preset` as `preset=...`, then every `--set`.
    pub fn assignments(&self) -> Vec<String> {
        let preset = self.preset.iter().map(|p| format!("preset={p}"));
        preset.chain(self.set.iter().cloned()).collect()
    }
}

/// Recording and live changes of `simulate`.
#[derive(clap::Args, Clone)]
pub struct RecordArgs {
    /// Record the node's topics into this MCAP file (log time = wall time of publication,
    /// header stamps = simulation time).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Record them as a rosbag2 directory (MCAP + metadata.yaml).
    #[arg(long = "record-bag", value_name = "DIR")]
    pub record_bag: Option<PathBuf>,
    /// Also record the particle cloud (sensor_msgs/PointCloud2) every this many simulated seconds.
    #[arg(long = "record-particles-every", value_name = "S", allow_hyphen_values = true,
          value_parser = positive_seconds)]
    pub record_particles_every: Option<f64>,
    /// Change a live parameter at a discharge time, as the node would, e.g.
    /// --set-at 0.2:insert.vertex_angle_deg=90 (repeatable).
    #[arg(
        long = "set-at",
        value_name = "TIME:KEY=VALUE",
        allow_hyphen_values = true
    )]
    pub set_at: Vec<String>,
}
