//! The study's low-speed zone, measured so that it stands up to the choices behind it.
//!
//! Over the steady window (15–60 % of the mass discharged, or all of a recirculating run) the
//! particle velocities are averaged per cell of three grids ([`GRIDS_M`]). A cell is **counted**
//! only when
//! - particles were seen in it at least [`MIN_CELL_SAMPLES`] times (particle × sample), so a
//!   mean of one or two bouncing spheres is not a cell of the zone, and
//! - it held material in at least [`MIN_OCCUPANCY`] of the window's samples: the region that
//!   holds material for the whole window (the share below one allows for the gaps of the
//!   packing in small cells). The descending free surface and the stray sphere bouncing
//!   above it are outside this region.
//!
//! The zone is the share of the counted cells whose mean speed is below a threshold
//! ([`THRESHOLDS`]) × the mean outlet speed. [`LowSpeedZone::fractions`] holds every
//! (grid, threshold) pair, the sensitivity table of `REPORT.md`; the reference pair
//! ([`REFERENCE`]: 0.02 m, 10 %) is the one the verdicts use, and its cell map is drawn.

use serde::{Deserialize, Serialize};

use crate::math::Real;
use crate::scenario::silo::Silo;

/// Grid cells of the sensitivity table (m).
pub const GRIDS_M: [Real; 3] = [0.01, 0.02, 0.04];

/// Speed thresholds of the sensitivity table, as fractions of the mean outlet speed.
pub const THRESHOLDS: [Real; 3] = [0.05, 0.10, 0.20];

/// (grid index, threshold index) of the measure the verdicts use: 0.02 m, 10 %.
pub const REFERENCE: (usize, usize) = (1, 1);

/// A counted cell averages at least this many particle velocities.
pub const MIN_CELL_SAMPLES: u64 = 10;

/// A counted cell held material in at least this share of the window's samples.
pub const MIN_OCCUPANCY: Real = 0.8;

/// One grid's accumulators.
#[derive(Clone, Debug)]
struct Grid {
    cell: Real,
    nx: usize,
    nz: usize,
    origin_x: Real,
    sum_u: Vec<Real>,
    sum_w: Vec<Real>,
    visits: Vec<u64>,
    /// Samples in which the cell held at least one particle.
    occupied: Vec<u64>,
    /// The last sample (1-based) that saw a particle in the cell.
    seen_at: Vec<u64>,
}

impl Grid {
    fn new(cell: Real, width: Real, height: Real) -> Self {
        let nx = (width / cell).ceil() as usize;
        let nz = (height / cell).ceil() as usize;
        let n = nx * nz;
        Self {
            cell,
            nx,
            nz,
            origin_x: -0.5 * nx as Real * cell,
            sum_u: vec![0.0; n],
            sum_w: vec![0.0; n],
            visits: vec![0; n],
            occupied: vec![0; n],
            seen_at: vec![0; n],
        }
    }

    fn add(&mut self, sample: u64, x: Real, z: Real, u: Real, w: Real) {
        let ix = ((x - self.origin_x) / self.cell).floor();
        let iz = (z / self.cell).floor();
        if ix < 0.0 || iz < 0.0 || ix as usize >= self.nx || iz as usize >= self.nz {
            return;
        }
        let k = iz as usize * self.nx + ix as usize;
        self.sum_u[k] += u;
        self.sum_w[k] += w;
        self.visits[k] += 1;
        if self.seen_at[k] != sample {
            self.seen_at[k] = sample;
            self.occupied[k] += 1;
        }
    }

    /// Per cell: `None` when not counted, else the mean speed.
    fn speeds(&self, samples: u64) -> Vec<Option<Real>> {
        let min_occupied = (MIN_OCCUPANCY * samples as Real).ceil() as u64;
        (0..self.visits.len())
            .map(|k| {
                let v = self.visits[k];
                (samples > 0 && v >= MIN_CELL_SAMPLES && self.occupied[k] >= min_occupied).then(
                    || {
                        let (u, w) = (self.sum_u[k] / v as Real, self.sum_w[k] / v as Real);
                        (u * u + w * w).sqrt()
                    },
                )
            })
            .collect()
    }
}

/// The accumulating measure (sampled once per output interval of the window).
#[derive(Clone, Debug)]
pub struct LowSpeedSampler {
    grids: Vec<Grid>,
    samples: u64,
    outlet_speed_sum: Real,
    outlet_samples: u64,
}

/// Cell states of the drawn map.
pub const CELL_NOT_COUNTED: u8 = 0;
pub const CELL_FLOWING: u8 = 1;
pub const CELL_LOW_SPEED: u8 = 2;

