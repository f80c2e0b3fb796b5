//! The pair stage: gravity, then each force block's pairs and wall contacts, their
//! segment sums, and the halves of pairs that reach into a later block (deferred to that
//! particle's gather in the particle stage).

use crate::contact::{self, ContactKinematics, ContactVector, Space, Space3};
use crate::materials::{MaterialTable, PairLaws, UniformLinearLaw};
use crate::math::{larger, Real, Vector3};
use crate::neighbors::{ContactSet, WallContact};
use crate::parallel::{for_each_block, Blocks, WorkerPool};
use crate::particles::{flags, ParticleSet};
use crate::walls::WallSet;

use super::pair_lanes::{pack_records, Avx, PackSource, PairKernel, PlanarRecord};
use super::particle_stage::{finalize_particles, FinalizeInputs, ParticleRange};
use super::team::StageArrays;
use super::SolverSettings;

/// What the contact law gives one pair: the force on its first particle (the second receives
/// the opposite), the torque on each, and the overlap.
#[derive(Clone, Copy, Debug)]
pub(super) struct PairOutput<S: Space> {
    pub(super) force: S::Linear,
    pub(super) torque_first: S::Angular,
    pub(super) torque_second: S::Angular,
    /// Overlap (m); divided by the radius per particle, which gives the same worst overlap /
    /// smaller radius as a division per pair.
    pub(super) overlap: Real,
}

/// The second particle's half of a pair that reaches into a later force block, left for that
/// particle's gather (see [`crate::neighbors::force_block`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct DeferredHalf<S: Space> {
    /// Force on the pair's first particle: the second receives its opposite.
    pub(super) force: S::Linear,
    /// Torque on the second particle.
    pub(super) torque: S::Angular,
    pub(super) overlap: Real,
}

impl<S: Space> Default for DeferredHalf<S> {
    fn default() -> Self {
        Self {
            force: S::Linear::zeros(),
            torque: S::Angular::zeros(),
            overlap: 0.0,
        }
    }
}

/// The particle arrays the contact law reads, all of one length.
#[derive(Clone, Copy)]
pub(super) struct PairInputs<'a> {
    pub(super) position: &'a [Vector3],
    pub(super) velocity: &'a [Vector3],
    pub(super) angular_velocity: &'a [Vector3],
    pub(super) radius: &'a [Real],
    pub(super) mass: &'a [Real],
    pub(super) material: &'a [u16],
    /// The particles as the planar lanes read them ([`PlanarRecord`]), or empty when the
    /// lanes do not run.
    pub(super) records: &'a [PlanarRecord],
}

