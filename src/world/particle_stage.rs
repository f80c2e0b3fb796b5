//! The particle stage: each particle's deferred halves, its health and the closing
//! half-kick, chunk by chunk.

use crate::contact::Space;
use crate::integrator;
use crate::math::{all_finite, larger, Real, Vector3};
use crate::neighbors::ContactSet;
use crate::parallel::par_chunks_mut;
use crate::particles::{flags, ParticleSet};
#[cfg(feature = "parallel")]
use rayon::prelude::*;

use super::pair_stage::{DeferredHalf, ForceStage};

impl ForceStage<'_> {
    /// Per particle: the deferred halves of its pairs, its health (worst overlap fraction, NaN
    /// for a non-finite force), then the closing half-kick with the summed force (done here,
    /// while the sums are at hand, rather than in a pass of its own). Returns whether some
    /// particle's health is beyond `overlap_limit` or NaN.
    pub(super) fn particles<S: Space>(
        &self,
        particles: &mut ParticleSet,
        contacts: &ContactSet,
        deferred: &[DeferredHalf<S>],
        health: &mut [Real],
        overlap_limit: Real,
    ) -> bool {
        let half = 0.5 * self.dt;
        let chunk = self.chunk.max(1);
        // The chunks write forces and motion and read the rest: disjoint fields of one set.
        let shared = FinalizeInputs {
            position: &particles.position,
            radius: &particles.radius,
            inverse_mass: &particles.inverse_mass,
            inverse_inertia: &particles.inverse_inertia,
            state: &particles.flags,
            deferred_offsets: &contacts.deferred_offsets,
            deferred_of: &contacts.deferred_of,
            deferred,
            overlap_limit,
        };
        par_chunks_mut!(particles.force, chunk)
            .zip(par_chunks_mut!(particles.torque, chunk))
            .zip(par_chunks_mut!(particles.velocity, chunk))
            .zip(par_chunks_mut!(particles.angular_velocity, chunk))
            .zip(par_chunks_mut!(health, chunk))
            .enumerate()
            .map(
                |(c, ((((forces, torques), velocity), angular_velocity), health))| {
                    let range = c * chunk..c * chunk + forces.len();
                    let particles = ParticleRange {
                        force: forces,
                        torque: torques,
                        velocity,
                        angular_velocity,
                        health,
                    };
                    finalize_particles::<S>(range, particles, &shared, half)
                },
            )
            // Every chunk runs (no early stop, as `any` could): then the flags are combined.
            .filter(|&unhealthy| unhealthy)
            .count()
            > 0
    }
}

/// What finishing a range of particles reads: the particles' fixed data and the deferred halves.
pub(super) struct FinalizeInputs<'a, S: Space> {
    pub(super) position: &'a [Vector3],
    pub(super) radius: &'a [Real],
    pub(super) inverse_mass: &'a [Real],
    pub(super) inverse_inertia: &'a [Real],
    pub(super) state: &'a [u8],
    pub(super) deferred_offsets: &'a [u32],
    pub(super) deferred_of: &'a [u32],
    pub(super) deferred: &'a [DeferredHalf<S>],
    pub(super) overlap_limit: Real,
}

/// What finishing a range of particles writes, cut to that range.
pub(super) struct ParticleRange<'a> {
    pub(super) force: &'a mut [Vector3],
    pub(super) torque: &'a mut [Vector3],
    pub(super) velocity: &'a mut [Vector3],
    pub(super) angular_velocity: &'a mut [Vector3],
    pub(super) health: &'a mut [Real],
}

/// Finishes the particles of `range` once every pair touching them has run: adds their
/// deferred halves, notes their health (worst overlap fraction, NaN for a non-finite force)
/// and gives them the closing half-kick (`half` = ½Δt). Returns whether one is unhealthy.
#[inline(always)]
pub(super) fn finalize_particles<S: Space>(
    range: std::ops::Range<usize>,
    particles: ParticleRange<'_>,
    shared: &FinalizeInputs<'_, S>,
    half: Real,
) -> bool {
    let ParticleRange {
        force: forces,
        torque: torques,
        velocity,
        angular_velocity,
        health,
    } = particles;
    let FinalizeInputs {
        position,
        radius,
        inverse_mass,
        inverse_inertia,
        state,
        deferred_offsets,
        deferred_of,
        deferred,
        overlap_limit,
    } = *shared;
    let start = range.start;
    let len = forces.len();
    let (torques, velocity, angular_velocity, health) = (
        &mut torques[..len],
        &mut velocity[..len],
        &mut angular_velocity[..len],
        &mut health[..len],
    );
    // Every per-particle array cut to this range: indexed by k < len, unchecked by
    // construction.
    let (position, radius, inverse_mass, inverse_inertia, state) = (
        &position[range.clone()],
        &radius[range.clone()],
        &inverse_mass[range.clone()],
        &inverse_inertia[range.clone()],
        &state[range],
    );
    let deferred_offsets = &deferred_offsets[start..=start + len];
    let mut unhealthy = false;
    for i in 0..len {
        if state[i] & flags::ACTIVE == 0 {
            forces[i] = Vector3::zeros();
            torques[i] = Vector3::zeros();
            health[i] = 0.0;
            continue;
        }
        let mut total_force = S::linear(&forces[i]);
        let mut total_torque = S::angular(&torques[i]);
        let mut worst_overlap = health[i];
        let own = deferred_offsets[i] as usize..deferred_offsets[i + 1] as usize;
        for &slot in &deferred_of[own] {
            let deferred_half = &deferred[slot as usize];
            total_force -= deferred_half.force;
            total_torque += deferred_half.torque;
            worst_overlap = larger(worst_overlap, deferred_half.overlap);
        }
        let total_force = S::linear_to_3d(total_force);
        let total_torque = S::angular_to_3d(total_torque);
        let fraction = if all_finite(&[&total_force, &position[i]]) {
            worst_overlap / radius[i]
        } else {
            Real::NAN
        };
        // One comparison, also true for NaN.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let beyond = !(fraction <= overlap_limit);
        unhealthy |= beyond;
        health[i] = fraction;
        let (a, alpha) = (half * inverse_mass[i], half * inverse_inertia[i]);
        let (v, w) = (&mut velocity[i], &mut angular_velocity[i]);
        if S::PLANAR {
            integrator::half_kick::<true>(v, w, &total_force, &total_torque, a, alpha);
        } else {
            integrator::half_kick::<false>(v, w, &total_force, &total_torque, a, alpha);
        }
        forces[i] = total_force;
        torques[i] = total_torque;
    }
    unhealthy
}
