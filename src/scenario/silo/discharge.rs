//! Discharge: the plug removed, discharged particles counted and, with recirculation, put
//! back above the fill where there is room.

use serde::{Deserialize, Serialize};

use super::{next_random, Silo};
use crate::config::SiloGeometry;
use crate::math::{vec3, Real, Vector3};
use crate::particles::flags;
use crate::walls::WallSet;

/// The velocity a recirculated particle starts with: falling gently onto the fill.
const REINSERTION_VELOCITY: Vector3 = Vector3::new(0.0, 0.0, -0.1);

/// Discharged particles so far.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DischargeCount {
    pub particles: u64,
    pub mass: Real,
    /// (discharge time, cumulative particles, cumulative mass) at each discharge event.
    pub history: Vec<(Real, u64, Real)>,
}

impl Silo {
    /// Removes the plug: discharge starts now (t = 0 of the discharge).
    pub fn start_discharge(&mut self) {
        self.world.set_wall_enabled(self.plug, false);
        self.discharge_start = Some(self.world.time);
    }

    /// Simulation time since the plug was removed.
    pub fn discharge_time(&self) -> Real {
        self.discharge_start.map_or(0.0, |t0| self.world.time - t0)
    }

    /// Removes (or queues for re-insertion at the top) the particles that fell below the
    /// removal depth.
    pub(super) fn collect_discharged(&mut self) {
        let Some(t0) = self.discharge_start else {
            return;
        };
        let limit = -self.config.discharge.removal_depth_m;
        let n = self.world.particles.len();
        for i in 0..n {
            if self.world.particles.flags[i] & flags::ACTIVE == 0
                || self.world.particles.position[i].z > limit
            {
                continue;
            }
            let mass = self.world.particles.mass[i];
            self.discharge.particles += 1;
            self.discharge.mass += mass;
            self.discharge.history.push((
                self.world.time - t0,
                self.discharge.particles,
                self.discharge.mass,
            ));
            self.world.deactivate(i);
            if self.config.discharge.recirculate {
                self.pending_reinsertion.push(i);
            }
        }
        if !self.pending_reinsertion.is_empty() {
            self.reinsert_pending();
        }
    }

    /// The height below which a particle is discharged, once the plug is out (None before).
    #[cfg(feature = "mpi")]
    pub(crate) fn removal_height(&self) -> Option<Real> {
        self.discharge_start
            .map(|_| -self.config.discharge.removal_depth_m)
    }

    /// Counts and removes the discharged particles `ids` (ascending, all below the removal
    /// height), as [`Silo::collect_discharged`] does (queued for reinsertion when
    /// recirculating): the MPI ranks find them among their own and every rank applies the
    /// same list.
    #[cfg(feature = "mpi")]
    pub(crate) fn remove_discharged(&mut self, ids: impl Iterator<Item = usize>) {
        let Some(t0) = self.discharge_start else {
            return;
        };
        for i in ids {
            self.discharge.particles += 1;
            self.discharge.mass += self.world.particles.mass[i];
            self.discharge.history.push((
                self.world.time - t0,
                self.discharge.particles,
                self.discharge.mass,
            ));
            self.world.deactivate(i);
            if self.config.discharge.recirculate {
                self.pending_reinsertion.push(i);
            }
        }
    }

    /// The particles waiting for a spot, in queue order (alike on every rank).
    #[cfg(feature = "mpi")]
    pub(crate) fn waiting_for_reinsertion(&self) -> &[usize] {
        &self.pending_reinsertion
    }

    /// Heights outside which no active particle can touch a spot the search may pick this
    /// step: a spot's z is within the band (at most 4 diameters above its floor), and a
    /// particle blocks it from r_j + 1.1 r_i, under 1.1 diameters; a margin of 2 diameters
    /// covers both and any rounding. The MPI ranks send rank 0 only these.
    #[cfg(feature = "mpi")]
    pub(crate) fn reinsertion_window(&self) -> (Real, Real) {
        let diameter = self.config.max_diameter_m();
        let low = self.band_floor();
        (low - 2.0 * diameter, low + 6.0 * diameter)
    }

    /// Rank 0's search over the ranks: as one process, over rank 0's arrays holding every
    /// active particle of [`Silo::reinsertion_window`]. Returns how many were placed (the
    /// first of [`Silo::waiting_for_reinsertion`]) and the generator's state after.
    #[cfg(feature = "mpi")]
    pub(crate) fn reinsert_waiting(&mut self) -> (usize, u64) {
        (self.reinsert_pending(), self.rng_state)
    }

    /// The other ranks: rank 0's spots for the first waiting particles, applied as
    /// [`Silo::reinsert_waiting`] applied them, and its generator's state.
    #[cfg(feature = "mpi")]
    pub(crate) fn reinsert_at(&mut self, spots: &[Vector3], rng_state: u64) {
        for (k, &position) in spots.iter().enumerate() {
            let i = self.pending_reinsertion[k];
            self.world.reinsert(i, position, REINSERTION_VELOCITY);
        }
        self.pending_reinsertion.drain(..spots.len());
        self.rng_state = rng_state;
    }

