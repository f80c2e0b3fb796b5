//! One 3D world over MPI ranks (feature `mpi`): slabs along z, the silo axis
//! ([`partition`]), each rank owning the particles of its slab and holding copies (ghosts) of
//! its neighbours' within the halo ([`halo`]), handing particles over with their contact
//! history at a rebuild ([`migration`]), gathering to rank 0 ([`reduction`]), and writing
//! and loading checkpoints in the one-process format ([`checkpoint`]).
//!
//! Every rank keeps the whole world's arrays, indexed by global id (particles are never
//! removed, so an index is an id); the particles that are neither owned nor ghosts are
//! inactive on that rank. Then a rank's pair list is the one-rank list restricted, in the same
//! order, the force blocks are the one-rank blocks, and each owned particle sums the same
//! terms in the same order as on one rank: the trajectories are bitwise those of one rank for
//! any rank count. Pairs of an owned particle and a ghost are computed on both ranks (LAMMPS
//! `newton off`). The price of the global arrays is O(N) memory and a flag test per inactive
//! particle per step on every rank; docs/mpi.md says how a compact local numbering keeps the
//! order. See docs/mpi.md for the design and the measured figures.

mod balance;
pub mod bench;
mod checkpoint;
mod halo;
mod migration;
#[cfg(feature = "ros")]
pub mod node;
mod partition;
mod reduction;
pub mod simulate;

pub use checkpoint::GatheredWorld;
pub use partition::Slabs;

use std::time::Instant;

use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::error::{CheckpointError, StepError};
use crate::math::Real;
use crate::neighbors::ContactSet;
use crate::particles::ParticleSet;
use crate::world::{StepHook, World};
use balance::Balance;
use halo::{Halo, Neighbours};

/// What a particle is to this rank.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    /// Another rank's, out of this rank's reach: inactive here.
    Remote,
    Owned,
    /// Another rank's, within the halo: its state is copied here each step.
    Ghost,
}

#[derive(Debug, thiserror::Error)]
pub enum DomainError {
    #[error("{key} = {value} is out of range {range}")]
    OutOfRange {
        key: String,
        value: String,
        range: String,
    },
    #[error("rank {rank}: {source}")]
    Step { rank: usize, source: StepError },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// Counts of a decomposed run, per rank.
#[derive(Clone, Debug, Default)]
pub struct DomainStats {
    pub steps: u64,
    /// Particles this rank handed to a neighbour.
    pub crossings: u64,
    /// Bytes this rank sent in the steps' halo exchanges (rebuilds not counted).
    pub halo_bytes: u64,
    /// Wall-clock seconds in communication (halo, rebuild vote, hand-over).
    pub communication_seconds: f64,
    /// Pair springs and wall slots of migrants taken from their senders.
    pub springs_taken: u64,
    /// Springs or wall slots of a migrant that the receiver had not listed (none if the
    /// halo is wide enough: see [`migration`]).
    pub lost_springs: u64,
    /// Re-cuts of the slabs at equal counts ([`balance`]; alike on every rank).
    pub rebalances: u64,
    /// Re-cuts not made because a slab would have been thinner than the halo.
    pub cuts_kept: u64,
    /// Particles this rank took from another at the re-cuts.
    pub rebalance_moved: u64,
    /// Wall-clock seconds in the re-cuts (their gathers included).
    pub rebalance_seconds: f64,
}

/// This rank's part of a decomposed world.
pub struct Domain {
    comm: SimpleCommunicator,
    rank: usize,
    size: usize,
    neighbours: Neighbours,
    slabs: Slabs,
    halo_width: Real,
    role: Vec<Role>,
    halo: Halo,
    /// Scratch of the hand-over: side + 1 of each particle leaving.
    leaving: Vec<u8>,
    balance: Balance,
    pub stats: DomainStats,
}

impl Domain {
    /// Decomposes `world` (the same world on every rank, as built or loaded from a
    /// checkpoint) over the ranks of `comm` at equal particle counts. Refuses a rank count
    /// that leaves a slab thinner than the halo. Collective.
    pub fn new(comm: SimpleCommunicator, world: &mut World) -> Result<Domain, DomainError> {
        let (rank, size) = (comm.rank() as usize, comm.size() as usize);
        let particles = &world.particles;
        let n = particles.len();
        let active: Vec<usize> = (0..n).filter(|&i| particles.is_active(i)).collect();
        let largest_radius = active
            .iter()
            .map(|&i| particles.radius[i])
            .fold(0.0, Real::max);
        // Pairs reach 2 r + skin at a rebuild; one more skin covers a migrant's partners at
        // the previous rebuild (see `migration`), whose springs the receiver must have.
        let halo_width = 2.0 * largest_radius + 2.0 * world.contacts.skin;
        let heights: Vec<Real> = active.iter().map(|&i| particles.position[i].z).collect();
        let slabs = Slabs::balanced(&heights, size, halo_width)?;
        let mut role = vec![Role::Remote; n];
        for &i in &active {
            if slabs.owner(particles.position[i].z) == rank {
                role[i] = Role::Owned;
            }
        }
        let mut domain = Domain {
            comm,
            rank,
            size,
            neighbours: Neighbours::of(rank, size),
            slabs,
            halo_width,
            role,
            halo: Halo::default(),
            leaving: Vec::new(),
            balance: Balance::new(size),
            stats: DomainStats::default(),
        };
        domain.renew_ghosts(&mut world.particles);
        // Valid lists (a world built or loaded) are restricted, not rebuilt: the ranks then
        // rebuild at the steps one process does, and a loaded world's history is kept whole.
        if domain.restrict_lists(&world.particles, &mut world.contacts) {
            world.mark_idle_blocks();
        } else {
            world
                .refresh_contacts()
                .map_err(|source| DomainError::Step { rank, source })?;
        }
        Ok(domain)
    }

