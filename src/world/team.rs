//! The team step (with two or more workers, a step that keeps its neighbour lists runs from
//! the kick–drift to the closing half-kick as one fork–join), and the arrays and block
//! layout it shares out. Every `unsafe` of the world's sharing is here, under one SAFETY
//! invariant: this is the one file to audit for it (`pair_lanes` holds the others: AVX
//! intrinsics and loads).

#[cfg(feature = "parallel")]
use std::time::Instant;

#[cfg(feature = "parallel")]
use crate::contact::{Planar, Space3};
#[cfg(feature = "parallel")]
use crate::integrator;
use crate::math::{Real, Vector3};
use crate::neighbors::{ContactSet, WallContact};
#[cfg(feature = "parallel")]
use crate::parallel::{team, SharedMut, TeamScratch};
use crate::particles::ParticleSet;

#[cfg(feature = "parallel")]
use super::pair_lanes::{pack_records, PackSource, PairKernel, PlanarRecord};
use super::pair_stage::BlockTally;
#[cfg(feature = "parallel")]
use super::pair_stage::{
    add_rows, BlockInputs, DeferredHalf, ForceStage, PairBlock, PairInputs, SegmentTally,
};
#[cfg(feature = "parallel")]
use super::particle_stage::{finalize_particles, FinalizeInputs, ParticleRange};
#[cfg(feature = "parallel")]
use super::{Stage, StageClock, World};

#[cfg(feature = "parallel")]
impl ForceStage<'_> {
    /// The step from the kick and drift to the closing half-kick as one team of `members`
    /// workers (one fork and join instead of three): the kick and drift, then (unless a
    /// particle has moved beyond `watch`, when the team stops there for the neighbour lists
    /// to be rebuilt) the pair stage block by block, then the particle stage. Each phase
    /// waits for the one before; each unit of work does exactly what it does in the
    /// separate stages, so that the results are the same bits.
    #[cfg(feature = "parallel")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn team<S: PairKernel>(
        &self,
        members: usize,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
        deferred: &mut Vec<DeferredHalf<S>>,
        records: &mut Vec<PlanarRecord>,
        worst_overlap: &mut Vec<Real>,
        tally: &mut BlockTally,
        scratch: &mut TeamScratch,
        overlap_limit: Real,
        limit_sq: Real,
        ends: &[std::sync::OnceLock<Instant>; 2],
    ) -> TeamOutcome {
        use std::sync::atomic::{AtomicBool, Ordering};
        let n = particles.len();
        let block_count = self.prepare_pairs(n, contacts, deferred, worst_overlap, tally);
        // Packed run by run after the drift, by the member that drifted the run.
        let packs = self.packs_records::<S>();
        records.resize(if packs { n } else { 0 }, PlanarRecord::default());
        let arrays = StageArrays::split(n, particles, contacts, tally);
        // Particle runs of the kick and drift and of the particle stage: the same runs, so
        // that a member finishes the particles it drifted.
        let run = self.chunk.clamp(1, n.max(1));
        let runs = n.div_ceil(run);
        // The particle stage's units: its runs, then the wall tally's sum over the blocks,
        // taken by the first member done with its runs (the last unit of the last share).
        let [drift, pairs, finish] = scratch.phases([runs, block_count, runs + 1]);
        let (moved, unhealthy) = (AtomicBool::new(false), AtomicBool::new(false));
        let views = TeamViews::new(
            arrays,
            &mut worst_overlap[..n],
            deferred,
            records,
            run,
            limit_sq,
            overlap_limit,
        );
        let member = |member: usize| {
            drift.run(member, members, |u| {
                if views.drift_run(self, u) {
                    moved.store(true, Ordering::Relaxed);
                }
                if packs {
                    views.pack_run(u);
                }
            });
            if member == 0 {
                let _ = ends[0].set(Instant::now());
            }
            if moved.load(Ordering::Relaxed) {
                return;
            }
            pairs.run(member, members, |b| views.pair_block(self, b));
            if member == 0 {
                let _ = ends[1].set(Instant::now());
            }
            finish.run(member, members, |u| {
                if u == runs {
                    views.add_tally_rows();
                } else if views.finish_run(self, u) {
                    unhealthy.store(true, Ordering::Relaxed);
                }
            });
        };
        team(0..members, &member);
        if moved.into_inner() {
            TeamOutcome::MustRebuild
        } else {
            TeamOutcome::Finished {
                unhealthy: unhealthy.into_inner(),
            }
        }
    }
}

