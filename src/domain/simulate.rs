//! `silo-dem simulate` under `mpirun`: the cylindrical silo decomposed over the ranks, rank 0
//! writing every output, bitwise those of one process.
//!
//! - The fill: every rank fills the same silo (deterministic); rank 0 alone writes the cache.
//!   Rank 0 says whether the cache holds the fill before anyone fills, so that every rank
//!   loads it or every rank fills.
//! - The discharge: each rank finds its own particles below the removal depth; the ids are
//!   gathered to every rank, which removes them in id order (counts and history as one process
//!   has them) and rebuilds at the next step.
//! - Wall tallies: every step rank 0 gathers the owned particles' wall forces and sums them in
//!   global id order, block by block, as the one-process tally does (a rank's own tallies
//!   include its ghosts').
//! - Outputs read rank 0's arrays, gathered (states and which particles are in the silo) only
//!   at the steps whose outputs read them.

use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::config::{Config, SiloGeometry};
use crate::math::{Real, Vector3};
use crate::particles::{flags, ParticleSet};
use crate::scenario::silo::{FillCache, Silo};
use crate::simulate::{Partners, Run, SimulateError};
use crate::snapshot::Telemetry;
use crate::walls::WallSet;
use crate::world::World;

use super::{Domain, DomainError, Role};

/// Refuses what the ranks do not run: the planar silo, more than one thread per rank. Before
/// any work, alike on every rank.
pub fn check(config: &Config) -> Result<(), DomainError> {
    let refuse = |key: &str, value: String, range: &str| {
        Err(DomainError::OutOfRange {
            key: key.into(),
            value,
            range: range.into(),
        })
    };
    if config.silo.geometry != SiloGeometry::Cylindrical {
        return refuse(
            "silo.geometry",
            "planar".into(),
            "{cylindrical} under mpirun: the planar silo is not decomposed (run it as one process)",
        );
    }
    if config.solver.threads != 1 {
        return refuse(
            "solver.threads",
            config.solver.threads.to_string(),
            "[1, 1] under mpirun: each rank runs one thread (start more ranks instead)",
        );
    }
    Ok(())
}

/// Reals per gathered wall force: the particle's id, the flat segment index, the normal force
/// and the force on the particle.
const WALL_FORCE: usize = 6;

/// This rank among the others, for [`crate::simulate::simulate_among`].
pub struct Ranks {
    /// Until [`Partners::start`] decomposes the world with it.
    comm: Option<SimpleCommunicator>,
    domain: Option<Domain>,
    rank: usize,
    /// Particles active over all ranks (the one-process count, for the speed figure).
    active: u64,
    /// Rank 0's arrays hold the gathered state (and its flags say which are in the world).
    gathered: bool,
    tally: WallTally,
    discharged: Vec<u64>,
    discharged_all: Vec<u64>,
    /// The recirculation's scratch: (id, x, y, z) of the owned particles in the reinsertion
    /// window, rank 0's gather of them, the window's particles rank 0 lent itself, and the
    /// spots (x, y, z) broadcast.
    window: Vec<f64>,
    window_all: Vec<f64>,
    lent: Vec<usize>,
    spots: Vec<f64>,
    positions: Vec<Vector3>,
    /// The queue before the search (its first `placed` are the ones placed).
    queue: Vec<usize>,
    /// Searches for spots made over the ranks, and the particles sent to rank 0 for them.
    reinsertion_rounds: u64,
    window_particles: u64,
    counts: Vec<i32>,
    displs: Vec<i32>,
    /// Rank 0's line on the decomposition, after the run.
    report: Option<String>,
}

impl Ranks {
    pub fn new(comm: SimpleCommunicator) -> Self {
        let (rank, size) = (comm.rank() as usize, comm.size() as usize);
        Ranks {
            comm: Some(comm),
            domain: None,
            rank,
            active: 0,
            gathered: false,
            tally: WallTally::default(),
            discharged: Vec::new(),
            discharged_all: Vec::new(),
            window: Vec::new(),
            window_all: Vec::new(),
            lent: Vec::new(),
            spots: Vec::new(),
            positions: Vec::new(),
            queue: Vec::new(),
            reinsertion_rounds: 0,
            window_particles: 0,
            counts: vec![0; size],
            displs: vec![0; size],
            report: None,
        }
    }

