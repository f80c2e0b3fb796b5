//! Migration at a rebuild: particles whose height left the slab go to the neighbour's, with
//! their tangential history (pair springs keyed by global ids, wall springs by wall), then
//! each rank sends its neighbours the ghosts they need for the new lists.
//!
//! The receiver held a migrant as a ghost (it moved at most half a skin since the last
//! rebuild, and the halo is two skins wider than the pair reach), with the same pairs
//! listed; but pairs between two ghosts were never summed into anything it owned, so their
//! springs may be stale. The sender's are right: it owned the particle. So the receiver
//! takes the sender's springs for every pair of the migrant.

use crate::math::Vector3;
use crate::neighbors::ContactSet;
use crate::particles::{flags, ParticleSet};

use super::halo::{pack_state, unpack_state, STATE};
use super::{Domain, Role};

/// Reals per migrant: its id, then its state.
const MIGRANT: usize = 1 + STATE;
/// Reals per pair spring: the pair's ids and the spring.
const SPRING: usize = 5;
/// Reals per wall slot: the particle's id, the wall, segment, in-contact flag, spring, force,
/// normal force.
const WALL_SLOT: usize = 4 + 3 + 3 + 1;

/// What a rebuild's hand-over sends to one side.
#[derive(Debug, Default)]
pub(super) struct Outgoing {
    migrants: Vec<f64>,
    springs: Vec<f64>,
    walls: Vec<f64>,
    ghosts: Vec<f64>,
}

impl Domain {
    /// Hands the particles that left this slab to their new owners, with their history, and
    /// takes those that entered it. Returns how many left.
    pub(super) fn hand_over(
        &mut self,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
    ) -> u64 {
        let n = particles.len();
        // Side + 1 of each particle leaving this rank (0: staying or not owned).
        self.leaving.clear();
        self.leaving.resize(n, 0);
        let mut out = [Outgoing::default(), Outgoing::default()];
        let mut left = 0;
        for i in 0..n {
            if self.role[i] != Role::Owned {
                continue;
            }
            let owner = self.slabs.owner(particles.position[i].z);
            if owner == self.rank {
                continue;
            }
            // Slabs at least a halo thick and moves of at most half a skin between
            // rebuilds: a particle crosses into a neighbour, never further.
            let side = usize::from(owner > self.rank);
            self.leaving[i] = side as u8 + 1;
            self.role[i] = Role::Remote;
            left += 1;
            let o = &mut out[side];
            let start = o.migrants.len();
            o.migrants.resize(start + MIGRANT, 0.0);
            o.migrants[start] = i as f64;
            pack_state(particles, i, &mut o.migrants[start + 1..]);
            for slot in contacts.wall_candidates(i) {
                o.walls.extend_from_slice(&[
                    i as f64,
                    slot.wall as f64,
                    slot.segment as f64,
                    f64::from(u8::from(slot.in_contact)),
                ]);
                o.walls.extend_from_slice(slot.spring.as_slice());
                o.walls.extend_from_slice(slot.force.as_slice());
                o.walls.push(slot.normal_force);
            }
        }
        for k in 0..contacts.pair_count() {
            let spring = contacts.spring[k];
            if spring.iter().all(|c| c.to_bits() == 0) {
                continue;
            }
            let (a, b) = (contacts.first[k] as usize, contacts.second[k] as usize);
            for side in [self.leaving[a], self.leaving[b]] {
                if side > 0 {
                    let o = &mut out[side as usize - 1].springs;
                    o.extend_from_slice(&[a as f64, b as f64]);
                    o.extend_from_slice(spring.as_slice());
                }
            }
        }
        let mut incoming = [Vec::new(), Vec::new()];
        let [in0, in1] = &mut incoming;
        self.neighbours
            .exchange_vec(&self.comm, [&out[0].migrants, &out[1].migrants], [in0, in1]);
        for message in &incoming {
            for m in message.chunks_exact(MIGRANT) {
                let i = m[0] as usize;
                self.role[i] = Role::Owned;
                unpack_state(particles, i, &m[1..]);
            }
        }
        let [in0, in1] = &mut incoming;
        self.neighbours
            .exchange_vec(&self.comm, [&out[0].springs, &out[1].springs], [in0, in1]);
        for message in &incoming {
            for s in message.chunks_exact(SPRING) {
                self.take_spring(contacts, s);
            }
        }
        let [in0, in1] = &mut incoming;
        self.neighbours
            .exchange_vec(&self.comm, [&out[0].walls, &out[1].walls], [in0, in1]);
        for message in &incoming {
            let lost = take_wall_slots(contacts, message);
            self.stats.lost_springs += lost;
            self.stats.springs_taken += (message.len() / WALL_SLOT) as u64 - lost;
        }
        left
    }

