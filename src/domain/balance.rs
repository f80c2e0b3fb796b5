//! Load balance at a rebuild: when the fullest rank owns more than [`IMBALANCE_THRESHOLD`]
//! times the mean, the slabs are cut again at equal counts of the active particles' heights.
//!
//! The re-cut is the decomposition of a gathered world: every rank takes every rank's owned
//! particles with their pair springs and wall slots (the one-process state and lists, as a
//! gathered checkpoint has them), keeps those of its new slab as owned, and the rebuild that
//! follows (the ranks rebuild at this step anyway) carries the history from the one-process
//! lists. The new lists are the one-process lists restricted, so the trajectories stay
//! bitwise one process's. A re-cut that would leave a slab thinner than the halo keeps the old
//! cut (counted), and is tried again only once a tenth of the particles have gone.

use std::time::Instant;

use mpi::datatype::PartitionMut;
use mpi::traits::*;

use crate::neighbors::ContactSet;
use crate::particles::ParticleSet;

use super::checkpoint::{assemble, parts, PARTICLE};
use super::{Domain, Role, Slabs};

/// The largest owned count over the mean above which the slabs are cut again. Chosen from a
/// draining 10^5 cylinder at 2 ranks (docs/mpi.md, "Load balance"): a re-cut cost under a
/// second, the imbalance grew by 2–6·10^-5 of the mean per step at 75–92 ms a step, and the
/// ranks' step follows the fullest rank; the threshold t that minimises re-cuts plus the
/// steps lost to imbalance, t − 1 = sqrt(2 × cost × growth / step), is 1.02–1.04 there, and
/// 1.05 loses within a point of the least.
pub const IMBALANCE_THRESHOLD: f64 = 1.05;

/// Scratch of the re-cut's gathers, kept between rebuilds (a re-cut is no steady step).
#[derive(Debug, Default)]
pub(super) struct Balance {
    /// Each rank's owned count at the last rebuild.
    pub(super) owned: Vec<u64>,
    counts: Vec<i32>,
    displs: Vec<i32>,
    /// The active total when a re-cut was last refused (thinner than the halo).
    refused_at: Option<u64>,
}

impl Balance {
    pub(super) fn new(size: usize) -> Self {
        Balance {
            owned: vec![0; size],
            counts: vec![0; size],
            displs: vec![0; size],
            refused_at: None,
        }
    }
}

impl Domain {
    /// At a rebuild, before the hand-over: cuts the slabs again when the ranks' owned counts
    /// are uneven, making every rank's roles those of the new cut. True when it re-cut (then
    /// no hand-over is due: each rank owns the particles of its new slab, with their state;
    /// the old lists are the one-process lists, whose history the rebuild carries). Collective.
    pub(super) fn rebalance_if_uneven(
        &mut self,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
    ) -> bool {
        if self.size < 2 {
            return false;
        }
        let mine = self.owned() as u64;
        self.comm
            .all_gather_into(&mine, &mut self.balance.owned[..]);
        let total: u64 = self.balance.owned.iter().sum();
        let largest = self.balance.owned.iter().copied().max().unwrap_or(0);
        let mean = total as f64 / self.size as f64;
        if self.rank == 0 {
            log::debug!("owned per rank at a rebuild: {:?}", self.balance.owned);
        }
        if total == 0 || (largest as f64) <= IMBALANCE_THRESHOLD * mean {
            return false;
        }
        // A cut refused for a thin slab is retried once a tenth of the particles are gone.
        if self
            .balance
            .refused_at
            .is_some_and(|at| total * 10 > at * 9)
        {
            return false;
        }
        let clock = Instant::now();
        let all = self.gather_everywhere(particles, contacts);
        let messages: Vec<&[f64]> = self
            .balance
            .displs
            .iter()
            .zip(&self.balance.counts)
            .map(|(&d, &c)| &all[d as usize..(d + c) as usize])
            .collect();
        let mut heights = Vec::with_capacity(total as usize);
        for &message in &messages {
            let (states, _, _) = parts(message);
            // A gathered state: the id, then the position (see `checkpoint::PARTICLE`).
            heights.extend(states.chunks_exact(PARTICLE).map(|s| s[3]));
        }
        let Ok(slabs) = Slabs::balanced(&heights, self.size, self.halo_width) else {
            self.balance.refused_at = Some(total);
            self.stats.cuts_kept += 1;
            self.stats.rebalance_seconds += clock.elapsed().as_secs_f64();
            return false;
        };
        self.balance.refused_at = None;
        let (whole_particles, whole_contacts) = assemble(particles, contacts, &messages);
        self.slabs = slabs;
        for role in self.role.iter_mut() {
            *role = Role::Remote;
        }
        let mut moved = 0;
        for (r, &message) in messages.iter().enumerate() {
            let (states, _, _) = parts(message);
            for s in states.chunks_exact(PARTICLE) {
                let i = s[0] as usize;
                if self.slabs.owner(whole_particles.position[i].z) != self.rank {
                    continue;
                }
                moved += u64::from(r != self.rank);
                self.role[i] = Role::Owned;
                particles.position[i] = whole_particles.position[i];
                particles.velocity[i] = whole_particles.velocity[i];
                particles.angular_velocity[i] = whole_particles.angular_velocity[i];
                particles.force[i] = whole_particles.force[i];
                particles.torque[i] = whole_particles.torque[i];
                particles.flags[i] = whole_particles.flags[i];
            }
        }
        take_lists(contacts, whole_contacts);
        if self.rank == 0 {
            log::info!(
                "slabs cut again at equal counts: owned {:?}, edges now {:?}",
                self.balance.owned,
                self.slabs.edges
            );
        }
        self.stats.rebalances += 1;
        self.stats.rebalance_moved += moved;
        self.stats.rebalance_seconds += clock.elapsed().as_secs_f64();
        true
    }

    /// Every rank's owned particles, pairs and wall slots (`pack_owned`), on every rank,
    /// rank after rank; `balance.counts` and `balance.displs` say where each one's is.
    fn gather_everywhere(&mut self, particles: &ParticleSet, contacts: &ContactSet) -> Vec<f64> {
        let mine = self.pack_owned(particles, contacts);
        // MPI counts are i32: 2^31 reals is about 3·10^7 particles per rank.
        let length = i32::try_from(mine.len()).expect("under 2^31 reals per rank");
        let Balance { counts, displs, .. } = &mut self.balance;
        self.comm.all_gather_into(&length, &mut counts[..]);
        let mut total = 0usize;
        for (d, &c) in displs.iter_mut().zip(counts.iter()) {
            *d = i32::try_from(total).expect("under 2^31 reals in all");
            total += c as usize;
        }
        let mut all = vec![0.0; total];
        self.comm.all_gather_varcount_into(
            &mine[..],
            &mut PartitionMut::new(&mut all[..], &counts[..], &displs[..]),
        );
        all
    }
}

/// The one-process pair and wall lists in place of this rank's (its idle blocks, reference
/// positions and counts stay: the rebuild that follows renews them).
fn take_lists(contacts: &mut ContactSet, whole: ContactSet) {
    contacts.first = whole.first;
    contacts.second = whole.second;
    contacts.spring = whole.spring;
    contacts.first_offsets = whole.first_offsets;
    contacts.wall_count = whole.wall_count;
    contacts.wall_offsets = whole.wall_offsets;
    contacts.wall_contacts = whole.wall_contacts;
}