    /// Rank 0's line on the decomposition (rank count, crossings, halo), after the run.
    pub fn report(&self) -> Option<&str> {
        self.report.as_deref()
    }

    fn domain(&mut self) -> &mut Domain {
        self.domain
            .as_mut()
            .expect("Partners::start decomposes the world first")
    }

    /// The communicator: before the first decomposition held here, after it by the domain.
    pub(crate) fn communicator(&self) -> &SimpleCommunicator {
        match &self.domain {
            Some(domain) => &domain.comm,
            None => self.comm.as_ref().expect("a communicator"),
        }
    }

    /// Decomposes `world` (filled alike on every rank) over the ranks, again after a reset
    /// (the node's ResetSimulation reloads the fill); collective.
    pub(crate) fn decompose(&mut self, world: &mut World) -> Result<(), DomainError> {
        let comm = match self.domain.take() {
            Some(domain) => domain.comm,
            None => self.comm.take().expect("a communicator"),
        };
        let (valid, rebuilds) = (world.contacts.valid, world.contacts.rebuilds);
        let domain = Domain::new(comm, world)?;
        if !valid {
            // The one-process run rebuilds at its first discharge step (the plug went): so
            // do the ranks, and the rebuild of the decomposition is not one of its rebuilds
            // (the count is in a checkpoint). A resumed world's valid lists were restricted:
            // the ranks rebuild when one process does.
            world.contacts.valid = false;
            world.contacts.rebuilds = rebuilds;
        }
        self.active = domain.sum(domain.owned() as f64) as u64;
        self.tally.prepare(&world.walls);
        self.gathered = false;
        self.domain = Some(domain);
        Ok(())
    }

    /// Particles active over all ranks.
    pub(crate) fn active(&self) -> u64 {
        self.active
    }

    /// One discharge step of the decomposed silo, as [`Silo::step`]: the insert driven, this
    /// rank's part stepped, the wall tallies reduced to rank 0, the discharged particles
    /// removed alike on every rank, and the waiting ones put back above the fill
    /// ([`Ranks::reinsert`]); collective.
    pub(crate) fn step_silo(&mut self, silo: &mut Silo) -> Result<(), DomainError> {
        if self.rank == 0 {
            self.tally.save(&silo.world.walls);
        }
        silo.drive_insert();
        let domain = self.domain.as_mut().expect("decomposed");
        domain.step(&mut silo.world)?;
        self.tally.reduce(domain, &mut silo.world);
        let Some(limit) = silo.removal_height() else {
            return Ok(());
        };
        discharged_over_ranks(self, &silo.world.particles, limit);
        if !self.discharged_all.is_empty() {
            silo.remove_discharged(self.discharged_all.iter().map(|&i| i as usize));
            let domain = self.domain.as_mut().expect("decomposed");
            for &i in &self.discharged_all {
                domain.role[i as usize] = Role::Remote;
            }
            self.active -= self.discharged_all.len() as u64;
        }
        if !silo.waiting_for_reinsertion().is_empty() {
            self.reinsert(silo);
        }
        Ok(())
    }

