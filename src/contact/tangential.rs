//! Tangential part: an incremental spring with history, kept in the current tangent plane,
//! capped by Coulomb friction (Cundall–Strack).

use super::{ContactKinematics, ContactVector, Space};
use crate::materials::{ElasticLaw, PairLaw};
use crate::math::Real;

/// Tangential force on particle i; updates `spring` (the accumulated tangential displacement).
#[inline(always)]
pub fn tangential_force<S: Space>(
    law: &PairLaw,
    contact: &ContactKinematics<S>,
    spring: &mut S::Linear,
    tangential_velocity: S::Linear,
    normal_force: Real,
    normal_damping_coefficient: Real,
    dt: Real,
) -> S::Linear {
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
    // |p|² is summed directly (not |s|² − (n·s)²) so that a spring nearly along n keeps its
    // direction; one square root per step instead of two.
    let along_normal = n.dot(spring);
    if along_normal != 0.0 {
        let length_sq = spring.norm_squared();
        let projected = *spring - n * along_normal;
        let projected_sq = projected.norm_squared();
        *spring = if projected_sq > 0.0 {
            projected * (length_sq / projected_sq).sqrt()
        } else {
            S::Linear::zeros()
        };
    }
    *spring += tangential_velocity * dt;

    let damping = law.tangential_damping_ratio * normal_damping_coefficient;
    let trial = -(*spring * stiffness) - tangential_velocity * damping;
    let limit = law.friction * normal_force;
    // Compared squared: most contacts of a dense bed stick, and then need no square root.
    let trial_sq = trial.norm_squared();
    if trial_sq > limit * limit {
        // Sliding: the force sits on the Coulomb cone and the spring is what would produce it.
        // trial_sq > limit² ≥ 0, so the root is positive.
        let force = trial * (limit / trial_sq.sqrt());
        *spring = if stiffness > 0.0 {
            -(force + tangential_velocity * damping) * (1.0 / stiffness)
        } else {
            S::Linear::zeros()
        };
        force
    } else {
        trial
    }
}