impl PairInputs<'_> {
    /// The same slices, each cut to the length of the positions where it is used: then the
    /// optimiser knows they have one length, and one bounds check on an index serves all.
    #[inline(always)]
    fn of_one_length(self) -> Self {
        let n = self.position.len();
        Self {
            position: &self.position[..n],
            velocity: &self.velocity[..n],
            angular_velocity: &self.angular_velocity[..n],
            radius: &self.radius[..n],
            mass: &self.mass[..n],
            material: &self.material[..n],
            records: self.records,
        }
    }

    /// The contact law between particle i and the wall of `slot`, advancing the slot's spring
    /// and noting its force; None (and the slot cleared) when they do not touch. Gives the
    /// force, the overlap and the torque on the particle.
    #[inline(always)]
    fn wall_contact(
        &self,
        i: usize,
        walls: &WallSet,
        materials: &MaterialTable,
        slot: &mut WallContact,
        dt: Real,
    ) -> Option<(contact::ContactForce<Space3>, Real, Vector3)> {
        let (position, radius) = (&self.position[i], self.radius[i]);
        let wall = &walls.walls[slot.wall as usize];
        let hit = if wall.enabled {
            wall.geometry.closest_point(position, radius)
        } else {
            None
        };
        let Some(hit) = hit.filter(|h| h.distance < radius) else {
            slot.in_contact = false;
            slot.spring = Vector3::zeros();
            slot.force = Vector3::zeros();
            slot.normal_force = 0.0;
            return None;
        };
        let overlap = radius - hit.distance;
        let lever = hit.distance.max(0.0);
        let wall_velocity = wall.velocity + wall.geometry.surface_velocity(&hit.point, hit.segment);
        let spin = self.angular_velocity[i];
        let relative_velocity =
            self.velocity[i] - wall_velocity - (spin * lever).cross(&hit.normal);
        let kinematics = ContactKinematics::<Space3> {
            normal: hit.normal,
            overlap,
            relative_velocity,
            relative_angular_velocity: spin,
            effective_mass: self.mass[i],
            radius_product: radius,
            radius_sum: 1.0,
        };
        let law = materials.wall_pair(self.material[i], wall.material);
        let result = contact::evaluate(law, &kinematics, &mut slot.spring, dt);
        let torque = -hit.normal.cross(&result.tangential_force) * lever + result.rolling_torque;
        slot.in_contact = true;
        slot.segment = hit.segment;
        slot.force = result.force;
        slot.normal_force = result.normal_force;
        Some((result, overlap, torque))
    }

    /// Whether pair (i, j) touches: the offset from j to i and its squared length, when so.
    #[inline(always)]
    fn touching<S: Space>(&self, i: usize, j: usize) -> Option<(S::Linear, Real)> {
        let offset = S::linear(&self.position[i]) - S::linear(&self.position[j]);
        let reach = self.radius[i] + self.radius[j];
        let distance_sq = offset.norm_squared();
        (distance_sq < reach * reach).then_some((offset, distance_sq))
    }

    /// The contact law on a touching pair (i, j) in space `S` ([`Self::touching`] gave the
    /// offset and d²), advancing its spring.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn contact<S: Space>(
        &self,
        i: usize,
        j: usize,
        (offset, distance_sq): (S::Linear, Real),
        laws: impl PairLaws,
        spring: &mut Vector3,
        dt: Real,
    ) -> PairOutput<S> {
        let Self {
            velocity,
            angular_velocity,
            radius,
            mass,
            material,
            ..
        } = *self;
        let reach = radius[i] + radius[j];
        // The root and the division both start from d², side by side, rather than one after
        // the other as in 1/√(d²): every later operation waits for the normal.
        let (distance, normal) = if distance_sq > 0.0 {
            let distance = distance_sq.sqrt();
            let inverse_distance_sq = 1.0 / distance_sq;
            (distance, offset * (distance * inverse_distance_sq))
        } else {
            (0.0, S::fallback_normal())
        };
        let overlap = reach - distance;
        // Lever arms to the contact point, which sits in the middle of the overlap.
        let lever_i = radius[i] - 0.5 * overlap;
        let lever_j = radius[j] - 0.5 * overlap;
        let (spin_i, spin_j) = (
            S::angular(&angular_velocity[i]),
            S::angular(&angular_velocity[j]),
        );
        let relative_velocity = S::linear(&velocity[i])
            - S::linear(&velocity[j])
            - S::spin_velocity(spin_i * lever_i + spin_j * lever_j, normal);
        let law = laws.pair(material[i], material[j]);
        let kinematics = ContactKinematics::<S> {
            normal,
            overlap,
            relative_velocity,
            relative_angular_velocity: spin_i - spin_j,
            effective_mass: mass[i] * mass[j] / (mass[i] + mass[j]),
            radius_product: radius[i] * radius[j],
            radius_sum: reach,
        };
        let mut history = S::spring(spring);
        let result = contact::evaluate(&law, &kinematics, &mut history, dt);
        *spring = S::spring_to_3d(history);
        // Torque about each particle's own centre (eq. 6 as printed, r_i × F, would be a
        // moment about the origin): the tangential force acts at the contact point.
        let arm = S::tangential_moment(normal, result.tangential_force);
        PairOutput {
            force: result.force,
            torque_first: -(arm * lever_i) + result.rolling_torque,
            torque_second: -(arm * lever_j) - result.rolling_torque,
            overlap,
        }
    }
}

