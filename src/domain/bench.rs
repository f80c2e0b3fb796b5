//! `silo-dem bench` under `mpirun`: the 3D cases decomposed over the ranks, timed on rank 0
//! between barriers, with the halo's bytes and the share of time in communication.

use std::time::Instant;

use serde::Serialize;

use crate::bench::{self, BenchResult};
use crate::math::Real;
use crate::world::World;

use super::{Domain, DomainError};

/// A case run over the ranks: the one-rank figures (particles: all ranks'), and the
/// decomposition's own.
#[derive(Clone, Debug, Serialize)]
pub struct RankBench {
    #[serde(flatten)]
    pub result: BenchResult,
    pub ranks: usize,
    /// Particles each rank owned at the end.
    pub owned: Vec<usize>,
    /// Ghosts over all ranks at the end.
    pub ghosts: usize,
    /// Bytes all ranks sent per step in the halo exchange (rebuilds not counted).
    pub halo_bytes_per_step: Real,
    /// The largest share over ranks of the timed steps' wall-clock time spent communicating
    /// (halo exchange, rebuild vote, hand-over: waiting for a slower rank counts here).
    pub communication_share: Real,
    /// Each rank's timed seconds outside communication: its share of the work (their spread
    /// is the load imbalance).
    pub compute_seconds: Vec<Real>,
    /// Particles handed from one rank to another over the whole run.
    pub crossings: u64,
    pub lost_springs: u64,
    /// Re-cuts of the slabs at equal counts as the owned counts drifted apart, and those
    /// not made (a slab would have been thinner than the halo).
    pub rebalances: u64,
    pub cuts_kept: u64,
    /// The slowest rank's wall-clock seconds in the re-cuts (untimed steps included).
    pub rebalance_seconds: Real,
    /// Force blocks without a particle of the rank, right after the decomposition, on each
    /// rank (the pair stage skips them), and the blocks of the world.
    pub idle_blocks_at_start: Vec<usize>,
    pub blocks: usize,
}

impl std::fmt::Display for RankBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}\n    ranks: {}, owned {:?}, {} ghosts, halo {:.0} bytes per step, {:.1} % of the time communicating, compute seconds per rank {:.3?}, {} boundary crossings, {} springs lost, {} rebalances ({} cuts kept, {:.3} s), {} idle blocks at the start ({:?} of {} on each rank)",
            self.result,
            self.ranks,
            self.owned,
            self.ghosts,
            self.halo_bytes_per_step,
            100.0 * self.communication_share,
            self.compute_seconds,
            self.crossings,
            self.lost_springs,
            self.rebalances,
            self.cuts_kept,
            self.rebalance_seconds,
            self.idle_blocks_at_start.iter().sum::<usize>(),
            self.idle_blocks_at_start,
            self.blocks
        )
    }
}

/// Steps `world` over the ranks: `untimed` first, then `steps` timed. The state digest is of
/// the whole world, gathered on rank 0 (None on the others).
pub fn run(
    case: &str,
    mut world: World,
    domain_comm: mpi::topology::SimpleCommunicator,
    untimed: u64,
    steps: u64,
) -> Result<RankBench, DomainError> {
    let mut domain = Domain::new(domain_comm, &mut world)?;
    let idle = world
        .contacts
        .idle_blocks
        .iter()
        .filter(|&&idle| idle)
        .count();
    let mut idle_blocks_at_start = vec![0usize; domain.size()];
    idle_blocks_at_start[domain.rank()] = idle;
    for entry in &mut idle_blocks_at_start {
        *entry = domain.sum(*entry as f64) as usize;
    }
    let blocks = world
        .particles
        .len()
        .div_ceil(world.contacts.block_size.max(1));
    for _ in 0..untimed {
        domain.step(&mut world)?;
    }
    domain.barrier();
    world.reset_timings();
    let (rebuilds, before) = (world.contacts.rebuilds, domain.stats.clone());
    let clock = Instant::now();
    for _ in 0..steps {
        domain.step(&mut world)?;
    }
    domain.barrier();
    let clock_seconds = clock.elapsed().as_secs_f64();
    let seconds = domain.max(clock_seconds);
    let communication = domain.stats.communication_seconds - before.communication_seconds;
    let particles = domain.sum(domain.owned() as f64) as usize;
    let sum = |v: usize| domain.sum(v as f64) as usize;
    let local = bench::ListCounts::of(&world);
    // Over all ranks: a pair of an owned particle and a ghost is listed on both.
    let counts = bench::ListCounts {
        listed: sum(local.listed),
        deferred: sum(local.deferred),
        touching: sum(local.touching),
    };
    let halo_bytes = domain.sum((domain.stats.halo_bytes - before.halo_bytes) as f64);
    let mut owned = vec![0usize; domain.size()];
    owned[domain.rank()] = domain.owned();
    for entry in &mut owned {
        *entry = sum(*entry);
    }
    let mut compute_seconds = vec![0.0; domain.size()];
    compute_seconds[domain.rank()] = clock_seconds - communication;
    for entry in &mut compute_seconds {
        *entry = domain.sum(*entry);
    }
    let name = format!("{case}, {} MPI ranks", domain.size());
    let mut result = bench::figures(&name, &world, particles, steps, seconds, counts, rebuilds);
    let gathered = domain.gather_to_root(&mut world.particles);
    result.state_digest = gathered.map(|owned| bench::state_digest(&world.particles, |i| owned[i]));
    Ok(RankBench {
        result,
        ranks: domain.size(),
        owned,
        ghosts: domain.sum(domain.ghosts() as f64) as usize,
        halo_bytes_per_step: halo_bytes / steps.max(1) as Real,
        communication_share: domain.max(communication) / seconds,
        compute_seconds,
        crossings: domain.sum(domain.stats.crossings as f64) as u64,
        lost_springs: domain.sum(domain.stats.lost_springs as f64) as u64,
        // Alike on every rank.
        rebalances: domain.stats.rebalances,
        cuts_kept: domain.stats.cuts_kept,
        rebalance_seconds: domain.max(domain.stats.rebalance_seconds),
        idle_blocks_at_start,
        blocks,
    })
}