    /// The waiting particles put back above the fill as one process puts them: rank 0 takes
    /// every rank's particles of the reinsertion window (not the whole state: only those can
    /// block a spot), searches as one process does, and broadcasts the spots and its
    /// generator's state; every rank reinserts them, the owner of the new height owning each
    /// (a discharged particle has no springs to carry), and rebuilds at the next step as
    /// one process does. Collective; alike on every rank whether to call it (the queue is).
    fn reinsert(&mut self, silo: &mut Silo) {
        let (low, high) = silo.reinsertion_window();
        self.queue.clear();
        self.queue.extend_from_slice(silo.waiting_for_reinsertion());
        let domain = self.domain.as_mut().expect("decomposed");
        let p = &silo.world.particles;
        self.window.clear();
        for i in 0..p.len() {
            let x = p.position[i];
            if domain.role[i] == Role::Owned && (low..=high).contains(&x.z) {
                self.window.extend_from_slice(&[i as f64, x.x, x.y, x.z]);
            }
        }
        let root = domain.comm.process_at_rank(0);
        let count = self.window.len() as i32;
        // [placed, generator state], then the placed particles' spots.
        let mut header = [0u64; 2];
        if domain.rank != 0 {
            root.gather_into(&count);
            root.gather_varcount_into(&self.window[..]);
        } else {
            self.counts.resize(domain.size, 0);
            self.displs.resize(domain.size, 0);
            root.gather_into_root(&count, &mut self.counts[..]);
            let total = offsets(&self.counts, &mut self.displs);
            self.window_all.resize(total, 0.0);
            self.reinsertion_rounds += 1;
            self.window_particles += total as u64 / 4;
            root.gather_varcount_into_root(
                &self.window[..],
                &mut PartitionMut::new(
                    &mut self.window_all[..],
                    &self.counts[..],
                    &self.displs[..],
                ),
            );
            let p = &mut silo.world.particles;
            self.lent.clear();
            for entry in self.window_all.chunks_exact(4) {
                let i = entry[0] as usize;
                if !p.is_active(i) {
                    self.lent.push(i);
                    p.flags[i] |= flags::ACTIVE;
                }
                p.position[i] = Vector3::new(entry[1], entry[2], entry[3]);
            }
            let (placed, rng_state) = silo.reinsert_waiting();
            header = [placed as u64, rng_state];
            let p = &mut silo.world.particles;
            for &i in &self.lent {
                p.flags[i] &= !flags::ACTIVE;
            }
            self.spots.clear();
            for &i in &self.queue[..placed] {
                let x = p.position[i];
                self.spots.extend_from_slice(&[x.x, x.y, x.z]);
            }
        }
        root.broadcast_into(&mut header[..]);
        let placed = header[0] as usize;
        if placed == 0 {
            return;
        }
        self.spots.resize(3 * placed, 0.0);
        root.broadcast_into(&mut self.spots[..]);
        if domain.rank != 0 {
            self.positions.clear();
            let spots = self.spots.chunks_exact(3);
            self.positions
                .extend(spots.map(|x| Vector3::new(x[0], x[1], x[2])));
            silo.reinsert_at(&self.positions, header[1]);
        }
        let p = &mut silo.world.particles;
        for &i in &self.queue[..placed] {
            if domain.slabs.owner(p.position[i].z) == domain.rank {
                domain.role[i] = Role::Owned;
            } else {
                domain.role[i] = Role::Remote;
                p.flags[i] &= !flags::ACTIVE;
            }
        }
        self.active += placed as u64;
    }

    /// Rank 0 takes every rank's particles into its arrays, marked active; collective.
    pub(crate) fn gather(&mut self, particles: &mut ParticleSet) {
        if let Some(owned) = self.domain().gather_to_root(particles) {
            for (flag, owned) in particles.flags.iter_mut().zip(owned) {
                if owned {
                    *flag |= flags::ACTIVE;
                }
            }
            self.gathered = true;
        }
    }

    /// After a [`Ranks::gather`]'s outputs: rank 0's particles of the other ranks inactive
    /// again.
    pub(crate) fn release(&mut self, particles: &mut ParticleSet) {
        if std::mem::take(&mut self.gathered) {
            let domain = self.domain();
            for (flag, role) in particles.flags.iter_mut().zip(&domain.role) {
                if *role == Role::Remote {
                    *flag &= !flags::ACTIVE;
                }
            }
        }
    }

    /// The listed pairs of active particles that touch, over all ranks (each counted on the
    /// rank that owns its first particle: a pair's two ranks list it in the same order), on
    /// every rank; collective. Before a gather (it reads this rank's own flags).
    pub(crate) fn touching_pairs(&mut self, world: &World) -> u64 {
        let domain = self.domain();
        let (p, c) = (&world.particles, &world.contacts);
        let mine = c
            .first
            .iter()
            .zip(&c.second)
            .filter(|(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                let reach = p.radius[i] + p.radius[j];
                domain.role[i] == Role::Owned
                    && p.is_active(j)
                    && (p.position[i] - p.position[j]).norm_squared() < reach * reach
            })
            .count();
        domain.sum(mine as f64) as u64
    }
}