/// One force block's share of the pair stage: its particles' sums and its pairs' springs and
/// deferred halves. Offsets are absolute (particle, pair, deferred slot of the first entry).
pub(super) struct PairBlock<'a, S: Space> {
    pub(super) first_block: usize,
    pub(super) first_particle: usize,
    pub(super) first_pair: usize,
    pub(super) first_deferred: usize,
    pub(super) force: &'a mut [Vector3],
    pub(super) torque: &'a mut [Vector3],
    pub(super) worst_overlap: &'a mut [Real],
    pub(super) springs: &'a mut [Vector3],
    pub(super) deferred: &'a mut [DeferredHalf<S>],
    /// The block's wall candidates, particle after particle (`wall_count` each).
    pub(super) wall_slots: &'a mut [WallContact],
    /// Per block, each wall segment's normal force and force from this block's particles.
    pub(super) tally: SegmentTally<'a>,
    pub(super) block_size: usize,
    pub(super) first_offsets: &'a [u32],
    pub(super) deferred_start: &'a [u32],
    pub(super) wall_offsets: &'a [u32],
}

/// Wall-segment sums of some blocks, `segments` entries per block.
pub(super) struct SegmentTally<'a> {
    pub(super) segments: usize,
    pub(super) normal_force: &'a mut [Real],
    pub(super) force: &'a mut [Vector3],
}

impl<S: Space> Blocks for PairBlock<'_, S> {
    fn split_at(self, block: usize) -> (Self, Self) {
        let end = self.first_particle + self.force.len();
        let particle = (block * self.block_size).min(end);
        let pair = self.first_offsets[particle] as usize;
        let deferred = self.deferred_start[block] as usize;
        let (force, force_rest) = self.force.split_at_mut(particle - self.first_particle);
        let (torque, torque_rest) = self.torque.split_at_mut(particle - self.first_particle);
        let (worst, worst_rest) = self
            .worst_overlap
            .split_at_mut(particle - self.first_particle);
        let (springs, springs_rest) = self.springs.split_at_mut(pair - self.first_pair);
        let (halves, halves_rest) = self.deferred.split_at_mut(deferred - self.first_deferred);
        let (slots, slots_rest) = self.wall_slots.split_at_mut(
            (self.wall_offsets[particle] - self.wall_offsets[self.first_particle]) as usize,
        );
        let segments = self.tally.segments;
        let tally_cut = (block - self.first_block) * segments;
        let (normal, normal_rest) = self.tally.normal_force.split_at_mut(tally_cut);
        let (tally_force, tally_force_rest) = self.tally.force.split_at_mut(tally_cut);
        (
            Self {
                force,
                torque,
                worst_overlap: worst,
                springs,
                deferred: halves,
                wall_slots: slots,
                tally: SegmentTally {
                    segments,
                    normal_force: normal,
                    force: tally_force,
                },
                ..self
            },
            Self {
                first_block: block,
                first_particle: particle,
                first_pair: pair,
                first_deferred: deferred,
                force: force_rest,
                torque: torque_rest,
                worst_overlap: worst_rest,
                springs: springs_rest,
                deferred: halves_rest,
                wall_slots: slots_rest,
                tally: SegmentTally {
                    segments,
                    normal_force: normal_rest,
                    force: tally_force_rest,
                },
                ..self
            },
        )
    }
}

/// What every block of the pair stage reads.
#[derive(Clone, Copy)]
pub(super) struct BlockInputs<'a> {
    pub(super) pairs: PairInputs<'a>,
    pub(super) first: &'a [u32],
    pub(super) second: &'a [u32],
    pub(super) wall_count: &'a [u8],
    pub(super) state: &'a [u8],
    pub(super) segment_start: &'a [usize],
    /// [`ContactSet::idle_blocks`](crate::neighbors::ContactSet::idle_blocks).
    pub(super) idle_blocks: &'a [bool],
}

impl BlockInputs<'_> {
    /// Whether block b has nothing to compute (no active particle since the last two rebuilds).
    pub(super) fn idle(&self, b: usize) -> bool {
        self.idle_blocks.get(b).copied().unwrap_or(false)
    }
}

