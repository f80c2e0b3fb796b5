//! Central-difference time stepping (paper eq. 11–15) in its velocity-Verlet form: half a kick,
//! a drift, the forces, half a kick. Also the planar constraint and the time-step check.

use crate::error::ConfigError;
use crate::materials::MaterialTable;
use crate::math::{Real, Vector3};
#[cfg(feature = "parallel")]
use rayon::prelude::*;

use crate::parallel::par_iter_mut;
use crate::particles::{flags, ParticleSet};

/// Refuse a time step above this fraction of the shortest collision time.
pub const MAX_STEP_FRACTION: Real = 0.1;
/// Warn above this fraction.
pub const WARN_STEP_FRACTION: Real = 0.05;

/// v ← v + ½Δt a, x ← x + Δt v (the first half of the step).
pub fn kick_and_drift(particles: &mut ParticleSet, dt: Real, planar: bool) {
    let half = 0.5 * dt;
    let ParticleSet {
        position,
        velocity,
        angular_velocity,
        force,
        torque,
        inverse_mass,
        inverse_inertia,
        flags: state,
        ..
    } = particles;
    par_iter_mut!(position)
        .zip(par_iter_mut!(velocity))
        .zip(par_iter_mut!(angular_velocity))
        .enumerate()
        .for_each(|(i, ((x, v), w))| {
            if state[i] & flags::ACTIVE == 0 {
                return;
            }
            *v += force[i] * (half * inverse_mass[i]);
            *w += torque[i] * (half * inverse_inertia[i]);
            if planar {
                v.y = 0.0;
                w.x = 0.0;
                w.z = 0.0;
            }
            *x += *v * dt;
        });
}

/// v ← v + ½Δt a with the new forces (the second half).
pub fn kick(particles: &mut ParticleSet, dt: Real, planar: bool) {
    let half = 0.5 * dt;
    let ParticleSet {
        velocity,
        angular_velocity,
        force,
        torque,
        inverse_mass,
        inverse_inertia,
        flags: state,
        ..
    } = particles;
    par_iter_mut!(velocity)
        .zip(par_iter_mut!(angular_velocity))
        .enumerate()
        .for_each(|(i, (v, w))| {
            if state[i] & flags::ACTIVE == 0 {
                return;
            }
            *v += force[i] * (half * inverse_mass[i]);
            *w += torque[i] * (half * inverse_inertia[i]);
            if planar {
                v.y = 0.0;
                w.x = 0.0;
                w.z = 0.0;
            }
        });
}

/// Projects the state onto the x–z plane (LAMMPS `enforce2d`).
pub fn enforce_planar(particles: &mut ParticleSet) {
    for i in 0..particles.len() {
        particles.position[i].y = 0.0;
        particles.velocity[i].y = 0.0;
        let w = &mut particles.angular_velocity[i];
        *w = Vector3::new(0.0, w.y, 0.0);
    }
}

/// Shortest collision time of the world's material pairs, and which pair it is.
pub fn shortest_collision_time(
    particles: &ParticleSet,
    materials: &MaterialTable,
    impact_speed: Real,
) -> Option<(Real, String)> {
    if particles.is_empty() {
        return None;
    }
    let (lightest, smallest) = (0..particles.len())
        .fold((Real::INFINITY, Real::INFINITY), |(m, r), i| {
            (m.min(particles.mass[i]), r.min(particles.radius[i]))
        });
    let mut best: Option<(Real, String)> = None;
    let mut consider = |tc: Option<Real>, label: String| {
        if let Some(tc) = tc {
            if best.as_ref().is_none_or(|(b, _)| tc < *b) {
                best = Some((tc, label));
            }
        }
    };
    for (k, law) in materials.particle_particle.iter().enumerate() {
        consider(
            law.collision_time(lightest / 2.0, smallest / 2.0, impact_speed),
            format!(
                "particle-particle (materials {}/{})",
                k / materials.particle_materials.max(1),
                k % materials.particle_materials.max(1)
            ),
        );
    }
    for (k, law) in materials.particle_wall.iter().enumerate() {
        consider(
            law.collision_time(lightest, smallest, impact_speed),
            format!(
                "particle-wall (particle material {}, wall material {})",
                k / materials.wall_materials.max(1),
                k % materials.wall_materials.max(1)
            ),
        );
    }
    best
}

/// Refuses Δt > t_c/10 (and warns above t_c/20).
pub fn check_time_step(
    dt: Real,
    particles: &ParticleSet,
    materials: &MaterialTable,
    impact_speed: Real,
) -> Result<(), ConfigError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(ConfigError::OutOfRange {
            key: "time_step_s".into(),
            value: dt.to_string(),
            range: "(0, t_c/10]".into(),
        });
    }
    let Some((tc, pair)) = shortest_collision_time(particles, materials, impact_speed) else {
        return Ok(());
    };
    if dt > MAX_STEP_FRACTION * tc {
        return Err(ConfigError::OutOfRange {
            key: "time_step_s".into(),
            value: format!("{dt:e}"),
            range: format!(
                "(0, {:e}] = t_c/10, with collision time t_c = {tc:e} s of the {pair} contact",
                MAX_STEP_FRACTION * tc
            ),
        });
    }
    if dt > WARN_STEP_FRACTION * tc {
        log::warn!("time_step_s = {dt:e} is above t_c/20 = {:e} (t_c of the {pair} contact): collisions are resolved coarsely", WARN_STEP_FRACTION * tc);
    }
    Ok(())
}
