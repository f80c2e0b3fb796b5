//! silo-dem: soft-sphere discrete-element simulation of granular silo discharge with an
//! inverted-cone insert.
//!
//! The physics core (`particles`, `materials`, `contact`, `walls`, `neighbors`, `integrator`,
//! `world`) knows nothing of ROS 2, shared memory or MCAP; `scenario` and `measure` build the
//! paper's silo on it, and the edges (`ros`, `shm`, `record`, `report`) consume snapshots.

pub mod bench;
pub mod config;
pub mod contact;
#[cfg(feature = "mpi")]
pub mod domain;
pub mod error;
pub mod experiment;
pub mod flag_values;
pub mod integrator;
pub mod interrupt;
pub mod log_noise;
pub mod materials;
pub mod math;
pub mod measure;
#[cfg(any(feature = "ros", feature = "record"))]
pub mod msg;
pub mod neighbors;
pub mod output_path;
mod parallel;
pub mod particles;
pub mod progress;
#[cfg(feature = "record")]
pub mod record;
pub mod report;
#[cfg(feature = "ros")]
pub mod ros;
pub mod scenario;
#[cfg(feature = "shm")]
pub mod shm;
pub mod silo_figures;
pub mod silo_geometry;
pub mod simulate;
pub mod snapshot;
pub mod study;
pub mod walls;
pub mod world;

pub use math::{vec3, Real, Vector3};
pub use world::{SolverSettings, World, WorldBuilder};
