//! Rolling part: a constant rolling-resistance torque (EDEM type A), off when μ_r = 0.

use super::ContactKinematics;
use crate::materials::PairLaw;
use crate::math::{Real, Vector3};

/// Torque on particle i opposing the relative rotation, magnitude μ_r R* F_n.
#[inline(always)]
pub fn rolling_resistance_torque(
    law: &PairLaw,
    normal_force: Real,
    contact: &ContactKinematics,
) -> Vector3 {
    if law.rolling_friction == 0.0 {
        return Vector3::zeros();
    }
    let n = contact.normal;
    // Only rolling (about axes in the contact plane) is resisted, not twisting about n.
    let rolling = contact.relative_angular_velocity - n * n.dot(&contact.relative_angular_velocity);
    let speed = rolling.norm();
    // Below this rate the constant torque would reverse every step: treat as at rest.
    if speed < 1e-9 {
        return Vector3::zeros();
    }
    -rolling * (law.rolling_friction * contact.effective_radius * normal_force / speed)
}
