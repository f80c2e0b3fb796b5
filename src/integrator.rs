//! Central-difference time stepping (paper eq. 11–15) in its velocity-Verlet form: half a kick,
//! a drift, the forces, half a kick. Also the planar constraint and the time-step check.

use crate::error::WorldError;
use crate::materials::MaterialTable;
use crate::math::{larger, Real, Vector3};
#[cfg(feature = "parallel")]
use rayon::prelude::*;

use crate::neighbors::DisplacementWatch;
use crate::parallel::par_chunks_mut;
use crate::particles::{flags, ParticleSet};

/// Refuse a time step above this fraction of the shortest collision time.
pub const MAX_STEP_FRACTION: Real = 0.1;
/// Warn above this fraction.
pub const WARN_STEP_FRACTION: Real = 0.05;

/// v ← v + ½Δt a, x ← x + Δt v (the first half of the step). `chunk`: particles per piece
/// of work when split across threads (`usize::MAX`: one piece). Returns true when a particle
/// moved beyond `watch` (the neighbour list's skin), checked in the same pass.
pub fn kick_and_drift(
    particles: &mut ParticleSet,
    dt: Real,
    planar: bool,
    chunk: usize,
    watch: Option<DisplacementWatch>,
) -> bool {
    if planar {
        half_step::<true>(particles, dt, chunk, watch)
    } else {
        half_step::<false>(particles, dt, chunk, watch)
    }
}

/// Half a kick, then the drift. Monomorphised per mode, so that the inner loop has no mode
/// tests. (The closing half-kick, v ← v + ½Δt a with the new forces, is done by the world's
/// particle stage as each particle's forces are summed: [`half_kick`].)
fn half_step<const PLANAR: bool>(
    particles: &mut ParticleSet,
    dt: Real,
    chunk: usize,
    watch: Option<DisplacementWatch>,
) -> bool {
    let chunk = chunk.max(1);
    // The chunks write the motion arrays and read the others: disjoint fields of one set.
    let moved = par_chunks_mut!(particles.position, chunk)
        .zip(par_chunks_mut!(particles.velocity, chunk))
        .zip(par_chunks_mut!(particles.angular_velocity, chunk))
        .enumerate()
        .map(|(c, ((x, v), w))| {
            let start = c * chunk;
            let range = start..start + x.len();
            let part = DriftPart {
                force: &particles.force[range.clone()],
                torque: &particles.torque[range.clone()],
                inverse_mass: &particles.inverse_mass[range.clone()],
                inverse_inertia: &particles.inverse_inertia[range.clone()],
                state: &particles.flags[range.clone()],
                watch: watch.as_ref().map(|w| (&w.reference[range], w.limit_sq)),
            };
            kick_and_drift_part::<PLANAR>(x, v, w, &part, dt)
        })
        // A count, not `any`: `any` may stop early and leave chunks undrifted.
        .filter(|&moved| moved)
        .count();
    moved > 0
}

/// What the kick and drift of a run of particles read, cut to that run: forces, inverse
/// masses, states, and the neighbour list's reference positions with the squared distance
/// from them beyond which it must be rebuilt.
pub(crate) struct DriftPart<'a> {
    pub force: &'a [Vector3],
    pub torque: &'a [Vector3],
    pub inverse_mass: &'a [Real],
    pub inverse_inertia: &'a [Real],
    pub state: &'a [u8],
    pub watch: Option<(&'a [Vector3], Real)>,
}

/// Half a kick and the drift of the run of particles `x`, `v`, `w` (of `part`'s length);
/// returns whether one moved beyond the watch. Its arrays are all cut to one length first,
/// so that the inner loop has no bounds checks; two loops, so that the unwatched one
/// carries no test for the watch.
#[inline(always)]
pub(crate) fn kick_and_drift_part<const PLANAR: bool>(
    x: &mut [Vector3],
    v: &mut [Vector3],
    w: &mut [Vector3],
    part: &DriftPart<'_>,
    dt: Real,
) -> bool {
    let half = 0.5 * dt;
    let len = x.len();
    let (v, w) = (&mut v[..len], &mut w[..len]);
    let (f, t, inv_m, inv_i, state) = (
        &part.force[..len],
        &part.torque[..len],
        &part.inverse_mass[..len],
        &part.inverse_inertia[..len],
        &part.state[..len],
    );
    match part.watch {
        Some((reference, limit_sq)) => {
            let reference = &reference[..len];
            let mut largest_sq: Real = 0.0;
            for k in 0..len {
                if state[k] & flags::ACTIVE != 0 {
                    let (a, alpha) = (half * inv_m[k], half * inv_i[k]);
                    half_kick::<PLANAR>(&mut v[k], &mut w[k], &f[k], &t[k], a, alpha);
                    x[k] += v[k] * dt;
                    largest_sq = larger(largest_sq, (x[k] - reference[k]).norm_squared());
                }
            }
            largest_sq > limit_sq
        }
        None => {
            for k in 0..len {
                if state[k] & flags::ACTIVE != 0 {
                    let (a, alpha) = (half * inv_m[k], half * inv_i[k]);
                    half_kick::<PLANAR>(&mut v[k], &mut w[k], &f[k], &t[k], a, alpha);
                    x[k] += v[k] * dt;
                }
            }
            false
        }
    }
}

/// Half a kick of one particle with accelerations `a`·f and `alpha`·t (a = ½Δt/m,
/// alpha = ½Δt/I); in planar mode only in the x–z plane and about y.
#[inline(always)]
pub(crate) fn half_kick<const PLANAR: bool>(
    v: &mut Vector3,
    w: &mut Vector3,
    f: &Vector3,
    t: &Vector3,
    a: Real,
    alpha: Real,
) {
    if PLANAR {
        v.x += f.x * a;
        v.z += f.z * a;
        v.y = 0.0;
        *w = Vector3::new(0.0, w.y + t.y * alpha, 0.0);
    } else {
        *v += f * a;
        *w += t * alpha;
    }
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
) -> Result<(), WorldError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(WorldError::OutOfRange {
            key: "time_step_s".into(),
            value: dt.to_string(),
            range: "(0, t_c/10]".into(),
        });
    }
    let Some((tc, pair)) = shortest_collision_time(particles, materials, impact_speed) else {
        return Ok(());
    };
    if dt > MAX_STEP_FRACTION * tc {
        return Err(WorldError::OutOfRange {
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
