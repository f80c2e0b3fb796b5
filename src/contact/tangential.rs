//! Tangential part: an incremental spring with history, kept in the current tangent plane,
//! capped by Coulomb friction (Cundall–Strack).

use super::ContactKinematics;
use crate::materials::{ElasticLaw, PairLaw};
use crate::math::{Real, Vector3};

/// Tangential force on particle i; updates `spring` (the accumulated tangential displacement).
#[inline(always)]
pub fn tangential_force(
    law: &PairLaw,
    contact: &ContactKinematics,
    spring: &mut Vector3,
    tangential_velocity: Vector3,
    normal_force: Real,
    normal_damping_coefficient: Real,
    dt: Real,
) -> Vector3 {
    let n = contact.normal;
    let stiffness = match law.elastic {
        ElasticLaw::Linear {
            tangential_stiffness,
            ..
        } => tangential_stiffness,
        ElasticLaw::Hertz {
            effective_shear_modulus,
            ..
        } => 8.0 * effective_shear_modulus * (contact.effective_radius * contact.overlap).sqrt(),
    };
    // The contact plane turns as the bodies roll: rotate the spring into it, keeping its length.
    let length = spring.norm();
    if length > 0.0 {
        let projected = *spring - n * n.dot(spring);
        let projected_length = projected.norm();
        *spring = if projected_length > 0.0 {
            projected * (length / projected_length)
        } else {
            Vector3::zeros()
        };
    }
    *spring += tangential_velocity * dt;

    let damping = law.tangential_damping_ratio * normal_damping_coefficient;
    let trial = -stiffness * *spring - damping * tangential_velocity;
    let limit = law.friction * normal_force;
    let trial_magnitude = trial.norm();
    if trial_magnitude > limit {
        // Sliding: the force sits on the Coulomb cone and the spring is what would produce it.
        let force = if trial_magnitude > 0.0 {
            trial * (limit / trial_magnitude)
        } else {
            Vector3::zeros()
        };
        *spring = if stiffness > 0.0 {
            -(force + damping * tangential_velocity) / stiffness
        } else {
            Vector3::zeros()
        };
        force
    } else {
        trial
    }
}