/// What the members of a team share: the arrays every unit reads whole, and the ones units
/// write in parts ([`SharedMut`]).
///
/// SAFETY (every `part_mut`, `part` and `whole` of its methods): each unit's parts are its
/// own particles, pairs, deferred slots, wall slots and tally rows, which no other unit of
/// the same phase touches (blocks and runs do not overlap; a pair, its spring and its
/// deferred slot belong to its first particle's block; the particle stage's last unit, the
/// tally's sum, alone writes the segment totals), and a unit is run by the one member that
/// claimed it. What a phase reads whole is written in no unit of that phase (the drift
/// writes positions and velocities, which the pairs read whole; the pairs write deferred
/// halves and tally rows, which the particle stage reads whole), and `Phase::run` returns
/// only once every unit of its phase has run.
#[cfg(feature = "parallel")]
struct TeamViews<'a, S: PairKernel> {
    position: SharedMut<'a, Vector3>,
    velocity: SharedMut<'a, Vector3>,
    angular_velocity: SharedMut<'a, Vector3>,
    force: SharedMut<'a, Vector3>,
    torque: SharedMut<'a, Vector3>,
    worst_overlap: SharedMut<'a, Real>,
    springs: SharedMut<'a, Vector3>,
    deferred: SharedMut<'a, DeferredHalf<S>>,
    records: SharedMut<'a, PlanarRecord>,
    wall_slots: SharedMut<'a, WallContact>,
    tally_normal: SharedMut<'a, Real>,
    tally_force: SharedMut<'a, Vector3>,
    tally_total_normal: SharedMut<'a, Real>,
    tally_total_force: SharedMut<'a, Vector3>,
    radius: &'a [Real],
    mass: &'a [Real],
    inverse_mass: &'a [Real],
    inverse_inertia: &'a [Real],
    material: &'a [u16],
    state: &'a [u8],
    first: &'a [u32],
    second: &'a [u32],
    deferred_offsets: &'a [u32],
    deferred_of: &'a [u32],
    layout: BlockLayout<'a>,
    wall_count: &'a [u8],
    reference: &'a [Vector3],
    segment_start: &'a [usize],
    idle_blocks: &'a [bool],
    /// Particles per run of the kick and drift and of the particle stage.
    run: usize,
    limit_sq: Real,
    overlap_limit: Real,
}

#[cfg(feature = "parallel")]
impl<'a, S: PairKernel> TeamViews<'a, S> {
    fn new(
        a: StageArrays<'a>,
        worst_overlap: &'a mut [Real],
        deferred: &'a mut [DeferredHalf<S>],
        records: &'a mut [PlanarRecord],
        run: usize,
        limit_sq: Real,
        overlap_limit: Real,
    ) -> Self {
        Self {
            position: SharedMut::new(a.position),
            velocity: SharedMut::new(a.velocity),
            angular_velocity: SharedMut::new(a.angular_velocity),
            force: SharedMut::new(a.force),
            torque: SharedMut::new(a.torque),
            worst_overlap: SharedMut::new(worst_overlap),
            springs: SharedMut::new(a.spring),
            deferred: SharedMut::new(deferred),
            records: SharedMut::new(records),
            wall_slots: SharedMut::new(a.wall_contacts),
            tally_normal: SharedMut::new(a.tally_normal),
            tally_force: SharedMut::new(a.tally_force),
            tally_total_normal: SharedMut::new(a.tally_total_normal),
            tally_total_force: SharedMut::new(a.tally_total_force),
            radius: a.radius,
            mass: a.mass,
            inverse_mass: a.inverse_mass,
            inverse_inertia: a.inverse_inertia,
            material: a.material,
            state: a.state,
            first: a.first,
            second: a.second,
            deferred_offsets: a.deferred_offsets,
            deferred_of: a.deferred_of,
            layout: a.layout,
            wall_count: a.wall_count,
            reference: a.reference,
            segment_start: a.segment_start,
            idle_blocks: a.idle_blocks,
            run,
            limit_sq,
            overlap_limit,
        }
    }

