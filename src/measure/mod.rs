//! Measurements read from the silo between steps: wall pressure per segment, discharge rate,
//! velocity field and the low-speed zone. They never reach into the solver's internals.

use serde::Serialize;

use crate::math::Real;
use crate::scenario::silo::Silo;
use crate::snapshot::{DischargeSnapshot, InsertSnapshot, WallPressureSnapshot};

/// Pressure on the hopper walls, averaged since the last call.
pub fn hopper_pressure(silo: &mut Silo, window_s: Real) -> WallPressureSnapshot {
    let (left, right) = (silo.left_hopper, silo.right_hopper);
    let (left_force, right_force, _) = silo.take_segment_forces(left, right);
    let segments = left_force.len();
    let segment_length = silo.layout.hopper_wall_length() / segments as Real;
    let area = segment_length * silo.layout.slab_depth;
    WallPressureSnapshot {
        segment_centre_m: (0..segments)
            .map(|k| (k as Real + 0.5) * segment_length)
            .collect(),
        left_pressure_pa: left_force.iter().map(|f| f / area).collect(),
        right_pressure_pa: right_force.iter().map(|f| f / area).collect(),
        left_normal_force_n: left_force,
        right_normal_force_n: right_force,
        window_s,
    }
}

/// Pressure on the bin walls (segment 0 lowest), averaged since the last call.
pub fn bin_pressure(silo: &mut Silo) -> (Vec<Real>, Vec<Real>, Vec<Real>) {
    let (left, right) = (silo.left_bin, silo.right_bin);
    let (left_force, right_force, _) = silo.take_segment_forces(left, right);
    let segments = left_force.len();
    let bin_height = silo.layout.height - silo.layout.hopper_height;
    let segment_length = bin_height / segments as Real;
    let area = segment_length * silo.layout.slab_depth;
    let centres = (0..segments)
        .map(|k| silo.layout.hopper_height + (k as Real + 0.5) * segment_length)
        .collect();
    (
        centres,
        left_force.iter().map(|f| f / area).collect(),
        right_force.iter().map(|f| f / area).collect(),
    )
}

/// The insert now, with the force it carries averaged since the last call.
pub fn insert_state(silo: &mut Silo) -> InsertSnapshot {
    let kin = silo.insert_kinematics.clone();
    let (force, enabled) = match silo.insert {
        Some(index) => {
            let wall = silo.world.walls.get_mut(index);
            let (_, force, _) = wall.take_average();
            ([force.x, force.y, force.z], wall.enabled)
        }
        None => ([0.0; 3], false),
    };
    InsertSnapshot {
        enabled,
        target_vertex_angle_deg: kin.target.vertex_angle_deg,
        vertex_angle_deg: kin.current.vertex_angle_deg,
        target_height_above_orifice_m: kin.target.height_above_orifice,
        height_above_orifice_m: kin.current.height_above_orifice,
        base_radius_m: kin.current.base_radius,
        moving: kin.moving(),
        force_n: force,
    }
}

/// Discharge rate over a sliding window of `window_s` ending now.
pub fn discharge_state(silo: &Silo, window_s: Real) -> DischargeSnapshot {
    let now = silo.discharge_time();
    let history = &silo.discharge.history;
    let start = now - window_s;
    // The cumulative count just before the window opened.
    let before = history
        .iter()
        .rev()
        .find(|(t, _, _)| *t <= start)
        .map_or((0, 0.0), |(_, n, m)| (*n, *m));
    let span = window_s.min(now).max(1e-12);
    DischargeSnapshot {
        particles_per_s: (silo.discharge.particles - before.0) as Real / span,
        mass_kg_per_s: (silo.discharge.mass - before.1) / span,
        cumulative_particles: silo.discharge.particles,
        cumulative_mass_kg: silo.discharge.mass,
        particles_in_silo: silo.particles_in_silo(),
    }
}

/// Mean discharge rate between the times `from` and `to` (particles/s, kg/s).
pub fn mean_rate(silo: &Silo, from: Real, to: Real) -> (Real, Real) {
    let at = |t: Real| {
        silo.discharge
            .history
            .iter()
            .rev()
            .find(|(ti, _, _)| *ti <= t)
            .map_or((0u64, 0.0), |(_, n, m)| (*n, *m))
    };
    let (a, b) = (at(from), at(to));
    let span = (to - from).max(1e-12);
    ((b.0 - a.0) as Real / span, (b.1 - a.1) / span)
}