/// The particles below `limit` that this rank owns, ascending, then every rank's, ascending,
/// on every rank; collective.
fn discharged_over_ranks(ranks: &mut Ranks, particles: &ParticleSet, limit: Real) {
    let Ranks {
        domain,
        discharged,
        discharged_all,
        counts,
        displs,
        ..
    } = ranks;
    let domain = domain.as_ref().expect("decomposed");
    discharged.clear();
    for i in 0..particles.len() {
        if domain.role[i] == Role::Owned && particles.position[i].z <= limit {
            discharged.push(i as u64);
        }
    }
    let count = discharged.len() as i32;
    domain.comm.all_gather_into(&count, &mut counts[..]);
    let total = offsets(counts, displs);
    discharged_all.resize(total, 0);
    domain.comm.all_gather_varcount_into(
        &discharged[..],
        &mut PartitionMut::new(&mut discharged_all[..], &counts[..], &displs[..]),
    );
    discharged_all.sort_unstable();
}

/// Fills `displs` from `counts`; returns the total.
fn offsets(counts: &[i32], displs: &mut [i32]) -> usize {
    let mut total = 0;
    for (d, c) in displs.iter_mut().zip(counts) {
        *d = total;
        total += c;
    }
    total as usize
}

impl Partners for Ranks {
    fn writes_outputs(&self) -> bool {
        self.rank == 0
    }

    fn fill_cache(&mut self, config: &Config) -> FillCache {
        let rank0 = self.rank == 0;
        let mut cached = u8::from(
            rank0
                && crate::scenario::silo::Silo::fill_cache_path(config).is_some_and(|p| p.exists()),
        );
        self.communicator()
            .process_at_rank(0)
            .broadcast_into(&mut cached);
        if self.rank == 0 {
            FillCache::READ_WRITE
        } else {
            FillCache {
                read: cached != 0,
                write: false,
            }
        }
    }

    fn start(&mut self, run: &mut Run) -> Result<(), SimulateError> {
        Ok(self.decompose(&mut run.silo.world)?)
    }

    fn step(
        &mut self,
        run: &mut Run,
        needs_state: &dyn Fn(u64) -> bool,
    ) -> Result<Option<Telemetry>, SimulateError> {
        let active = self.active;
        let closed = run.advance(active, |silo| self.step_silo(silo))?;
        if closed || needs_state(run.silo.world.step_count) {
            self.gather(&mut run.silo.world.particles);
        }
        Ok(closed.then(|| run.output()))
    }

    fn after_outputs(&mut self, run: &mut Run) {
        self.release(&mut run.silo.world.particles);
    }

    fn save_checkpoint(
        &mut self,
        run: &mut Run,
        path: &std::path::Path,
    ) -> Result<(), SimulateError> {
        let Some(mut whole) = self.domain().gather_world(&run.silo.world) else {
            return Ok(());
        };
        whole.swap_with(&mut run.silo.world);
        let saved = run.save_checkpoint(path);
        whole.swap_with(&mut run.silo.world);
        saved
    }

    fn finish(&mut self, run: &mut Run) {
        self.gather(&mut run.silo.world.particles);
        let domain = self.domain();
        let stats = domain.stats.clone();
        let sum = |v: u64| domain.sum(v as f64) as u64;
        let (crossings, lost) = (sum(stats.crossings), sum(stats.lost_springs));
        let halo = domain.sum(stats.halo_bytes as f64) / stats.steps.max(1) as f64;
        let communicating = domain.max(stats.communication_seconds);
        let size = domain.size;
        let (rebalances, kept) = (stats.rebalances, stats.cuts_kept);
        let recutting = domain.max(stats.rebalance_seconds);
        if self.rank == 0 {
            let mut report = format!(
                "over {size} MPI ranks: {crossings} boundary crossings, {lost} springs lost, {rebalances} rebalances ({kept} cuts kept, {recutting:.2} s), halo {halo:.0} bytes per step, {communicating:.2} s communicating (the slowest rank's, waiting included)"
            );
            if self.reinsertion_rounds > 0 {
                let (rounds, sent) = (self.reinsertion_rounds, self.window_particles);
                let per_round = sent as f64 / rounds as f64;
                report.push_str(&format!(
                    ", {rounds} reinsertion searches ({per_round:.0} particles near the band sent to rank 0 per search, of {} active)",
                    self.active
                ));
            }
            self.report = Some(report);
        }
    }