    /// The particles of run `u`.
    fn run_range(&self, u: usize) -> std::ops::Range<usize> {
        let n = self.radius.len();
        u * self.run..((u + 1) * self.run).min(n)
    }

    /// The planar records of run `u`, from its positions and velocities just drifted.
    fn pack_run(&self, u: usize) {
        let r = self.run_range(u);
        let (records, source) = unsafe {
            (
                self.records.part_mut(r.clone()),
                PackSource {
                    position: self.position.part(r.clone()),
                    velocity: self.velocity.part(r.clone()),
                    angular_velocity: self.angular_velocity.part(r.clone()),
                    radius: &self.radius[r.clone()],
                    mass: &self.mass[r],
                },
            )
        };
        pack_records(records, source);
    }

    /// Kick and drift of run `u`; whether one of its particles moved beyond the watch.
    fn drift_run(&self, stage: &ForceStage<'_>, u: usize) -> bool {
        let r = self.run_range(u);
        let part = integrator::DriftPart {
            force: unsafe { self.force.part(r.clone()) },
            torque: unsafe { self.torque.part(r.clone()) },
            inverse_mass: &self.inverse_mass[r.clone()],
            inverse_inertia: &self.inverse_inertia[r.clone()],
            state: &self.state[r.clone()],
            watch: Some((&self.reference[r.clone()], self.limit_sq)),
        };
        let (x, v, w) = unsafe {
            (
                self.position.part_mut(r.clone()),
                self.velocity.part_mut(r.clone()),
                self.angular_velocity.part_mut(r),
            )
        };
        if S::PLANAR {
            integrator::kick_and_drift_part::<true>(x, v, w, &part, stage.dt)
        } else {
            integrator::kick_and_drift_part::<false>(x, v, w, &part, stage.dt)
        }
    }

    /// The pairs and walls of force block `b`.
    fn pair_block(&self, stage: &ForceStage<'_>, b: usize) {
        let shared = BlockInputs {
            pairs: PairInputs {
                position: unsafe { self.position.whole() },
                velocity: unsafe { self.velocity.whole() },
                angular_velocity: unsafe { self.angular_velocity.whole() },
                radius: self.radius,
                mass: self.mass,
                material: self.material,
                records: unsafe { self.records.whole() },
            },
            first: self.first,
            second: self.second,
            wall_count: self.wall_count,
            state: self.state,
            segment_start: self.segment_start,
            idle_blocks: self.idle_blocks,
        };
        let layout = &self.layout;
        let span = layout.span(b);
        let p = span.particles.clone();
        let part = unsafe {
            PairBlock::<S> {
                first_block: b,
                first_particle: p.start,
                first_pair: span.pairs.start,
                first_deferred: span.deferred.start,
                force: self.force.part_mut(p.clone()),
                torque: self.torque.part_mut(p.clone()),
                worst_overlap: self.worst_overlap.part_mut(p),
                springs: self.springs.part_mut(span.pairs),
                deferred: self.deferred.part_mut(span.deferred),
                wall_slots: self.wall_slots.part_mut(span.wall_slots),
                tally: SegmentTally {
                    segments: layout.segments,
                    normal_force: self.tally_normal.part_mut(span.tally.clone()),
                    force: self.tally_force.part_mut(span.tally),
                },
                block_size: layout.block_size,
                first_offsets: layout.first_offsets,
                deferred_start: layout.deferred_start,
                wall_offsets: layout.wall_offsets,
            }
        };
        stage.block_pass(&shared, part);
    }

