//! A finite plane: a rectangle with one active face.

use serde::{Deserialize, Serialize};

use super::WallPoint;
use crate::math::{Real, Vector3};

/// Rectangle `origin + s·u + t·v`, s ∈ [0, u_length], t ∈ [0, v_length]; the active face is on
/// the side of `u × v`. Segments split it into equal strips along `u` (segment 0 at `origin`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rectangle {
    pub origin: Vector3,
    pub u: Vector3,
    pub v: Vector3,
    pub u_length: Real,
    pub v_length: Real,
    pub segments: u16,
}

impl Rectangle {
    /// `u` and `v` are normalised; they must be orthogonal.
    pub fn new(
        origin: Vector3,
        u: Vector3,
        u_length: Real,
        v: Vector3,
        v_length: Real,
        segments: u16,
    ) -> Self {
        Self {
            origin,
            u: u.normalize(),
            v: v.normalize(),
            u_length,
            v_length,
            segments: segments.max(1),
        }
    }

    pub fn normal(&self) -> Vector3 {
        self.u.cross(&self.v)
    }

    #[inline(always)]
    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        let normal = self.normal();
        let relative = centre - self.origin;
        let signed = relative.dot(&normal);
        // Only the active face, and not from far behind it (a particle that crossed a thin wall
        // is not pulled back through it).
        if signed > range || signed < -range {
            return None;
        }
        let s = relative.dot(&self.u);
        let t = relative.dot(&self.v);
        let sc = s.clamp(0.0, self.u_length);
        let tc = t.clamp(0.0, self.v_length);
        let point = self.origin + self.u * sc + self.v * tc;
        let segment = ((sc / self.u_length * self.segments as Real) as u16).min(self.segments - 1);
        if sc == s && tc == t {
            return Some(WallPoint {
                distance: signed,
                normal,
                point,
                segment,
            });
        }
        // Beyond an edge: the edge itself is the contact (only from the active side).
        if signed < 0.0 {
            return None;
        }
        let offset = centre - point;
        let distance = offset.norm();
        if distance > range || distance == 0.0 {
            return None;
        }
        Some(WallPoint {
            distance,
            normal: offset / distance,
            point,
            segment,
        })
    }
}