    fn all_go_on(&mut self, go_on: bool) -> bool {
        let mut all = 0u8;
        self.domain()
            .comm
            .all_reduce_into(&u8::from(go_on), &mut all, SystemOperation::min());
        all != 0
    }

    fn writers_verdict(&mut self, (done, jammed): (bool, bool)) -> (bool, bool) {
        let mut verdict = [u8::from(done), u8::from(jammed)];
        self.domain()
            .comm
            .process_at_rank(0)
            .broadcast_into(&mut verdict[..]);
        (verdict[0] != 0, verdict[1] != 0)
    }
}

/// Rank 0's wall tallies as one process sums them, and the scratch of their gather.
#[derive(Debug, Default)]
struct WallTally {
    /// Each wall's first segment in the flat numbering.
    segment_start: Vec<usize>,
    /// Rank 0's accumulators before the step (the step added its own, ghosts included).
    saved_normal: Vec<Vec<Real>>,
    saved_force: Vec<Vec<Vector3>>,
    saved_steps: Vec<u64>,
    mine: Vec<f64>,
    all: Vec<f64>,
    counts: Vec<i32>,
    displs: Vec<i32>,
    cursor: Vec<usize>,
    ends: Vec<usize>,
    row_normal: Vec<Real>,
    row_force: Vec<Vector3>,
    total_normal: Vec<Real>,
    total_force: Vec<Vector3>,
}

impl WallTally {
    fn prepare(&mut self, walls: &WallSet) {
        self.segment_start.clear();
        let mut segments = 0;
        for wall in &walls.walls {
            self.segment_start.push(segments);
            segments += wall.segment_normal_force.len();
        }
        self.row_normal = vec![0.0; segments];
        self.row_force = vec![Vector3::zeros(); segments];
        self.total_normal = vec![0.0; segments];
        self.total_force = vec![Vector3::zeros(); segments];
    }

    fn save(&mut self, walls: &WallSet) {
        self.saved_normal.resize(walls.len(), Vec::new());
        self.saved_force.resize(walls.len(), Vec::new());
        self.saved_steps.resize(walls.len(), 0);
        for (w, wall) in walls.walls.iter().enumerate() {
            self.saved_normal[w].clone_from(&wall.accumulated_normal_force);
            self.saved_force[w].clone_from(&wall.accumulated_force);
            self.saved_steps[w] = wall.accumulated_steps;
        }
    }

    /// Gathers the owned particles' wall forces of this step to rank 0, which sums them per
    /// segment in global id order within each force block, then the blocks in order (as
    /// `World::tally_walls` does), and puts them in place of its own; collective.
    fn reduce(&mut self, domain: &Domain, world: &mut World) {
        let segments = world
            .walls
            .walls
            .iter()
            .map(|w| w.segment_normal_force.len());
        if segments.sum::<usize>() != self.total_normal.len()
            || self.segment_start.len() != world.walls.len()
        {
            // A wall reshaped with another segment count (its tallies started over).
            self.prepare(&world.walls);
        }
        self.mine.clear();
        let (particles, contacts) = (&world.particles, &world.contacts);
        for i in 0..particles.len() {
            if domain.role[i] != Role::Owned || contacts.wall_offsets.len() <= i + 1 {
                continue;
            }
            for slot in contacts.wall_candidates(i).iter().filter(|s| s.in_contact) {
                let k = self.segment_start[slot.wall as usize] + slot.segment as usize;
                let f = slot.force;
                self.mine.extend_from_slice(&[
                    i as f64,
                    k as f64,
                    slot.normal_force,
                    f.x,
                    f.y,
                    f.z,
                ]);
            }
        }
        let root = domain.comm.process_at_rank(0);
        let count = self.mine.len() as i32;
        if domain.rank != 0 {
            root.gather_into(&count);
            root.gather_varcount_into(&self.mine[..]);
            return;
        }
        self.counts.resize(domain.size, 0);
        self.displs.resize(domain.size, 0);
        root.gather_into_root(&count, &mut self.counts[..]);
        let total = offsets(&self.counts, &mut self.displs);
        self.all.resize(total, 0.0);
        root.gather_varcount_into_root(
            &self.mine[..],
            &mut PartitionMut::new(&mut self.all[..], &self.counts[..], &self.displs[..]),
        );
        self.sum_in_id_order(world.contacts.block_size.max(1));
        self.put_in_place(&mut world.walls);
    }

