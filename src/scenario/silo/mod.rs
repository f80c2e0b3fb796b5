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
}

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

    /// Loads a saved silo; the live settings of `config` (recirculation, threads, output) apply.
    pub fn load(path: &std::path::Path, config: &Config) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut silo: Silo = bincode::deserialize(&bytes).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        silo.world.set_threads(config.solver.threads as usize);
        // The fill key leaves out what does not shape the fill: take those from this run's
        // configuration, not from the run that cached the fill.
        silo.insert_kinematics.max_translation_speed = config.insert.max_translation_speed_m_per_s;
        silo.insert_kinematics.max_angle_rate_deg = config.insert.max_angle_rate_deg_per_s;
        silo.config = config.clone();
        Ok(silo)
    }
}
