//! The inner face of a vertical (or any-axis) cylinder: the bin of a cylindrical silo.

use serde::{Deserialize, Serialize};

use super::WallPoint;
use crate::math::{Real, Vector3};

/// Cylinder of `radius` from `base_centre` along unit `axis` over `height`, particles inside.
/// Split into `rings` along the axis (ring 0 at the base) × `sectors` around it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Cylinder {
    pub base_centre: Vector3,
    pub axis: Vector3,
    pub radius: Real,
    pub height: Real,
    pub rings: u16,
    pub sectors: u16,
}

/// Sector of the azimuth of `radial` about `axis` (x towards sector 0).
#[inline(always)]
pub(crate) fn sector_of(radial: &Vector3, sectors: u16) -> u16 {
    if sectors <= 1 {
        return 0;
    }
    let angle = radial.y.atan2(radial.x).rem_euclid(std::f64::consts::TAU);
    ((angle / std::f64::consts::TAU * sectors as Real) as u16).min(sectors - 1)
}

impl Cylinder {
    #[inline(always)]
    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        let relative = centre - self.base_centre;
        let axial = relative.dot(&self.axis);
        if axial < 0.0 || axial > self.height {
            return None;
        }
        let radial = relative - self.axis * axial;
        let rho = radial.norm();
        let distance = self.radius - rho;
        if distance > range || rho == 0.0 {
            return None;
        }
        let outward = radial / rho;
        let ring = ((axial / self.height * self.rings as Real) as u16).min(self.rings - 1);
        Some(WallPoint {
            distance,
            normal: -outward,
            point: self.base_centre + self.axis * axial + outward * self.radius,
            segment: ring * self.sectors + sector_of(&outward, self.sectors),
        })
    }

    pub fn segment_area(&self, _segment: usize) -> Real {
        std::f64::consts::TAU * self.radius * self.height
            / (self.rings as Real * self.sectors as Real)
    }
}