    /// Merges the ranks' lists (each ascending by id; a particle's forces are on one rank, in
    /// slot order) and sums them as the one-process tally.
    fn sum_in_id_order(&mut self, block_size: usize) {
        self.total_normal.fill(0.0);
        self.total_force.fill(Vector3::zeros());
        self.row_normal.fill(0.0);
        self.row_force.fill(Vector3::zeros());
        self.cursor.clear();
        self.cursor.extend(self.displs.iter().map(|&d| d as usize));
        let mut ends = std::mem::take(&mut self.ends);
        ends.clear();
        let spans = self.displs.iter().zip(&self.counts);
        ends.extend(spans.map(|(&d, &c)| (d + c) as usize));
        let mut block = None;
        loop {
            let next = (0..self.cursor.len())
                .filter(|&r| self.cursor[r] < ends[r])
                .min_by(|&a, &b| self.all[self.cursor[a]].total_cmp(&self.all[self.cursor[b]]));
            let Some(r) = next else { break };
            let at = self.cursor[r];
            self.cursor[r] += WALL_FORCE;
            let entry: [f64; WALL_FORCE] = self.all[at..at + WALL_FORCE]
                .try_into()
                .expect("whole entries");
            let (i, k) = (entry[0] as usize, entry[1] as usize);
            if block.is_some_and(|b| b != i / block_size) {
                self.flush_row();
            }
            block = Some(i / block_size);
            // As the force block's row: normal forces added, the force on the wall taken
            // away, from +0.0. Blocks with no wall force add +0.0, which changes no sum.
            self.row_normal[k] += entry[2];
            self.row_force[k] -= Vector3::new(entry[3], entry[4], entry[5]);
        }
        if block.is_some() {
            self.flush_row();
        }
        self.ends = ends;
    }

    fn flush_row(&mut self) {
        for (total, row) in self.total_normal.iter_mut().zip(&mut self.row_normal) {
            *total += *row;
            *row = 0.0;
        }
        for (total, row) in self.total_force.iter_mut().zip(&mut self.row_force) {
            *total += *row;
            *row = Vector3::zeros();
        }
    }

    /// The step's sums and the accumulators as one process has them.
    fn put_in_place(&self, walls: &mut WallSet) {
        for (w, wall) in walls.walls.iter_mut().enumerate() {
            let start = self.segment_start[w];
            let count = wall.segment_normal_force.len();
            wall.segment_normal_force
                .copy_from_slice(&self.total_normal[start..start + count]);
            wall.segment_force
                .copy_from_slice(&self.total_force[start..start + count]);
            wall.accumulated_normal_force
                .clone_from(&self.saved_normal[w]);
            wall.accumulated_force.clone_from(&self.saved_force[w]);
            for (acc, f) in wall
                .accumulated_normal_force
                .iter_mut()
                .zip(&wall.segment_normal_force)
            {
                *acc += f;
            }
            for (acc, f) in wall.accumulated_force.iter_mut().zip(&wall.segment_force) {
                *acc += f;
            }
            wall.accumulated_steps = self.saved_steps[w] + 1;
        }
    }
}