/// The two force stages: the pairs and walls, block by block, then each particle's deferred
/// halves, health and closing half-kick (with one worker, block by block right after the
/// block's pairs). Each particle sums gravity, then its pairs within its block in pair order,
/// then its walls, then its deferred halves in pair order: the same order for any thread
/// count.
pub(super) struct ForceStage<'a> {
    pub(super) walls: &'a WallSet,
    pub(super) materials: &'a MaterialTable,
    /// The table's one law when it is [`UniformLinearLaw`]'s kind (the paper's).
    pub(super) uniform_law: Option<UniformLinearLaw>,
    /// On a CPU with the lanes, the planar pairs run four at a time ([`super::pair_lanes`]).
    pub(super) lanes: Option<Avx>,
    pub(super) gravity: Vector3,
    pub(super) dt: Real,
    pub(super) parallel: bool,
    pub(super) chunk: usize,
}

impl<'a> ForceStage<'a> {
    pub(super) fn new(
        walls: &'a WallSet,
        materials: &'a MaterialTable,
        settings: &SolverSettings,
        pool: &WorkerPool,
        particles: usize,
    ) -> Self {
        Self {
            walls,
            materials,
            uniform_law: UniformLinearLaw::of(materials),
            lanes: Avx::detect(),
            gravity: settings.gravity,
            dt: settings.time_step,
            parallel: pool.threads() > 1,
            chunk: pool.chunk(particles),
        }
    }

