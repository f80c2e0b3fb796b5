//! Rolling part: a constant rolling-resistance torque (EDEM type A), off when μ_r = 0.

use super::{ContactKinematics, ContactVector, Space};
use crate::materials::PairLaw;
use crate::math::Real;

/// Torque on particle i opposing the relative rotation, magnitude μ_r R* F_n.
#[inline(always)]
pub fn rolling_resistance_torque<S: Space>(
    law: &PairLaw,
    normal_force: Real,
    contact: &ContactKinematics<S>,
) -> S::Angular {
    if law.rolling_friction == 0.0 {
        return S::Angular::zeros();
    }
    let n = contact.normal;
    // Only rolling (about axes in the contact plane) is resisted, not twisting about n.
    let rolling = S::rolling_part(contact.relative_angular_velocity, n);
    let speed = rolling.norm_squared().sqrt();
    // Below this rate the constant torque would reverse every step: treat as at rest.
    if speed < 1e-9 {
        return S::Angular::zeros();
    }
    -(rolling * (law.rolling_friction * contact.effective_radius() * normal_force / speed))
}
