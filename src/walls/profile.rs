//! A convex profile swept into a solid: extruded along y (the planar insert, a triangular
//! prism) or revolved about the vertical axis (the 3D cone insert). Particles are outside.
//! Each vertex may move, so the insert can reshape and translate kinematically.

use serde::{Deserialize, Serialize};

use super::{closest_on_segment_2d, WallPoint};
use crate::math::{Real, Vector3};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ProfileSweep {
    /// Profile in (x, z), extruded along y over `depth`.
    Extruded,
    /// Profile in (ρ, z), ρ ≥ 0, revolved about the z axis through `origin`.
    Revolved,
}

/// Convex polygon, vertices counter-clockwise in (a, z) relative to `origin`.
/// Segment k is the face from vertex k to vertex k+1.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConvexProfile {
    pub origin: Vector3,
    pub sweep: ProfileSweep,
    pub vertices: Vec<[Real; 2]>,
    /// Velocity of each vertex (a, z), m/s: the surface moves as the interpolation of these.
    pub vertex_velocities: Vec<[Real; 2]>,
    /// Extrusion depth (for face areas of the planar insert).
    pub depth: Real,
}

impl ConvexProfile {
    pub fn new(
        origin: Vector3,
        sweep: ProfileSweep,
        vertices: Vec<[Real; 2]>,
        depth: Real,
    ) -> Self {
        let n = vertices.len();
        Self {
            origin,
            sweep,
            vertices,
            vertex_velocities: vec![[0.0; 2]; n],
            depth,
        }
    }

    /// 2D coordinates of a point and the unit radial direction used to map back to 3D.
    #[inline(always)]
    fn to_profile(&self, p: &Vector3) -> ([Real; 2], Vector3) {
        let r = p - self.origin;
        match self.sweep {
            ProfileSweep::Extruded => ([r.x, r.z], Vector3::x()),
            ProfileSweep::Revolved => {
                let rho = (r.x * r.x + r.y * r.y).sqrt();
                let radial = if rho > 0.0 {
                    Vector3::new(r.x / rho, r.y / rho, 0.0)
                } else {
                    Vector3::x()
                };
                ([rho, r.z], radial)
            }
        }
    }

    #[inline(always)]
    fn to_world(&self, q: [Real; 2], radial: &Vector3, p: &Vector3) -> Vector3 {
        match self.sweep {
            ProfileSweep::Extruded => Vector3::new(self.origin.x + q[0], p.y, self.origin.z + q[1]),
            ProfileSweep::Revolved => self.origin + radial * q[0] + Vector3::z() * q[1],
        }
    }

    #[inline(always)]
    fn edge(&self, k: usize) -> ([Real; 2], [Real; 2]) {
        (
            self.vertices[k],
            self.vertices[(k + 1) % self.vertices.len()],
        )
    }

    /// Outward unit normal of face k (counter-clockwise polygon: the right-hand side).
    #[inline(always)]
    fn edge_normal(&self, k: usize) -> [Real; 2] {
        let (a, b) = self.edge(k);
        let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
        let l = (dx * dx + dz * dz).sqrt();
        [dz / l, -dx / l]
    }

    #[inline(always)]
    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        let (p, radial) = self.to_profile(centre);
        let n = self.vertices.len();
        let mut best_outside: Option<(Real, [Real; 2], usize)> = None;
        let mut deepest: Option<(Real, usize)> = None;
        let mut outside = false;
        for k in 0..n {
            let (a, b) = self.edge(k);
            let normal = self.edge_normal(k);
            let signed = (p[0] - a[0]) * normal[0] + (p[1] - a[1]) * normal[1];
            if signed > 0.0 {
                outside = true;
                let (q, _) = closest_on_segment_2d(p, a, b);
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                if best_outside.is_none_or(|(best, _, _)| d2 < best) {
                    best_outside = Some((d2, q, k));
                }
            }
            if deepest.is_none_or(|(s, _)| signed > s) {
                deepest = Some((signed, k));
            }
        }
        let (distance, q, normal2, face) = if outside {
            let (d2, q, k) = best_outside?;
            let distance = d2.sqrt();
            if distance > range {
                return None;
            }
            (
                distance,
                q,
                [(p[0] - q[0]) / distance, (p[1] - q[1]) / distance],
                k,
            )
        } else {
            let (signed, k) = deepest?;
            if signed < -range {
                return None;
            }
            let normal = self.edge_normal(k);
            (
                signed,
                [p[0] - signed * normal[0], p[1] - signed * normal[1]],
                normal,
                k,
            )
        };
        let normal = match self.sweep {
            ProfileSweep::Extruded => Vector3::new(normal2[0], 0.0, normal2[1]),
            ProfileSweep::Revolved => radial * normal2[0] + Vector3::z() * normal2[1],
        };
        Some(WallPoint {
            distance,
            normal,
            point: self.to_world(q, &radial, centre),
            segment: face as u16,
        })
    }

    /// Velocity of the surface at `point` on face `segment`.
    #[inline(always)]
    pub fn surface_velocity(&self, point: &Vector3, segment: u16) -> Vector3 {
        let k = segment as usize;
        let (p, radial) = self.to_profile(point);
        let (a, b) = self.edge(k);
        let (_, t) = closest_on_segment_2d(p, a, b);
        let va = self.vertex_velocities[k];
        let vb = self.vertex_velocities[(k + 1) % self.vertices.len()];
        let v = [va[0] + t * (vb[0] - va[0]), va[1] + t * (vb[1] - va[1])];
        match self.sweep {
            ProfileSweep::Extruded => Vector3::new(v[0], 0.0, v[1]),
            ProfileSweep::Revolved => radial * v[0] + Vector3::z() * v[1],
        }
    }

    /// Area of face k.
    pub fn face_area(&self, k: usize) -> Real {
        let (a, b) = self.edge(k);
        let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        match self.sweep {
            ProfileSweep::Extruded => length * self.depth,
            ProfileSweep::Revolved => std::f64::consts::PI * (a[0] + b[0]) * length,
        }
    }
}