    /// Returns, when it has also finished the particles (one worker: see below), whether one
    /// of them is unhealthy; None when [`ForceStage::particles`] is still to run.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn pairs<S: PairKernel>(
        &self,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
        deferred: &mut Vec<DeferredHalf<S>>,
        records: &mut Vec<PlanarRecord>,
        worst_overlap: &mut Vec<Real>,
        tally: &mut BlockTally,
        overlap_limit: Real,
    ) -> Option<bool> {
        let n = particles.len();
        let block_count = self.prepare_pairs(n, contacts, deferred, worst_overlap, tally);
        if self.packs_records::<S>() {
            records.resize(n, PlanarRecord::default());
            pack_records(
                records,
                PackSource {
                    position: &particles.position,
                    velocity: &particles.velocity,
                    angular_velocity: &particles.angular_velocity,
                    radius: &particles.radius,
                    mass: &particles.mass,
                },
            );
        } else {
            records.clear();
        }
        let a = StageArrays::split(n, particles, contacts, tally);
        let layout = a.layout;
        // Slices of one common length n: once `i < n` is checked for one array the optimiser
        // drops the same check for the others (one bounds check per particle, not six).
        macro_rules! inputs {
            () => {
                BlockInputs {
                    pairs: PairInputs {
                        position: &a.position[..n],
                        velocity: &a.velocity[..n],
                        angular_velocity: &a.angular_velocity[..n],
                        radius: a.radius,
                        mass: a.mass,
                        material: a.material,
                        records,
                    },
                    first: a.first,
                    second: a.second,
                    wall_count: a.wall_count,
                    state: a.state,
                    segment_start: a.segment_start,
                    idle_blocks: a.idle_blocks,
                }
            };
        }
        if self.parallel {
            let blocks = PairBlock::<S> {
                first_block: 0,
                first_particle: 0,
                first_pair: 0,
                first_deferred: 0,
                force: a.force,
                torque: a.torque,
                worst_overlap: &mut worst_overlap[..n],
                springs: a.spring,
                deferred,
                wall_slots: a.wall_contacts,
                tally: SegmentTally {
                    segments: layout.segments,
                    normal_force: a.tally_normal,
                    force: a.tally_force,
                },
                block_size: layout.block_size,
                first_offsets: layout.first_offsets,
                deferred_start: layout.deferred_start,
                wall_offsets: layout.wall_offsets,
            };
            let shared = inputs!();
            for_each_block(true, 0..block_count, blocks, &|_, block: PairBlock<S>| {
                self.block_pass(&shared, block)
            });
            return None;
        }
        // One worker: each block is finished as soon as its pairs have run, while its
        // particles are in cache. Nothing later reads them: a pair belongs to the block of its
        // first (lower-numbered) particle, so later blocks reach only forwards, and the
        // block's deferred halves were written by earlier blocks. The arithmetic is the same
        // as in the separate particle stage, so results do not depend on the thread count.
        let mut unhealthy = false;
        for b in 0..block_count {
            let span = layout.span(b);
            let p = span.particles.clone();
            let part = PairBlock::<S> {
                first_block: b,
                first_particle: p.start,
                first_pair: span.pairs.start,
                first_deferred: span.deferred.start,
                force: &mut a.force[p.clone()],
                torque: &mut a.torque[p.clone()],
                worst_overlap: &mut worst_overlap[p.clone()],
                springs: &mut a.spring[span.pairs],
                deferred: &mut deferred[span.deferred],
                wall_slots: &mut a.wall_contacts[span.wall_slots],
                tally: SegmentTally {
                    segments: layout.segments,
                    normal_force: &mut a.tally_normal[span.tally.clone()],
                    force: &mut a.tally_force[span.tally],
                },
                block_size: layout.block_size,
                first_offsets: layout.first_offsets,
                deferred_start: layout.deferred_start,
                wall_offsets: layout.wall_offsets,
            };
            self.block_pass(&inputs!(), part);
            if a.idle_blocks.get(b).copied().unwrap_or(false) {
                continue;
            }
            let finish = FinalizeInputs {
                position: a.position,
                radius: a.radius,
                inverse_mass: a.inverse_mass,
                inverse_inertia: a.inverse_inertia,
                state: a.state,
                deferred_offsets: a.deferred_offsets,
                deferred_of: a.deferred_of,
                deferred,
                overlap_limit,
            };
            let range = ParticleRange {
                force: &mut a.force[p.clone()],
                torque: &mut a.torque[p.clone()],
                velocity: &mut a.velocity[p.clone()],
                angular_velocity: &mut a.angular_velocity[p.clone()],
                health: &mut worst_overlap[p.clone()],
            };
            unhealthy |= finalize_particles::<S>(p, range, &finish, 0.5 * self.dt);
        }
        Some(unhealthy)
    }

    /// Whether the pair stage of space `S` runs on the planar lanes, and so needs the
    /// particles' [`PlanarRecord`]s.
    pub(super) fn packs_records<S: Space>(&self) -> bool {
        S::PLANAR && self.lanes.is_some() && self.uniform_law.is_some()
    }

    /// Sizes the pair stage's scratch for `n` particles; returns the number of force blocks.
    pub(super) fn prepare_pairs<S: Space>(
        &self,
        n: usize,
        contacts: &ContactSet,
        deferred: &mut Vec<DeferredHalf<S>>,
        worst_overlap: &mut Vec<Real>,
        tally: &mut BlockTally,
    ) -> usize {
        deferred.resize(contacts.deferred_count(), DeferredHalf::default());
        worst_overlap.resize(n, 0.0);
        let block_count = n.div_ceil(contacts.block_size.max(1));
        tally.prepare(self.walls, block_count);
        block_count
    }

    /// One force block of the pair stage: gravity, its pairs, its wall contacts and their
    /// segment sums.
    pub(super) fn block_pass<S: PairKernel>(
        &self,
        shared: &BlockInputs<'_>,
        block: PairBlock<'_, S>,
    ) {
        let ForceStage {
            walls,
            materials,
            gravity,
            dt,
            ..
        } = *self;
        let BlockInputs {
            pairs: inputs,
            first,
            second,
            wall_count,
            state,
            segment_start,
            ..
        } = *shared;
        if shared.idle(block.first_block) {
            // Its rows of segment sums are zero already (its particles had no walls when it
            // last ran); kept so for the tally whatever happens.
            block.tally.normal_force.fill(0.0);
            block.tally.force.fill(Vector3::zeros());
            return;
        }
        let PairBlock {
            first_particle,
            first_pair,
            force,
            torque,
            worst_overlap,
            springs,
            deferred,
            wall_slots,
            tally,
            ..
        } = block;
        let inputs = inputs.of_one_length();
        let len = force.len();
        let (torque, worst_overlap) = (&mut torque[..len], &mut worst_overlap[..len]);
        let end = first_particle + len;
        let mass = &inputs.mass[first_particle..end];
        for a in 0..len {
            force[a] = S::linear_to_3d(S::linear(&(gravity * mass[a])));
            torque[a] = Vector3::zeros();
            worst_overlap[a] = 0.0;
        }
        let pairs = first_pair..first_pair + springs.len();
        let (first, second) = (&first[pairs.clone()], &second[pairs]);
        let mut sums = BlockSums {
            first_particle,
            force: &mut *force,
            torque: &mut *torque,
            worst_overlap: &mut *worst_overlap,
            deferred,
            slot: 0,
        };
        match self.uniform_law {
            // The records were packed: `packs_records` asks the same.
            Some(law) => match self.lanes {
                Some(avx) => {
                    S::uniform_pairs(avx, &inputs, law, (first, second), springs, &mut sums, dt)
                }
                None => pair_loop(&inputs, law, (first, second), springs, &mut sums, dt),
            },
            None => pair_loop(&inputs, materials, (first, second), springs, &mut sums, dt),
        }
        // Wall contacts are few: evaluated in 3D, then brought into the space (in
        // planar mode that drops the y force and x, z torques the integrator would
        // ignore anyway). Each block sums its own wall-segment forces.
        let SegmentTally {
            segments,
            normal_force: segment_normal,
            force: segment_force,
        } = tally;
        let (segment_normal, segment_force) = (
            &mut segment_normal[..segments],
            &mut segment_force[..segments],
        );
        segment_normal.fill(0.0);
        segment_force.fill(Vector3::zeros());
        let mut next_slot = 0;
        for a in 0..len {
            let i = first_particle + a;
            let count = wall_count[i] as usize;
            let slots = next_slot..next_slot + count;
            next_slot = slots.end;
            if count == 0 || state[i] & flags::ACTIVE == 0 {
                continue;
            }
            for slot in &mut wall_slots[slots] {
                let Some((result, overlap, torque_on_particle)) =
                    inputs.wall_contact(i, walls, materials, slot, dt)
                else {
                    continue;
                };
                S::add_linear(&mut force[a], S::linear(&result.force));
                S::add_angular(&mut torque[a], S::angular(&torque_on_particle));
                worst_overlap[a] = larger(worst_overlap[a], overlap);
                let k = segment_start[slot.wall as usize] + slot.segment as usize;
                segment_normal[k] += result.normal_force;
                segment_force[k] -= result.force;
            }
        }
    }
}