    /// One received pair spring, written over this rank's copy in the old lists.
    fn take_spring(&mut self, contacts: &mut ContactSet, s: &[f64]) {
        let (a, b) = (s[0] as usize, s[1] as u32);
        let pairs = contacts.first_offsets[a] as usize..contacts.first_offsets[a + 1] as usize;
        match contacts.second[pairs.clone()].binary_search(&b) {
            Ok(k) => {
                contacts.spring[pairs.start + k] = Vector3::new(s[2], s[3], s[4]);
                self.stats.springs_taken += 1;
            }
            Err(_) => self.stats.lost_springs += 1,
        }
    }

    /// Sends each neighbour the owned particles within the halo of its slab, and takes the
    /// ghosts it sends; every other particle not owned is remote. Sets the local ACTIVE flags
    /// and sizes the step's buffers.
    pub(super) fn renew_ghosts(&mut self, particles: &mut ParticleSet) {
        let (lo, hi) = self.slabs.bounds(self.rank);
        let h = self.halo_width;
        let mut out = [Outgoing::default(), Outgoing::default()];
        for s in 0..2 {
            self.halo.send[s].clear();
        }
        for i in 0..particles.len() {
            match self.role[i] {
                Role::Ghost => self.role[i] = Role::Remote,
                Role::Owned => {
                    let z = particles.position[i].z;
                    for (side, near) in [(0, z < lo + h), (1, z >= hi - h)] {
                        if near && self.neighbours.0[side].is_some() {
                            self.halo.send[side].push(i as u32);
                            let o = &mut out[side].ghosts;
                            let start = o.len();
                            o.resize(start + MIGRANT, 0.0);
                            o[start] = i as f64;
                            pack_state(particles, i, &mut o[start + 1..]);
                        }
                    }
                }
                Role::Remote => {}
            }
        }
        let mut incoming = [Vec::new(), Vec::new()];
        let [in0, in1] = &mut incoming;
        self.neighbours
            .exchange_vec(&self.comm, [&out[0].ghosts, &out[1].ghosts], [in0, in1]);
        for (s, message) in incoming.iter().enumerate() {
            self.halo.receive[s].clear();
            for m in message.chunks_exact(MIGRANT) {
                let i = m[0] as usize;
                self.role[i] = Role::Ghost;
                self.halo.receive[s].push(i as u32);
                unpack_state(particles, i, &m[1..]);
            }
        }
        for (flag, role) in particles.flags.iter_mut().zip(&self.role) {
            if *role == Role::Remote {
                *flag &= !flags::ACTIVE;
            } else {
                *flag |= flags::ACTIVE;
            }
        }
        self.halo.size_buffers();
    }
}

/// Received wall slots of migrants, written over this rank's copies (the same walls: the
/// candidates were listed from the same position at the last rebuild). Returns how many it
/// did not find.
fn take_wall_slots(contacts: &mut ContactSet, message: &[f64]) -> u64 {
    let mut lost = 0;
    for w in message.chunks_exact(WALL_SLOT) {
        let i = w[0] as usize;
        let range = contacts.wall_offsets[i] as usize..contacts.wall_offsets[i + 1] as usize;
        if let Some(slot) = contacts.wall_contacts[range]
            .iter_mut()
            .find(|slot| slot.wall == w[1] as u16)
        {
            slot.segment = w[2] as u16;
            slot.in_contact = w[3] != 0.0;
            slot.spring = Vector3::new(w[4], w[5], w[6]);
            slot.force = Vector3::new(w[7], w[8], w[9]);
            slot.normal_force = w[10];
        } else {
            lost += 1;
        }
    }
    lost
}
