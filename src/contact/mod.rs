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
    /// The radii as r_i r_j and r_i + r_j (a wall contact: r and 1): the effective radius
    /// R* = r_i r_j / (r_i + r_j), which only the Hertz law and rolling resistance use, then
    /// costs a division only in a law that needs it (2–4 % of the planar silo's step).
    pub radius_product: Real,
    pub radius_sum: Real,
}

impl<S: Space> ContactKinematics<S> {
    /// R* = r_i r_j / (r_i + r_j); the particle's radius against a wall.
    #[inline(always)]
    pub fn effective_radius(&self) -> Real {
        self.radius_product / self.radius_sum
    }
}

/// What the law returns for particle i.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce<S: Space> {
    /// Total contact force on i.
    pub force: S::Linear,
    /// Magnitude of the normal force (≥ 0).
    pub normal_force: Real,
    /// Tangential part of `force`, in tangent coordinates.
    pub tangential_force: S::Tangent,
    /// Rolling-resistance torque on i (the other body receives its opposite).
    pub rolling_torque: S::Angular,
}

/// Evaluates the law and advances the tangential spring `spring` (the contact history).
#[inline(always)]
pub fn evaluate<S: Space>(
    law: &PairLaw,
    contact: &ContactKinematics<S>,
    spring: &mut S::Tangent,
    dt: Real,
) -> ContactForce<S> {
    let n = contact.normal;
    let normal_speed = contact.relative_velocity.dot(&n);
    let tangential_velocity = S::tangential_part(contact.relative_velocity, n, normal_speed);

    let (elastic, normal_stiffness) = normal_elastic_force(&law.elastic, contact);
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
        force: n * normal_force + S::from_tangent(tangential, n),
        normal_force,
        tangential_force: tangential,
        rolling_torque,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::materials::NormalDamping;
    use crate::math::Vector3;

    /// One in-plane contact over 20,000 steps, its normal turning all the way round (a
    /// sphere rolling over another), its tangential velocity swinging so that it sticks,
    /// slides both ways and sticks again: the planar law (spring as σ along t = ŷ × n) and
    /// the 3D law (spring vector carried into each new tangent plane) give the same force,
    /// torque arm and spring to rounding, with no drift (measured: worst gaps 5e-14 of F_n in
    /// force and moment, 1e-13 of the sliding spring length; a 1e-7 error in the planar
    /// tangent shows as 3e-8).
    #[test]
    fn planar_law_is_the_3d_law_on_in_plane_contacts() {
        let mut law = PairLaw::linear(1e5, 4e4, NormalDamping::MassSpecific(50.0), 0.5);
        law.tangential_damping_ratio = 0.3;
        let dt = 5e-6;
        let (mut spring_3d, mut spring_planar) = (Vector3::zeros(), 0.0);
        let (mut worst_force, mut worst_spring, mut worst_moment) = (0.0_f64, 0.0_f64, 0.0_f64);
        let (mut slid, mut stuck) = (0, 0);
        for step in 0..20_000 {
            let t = step as Real * dt;
            let angle = 60.0 * t;
            let normal = Vector3::new(angle.sin(), 0.0, angle.cos());
            let velocity = Vector3::new(
                0.02 * (300.0 * t).sin() + 0.01,
                0.0,
                -0.003 * (70.0 * t).cos(),
            );
            let kinematics_3d = ContactKinematics::<Space3> {
                normal,
                overlap: 2e-5 * (1.0 + 0.5 * (40.0 * t).sin()),
                relative_velocity: velocity,
                relative_angular_velocity: Vector3::zeros(),
                effective_mass: 1e-3,
                radius_product: 3e-3,
                radius_sum: 1.0,
            };
            let kinematics_planar = ContactKinematics::<Planar> {
                normal: Planar::linear(&normal),
                overlap: kinematics_3d.overlap,
                relative_velocity: Planar::linear(&velocity),
                relative_angular_velocity: 0.0,
                effective_mass: 1e-3,
                radius_product: 3e-3,
                radius_sum: 1.0,
            };
            let full = evaluate(&law, &kinematics_3d, &mut spring_3d, dt);
            let plane = evaluate(&law, &kinematics_planar, &mut spring_planar, dt);
            let scale = full.normal_force;
            assert_eq!(full.normal_force, plane.normal_force);
            let force_gap = (full.force - Planar::linear_to_3d(plane.force)).norm() / scale;
            let tangent = Vector3::new(normal.z, 0.0, -normal.x);
            // Against the spring's length at the Coulomb limit (a near-zero spring would make
            // a relative gap meaningless).
            let spring_gap =
                (spring_3d - tangent * spring_planar).norm() / (law.friction * scale / 4e4);
            let moment_gap = (Space3::tangential_moment(normal, full.tangential_force).y
                - Planar::tangential_moment(kinematics_planar.normal, plane.tangential_force))
            .abs()
                / scale;
            worst_force = worst_force.max(force_gap);
            worst_spring = worst_spring.max(spring_gap);
            worst_moment = worst_moment.max(moment_gap);
            if full.tangential_force.norm() >= 0.999_999 * law.friction * scale {
                slid += 1;
            } else {
                stuck += 1;
            }
        }
        println!("slid {slid}, stuck {stuck}; worst gaps: force {worst_force:e}, spring {worst_spring:e}, moment {worst_moment:e}");
        assert!(slid > 1000 && stuck > 1000, "slid {slid}, stuck {stuck}");
        assert!(
            worst_force < 1e-12,
            "force differs by {worst_force:e} of F_n"
        );
        assert!(
            worst_spring < 1e-12,
            "spring differs by {worst_spring:e} of μ F_n / k_t"
        );
        assert!(
            worst_moment < 1e-12,
            "moment differs by {worst_moment:e} of F_n"
        );
    }
}
