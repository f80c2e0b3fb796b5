//! Normal part of the contact law: the elastic spring and the dashpot.

use super::{ContactKinematics, Space};
use crate::materials::{ElasticLaw, NormalDamping, PairLaw};
use crate::math::Real;

/// Elastic normal force and the current normal stiffness dF/dδ (for damping).
#[inline(always)]
pub fn normal_elastic_force<S: Space>(
    elastic: &ElasticLaw,
    contact: &ContactKinematics<S>,
) -> (Real, Real) {
    let overlap = contact.overlap;
    match *elastic {
        ElasticLaw::Linear {
            normal_stiffness, ..
        } => (normal_stiffness * overlap, normal_stiffness),
        ElasticLaw::Hertz {
            effective_youngs_modulus,
            ..
        } => {
            let contact_radius = (contact.effective_radius() * overlap).sqrt();
            let stiffness = 2.0 * effective_youngs_modulus * contact_radius;
            (2.0 / 3.0 * stiffness * overlap, stiffness)
        }
    }
}

/// Dashpot coefficient c (N·s/m) such that the damping force is −c·v_n.
#[inline(always)]
pub fn normal_damping_force(law: &PairLaw, normal_stiffness: Real, effective_mass: Real) -> Real {
    match law.normal_damping {
        NormalDamping::Absolute(c) => c,
        NormalDamping::MassSpecific(gamma) => gamma * effective_mass,
        NormalDamping::Restitution {
            damping_ratio: zeta,
            ..
        } => {
            match law.elastic {
                ElasticLaw::Linear { .. } => {
                    2.0 * zeta * (effective_mass * normal_stiffness).sqrt()
                }
                // EDEM / LIGGGHTS Hertz–Mindlin: 2 √(5/6) β √(S_n m*), with −β = ζ-like factor.
                ElasticLaw::Hertz { .. } => {
                    2.0 * (5.0f64 / 6.0).sqrt() * zeta * (effective_mass * normal_stiffness).sqrt()
                }
            }
        }
    }
}
