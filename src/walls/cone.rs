//! A cone frustum's inner face: the hopper of a cylindrical silo.

use serde::{Deserialize, Serialize};

use super::cylinder::sector_of;
use super::{closest_on_segment_2d, WallPoint};
use crate::math::{Real, Vector3};

/// Frustum from radius `bottom_radius` at `base_centre` to `top_radius` at `height` along unit
/// `axis`; particles inside. Rings along the slant (ring 0 at the bottom) × sectors.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConeFrustum {
    pub base_centre: Vector3,
    pub axis: Vector3,
    pub bottom_radius: Real,
    pub top_radius: Real,
    pub height: Real,
    pub rings: u16,
    pub sectors: u16,
}

impl ConeFrustum {
    #[inline(always)]
    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        let relative = centre - self.base_centre;
        let axial = relative.dot(&self.axis);
        if axial < -range || axial > self.height + range {
            return None;
        }
        let radial = relative - self.axis * axial;
        let rho = radial.norm();
        if rho == 0.0 {
            return None;
        }
        let outward = radial / rho;
        // The problem is 2D in the meridian half-plane (ρ, z).
        let a = [self.bottom_radius, 0.0];
        let b = [self.top_radius, self.height];
        let (q, t) = closest_on_segment_2d([rho, axial], a, b);
        // Inward normal of the generator (towards the axis).
        let (gx, gz) = (b[0] - a[0], b[1] - a[1]);
        let g = (gx * gx + gz * gz).sqrt();
        let inward = [-gz / g, gx / g];
        let d = [rho - q[0], axial - q[1]];
        let signed = d[0] * inward[0] + d[1] * inward[1];
        let interior = t > 0.0 && t < 1.0;
        let (distance, n2) = if interior {
            (signed, inward)
        } else {
            let length = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if signed < 0.0 || length == 0.0 {
                return None;
            }
            (length, [d[0] / length, d[1] / length])
        };
        if distance > range || distance < -range {
            return None;
        }
        let ring = ((t * self.rings as Real) as u16).min(self.rings - 1);
        Some(WallPoint {
            distance,
            normal: outward * n2[0] + self.axis * n2[1],
            point: self.base_centre + self.axis * q[1] + outward * q[0],
            segment: ring * self.sectors + sector_of(&outward, self.sectors),
        })
    }

    /// Area of one ring sector of the slant surface.
    pub fn segment_area(&self, segment: usize) -> Real {
        let ring = (segment / self.sectors as usize) as Real;
        let rings = self.rings as Real;
        let radius_at = |f: Real| self.bottom_radius + (self.top_radius - self.bottom_radius) * f;
        let (r0, r1) = (radius_at(ring / rings), radius_at((ring + 1.0) / rings));
        let slant =
            ((self.top_radius - self.bottom_radius).powi(2) + self.height.powi(2)).sqrt() / rings;
        std::f64::consts::PI * (r0 + r1) * slant / self.sectors as Real
    }
}
