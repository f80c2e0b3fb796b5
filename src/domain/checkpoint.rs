//! Checkpoints over ranks: rank 0 gathers the owned particles' states and contact history
//! (pair springs keyed by global ids, wall slots) in global id order into the one-process
//! world, which it writes in the one-process format; and a world loaded from any checkpoint
//! (or built) has its lists restricted to a rank's particles without a rebuild, so that the
//! ranks rebuild at the steps one process does.
//!
//! The gathered world is the one-process world bit for bit: every owned particle's state,
//! force, torque and flags come from its owner; its pairs (those it is the first of) and wall
//! slots too, since the owner computed them; the reference positions come from the owner,
//! which held the particle at the last rebuild. The deferred numbering depends only on the
//! lists and the particle count. The wall-segment sums of the last step are summed again
//! from the gathered wall slots block by block in particle order, as the one-process tally
//! does. The sums accumulated since the last sample are rank 0's own: they are the
//! one-process sums only when the tallies are reduced to rank 0 every step.

use mpi::traits::*;

use crate::math::{vec3, Real, Vector3};
use crate::neighbors::{ContactSet, WallContact};
use crate::particles::ParticleSet;
use crate::walls::WallSet;
use crate::world::World;

use super::{Domain, DomainError, Role};

/// Reals per gathered particle: its id, position, velocity, angular velocity, force, torque,
/// reference position, flags.
pub(super) const PARTICLE: usize = 1 + 6 * 3 + 1;
/// Reals per gathered pair: its ids and its spring.
const PAIR: usize = 2 + 3;
/// Reals per gathered wall slot: the particle's id, wall, segment, in-contact flag, spring,
/// force, normal force.
const WALL_SLOT: usize = 4 + 3 + 3 + 1;

/// The one-process world's particles, lists and walls, gathered on rank 0. Swapped into the
/// rank's world for writing (a world checkpoint, or a silo holding the world), then back.
#[derive(Debug)]
pub struct GatheredWorld {
    particles: ParticleSet,
    contacts: ContactSet,
    walls: WallSet,
}

impl GatheredWorld {
    /// Exchanges the gathered parts with `world`'s: call once to write the one-process world,
    /// and once more to give the rank back its own before it steps again.
    pub fn swap_with(&mut self, world: &mut World) {
        std::mem::swap(&mut self.particles, &mut world.particles);
        std::mem::swap(&mut self.contacts, &mut world.contacts);
        std::mem::swap(&mut self.walls, &mut world.walls);
    }
}

impl Domain {
    /// Writes the world's checkpoint as one process would at this step: rank 0 gathers and
    /// writes, the others send. Collective; rank 0 reports a failure to write.
    pub fn save_checkpoint(
        &self,
        world: &mut World,
        path: &std::path::Path,
    ) -> Result<(), DomainError> {
        let Some(mut whole) = self.gather_world(world) else {
            return Ok(());
        };
        whole.swap_with(world);
        let saved = world.save_checkpoint(path);
        whole.swap_with(world);
        Ok(saved?)
    }

    /// Gathers the one-process world on rank 0 (None elsewhere). Collective.
    pub fn gather_world(&self, world: &World) -> Option<GatheredWorld> {
        let mine = self.pack_owned(&world.particles, &world.contacts);
        let root = self.comm.process_at_rank(0);
        if self.rank != 0 {
            root.send(&mine[..]);
            return None;
        }
        let mut messages = vec![mine];
        for r in 1..self.size {
            let (message, _) = self.comm.process_at_rank(r as i32).receive_vec::<f64>();
            messages.push(message);
        }
        let messages: Vec<&[f64]> = messages.iter().map(|m| &m[..]).collect();
        let (particles, contacts) = assemble(&world.particles, &world.contacts, &messages);
        let mut walls = world.walls.clone();
        tally_last_step(&particles, &contacts, &mut walls);
        Some(GatheredWorld {
            particles,
            contacts,
            walls,
        })
    }