    /// The wall tally's sum of the blocks' rows, per segment in block order ([`add_rows`]).
    fn add_tally_rows(&self) {
        let segments = self.layout.segments;
        unsafe {
            add_rows(
                segments,
                self.tally_normal.whole(),
                self.tally_force.whole(),
                self.tally_total_normal.part_mut(0..segments),
                self.tally_total_force.part_mut(0..segments),
            );
        }
    }

    /// Deferred halves, health and closing half-kick of run `u`; whether one of its particles
    /// is unhealthy.
    fn finish_run(&self, stage: &ForceStage<'_>, u: usize) -> bool {
        let r = self.run_range(u);
        let inputs = FinalizeInputs {
            position: unsafe { self.position.whole() },
            radius: self.radius,
            inverse_mass: self.inverse_mass,
            inverse_inertia: self.inverse_inertia,
            state: self.state,
            deferred_offsets: self.deferred_offsets,
            deferred_of: self.deferred_of,
            deferred: unsafe { self.deferred.whole() },
            overlap_limit: self.overlap_limit,
        };
        let range = unsafe {
            ParticleRange {
                force: self.force.part_mut(r.clone()),
                torque: self.torque.part_mut(r.clone()),
                velocity: self.velocity.part_mut(r.clone()),
                angular_velocity: self.angular_velocity.part_mut(r.clone()),
                health: self.worst_overlap.part_mut(r.clone()),
            }
        };
        finalize_particles::<S>(r, range, &inputs, 0.5 * stage.dt)
    }
}

/// The arrays of the pair and particle stages, taken out of their sets once, each cut to
/// its length for `n` particles.
pub(super) struct StageArrays<'a> {
    pub(super) position: &'a mut [Vector3],
    pub(super) velocity: &'a mut [Vector3],
    pub(super) angular_velocity: &'a mut [Vector3],
    pub(super) force: &'a mut [Vector3],
    pub(super) torque: &'a mut [Vector3],
    pub(super) radius: &'a [Real],
    pub(super) mass: &'a [Real],
    pub(super) inverse_mass: &'a [Real],
    pub(super) inverse_inertia: &'a [Real],
    pub(super) material: &'a [u16],
    pub(super) state: &'a [u8],
    pub(super) first: &'a [u32],
    pub(super) second: &'a [u32],
    pub(super) spring: &'a mut [Vector3],
    pub(super) deferred_offsets: &'a [u32],
    pub(super) deferred_of: &'a [u32],
    pub(super) layout: BlockLayout<'a>,
    pub(super) wall_count: &'a [u8],
    pub(super) wall_contacts: &'a mut [WallContact],
    /// The neighbour list's reference positions (empty while it has none).
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    pub(super) reference: &'a [Vector3],
    pub(super) segment_start: &'a [usize],
    pub(super) tally_normal: &'a mut [Real],
    pub(super) tally_force: &'a mut [Vector3],
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    pub(super) tally_total_normal: &'a mut [Real],
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    pub(super) tally_total_force: &'a mut [Vector3],
    pub(super) idle_blocks: &'a [bool],
}

impl<'a> StageArrays<'a> {
    pub(super) fn split(
        n: usize,
        particles: &'a mut ParticleSet,
        contacts: &'a mut ContactSet,
        tally: &'a mut BlockTally,
    ) -> Self {
        let reference = &contacts.reference_position;
        Self {
            position: &mut particles.position[..n],
            velocity: &mut particles.velocity[..n],
            angular_velocity: &mut particles.angular_velocity[..n],
            force: &mut particles.force[..n],
            torque: &mut particles.torque[..n],
            radius: &particles.radius[..n],
            mass: &particles.mass[..n],
            inverse_mass: &particles.inverse_mass[..n],
            inverse_inertia: &particles.inverse_inertia[..n],
            material: &particles.material[..n],
            state: &particles.flags[..n],
            first: &contacts.first,
            second: &contacts.second,
            spring: &mut contacts.spring,
            deferred_offsets: &contacts.deferred_offsets,
            deferred_of: &contacts.deferred_of,
            layout: BlockLayout {
                particles: n,
                block_size: contacts.block_size.max(1),
                first_offsets: &contacts.first_offsets,
                deferred_start: &contacts.deferred_start,
                wall_offsets: &contacts.wall_offsets,
                segments: tally.segments,
            },
            wall_count: &contacts.wall_count[..n],
            wall_contacts: &mut contacts.wall_contacts,
            reference: &reference[..if reference.len() == n { n } else { 0 }],
            segment_start: &tally.segment_start,
            tally_normal: &mut tally.normal_force,
            tally_force: &mut tally.force,
            tally_total_normal: &mut tally.total_normal_force,
            tally_total_force: &mut tally.total_force,
            idle_blocks: &contacts.idle_blocks,
        }
    }
}