    /// One step of this rank's part; then every ghost takes its owner's new state.
    /// Collective.
    pub fn step(&mut self, world: &mut World) -> Result<(), DomainError> {
        let rank = self.rank;
        world
            .step_with(self)
            .map_err(|source| DomainError::Step { rank, source })?;
        let clock = Instant::now();
        self.halo
            .exchange_states(&self.comm, &self.neighbours, &mut world.particles);
        self.stats.communication_seconds += clock.elapsed().as_secs_f64();
        self.stats.halo_bytes += self.halo.bytes_per_step() as u64;
        self.stats.steps += 1;
        Ok(())
    }

    pub fn rank(&self) -> usize {
        self.rank
    }

    pub fn size(&self) -> usize {
        self.size
    }

    pub fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    /// Particles this rank owns.
    pub fn owned(&self) -> usize {
        self.role.iter().filter(|r| **r == Role::Owned).count()
    }

    /// Each rank's owned count at the last rebuild (before a re-cut), on every rank.
    pub fn owned_at_last_rebuild(&self) -> &[u64] {
        &self.balance.owned
    }

    /// Ghosts this rank holds.
    pub fn ghosts(&self) -> usize {
        self.halo.receive[0].len() + self.halo.receive[1].len()
    }
}

/// Whether this process was started by an MPI launcher (Open MPI's `mpirun`, or a PMI one
/// such as Slurm's `srun` or MPICH's Hydra): then the commands run as ranks of one world.
pub fn launched_by_mpirun() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .any(|key| std::env::var_os(key).is_some())
}

impl StepHook for Domain {
    fn after_drift(
        &mut self,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
        must_rebuild: bool,
    ) -> Result<bool, StepError> {
        let clock = Instant::now();
        let mut any = 0u8;
        self.comm
            .all_reduce_into(&u8::from(must_rebuild), &mut any, SystemOperation::max());
        if any != 0 {
            if !self.rebalance_if_uneven(particles, contacts) {
                self.stats.crossings += self.hand_over(particles, contacts);
            }
            self.renew_ghosts(particles);
        }
        self.stats.communication_seconds += clock.elapsed().as_secs_f64();
        Ok(any != 0)
    }
}
