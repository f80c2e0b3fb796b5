//! A triangle mesh wall, loaded from STL (ASCII or binary).
//!
//! One contact per mesh and sphere: the nearest triangle. That is exact on flat and convex
//! meshes; in a concave crease a sphere touching two faces feels only the nearer one.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::WallPoint;
use crate::math::{Real, Vector3};

#[derive(Debug, Error)]
pub enum MeshError {
    #[error("cannot read STL {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("STL {path} is malformed: {message}")]
    Malformed { path: String, message: String },
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct TriangleMesh {
    /// Three vertices per triangle; the active face is on the side of (b−a)×(c−a).
    pub triangles: Vec<[Vector3; 3]>,
}

/// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection §5.1.5).
fn closest_on_triangle(p: &Vector3, a: &Vector3, b: &Vector3, c: &Vector3) -> (Vector3, bool) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, false);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, false);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), false);
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, false);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), false);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), false);
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), true)
}

impl TriangleMesh {
    pub fn from_stl_bytes(bytes: &[u8], path: &str) -> Result<Self, MeshError> {
        let malformed = |message: &str| MeshError::Malformed {
            path: path.to_string(),
            message: message.to_string(),
        };
        let is_ascii = bytes.starts_with(b"solid")
            && std::str::from_utf8(bytes).is_ok_and(|t| t.contains("facet"));
        let mut triangles = Vec::new();
        if is_ascii {
            let text = std::str::from_utf8(bytes).map_err(|_| malformed("not UTF-8"))?;
            let mut corner = Vec::with_capacity(3);
            for line in text.lines() {
                let mut words = line.split_whitespace();
                if words.next() == Some("vertex") {
                    let xyz: Vec<Real> = words
                        .map(|w| w.parse::<Real>())
                        .collect::<Result<_, _>>()
                        .map_err(|_| malformed("bad vertex"))?;
                    if xyz.len() != 3 {
                        return Err(malformed("vertex needs 3 coordinates"));
                    }
                    corner.push(Vector3::new(xyz[0], xyz[1], xyz[2]));
                    if corner.len() == 3 {
                        triangles.push([corner[0], corner[1], corner[2]]);
                        corner.clear();
                    }
                }
            }
        } else {
            if bytes.len() < 84 {
                return Err(malformed("shorter than a binary STL header"));
            }
            let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
            if bytes.len() < 84 + count * 50 {
                return Err(malformed("truncated binary STL"));
            }
            for t in 0..count {
                let base = 84 + t * 50 + 12;
                let f = |k: usize| {
                    let o = base + 4 * k;
                    f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as Real
                };
                triangles.push([
                    Vector3::new(f(0), f(1), f(2)),
                    Vector3::new(f(3), f(4), f(5)),
                    Vector3::new(f(6), f(7), f(8)),
                ]);
            }
        }
        if triangles.is_empty() {
            return Err(malformed("no triangles"));
        }
        Ok(Self { triangles })
    }

    pub fn from_stl_file(path: &std::path::Path) -> Result<Self, MeshError> {
        let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_stl_bytes(&bytes, &path.display().to_string())
    }

    pub fn translate(&mut self, displacement: &Vector3) {
        for t in &mut self.triangles {
            for v in t.iter_mut() {
                *v += displacement;
            }
        }
    }

    pub fn area(&self) -> Real {
        self.triangles
            .iter()
            .map(|[a, b, c]| 0.5 * (b - a).cross(&(c - a)).norm())
            .sum()
    }

    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        let mut best: Option<WallPoint> = None;
        for [a, b, c] in &self.triangles {
            let face_normal = (b - a).cross(&(c - a)).normalize();
            let signed = (centre - a).dot(&face_normal);
            if signed.abs() > range {
                continue;
            }
            let (q, interior) = closest_on_triangle(centre, a, b, c);
            let candidate = if interior {
                WallPoint {
                    distance: signed,
                    normal: face_normal,
                    point: q,
                    segment: 0,
                }
            } else {
                let offset = centre - q;
                let distance = offset.norm();
                if signed < 0.0 || distance > range || distance == 0.0 {
                    continue;
                }
                WallPoint {
                    distance,
                    normal: offset / distance,
                    point: q,
                    segment: 0,
                }
            };
            if best.is_none_or(|b| candidate.distance < b.distance) {
                best = Some(candidate);
            }
        }
        best
    }
}