/// What force block b owns: its particles, its pairs (and springs), its deferred slots, its
/// wall slots and its row of segment sums.
pub(super) struct BlockSpan {
    pub(super) particles: std::ops::Range<usize>,
    pub(super) pairs: std::ops::Range<usize>,
    pub(super) deferred: std::ops::Range<usize>,
    pub(super) wall_slots: std::ops::Range<usize>,
    pub(super) tally: std::ops::Range<usize>,
}

/// How the particles, pairs, deferred slots and segment sums divide into force blocks.
#[derive(Clone, Copy)]
pub(super) struct BlockLayout<'a> {
    pub(super) particles: usize,
    pub(super) block_size: usize,
    pub(super) first_offsets: &'a [u32],
    pub(super) deferred_start: &'a [u32],
    pub(super) wall_offsets: &'a [u32],
    pub(super) segments: usize,
}

impl BlockLayout<'_> {
    /// What block b owns.
    pub(super) fn span(&self, b: usize) -> BlockSpan {
        let p = b * self.block_size..((b + 1) * self.block_size).min(self.particles);
        BlockSpan {
            pairs: self.first_offsets[p.start] as usize..self.first_offsets[p.end] as usize,
            deferred: self.deferred_start[b] as usize..self.deferred_start[b + 1] as usize,
            wall_slots: self.wall_offsets[p.start] as usize..self.wall_offsets[p.end] as usize,
            tally: b * self.segments..(b + 1) * self.segments,
            particles: p,
        }
    }
}

/// How a team's step ended.
#[cfg(feature = "parallel")]
pub(super) enum TeamOutcome {
    /// A particle moved beyond the neighbour list's skin: the team stopped after the drift.
    MustRebuild,
    /// Forces and the closing half-kick are done; whether a particle is unhealthy.
    Finished { unhealthy: bool },
}

#[cfg(feature = "parallel")]
impl World {
    /// The team's step ([`ForceStage::team`]); its phases' times are those seen by the
    /// first member.
    #[cfg(feature = "parallel")]
    pub(super) fn team_stages(&mut self, limit_sq: Real, clock: &mut StageClock) -> TeamOutcome {
        let f = self.force_parts();
        let ends: [std::sync::OnceLock<Instant>; 2] = Default::default();
        // One call for either space (monomorphised each), with that space's deferred halves.
        macro_rules! team_in {
            ($space:ty, $deferred:expr) => {
                f.stage.team::<$space>(
                    f.threads,
                    f.particles,
                    f.contacts,
                    $deferred,
                    f.planar_records,
                    f.health,
                    f.wall_tally,
                    f.team,
                    f.limit,
                    limit_sq,
                    &ends,
                )
            };
        }
        let outcome = if f.planar {
            team_in!(Planar, f.planar_deferred)
        } else {
            team_in!(Space3, f.deferred)
        };
        for (stage, end) in [Stage::KickDrift, Stage::PairForces].into_iter().zip(&ends) {
            if let Some(&end) = end.get() {
                clock.lap_at(stage, end);
            }
        }
        clock.lap(match outcome {
            TeamOutcome::MustRebuild => Stage::KickDrift,
            TeamOutcome::Finished { .. } => Stage::ParticleForces,
        });
        outcome
    }
}