    /// This rank's owned particles, their pairs and their wall slots, in id order: three
    /// counts, then the three lists.
    pub(super) fn pack_owned(&self, particles: &ParticleSet, contacts: &ContactSet) -> Vec<f64> {
        let owned = (0..particles.len()).filter(|&i| self.role[i] == Role::Owned);
        let (mut states, mut pairs, mut slots) = (Vec::new(), Vec::new(), Vec::new());
        for i in owned {
            states.push(i as f64);
            for v in [
                &particles.position[i],
                &particles.velocity[i],
                &particles.angular_velocity[i],
                &particles.force[i],
                &particles.torque[i],
                &contacts.reference_position[i],
            ] {
                states.extend_from_slice(v.as_slice());
            }
            states.push(f64::from(particles.flags[i]));
            for k in contacts.first_offsets[i] as usize..contacts.first_offsets[i + 1] as usize {
                pairs.extend_from_slice(&[i as f64, f64::from(contacts.second[k])]);
                pairs.extend_from_slice(contacts.spring[k].as_slice());
            }
            for slot in contacts.wall_candidates(i) {
                slots.extend_from_slice(&[
                    i as f64,
                    f64::from(slot.wall),
                    f64::from(slot.segment),
                    f64::from(u8::from(slot.in_contact)),
                ]);
                slots.extend_from_slice(slot.spring.as_slice());
                slots.extend_from_slice(slot.force.as_slice());
                slots.push(slot.normal_force);
            }
        }
        let mut message = vec![
            (states.len() / PARTICLE) as f64,
            (pairs.len() / PAIR) as f64,
            (slots.len() / WALL_SLOT) as f64,
        ];
        message.extend(states);
        message.extend(pairs);
        message.extend(slots);
        message
    }

    /// Restricts the world's lists (valid, whole: built or loaded) to this rank's active
    /// particles: the lists a rebuild on this rank would have made at the last rebuild,
    /// whose pairs and wall slots carry the world's history. The reference positions and the
    /// rebuild count stay, so that the ranks rebuild when one process does. False when the
    /// lists must be rebuilt instead.
    pub(super) fn restrict_lists(
        &self,
        particles: &ParticleSet,
        contacts: &mut ContactSet,
    ) -> bool {
        let n = particles.len();
        let whole = contacts.first_offsets.len() == n + 1
            && contacts.wall_offsets.len() == n + 1
            && contacts.wall_count.len() == n
            && contacts.reference_position.len() == n;
        if !contacts.valid || !whole {
            return false;
        }
        let mut kept = 0;
        for i in 0..n {
            let pairs = contacts.first_offsets[i] as usize..contacts.first_offsets[i + 1] as usize;
            contacts.first_offsets[i] = kept as u32;
            if !particles.is_active(i) {
                continue;
            }
            for k in pairs {
                if particles.is_active(contacts.second[k] as usize) {
                    contacts.second[kept] = contacts.second[k];
                    contacts.spring[kept] = contacts.spring[k];
                    kept += 1;
                }
            }
        }
        contacts.first_offsets[n] = kept as u32;
        contacts.second.truncate(kept);
        contacts.spring.truncate(kept);
        contacts.first.clear();
        for i in 0..n {
            let count = contacts.first_offsets[i + 1] - contacts.first_offsets[i];
            contacts
                .first
                .extend(std::iter::repeat_n(i as u32, count as usize));
        }
        let mut kept = 0;
        for i in 0..n {
            let slots = contacts.wall_offsets[i] as usize..contacts.wall_offsets[i + 1] as usize;
            contacts.wall_offsets[i] = kept as u32;
            if particles.is_active(i) {
                contacts.wall_contacts.copy_within(slots.clone(), kept);
                kept += slots.len();
            } else {
                contacts.wall_count[i] = 0;
            }
        }
        contacts.wall_offsets[n] = kept as u32;
        contacts.wall_contacts.truncate(kept);
        contacts.renumber_deferred_pairs(n);
        true
    }
}

/// A rank's message: its particles' states, its pairs, its wall slots.
pub(super) fn parts(m: &[f64]) -> (&[f64], &[f64], &[f64]) {
    let (states, pairs) = (m[0] as usize * PARTICLE, m[1] as usize * PAIR);
    let rest = &m[3..];
    (
        &rest[..states],
        &rest[states..states + pairs],
        &rest[states + pairs..],
    )
}

