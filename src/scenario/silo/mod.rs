//! The paper's silo: a planar bin with a flat-wedge hopper, an inverted-cone insert (a
//! triangular prism in the slab), a plug under the outlet; fill, settle, discharge.
//!
//! Conventions: x across the silo (0 on the axis), z up with z = 0 at the orifice plane, y the
//! slab normal (planar mode keeps every particle at y = 0). The hopper angle is measured from
//! the horizontal; the insert height is that of its base above the orifice.
//!
//! One file per seam: `geometry` (walls and the world around them), `fill` (the lattice
//! and the fill cache), `settle` (settling until the bed stops compacting), `insert` (its
//! bounded-rate kinematics), `discharge` (the plug, counting, recirculation).

mod discharge;
mod fill;
mod geometry;
mod insert;
mod settle;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::{Config, SiloGeometry};
use crate::error::{CheckpointError, ConfigError, StepError};
use crate::materials::{MaterialTable, PairLaw};
use crate::math::{vec3, Real};
use crate::world::{SolverSettings, World};

pub use crate::silo_geometry::{check_insert, InsertShape, SiloLayout};
pub use discharge::DischargeCount;
pub use fill::FillCache;
pub use insert::InsertKinematics;
pub use settle::FillSettling;

#[derive(Debug, Error)]
pub enum SiloError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("checkpoint {path} was written with {key} = {in_file}, this run has {key} = {in_run}: resume it with the configuration it was written with")]
    ResumeMismatch {
        path: String,
        key: String,
        in_file: String,
        in_run: String,
    },
    #[error("checkpoint {path} holds a fill whose discharge has not started (a fill cache): run without a checkpoint to discharge it")]
    NotDischarging { path: String },
}

/// Keys a resumed run may set otherwise than the run that wrote the checkpoint: they choose
/// how the run is computed, shown or published, not the silo's state (the fill's settling
/// keys acted before the checkpoint). Live keys may differ too: they apply as a live change.
const RUN_SETTINGS: &[&str] = &[
    "solver.threads",
    "fill.",
    "measure.",
    "discharge.rate_window_s",
    "insert.max_translation_speed_m_per_s",
    "insert.max_angle_rate_deg_per_s",
    "publish_rate_hz",
    "real_time_factor",
    "lock_parameters",
    "lifecycle",
    "shm.",
];

/// The silo scenario: a world plus the silo's walls, insert and discharge bookkeeping.
#[derive(Debug, Serialize, Deserialize)]
pub struct Silo {
    pub config: Config,
    pub layout: SiloLayout,
    pub world: World,
    pub left_hopper: u16,
    pub right_hopper: u16,
    pub left_bin: u16,
    pub right_bin: u16,
    pub plug: u16,
    pub insert: Option<u16>,
    pub insert_kinematics: InsertKinematics,
    pub discharge: DischargeCount,
    /// Simulation time at which the plug was removed.
    pub discharge_start: Option<Real>,
    pub initial_mass: Real,
    pub initial_count: u64,
    /// Height of the settled fill's surface.
    pub fill_top: Real,
    /// How the fill was settled.
    pub settling: FillSettling,
    /// Recirculated particles waiting for a free spot above the fill.
    pending_reinsertion: Vec<usize>,
    rng_state: u64,
}

/// SplitMix64: small, seedable, reproducible across platforms.
fn next_random(state: &mut u64) -> Real {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as Real / (1u64 << 53) as Real
}

/// Solver settings and materials from the configuration.
pub fn solver_setup(config: &Config) -> Result<(SolverSettings, MaterialTable), ConfigError> {
    let pp = PairLaw::from_config(
        config.contact.model,
        &config.contact.particle_particle,
        "contact.particle_particle",
    )?;
    let pw = PairLaw::from_config(
        config.contact.model,
        &config.contact.particle_wall,
        "contact.particle_wall",
    )?;
    let settings = SolverSettings {
        time_step: config.time_step_s,
        gravity: vec3(0.0, 0.0, -config.gravity_m_per_s2),
        planar: config.silo.geometry == SiloGeometry::Planar,
        skin: config.solver.skin_fraction * config.min_diameter_m(),
        max_overlap_fraction: config.solver.max_overlap_fraction,
        impact_speed: config.contact.hertz_reference_speed_m_per_s,
        // `simulate --out DIR` puts it there instead.
        failure_checkpoint_dir: Some(std::env::temp_dir().join("silo-dem")),
    };
    Ok((settings, MaterialTable::single(pp, pw)))
}