/// The measure of one run, kept in `case.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LowSpeedZone {
    /// `[grid][threshold]`: share of the counted cells below the threshold ([`GRIDS_M`] ×
    /// [`THRESHOLDS`]).
    pub fractions: Vec<Vec<Real>>,
    /// Counted cells per grid.
    pub counted_cells: Vec<usize>,
    pub samples: u64,
    pub mean_outlet_speed_m_per_s: Real,
    /// The reference grid's cell map, x fastest from the left wall, z up from the orifice:
    /// [`CELL_NOT_COUNTED`], [`CELL_FLOWING`] or [`CELL_LOW_SPEED`].
    pub map: Vec<u8>,
    pub map_nx: usize,
    pub map_nz: usize,
    pub map_cell_m: Real,
}

impl LowSpeedZone {
    /// The share at the reference (grid, threshold).
    pub fn reference(&self) -> Option<Real> {
        self.fractions
            .get(REFERENCE.0)
            .and_then(|g| g.get(REFERENCE.1))
            .copied()
    }
}

impl LowSpeedSampler {
    pub fn new(width: Real, height: Real) -> Self {
        Self {
            grids: GRIDS_M
                .iter()
                .map(|&c| Grid::new(c, width, height))
                .collect(),
            samples: 0,
            outlet_speed_sum: 0.0,
            outlet_samples: 0,
        }
    }

    /// Adds the current velocities of the particles above the orifice (x–z plane).
    pub fn sample(&mut self, silo: &Silo) {
        let p = &silo.world.particles;
        let outlet_half = 0.5 * silo.layout.outlet_width;
        let outlet_band = silo.config.max_diameter_m();
        self.samples += 1;
        let (mut outlet_sum, mut outlet_count) = (0.0, 0u64);
        for i in 0..p.len() {
            if !p.is_active(i) {
                continue;
            }
            let (x, z) = (p.position[i].x, p.position[i].z);
            let v = p.velocity[i];
            if x.abs() < outlet_half && z.abs() < outlet_band {
                outlet_sum += v.norm();
                outlet_count += 1;
            }
            if z < 0.0 {
                continue;
            }
            for g in &mut self.grids {
                g.add(self.samples, x, z, v.x, v.z);
            }
        }
        if outlet_count > 0 {
            self.outlet_speed_sum += outlet_sum / outlet_count as Real;
            self.outlet_samples += 1;
        }
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    pub fn result(&self) -> LowSpeedZone {
        let outlet = if self.outlet_samples == 0 {
            0.0
        } else {
            self.outlet_speed_sum / self.outlet_samples as Real
        };
        let speeds: Vec<Vec<Option<Real>>> =
            self.grids.iter().map(|g| g.speeds(self.samples)).collect();
        let fractions = speeds
            .iter()
            .map(|cells| {
                let counted: Vec<Real> = cells.iter().flatten().copied().collect();
                THRESHOLDS
                    .iter()
                    .map(|t| {
                        let below = counted.iter().filter(|s| **s < t * outlet).count();
                        below as Real / counted.len().max(1) as Real
                    })
                    .collect()
            })
            .collect();
        let reference = &self.grids[REFERENCE.0];
        let threshold = THRESHOLDS[REFERENCE.1] * outlet;
        LowSpeedZone {
            fractions,
            counted_cells: speeds.iter().map(|c| c.iter().flatten().count()).collect(),
            samples: self.samples,
            mean_outlet_speed_m_per_s: outlet,
            map: speeds[REFERENCE.0]
                .iter()
                .map(|s| match s {
                    None => CELL_NOT_COUNTED,
                    Some(s) if *s < threshold => CELL_LOW_SPEED,
                    Some(_) => CELL_FLOWING,
                })
                .collect(),
            map_nx: reference.nx,
            map_nz: reference.nz,
            map_cell_m: reference.cell,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_needs_enough_samples_and_material_for_the_whole_window() {
        let mut g = Grid::new(0.02, 0.04, 0.04);
        // 20 samples: cell 0 full all along (slow), cell 1 a stray sphere in 3 samples,
        // cell 2 full for the first half only (the free surface went down), cell 3 full
        // all along (fast).
        for s in 1..=20 {
            for _ in 0..2 {
                g.add(s, -0.01, 0.01, 0.001, 0.0);
                g.add(s, 0.01, 0.03, 0.0, -0.5);
            }
            if s <= 3 {
                for _ in 0..5 {
                    g.add(s, 0.01, 0.01, 0.0, 0.0);
                }
            }
            if s <= 10 {
                g.add(s, -0.01, 0.03, 0.0, -0.2);
            }
        }
        let speeds = g.speeds(20);
        assert!((speeds[0].unwrap() - 0.001).abs() < 1e-12);
        assert_eq!(
            speeds[1], None,
            "15 visits in 3 of 20 samples: a stray sphere"
        );
        assert_eq!(speeds[2], None, "held material for half of the window");
        assert!((speeds[3].unwrap() - 0.5).abs() < 1e-12);
    }
}
