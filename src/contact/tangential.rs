//! Tangential part: an incremental spring with history, kept in the current tangent plane,
//! capped by Coulomb friction (Cundall–Strack).

use super::{ContactKinematics, ContactVector, Space};
use crate::materials::{ElasticLaw, PairLaw};
use crate::math::Real;

/// Below this r = (n·s)²/|s|² the series for the length-restoring factor is exact to rounding
/// (its first omitted term, 5r³/16, is below 4e-16).
const SERIES_LIMIT: Real = 1e-5;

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
    // The length is restored by the factor √(|s|²/|p|²) = 1/√(1 − r), r = (n·s)²/|s|². Between
    // two steps the normal turns by a tiny angle, r is of order 1e-12, and the series
    // 1 + r/2 + 3r²/8 is exact to rounding (next term 5r³/16); 1/|s|² does not depend on n, so
    // the one division overlaps the distance computation instead of lengthening the chain of
    // dependent operations every contact waits for.
    let length_sq = spring.norm_squared();
    if length_sq > 0.0 {
        let inverse_length_sq = 1.0 / length_sq;
        let along_normal = n.dot(spring);
        let projected = *spring - n * along_normal;
        let r = along_normal * along_normal * inverse_length_sq;
        *spring = if r < SERIES_LIMIT {
            projected * (1.0 + r * (0.5 + 0.375 * r))
        } else {
            // A large turn (a spring nearly along n): the exact factor from |p|² summed
            // directly, which keeps the direction when |s|² − (n·s)² would cancel.
            let projected_sq = projected.norm_squared();
            if projected_sq > 0.0 {
                projected * (length_sq / projected_sq).sqrt()
            } else {
                S::Linear::zeros()
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::Space3;
    use crate::materials::NormalDamping;
    use crate::math::Vector3;

    /// The spring is turned into the new tangent plane with its length kept, to rounding,
    /// both through the series (small turns) and through the exact factor (large turns).
    #[test]
    fn rotated_spring_keeps_its_length_and_lies_in_the_tangent_plane() {
        let law = PairLaw::linear(1e4, 1e3, NormalDamping::Absolute(0.0), 10.0);
        for tilt in [1e-7_f64, 1e-4, 2e-3, 0.3, 1.2] {
            // n turned by `tilt` out of the plane the spring lies in.
            let normal = Vector3::new(0.0, tilt.sin(), tilt.cos());
            let contact = ContactKinematics::<Space3> {
                normal,
                overlap: 1e-5,
                relative_velocity: Vector3::zeros(),
                relative_angular_velocity: Vector3::zeros(),
                effective_mass: 1e-3,
                effective_radius: 1e-3,
            };
            let original = Vector3::new(3e-6, 4e-6, 0.0);
            let mut spring = original;
            tangential_force(
                &law,
                &contact,
                &mut spring,
                Vector3::zeros(),
                1.0,
                0.0,
                1e-6,
            );
            let length_error = (spring.norm() - original.norm()).abs() / original.norm();
            let off_plane = spring.dot(&normal).abs() / original.norm();
            assert!(
                length_error < 4e-16,
                "tilt {tilt}: length error {length_error:e}"
            );
            assert!(off_plane < 4e-16, "tilt {tilt}: n·s / |s| = {off_plane:e}");
        }
    }
}