impl Silo {
    /// One step: the insert's kinematics, the solver, then the discharge bookkeeping.
    pub fn step(&mut self) -> Result<(), SiloError> {
        self.drive_insert();
        self.world.step()?;
        self.collect_discharged();
        Ok(())
    }

    /// Mean normal force per segment of (left, right) walls since the last call, lowest segment
    /// first, and the steps averaged. Resets the walls' accumulators.
    pub fn take_segment_forces(&mut self, left: u16, right: u16) -> (Vec<Real>, Vec<Real>, u64) {
        let (left_force, _, steps) = self.world.walls.get_mut(left).take_average();
        let (mut right_force, _, _) = self.world.walls.get_mut(right).take_average();
        right_force.reverse();
        (left_force, right_force, steps)
    }

    /// Particles inside the silo (above the orifice plane).
    pub fn particles_in_silo(&self) -> u64 {
        let p = &self.world.particles;
        (0..p.len())
            .filter(|&i| p.is_active(i) && p.position[i].z > 0.0)
            .count() as u64
    }

    /// Particles below the orifice plane that have not reached the removal depth yet.
    pub fn particles_in_transit(&self) -> u64 {
        let p = &self.world.particles;
        (0..p.len())
            .filter(|&i| p.is_active(i) && p.position[i].z <= 0.0)
            .count() as u64
    }

    pub fn save(&self, path: &std::path::Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let bytes = bincode::serialize(self).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let partial = path.with_extension("partial");
        std::fs::write(&partial, bytes).map_err(io)?;
        std::fs::rename(&partial, path).map_err(io)
    }

    /// Loads a checkpoint to continue its discharge with `config`: refuses a file whose silo
    /// `config` does not describe (the first key that differs, other than the live ones and
    /// [`RUN_SETTINGS`]) or whose discharge has not started. Live keys that differ become the
    /// insert's new target, as a live change at the checkpoint's time.
    pub fn resume(path: &std::path::Path, config: &Config) -> Result<Self, SiloError> {
        let mut silo = Self::read(path)?;
        let shown = path.display().to_string();
        if silo.discharge_start.is_none() {
            return Err(SiloError::NotDischarging { path: shown });
        }
        let run = config.parameters();
        for (key, written) in silo.config.parameters() {
            let free = RUN_SETTINGS
                .iter()
                .any(|s| key == *s || (s.ends_with('.') && key.starts_with(s)));
            if free || Config::parameter_info(&key).is_some_and(|info| info.live) {
                continue;
            }
            let wanted = run.iter().find(|(k, _)| *k == key).map(|(_, v)| v);
            if wanted != Some(&written) {
                return Err(SiloError::ResumeMismatch {
                    path: shown,
                    in_file: written.to_string(),
                    in_run: wanted.map_or("nothing".to_string(), |v| v.to_string()),
                    key,
                });
            }
        }
        let written = (
            InsertShape::from_config(&silo.config),
            silo.config.insert.enabled,
        );
        silo.adopt_run_settings(config);
        let shape = InsertShape::from_config(config);
        if (shape, config.insert.enabled) != written {
            silo.set_insert_target(shape, config.insert.enabled);
        }
        Ok(silo)
    }

    /// Loads a saved silo; the live settings of `config` (recirculation, threads, output) apply.
    pub fn load(path: &std::path::Path, config: &Config) -> Result<Self, CheckpointError> {
        let mut silo = Self::read(path)?;
        silo.adopt_run_settings(config);
        Ok(silo)
    }

    /// The silo saved in `path`, as written (its configuration too).
    fn read(path: &std::path::Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        })?;
        bincode::deserialize(&bytes).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    fn adopt_run_settings(&mut self, config: &Config) {
        self.world.set_threads(config.solver.threads as usize);
        // The fill key leaves out what does not shape the fill: take those from this run's
        // configuration, not from the run that cached the fill.
        self.insert_kinematics.max_translation_speed = config.insert.max_translation_speed_m_per_s;
        self.insert_kinematics.max_angle_rate_deg = config.insert.max_angle_rate_deg_per_s;
        self.config = config.clone();
    }
}
