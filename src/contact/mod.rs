//! The contact law, one for particle–particle and particle–wall contacts (paper eq. 3–6),
//! split as in LAMMPS GRANULAR into its normal, damping, tangential and rolling parts.
//!
//! Conventions: `normal` is the unit vector from the other body towards particle i; the
//! returned force acts on particle i (the other body receives its opposite).

mod normal;
mod rolling;
mod space;
mod tangential;

pub use normal::{normal_damping_force, normal_elastic_force};
pub use rolling::rolling_resistance_torque;
pub use space::{ContactVector, Planar, PlaneVector, Space, Space3};
pub use tangential::tangential_force;

use crate::materials::PairLaw;
use crate::math::Real;

/// Geometry and kinematics of one contact, as both pair and wall contacts provide it, in the
/// space `S` (3D, or the plane of planar mode).
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics<S: Space> {
    /// Unit vector from the other body towards particle i.
    pub normal: S::Linear,
    /// Overlap δ > 0.
    pub overlap: Real,
    /// Velocity of i relative to the other body at the contact point.
    pub relative_velocity: S::Linear,
    /// ω_i − ω_j (for rolling resistance).
    pub relative_angular_velocity: S::Angular,
    pub effective_mass: Real,
    pub effective_radius: Real,
}

/// What the law returns for particle i.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce<S: Space> {
    /// Total contact force on i.
    pub force: S::Linear,
    /// Magnitude of the normal force (≥ 0).
    pub normal_force: Real,
    /// Tangential part of `force`.
    pub tangential_force: S::Linear,
    /// Rolling-resistance torque on i (the other body receives its opposite).
    pub rolling_torque: S::Angular,
}

/// Evaluates the law and advances the tangential spring `spring` (the contact history).
#[inline(always)]
pub fn evaluate<S: Space>(
    law: &PairLaw,
    contact: &ContactKinematics<S>,
    spring: &mut S::Linear,
    dt: Real,
) -> ContactForce<S> {
    let n = contact.normal;
    let normal_speed = contact.relative_velocity.dot(&n);
    let tangential_velocity = contact.relative_velocity - n * normal_speed;

    let (elastic, normal_stiffness) =
        normal_elastic_force(&law.elastic, contact.overlap, contact.effective_radius);
    let damping_coefficient = normal_damping_force(law, normal_stiffness, contact.effective_mass);
    // Never attractive: the dashpot may not pull the bodies together as they separate.
    let normal_force = crate::math::larger(elastic - damping_coefficient * normal_speed, 0.0);

    let tangential = tangential_force(
        law,
        contact,
        spring,
        tangential_velocity,
        normal_force,
        damping_coefficient,
        dt,
    );
    let rolling_torque = rolling_resistance_torque(law, normal_force, contact);
    ContactForce {
        force: n * normal_force + tangential,
        normal_force,
        tangential_force: tangential,
        rolling_torque,
    }
}