/// A block's sums: the force, torque and worst overlap of its particles (from
/// `first_particle` on), and the halves of its pairs that reach past it (`end`), deferred in
/// pair order.
pub(super) struct BlockSums<'b, S: Space> {
    pub(super) first_particle: usize,
    pub(super) force: &'b mut [Vector3],
    pub(super) torque: &'b mut [Vector3],
    pub(super) worst_overlap: &'b mut [Real],
    pub(super) deferred: &'b mut [DeferredHalf<S>],
    /// The next deferred slot.
    pub(super) slot: usize,
}

impl<S: Space> BlockSums<'_, S> {
    fn end(&self) -> usize {
        self.first_particle + self.force.len()
    }

    /// Adds touching pair (i, j)'s output to i, and to j or j's deferred half.
    #[inline(always)]
    pub(super) fn add(&mut self, i: usize, j: usize, out: PairOutput<S>) {
        // All three cut to the block's length: one bounds check per index serves them.
        let len = self.force.len();
        let (force, torque, worst) = (
            &mut *self.force,
            &mut self.torque[..len],
            &mut self.worst_overlap[..len],
        );
        let a = i - self.first_particle;
        S::add_linear(&mut force[a], out.force);
        S::add_angular(&mut torque[a], out.torque_first);
        worst[a] = larger(worst[a], out.overlap);
        let b = j - self.first_particle;
        if b < len {
            S::add_linear(&mut force[b], -out.force);
            S::add_angular(&mut torque[b], out.torque_second);
            worst[b] = larger(worst[b], out.overlap);
        } else {
            self.deferred[self.slot] = DeferredHalf {
                force: out.force,
                torque: out.torque_second,
                overlap: out.overlap,
            };
            self.slot += 1;
        }
    }

    /// Notes a pair (i, j) that does not touch: an empty deferred half when j is past the block.
    #[inline(always)]
    pub(super) fn apart(&mut self, j: usize) {
        if j >= self.end() {
            self.deferred[self.slot] = DeferredHalf::default();
            self.slot += 1;
        }
    }
}