    /// Puts waiting particles back in a band above the settled fill where there is room, in
    /// queue order; once one finds no room the band is full for this step and the rest wait
    /// for the next (never into an overlap). Stopping there bounds a step's search to one
    /// failed particle: trying every waiting one, every step, made a crowded band cost
    /// waiting × 8 × N distance checks per step and the run crawl.
    fn reinsert_pending(&mut self) -> usize {
        let mut waiting = std::mem::take(&mut self.pending_reinsertion);
        let mut placed = 0;
        for &i in &waiting {
            let Some(position) = self.reinsertion_site(i) else {
                break;
            };
            self.world.reinsert(i, position, REINSERTION_VELOCITY);
            placed += 1;
        }
        waiting.drain(..placed);
        self.pending_reinsertion = waiting;
        placed
    }

    /// The floor of the reinsertion band (see [`Silo::reinsertion_site`]).
    fn band_floor(&self) -> Real {
        let diameter = self.config.max_diameter_m();
        let mut low = self.fill_top + diameter;
        if let Some((bottom, top)) = self.insert_extent() {
            if top > low - diameter && bottom < low + 5.0 * diameter {
                low = top + diameter;
            }
        }
        low.min(self.layout.height - 2.0 * diameter)
    }

    /// Lowest and highest z of the insert while it is there.
    fn insert_extent(&self) -> Option<(Real, Real)> {
        let index = self.insert?;
        if !self.world.walls.get(index).enabled {
            return None;
        }
        let z = self
            .insert_kinematics
            .current
            .vertices()
            .into_iter()
            .map(|v| v[1]);
        Some(z.fold((Real::INFINITY, Real::NEG_INFINITY), |(lo, hi), z| {
            (lo.min(z), hi.max(z))
        }))
    }

    /// A spot in the band above the settled fill where particle `i` is clear, by a tenth of its
    /// radius, of every active particle and every enabled wall; `None` after 8 tries. An insert
    /// raised into the band (it rises through it on its way up, or parks there above the bed)
    /// would fill much of it: the band then starts one diameter above the insert's top instead,
    /// and the spheres fall onto the insert and slide off into the bed.
    fn reinsertion_site(&mut self, i: usize) -> Option<Vector3> {
        let low = self.band_floor();
        let p = &self.world.particles;
        let radius = p.radius[i];
        let diameter = self.config.max_diameter_m();
        let high = (low + 4.0 * diameter).min(self.layout.height - radius);
        let half = 0.5 * self.layout.width - 1.5 * radius;
        let clearance = radius + 0.1 * radius;
        let free = |candidate: &Vector3| {
            (0..p.len()).all(|j| {
                !p.is_active(j) || (p.position[j] - candidate).norm() > p.radius[j] + clearance
            }) && clear_of_walls(
                &self.world.walls,
                self.insert,
                candidate,
                clearance,
                self.layout.width,
            )
        };
        let cylindrical = self.config.silo.geometry == SiloGeometry::Cylindrical;
        for _ in 0..8 {
            let candidate = if cylindrical {
                // Uniform over the disk of radius `half`.
                let rho = half * next_random(&mut self.rng_state).sqrt();
                let phi = std::f64::consts::TAU * next_random(&mut self.rng_state);
                let z = low + next_random(&mut self.rng_state) * (high - low);
                vec3(rho * phi.cos(), rho * phi.sin(), z)
            } else {
                let x = (next_random(&mut self.rng_state) * 2.0 - 1.0) * half;
                let z = low + next_random(&mut self.rng_state) * (high - low);
                vec3(x, 0.0, z)
            };
            if free(&candidate) {
                return Some(candidate);
            }
        }
        None
    }

    /// Particles waiting to be recirculated.
    pub fn pending_reinsertions(&self) -> usize {
        self.pending_reinsertion.len()
    }
}

/// Whether a sphere centred at `centre` keeps `clearance` from every enabled wall. A raised
/// insert can sit in the reinsertion band (it rises through it on its way up, or hovers there
/// above the bed); a sphere dropped inside it would start behind its surface, where the contact
/// law has no valid answer (the run stopped on an excessive overlap), or, deeper than its
/// contact range, would not touch it at all. So the insert, a solid, is also asked from `reach`
/// away, which covers its whole interior.
fn clear_of_walls(
    walls: &WallSet,
    insert: Option<u16>,
    centre: &Vector3,
    clearance: Real,
    reach: Real,
) -> bool {
    walls.walls.iter().enumerate().all(|(w, wall)| {
        let range = if insert == Some(w as u16) {
            reach
        } else {
            clearance
        };
        !wall.enabled
            || wall
                .geometry
                .closest_point(centre, range)
                .is_none_or(|hit| hit.distance > clearance)
    })
}
