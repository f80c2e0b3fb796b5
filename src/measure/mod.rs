//! Measurements read from the silo between steps: wall pressure per segment, discharge rate,
//! velocity field and the low-speed zone. They never reach into the solver's internals.

pub mod batch_means;

use serde::Serialize;

use crate::config::SiloGeometry;
use crate::math::{Real, Vector3};
use crate::scenario::silo::Silo;
use crate::snapshot::{DischargeSnapshot, InsertSnapshot, WallPressureSnapshot};
use crate::walls::WallGeometry;

/// Pressure on the hopper walls, averaged since the last call.
///
/// Cylindrical silo: per ring of the conical hopper (s1 at the outlet), the ring's normal force
/// over the ring's slant area; `left` and `right` both carry the ring values (the azimuthal
/// mean), `segment_centre_m` the distance along the slant from the outlet edge.
pub fn hopper_pressure(silo: &mut Silo, window_s: Real) -> WallPressureSnapshot {
    if silo.config.silo.geometry == SiloGeometry::Cylindrical {
        return hopper_ring_pressure(silo, window_s).0;
    }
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

/// Cylindrical silo: the hopper ring pressures (as [`hopper_pressure`]) and the pressure of
/// every ring sector, `[ring][sector]` (sector k spans azimuths [k, k+1)·2π/sectors from +x),
/// each the sector's normal force over the sector's area; averaged since the last call.
pub fn hopper_ring_pressure(
    silo: &mut Silo,
    window_s: Real,
) -> (WallPressureSnapshot, Vec<Vec<Real>>) {
    let index = silo.left_hopper;
    let wall = silo.world.walls.get_mut(index);
    let (rings, sectors) = match &wall.geometry {
        WallGeometry::Cone(c) => (c.rings as usize, c.sectors as usize),
        _ => (wall.segment_normal_force.len(), 1),
    };
    let areas: Vec<Real> = (0..rings * sectors)
        .map(|k| wall.geometry.segment_area(k))
        .collect();
    let (force, _, _) = wall.take_average();
    let ring_force: Vec<Real> = (0..rings)
        .map(|r| force[r * sectors..(r + 1) * sectors].iter().sum())
        .collect();
    let ring_area: Vec<Real> = (0..rings)
        .map(|r| areas[r * sectors..(r + 1) * sectors].iter().sum())
        .collect();
    let sector_pressure = (0..rings)
        .map(|r| {
            (0..sectors)
                .map(|k| force[r * sectors + k] / areas[r * sectors + k])
                .collect()
        })
        .collect();
    let pressure: Vec<Real> = ring_force
        .iter()
        .zip(&ring_area)
        .map(|(f, a)| f / a)
        .collect();
    let slant = silo.layout.hopper_wall_length() / rings as Real;
    (
        WallPressureSnapshot {
            segment_centre_m: (0..rings).map(|k| (k as Real + 0.5) * slant).collect(),
            left_pressure_pa: pressure.clone(),
            right_pressure_pa: pressure,
            left_normal_force_n: ring_force.clone(),
            right_normal_force_n: ring_force,
            window_s,
        },
        sector_pressure,
    )
}

/// Pressure on the bin walls (segment 0 lowest), averaged since the last call.
/// Cylindrical silo: per ring of the bin cylinder (normal force over the ring area), the same
/// values in both the left and the right vector.
pub fn bin_pressure(silo: &mut Silo) -> (Vec<Real>, Vec<Real>, Vec<Real>) {
    if silo.config.silo.geometry == SiloGeometry::Cylindrical {
        let index = silo.left_bin;
        let wall = silo.world.walls.get_mut(index);
        let (rings, sectors) = match &wall.geometry {
            WallGeometry::Cylinder(c) => (c.rings as usize, c.sectors as usize),
            _ => (wall.segment_normal_force.len(), 1),
        };
        let area = wall.geometry.segment_area(0) * sectors as Real;
        let (force, _, _) = wall.take_average();
        let pressure: Vec<Real> = (0..rings)
            .map(|r| force[r * sectors..(r + 1) * sectors].iter().sum::<Real>() / area)
            .collect();
        let ring_height = (silo.layout.height - silo.layout.hopper_height) / rings as Real;
        let centres = (0..rings)
            .map(|k| silo.layout.hopper_height + (k as Real + 0.5) * ring_height)
            .collect();
        return (centres, pressure.clone(), pressure);
    }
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
    #[serde(flatten)]
    sums: CellSums,
    pub samples: u64,
    outlet_speed_sum: Real,
    outlet_speed_samples: u64,
    /// Cylindrical silo: the x–z grid is the vertical mid-plane (|y| < cell/2), and this is
    /// the azimuthal average over every particle in (ρ, z).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub azimuthal: Option<AzimuthalField>,
}

/// Cell-averaged (radial, vertical) velocity on a (ρ, z) grid, averaged over the azimuth.
#[derive(Clone, Debug, Serialize)]
pub struct AzimuthalField {
    pub cell: Real,
    pub nrho: usize,
    pub nz: usize,
    #[serde(flatten)]
    sums: CellSums,
}

impl AzimuthalField {
    /// Mean (radial, vertical) velocity per cell, ρ index fastest; NaN where fewer than one
    /// visit per four samples (as the mid-plane field).
    pub fn mean_velocity(&self, samples: u64) -> (Vec<Real>, Vec<Real>) {
        self.sums.means(samples)
    }
}

/// Per cell of a grid: the summed (u, w) of the particles seen in it and how many were seen.
#[derive(Clone, Debug, Serialize)]
struct CellSums {
    sum_u: Vec<Real>,
    sum_w: Vec<Real>,
    visits: Vec<u64>,
}

impl CellSums {
    fn new(cells: usize) -> Self {
        Self {
            sum_u: vec![0.0; cells],
            sum_w: vec![0.0; cells],
            visits: vec![0; cells],
        }
    }

    fn add(&mut self, k: usize, u: Real, w: Real) {
        self.sum_u[k] += u;
        self.sum_w[k] += w;
        self.visits[k] += 1;
    }

    /// The mean (u, w) of each cell; NaN where a cell was visited in fewer than one sample in
    /// four (too seldom filled to count).
    fn means(&self, samples: u64) -> (Vec<Real>, Vec<Real>) {
        let min_visits = (samples / 4).max(1);
        let mean = |sum: &[Real]| -> Vec<Real> {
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
}

impl VelocityField {
    pub fn new(silo: &Silo) -> Self {
        let cell = silo.config.measure.grid_cell_m;
        let nx = (silo.layout.width / cell).ceil() as usize;
        let nz = (silo.layout.height / cell).ceil() as usize;
        let azimuthal = (silo.config.silo.geometry == SiloGeometry::Cylindrical).then(|| {
            let nrho = (0.5 * silo.layout.width / cell).ceil() as usize;
            AzimuthalField {
                cell,
                nrho,
                nz,
                sums: CellSums::new(nrho * nz),
            }
        });
        Self {
            origin: (-0.5 * nx as Real * cell, 0.0),
            cell,
            nx,
            nz,
            sums: CellSums::new(nx * nz),
            samples: 0,
            outlet_speed_sum: 0.0,
            outlet_speed_samples: 0,
            azimuthal,
        }
    }

    /// Adds the current velocities of the particles in the silo.
    pub fn sample(&mut self, silo: &Silo) {
        if self.azimuthal.is_some() {
            self.sample_cylindrical(silo);
            return;
        }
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
            self.add_to_cell(ix, iz, &p.velocity[i]);
        }
        self.close_sample(outlet_sum, outlet_count);
    }

    /// Adds a particle's (u, w) to the mid-plane cell of floored grid coordinates (ix, iz),
    /// when that cell is on the grid.
    fn add_to_cell(&mut self, ix: Real, iz: Real, velocity: &Vector3) {
        if ix < 0.0 || iz < 0.0 || ix as usize >= self.nx || iz as usize >= self.nz {
            return;
        }
        let k = iz as usize * self.nx + ix as usize;
        self.sums.add(k, velocity.x, velocity.z);
    }

    /// A sample is taken: the mean outlet speed of its `outlet_count` particles (summed to
    /// `outlet_sum`), when there were any, and one more sample.
    fn close_sample(&mut self, outlet_sum: Real, outlet_count: u64) {
        if outlet_count > 0 {
            self.outlet_speed_sum += outlet_sum / outlet_count as Real;
            self.outlet_speed_samples += 1;
        }
        self.samples += 1;
    }

    /// Cylindrical silo: the mid-plane slice |y| < cell/2 into the x–z grid, every particle
    /// into the (ρ, z) azimuthal average; the outlet speed over the whole circular outlet.
    fn sample_cylindrical(&mut self, silo: &Silo) {
        let p = &silo.world.particles;
        let outlet_half = 0.5 * silo.layout.outlet_width;
        let outlet_band = silo.config.max_diameter_m();
        let (mut outlet_sum, mut outlet_count) = (0.0, 0u64);
        if self.azimuthal.is_none() {
            return;
        }
        for i in 0..p.len() {
            if !p.is_active(i) {
                continue;
            }
            let (x, y, z) = (p.position[i].x, p.position[i].y, p.position[i].z);
            let rho = (x * x + y * y).sqrt();
            if rho < outlet_half && z.abs() < outlet_band {
                outlet_sum += p.velocity[i].norm();
                outlet_count += 1;
            }
            if z < 0.0 {
                continue;
            }
            let iz = (z / self.cell).floor();
            if iz as usize >= self.nz {
                continue;
            }
            // Borrowed per particle, so that the mid-plane cell below can take `self`.
            let Some(azimuthal) = self.azimuthal.as_mut() else {
                continue;
            };
            let ir = (rho / azimuthal.cell).floor() as usize;
            if ir < azimuthal.nrho {
                let k = iz as usize * azimuthal.nrho + ir;
                let radial = if rho > 0.0 {
                    (p.velocity[i].x * x + p.velocity[i].y * y) / rho
                } else {
                    0.0
                };
                azimuthal.sums.add(k, radial, p.velocity[i].z);
            }
            if y.abs() >= 0.5 * self.cell {
                continue;
            }
            let ix = ((x - self.origin.0) / self.cell).floor();
            self.add_to_cell(ix, iz, &p.velocity[i]);
        }
        self.close_sample(outlet_sum, outlet_count);
    }

    /// Cylindrical silo: the azimuthal average mirrored onto the x–z grid (x = ±ρ, the
    /// horizontal component ±u_ρ), for drawing like the mid-plane field.
    pub fn azimuthal_mirrored(&self) -> Option<(Vec<Real>, Vec<Real>)> {
        let a = self.azimuthal.as_ref()?;
        let (ur, wr) = a.mean_velocity(self.samples);
        let mut u = vec![Real::NAN; self.nx * self.nz];
        let mut w = vec![Real::NAN; self.nx * self.nz];
        for iz in 0..self.nz {
            for ix in 0..self.nx {
                let x = self.origin.0 + (ix as Real + 0.5) * self.cell;
                let ir = (x.abs() / a.cell).floor() as usize;
                if ir >= a.nrho {
                    continue;
                }
                let k = iz * a.nrho + ir;
                u[iz * self.nx + ix] = ur[k] * x.signum();
                w[iz * self.nx + ix] = wr[k];
            }
        }
        Some((u, w))
    }

    /// Mean velocity per cell (NaN where no particle was seen often enough to count as filled).
    pub fn mean_velocity(&self) -> (Vec<Real>, Vec<Real>) {
        self.sums.means(self.samples)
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
