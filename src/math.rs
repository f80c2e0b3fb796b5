//! Scalar and vector types shared by the whole crate.

/// Every physical quantity is stored in double precision (SI units).
pub type Real = f64;
/// A 3D vector in SI units.
pub type Vector3 = nalgebra::Vector3<Real>;

/// Shorthand constructor.
#[inline(always)]
pub fn vec3(x: Real, y: Real, z: Real) -> Vector3 {
    Vector3::new(x, y, z)
}

/// Unit vector, or zero when `v` has no length (avoids NaN for coincident points).
#[inline(always)]
pub fn normalize_or_zero(v: Vector3) -> Vector3 {
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        Vector3::zeros()
    }
}
