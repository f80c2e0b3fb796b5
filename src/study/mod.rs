//! `silo-dem study paper`: the paper's section 3 in one command. Seven cases (θ = 30/60/90° at
//! 0.06 m, levels A–D = 0.04/0.06/0.08/0.10 m at 60°, B shared, and a baseline without an
//! insert), read from `launch_config/paper_cases/*.yaml`, run from one shared fill, then
//! compared in figures and in `REPORT.md`, finding by finding.
//!
//! **One filled state.** The fill is made once *without* the insert (same seed, same bed).
//! For each case, [`install_insert`] puts the insert into that settled bed: the particles that
//! overlap the insert's region are taken out, and the bed settles briefly
//! ([`INSTALL_SETTLE_S`]) so that the particles above rest on the insert. Every case thus starts
//! from the same packing away from the insert; the cases differ in the particles the insert
//! displaced (reported per case). The prepared state is stored under
//! `<fill.cache_dir>/study-installed-v2/` keyed by [`Silo::fill_key`] of the case, and the case's
//! run loads it from there through the ordinary fill cache.
//!
//! **Verdicts** come from [`verdicts()`], a pure function of the per-case numbers
//! ([`CaseResult`]), so a test can change one number and see a verdict flip.

mod cases;
mod install;
pub mod lammps;
mod low_speed_figure;
pub mod low_speed_zone;
mod measure;
mod replicates;
mod report;
mod run;
pub mod significance;
pub mod steady;
mod verdicts;

use std::path::Path;

use thiserror::Error;

use crate::error::ConfigError;
use crate::math::Real;
use crate::scenario::silo::SiloError;
use crate::simulate::SimulateError;

pub use cases::{load_cases, CaseSpec};
pub use install::{install_insert, shared_fill_config};
pub use low_speed_zone::{LowSpeedSampler, LowSpeedZone};
pub use measure::{
    beverloo_rate, read_case, v_depth, CaseRecord, CaseResult, SeDof, VFrame, BATCH_DOF,
};
pub use replicates::{combine_seeds, seed_runs, SeedRun, DEFAULT_SEEDS, MAX_SEEDS};
pub use report::{report_markdown, FIGURES};
pub use run::{default_jobs, run_paper_study, StudyOptions, StudyResult, MAX_BASE_SEED};
pub use steady::{SteadyWindow, MAX_STEADY_S, STEADY_SETTLE_S};
pub use verdicts::{verdicts, Finding, Verdict};

/// `--quick`: particles in the silo (same silo, same insert geometry; a lower fill).
pub const QUICK_PARTICLES: u64 = 2000;

/// `--quick`: simulated discharge time per case (s).
pub const QUICK_DISCHARGE_S: Real = 0.8;

/// Settling time after the insert is put into the shared fill (s).
pub const INSTALL_SETTLE_S: Real = 0.1;

/// "About equal" outflow rates: (max − min) / mean at most this.
pub const EQUAL_RATE_TOLERANCE: Real = 0.10;

/// A V-shaped interface: the colour interfaces sit at least this much lower near the axis
/// than near the wall (m; one large particle diameter).
pub const V_SHAPE_MIN_DEPTH_M: Real = 0.0075;

/// The snapshot judged for the V shape: 2 = 40 % of the mass discharged (or the latest one
/// every insert case reached).
pub const V_SHAPE_SNAPSHOT: usize = 2;

/// Full study: a case ends when the silo is empty (or clogged), at most this (s).
pub const FULL_MAX_DISCHARGE_S: Real = 30.0;

/// The findings of the paper's section 3, in order; each is a line of `REPORT.md`.
pub const FINDING_TITLES: [&str; 7] = [
    "V-shaped interface",
    "Outflow rate about equal for the three vertex angles",
    "θ = 90° gives the smallest low-speed zone and θ = 30° the largest",
    "Maximum wall pressure at segment 10 (next to the bin wall)",
    "Mean wall pressure lowest at θ = 90° and highest at θ = 60°",
    "Level D gives the smallest low-speed zone and level A the largest",
    "Wall pressure highest at level A and lowest at level D",
];

#[derive(Debug, Error)]
pub enum StudyError {
    #[error("cannot read or write {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("case file {path}: {source}")]
    Case { path: String, source: ConfigError },
    #[error("no case files (*.yaml) in {0}")]
    NoCases(String),
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    #[error("the silo already has an insert; install_insert needs a fill made without one")]
    InsertPresent,
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Silo(#[from] SiloError),
    #[error(transparent)]
    Simulate(#[from] SimulateError),
    #[error(transparent)]
    OutputPath(#[from] crate::output_path::OutputPathError),
    #[error("case {case}: {source}")]
    InCase {
        case: String,
        source: Box<StudyError>,
    },
}

pub(super) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io {
        path: path.display().to_string(),
        source,
    }
}
