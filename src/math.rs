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

/// The larger of two values for the hot loops: one `maxsd`, where `f64::max` spends several
/// instructions on NaN rules (NaNs are caught separately, by [`all_finite`]).
#[inline(always)]
pub fn larger(a: Real, b: Real) -> Real {
    if a > b {
        a
    } else {
        b
    }
}

/// True when every component of every vector is finite: x·0 is 0 for finite x and NaN for
/// ±∞ or NaN, so one sum of products answers for all of them.
#[inline(always)]
pub fn all_finite(vectors: &[&Vector3]) -> bool {
    let mut zero = 0.0;
    for v in vectors {
        zero += v.x * 0.0 + v.y * 0.0 + v.z * 0.0;
    }
    zero == 0.0
}
