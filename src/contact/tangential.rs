//! Tangential part: an incremental spring with history, kept in the current tangent plane,
//! capped by Coulomb friction (Cundall–Strack).

use super::{ContactKinematics, ContactVector, Space};
use crate::materials::{ElasticLaw, PairLaw};
use crate::math::Real;

/// Tangential force on particle i, in the tangent coordinates of the space; updates `spring`
/// (the accumulated tangential displacement). `tangential_velocity` is in the same
/// coordinates.
#[inline(always)]
pub fn tangential_force<S: Space>(
    law: &PairLaw,
    contact: &ContactKinematics<S>,
    spring: &mut S::Tangent,
    tangential_velocity: S::Tangent,
    normal_force: Real,
    normal_damping_coefficient: Real,
    dt: Real,
) -> S::Tangent {
    let stiffness = match law.elastic {
        ElasticLaw::Linear {
            tangential_stiffness,
            ..
        } => tangential_stiffness,
        ElasticLaw::Hertz {
            effective_shear_modulus,
            ..
        } => 8.0 * effective_shear_modulus * (contact.effective_radius() * contact.overlap).sqrt(),
    };
    *spring = S::carry_spring(*spring, contact.normal);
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
            S::Tangent::zeros()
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
                radius_product: 1e-3,
                radius_sum: 1.0,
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