/// This rank's particles and lists with every rank's owned parts written over them, in id
/// order: the one-process particles and lists.
pub(super) fn assemble(
    particles: &ParticleSet,
    local: &ContactSet,
    messages: &[&[f64]],
) -> (ParticleSet, ContactSet) {
    let n = particles.len();
    let mut particles = particles.clone();
    let mut reference = local.reference_position.clone();
    let mut pair_offsets = vec![0u32; n + 1];
    let mut wall_count = vec![0u8; n];
    for message in messages {
        let (states, pairs, slots) = parts(message);
        for s in states.chunks_exact(PARTICLE) {
            let i = s[0] as usize;
            let v = |k: usize| vec3(s[k], s[k + 1], s[k + 2]);
            particles.position[i] = v(1);
            particles.velocity[i] = v(4);
            particles.angular_velocity[i] = v(7);
            particles.force[i] = v(10);
            particles.torque[i] = v(13);
            reference[i] = v(16);
            particles.flags[i] = s[19] as u8;
        }
        for p in pairs.chunks_exact(PAIR) {
            pair_offsets[p[0] as usize + 1] += 1;
        }
        for w in slots.chunks_exact(WALL_SLOT) {
            wall_count[w[0] as usize] += 1;
        }
    }
    for i in 0..n {
        pair_offsets[i + 1] += pair_offsets[i];
    }
    let mut wall_offsets = vec![0u32; n + 1];
    for i in 0..n {
        wall_offsets[i + 1] = wall_offsets[i] + u32::from(wall_count[i]);
    }
    let pairs = pair_offsets[n] as usize;
    let mut first = vec![0u32; pairs];
    let mut second = vec![0u32; pairs];
    let mut spring = vec![Vector3::zeros(); pairs];
    let mut wall_contacts = vec![WallContact::default(); wall_offsets[n] as usize];
    // Each particle's pairs and slots come from its one owner, in order: copy them in runs.
    let mut pair_cursor = pair_offsets[..n].to_vec();
    let mut wall_cursor = wall_offsets[..n].to_vec();
    for &message in messages {
        let (_, message_pairs, slots) = parts(message);
        for p in message_pairs.chunks_exact(PAIR) {
            let a = p[0] as usize;
            let k = pair_cursor[a] as usize;
            pair_cursor[a] += 1;
            (first[k], second[k]) = (a as u32, p[1] as u32);
            spring[k] = vec3(p[2], p[3], p[4]);
        }
        for w in slots.chunks_exact(WALL_SLOT) {
            let i = w[0] as usize;
            let k = wall_cursor[i] as usize;
            wall_cursor[i] += 1;
            wall_contacts[k] = WallContact {
                wall: w[1] as u16,
                segment: w[2] as u16,
                in_contact: w[3] != 0.0,
                spring: vec3(w[4], w[5], w[6]),
                force: vec3(w[7], w[8], w[9]),
                normal_force: w[10],
            };
        }
    }
    let mut contacts = ContactSet {
        skin: local.skin,
        first,
        second,
        spring,
        first_offsets: pair_offsets,
        block_size: 0,
        deferred_start: Vec::new(),
        deferred_offsets: Vec::new(),
        deferred_of: Vec::new(),
        wall_count,
        wall_offsets,
        wall_contacts,
        reference_position: reference,
        // The walls, the rebuild steps and so the count are the same on every rank.
        wall_motion: local.wall_motion,
        valid: local.valid,
        rebuilds: local.rebuilds,
        // No block is skipped: these lists are written, not stepped.
        ..ContactSet::default()
    };
    contacts.renumber_deferred_pairs(n);
    (particles, contacts)
}

/// The last step's wall-segment sums from the wall slots, as the one-process step sums them:
/// each force block's row (its particles in order, their touching slots in order), then the
/// rows in block order.
fn tally_last_step(particles: &ParticleSet, contacts: &ContactSet, walls: &mut WallSet) {
    let mut segment_start = Vec::new();
    let mut segments = 0;
    for wall in &mut walls.walls {
        segment_start.push(segments);
        segments += wall.segment_normal_force.len();
        wall.segment_normal_force.fill(0.0);
        wall.segment_force.fill(Vector3::zeros());
    }
    let n = particles.len();
    let block = contacts.block_size.max(1);
    let mut normal_row = vec![0.0 as Real; segments];
    let mut force_row = vec![Vector3::zeros(); segments];
    for start in (0..n).step_by(block) {
        normal_row.fill(0.0);
        force_row.fill(Vector3::zeros());
        for i in start..(start + block).min(n) {
            if !particles.is_active(i) {
                continue;
            }
            for slot in contacts.wall_candidates(i).iter().filter(|s| s.in_contact) {
                let k = segment_start[slot.wall as usize] + slot.segment as usize;
                normal_row[k] += slot.normal_force;
                force_row[k] -= slot.force;
            }
        }
        for (wall, &first) in walls.walls.iter_mut().zip(&segment_start) {
            let count = wall.segment_normal_force.len();
            for s in 0..count {
                wall.segment_normal_force[s] += normal_row[first + s];
                wall.segment_force[s] += force_row[first + s];
            }
        }
    }
}