/// Cell-averaged velocity on a regular x–z grid over the silo, accumulated over samples.
#[derive(Clone, Debug, Serialize)]
pub struct VelocityField {
    pub origin: (Real, Real),
    pub cell: Real,
    pub nx: usize,
    pub nz: usize,
    sum_u: Vec<Real>,
    sum_w: Vec<Real>,
    visits: Vec<u64>,
    pub samples: u64,
    outlet_speed_sum: Real,
    outlet_speed_samples: u64,
}

impl VelocityField {
    pub fn new(silo: &Silo) -> Self {
        let cell = silo.config.measure.grid_cell_m;
        let nx = (silo.layout.width / cell).ceil() as usize;
        let nz = (silo.layout.height / cell).ceil() as usize;
        Self {
            origin: (-0.5 * nx as Real * cell, 0.0),
            cell,
            nx,
            nz,
            sum_u: vec![0.0; nx * nz],
            sum_w: vec![0.0; nx * nz],
            visits: vec![0; nx * nz],
            samples: 0,
            outlet_speed_sum: 0.0,
            outlet_speed_samples: 0,
        }
    }

    /// Adds the current velocities of the particles in the silo.
    pub fn sample(&mut self, silo: &Silo) {
        let p = &silo.world.particles;
        let outlet_half = 0.5 * silo.layout.outlet_width;
        let outlet_band = silo.config.max_diameter_m();
        let (mut outlet_sum, mut outlet_count) = (0.0, 0u64);
        for i in 0..p.len() {
            if !p.is_active(i) {
                continue;
            }
            let (x, z) = (p.position[i].x, p.position[i].z);
            if x.abs() < outlet_half && z.abs() < outlet_band {
                outlet_sum += p.velocity[i].norm();
                outlet_count += 1;
            }
            if z < 0.0 {
                continue;
            }
            let ix = ((x - self.origin.0) / self.cell).floor();
            let iz = ((z - self.origin.1) / self.cell).floor();
            if ix < 0.0 || iz < 0.0 || ix as usize >= self.nx || iz as usize >= self.nz {
                continue;
            }
            let k = iz as usize * self.nx + ix as usize;
            self.sum_u[k] += p.velocity[i].x;
            self.sum_w[k] += p.velocity[i].z;
            self.visits[k] += 1;
        }
        if outlet_count > 0 {
            self.outlet_speed_sum += outlet_sum / outlet_count as Real;
            self.outlet_speed_samples += 1;
        }
        self.samples += 1;
    }

    /// Mean velocity per cell (NaN where no particle was seen often enough to count as filled).
    pub fn mean_velocity(&self) -> (Vec<Real>, Vec<Real>) {
        let min_visits = (self.samples / 4).max(1);
        let mean = |sum: &Vec<Real>| -> Vec<Real> {
            sum.iter()
                .zip(&self.visits)
                .map(|(s, &v)| {
                    if v >= min_visits {
                        s / v as Real
                    } else {
                        Real::NAN
                    }
                })
                .collect()
        };
        (mean(&self.sum_u), mean(&self.sum_w))
    }

    pub fn speed(&self) -> Vec<Real> {
        let (u, w) = self.mean_velocity();
        u.iter()
            .zip(&w)
            .map(|(u, w)| (u * u + w * w).sqrt())
            .collect()
    }

    /// Mean particle speed through the outlet over the samples.
    pub fn mean_outlet_speed(&self) -> Real {
        if self.outlet_speed_samples == 0 {
            0.0
        } else {
            self.outlet_speed_sum / self.outlet_speed_samples as Real
        }
    }

    /// Fraction of the filled area whose mean speed is below `fraction` × the outlet speed.
    pub fn low_speed_area_fraction(&self, fraction: Real) -> Real {
        let threshold = fraction * self.mean_outlet_speed();
        let speed = self.speed();
        let filled: Vec<&Real> = speed.iter().filter(|s| s.is_finite()).collect();
        if filled.is_empty() {
            return 0.0;
        }
        filled.iter().filter(|s| ***s < threshold).count() as Real / filled.len() as Real
    }
}