/// A block's pairs, in pair order, with the laws of `laws` (compiled once for the table and
/// once for a [`UniformLinearLaw`]: the same arithmetic).
#[inline(always)]
pub(super) fn pair_loop<S: Space>(
    inputs: &PairInputs<'_>,
    laws: impl PairLaws,
    (first, second): (&[u32], &[u32]),
    springs: &mut [Vector3],
    sums: &mut BlockSums<'_, S>,
    dt: Real,
) {
    let (first, second) = (&first[..springs.len()], &second[..springs.len()]);
    for k in 0..springs.len() {
        let (i, j) = (first[k] as usize, second[k] as usize);
        match inputs.touching::<S>(i, j) {
            Some(geometry) => {
                let out = inputs.contact::<S>(i, j, geometry, laws, &mut springs[k], dt);
                sums.add(i, j, out);
            }
            None => {
                springs[k] = Vector3::zeros();
                sums.apart(j);
            }
        }
    }
}

/// Scratch of the wall tally: each force block's sums per wall segment, added up in block
/// order afterwards (so the totals do not depend on the thread count).
#[derive(Debug, Default)]
pub(super) struct BlockTally {
    /// Index of each wall's first segment in a block's row.
    pub(super) segment_start: Vec<usize>,
    /// Segments of all walls: the length of a block's row.
    pub(super) segments: usize,
    pub(super) normal_force: Vec<Real>,
    pub(super) force: Vec<Vector3>,
    /// The rows added up: one entry per segment.
    pub(super) total_normal_force: Vec<Real>,
    pub(super) total_force: Vec<Vector3>,
}

impl BlockTally {
    pub(super) fn prepare(&mut self, walls: &WallSet, blocks: usize) {
        self.segment_start.clear();
        let mut segments = 0;
        for wall in &walls.walls {
            self.segment_start.push(segments);
            segments += wall.segment_normal_force.len();
        }
        self.segments = segments;
        self.normal_force.resize(blocks * segments, 0.0);
        self.force.resize(blocks * segments, Vector3::zeros());
        self.total_normal_force.resize(segments, 0.0);
        self.total_force.resize(segments, Vector3::zeros());
    }

    /// Adds the blocks' rows, in block order, into the totals.
    pub(super) fn add_rows(&mut self) {
        add_rows(
            self.segments,
            &self.normal_force,
            &self.force,
            &mut self.total_normal_force,
            &mut self.total_force,
        );
    }
}

/// The sums of the force blocks' rows (`segments` entries each, in block order) per segment:
/// every segment's total starts from zero and adds the blocks in order, whoever runs it.
pub(super) fn add_rows(
    segments: usize,
    normal_rows: &[Real],
    force_rows: &[Vector3],
    total_normal: &mut [Real],
    total_force: &mut [Vector3],
) {
    let (total_normal, total_force) = (&mut total_normal[..segments], &mut total_force[..segments]);
    total_normal.fill(0.0);
    total_force.fill(Vector3::zeros());
    if segments == 0 {
        return;
    }
    for row in normal_rows.chunks_exact(segments) {
        for (total, f) in total_normal.iter_mut().zip(row) {
            *total += f;
        }
    }
    for row in force_rows.chunks_exact(segments) {
        for (total, f) in total_force.iter_mut().zip(row) {
            *total += f;
        }
    }
}
