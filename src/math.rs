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

/// True when every component of every vector is finite, from one sum of the components: ±∞
/// or NaN in any makes the sum ±∞ or NaN. A sum beyond 1.8e308 also counts as not finite (no
/// healthy bed has one). Half the instructions of a product per component.
#[inline(always)]
pub fn all_finite(vectors: &[&Vector3]) -> bool {
    let mut sum = 0.0;
    for v in vectors {
        sum += v.x + v.y + v.z;
    }
    sum * 0.0 == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_sees_every_non_finite_component() {
        let finite = Vector3::new(1e300, -2.5, 0.0);
        assert!(all_finite(&[&finite, &Vector3::new(-1e300, 3.0, -0.0)]));
        for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY] {
            for k in 0..3 {
                let mut v = Vector3::new(0.1, 0.2, 0.3);
                v[k] = bad;
                assert!(!all_finite(&[&finite, &v]), "{bad} at {k}");
                assert!(!all_finite(&[&v, &finite]), "{bad} at {k}, first");
            }
        }
        // +∞ and −∞ in one sum give NaN: still not finite.
        let (up, down) = (
            Vector3::new(Real::INFINITY, 0.0, 0.0),
            Vector3::new(0.0, Real::NEG_INFINITY, 0.0),
        );
        assert!(!all_finite(&[&up, &down]));
    }
}
