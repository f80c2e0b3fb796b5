//! The vector spaces the contact law runs in: full 3D, or the x–z plane of planar mode, where
//! every y component of a position, velocity or force and every x and z component of an
//! angular velocity is identically zero. The planar space drops those zeros instead of
//! multiplying by them (adding or multiplying exact zeros changes nothing), and keeps a
//! contact's tangential quantities as one number along the tangent t = ŷ × n, the whole
//! tangent plane of a planar contact: the spring then turns with the contact exactly and for
//! free, where 3D projects it and restores its length. On planar input it computes the 3D
//! law's numbers to rounding, with well under half the arithmetic.

use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use crate::math::{Real, Vector3};

/// What the contact law needs of a vector.
pub trait ContactVector:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<Real, Output = Self>
    + AddAssign
    + SubAssign
    + Send
    + Sync
    + std::fmt::Debug
{
    fn zeros() -> Self;
    fn dot(&self, other: &Self) -> Real;
    #[inline(always)]
    fn norm_squared(&self) -> Real {
        self.dot(self)
    }
}

impl ContactVector for Vector3 {
    #[inline(always)]
    fn zeros() -> Self {
        Vector3::zeros()
    }
    #[inline(always)]
    fn dot(&self, other: &Self) -> Real {
        self.x * other.x + self.y * other.y + self.z * other.z
    }
}

/// An angular quantity about y (planar mode) is one number.
impl ContactVector for Real {
    #[inline(always)]
    fn zeros() -> Self {
        0.0
    }
    #[inline(always)]
    fn dot(&self, other: &Self) -> Real {
        self * other
    }
}

/// A vector of the x–z plane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlaneVector {
    pub x: Real,
    pub z: Real,
}

impl ContactVector for PlaneVector {
    #[inline(always)]
    fn zeros() -> Self {
        Self { x: 0.0, z: 0.0 }
    }
    #[inline(always)]
    fn dot(&self, other: &Self) -> Real {
        self.x * other.x + self.z * other.z
    }
}

impl Add for PlaneVector {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            x: self.x + o.x,
            z: self.z + o.z,
        }
    }
}

impl Sub for PlaneVector {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self {
            x: self.x - o.x,
            z: self.z - o.z,
        }
    }
}

impl Neg for PlaneVector {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self {
            x: -self.x,
            z: -self.z,
        }
    }
}

impl Mul<Real> for PlaneVector {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: Real) -> Self {
        Self {
            x: self.x * s,
            z: self.z * s,
        }
    }
}

impl AddAssign for PlaneVector {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        self.x += o.x;
        self.z += o.z;
    }
}

impl SubAssign for PlaneVector {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        self.x -= o.x;
        self.z -= o.z;
    }
}

/// A space: its linear and angular vector types and the products that mix them.
pub trait Space: Copy + Send + Sync + 'static {
    /// The x–z plane of planar mode (else full 3D).
    const PLANAR: bool;
    /// Positions, velocities, forces.
    type Linear: ContactVector;
    /// Angular velocities, torques.
    type Angular: ContactVector;
    /// Coordinates in a contact's tangent plane (tangential velocity, spring, force): a 3D
    /// vector in the plane normal to n; in planar mode one number, along t = ŷ × n.
    type Tangent: ContactVector;

    fn linear(v: &Vector3) -> Self::Linear;
    fn angular(w: &Vector3) -> Self::Angular;
    fn linear_to_3d(v: Self::Linear) -> Vector3;
    fn angular_to_3d(w: Self::Angular) -> Vector3;
    /// ω × n: the velocity of a point at unit distance along n on a body spinning at ω.
    fn spin_velocity(w: Self::Angular, n: Self::Linear) -> Self::Linear;
    /// n × f: the moment of f about a point at unit distance behind it along n.
    fn moment(n: Self::Linear, f: Self::Linear) -> Self::Angular;
    /// The part of ω about axes in the contact plane (rolling, not twisting about n).
    fn rolling_part(w: Self::Angular, n: Self::Linear) -> Self::Angular;
    /// The normal used when two centres coincide.
    fn fallback_normal() -> Self::Linear;
    /// Adds `v` to a 3D sum, touching only the components the space has (the others stay
    /// as they are: zero in planar mode).
    fn add_linear(sum: &mut Vector3, v: Self::Linear);
    fn add_angular(sum: &mut Vector3, w: Self::Angular);
    /// The tangential part of v, whose normal part is `normal_part` = v·n.
    fn tangential_part(v: Self::Linear, n: Self::Linear, normal_part: Real) -> Self::Tangent;
    /// A tangent-plane quantity as a vector of the space.
    fn from_tangent(t: Self::Tangent, n: Self::Linear) -> Self::Linear;
    /// n × f for f in the tangent plane: the moment of a tangential force about a point at
    /// unit distance behind the contact along n.
    fn tangential_moment(n: Self::Linear, f: Self::Tangent) -> Self::Angular;
    /// A stored spring (its 3D form, as the contact history keeps it) and back.
    fn spring(stored: &Vector3) -> Self::Tangent;
    fn spring_to_3d(s: Self::Tangent) -> Vector3;
    /// Carries a spring of the previous step's tangent plane into the plane of n, keeping
    /// its length.
    fn carry_spring(s: Self::Tangent, n: Self::Linear) -> Self::Tangent;
}

/// Full 3D.
#[derive(Clone, Copy, Debug)]
pub struct Space3;

impl Space for Space3 {
    const PLANAR: bool = false;
    type Linear = Vector3;
    type Angular = Vector3;
    type Tangent = Vector3;
    #[inline(always)]
    fn linear(v: &Vector3) -> Vector3 {
        *v
    }
    #[inline(always)]
    fn angular(w: &Vector3) -> Vector3 {
        *w
    }
    #[inline(always)]
    fn linear_to_3d(v: Vector3) -> Vector3 {
        v
    }
    #[inline(always)]
    fn angular_to_3d(w: Vector3) -> Vector3 {
        w
    }
    #[inline(always)]
    fn spin_velocity(w: Vector3, n: Vector3) -> Vector3 {
        w.cross(&n)
    }
    #[inline(always)]
    fn moment(n: Vector3, f: Vector3) -> Vector3 {
        n.cross(&f)
    }
    #[inline(always)]
    fn rolling_part(w: Vector3, n: Vector3) -> Vector3 {
        w - n * n.dot(&w)
    }
    #[inline(always)]
    fn fallback_normal() -> Vector3 {
        Vector3::z()
    }
    #[inline(always)]
    fn add_linear(sum: &mut Vector3, v: Vector3) {
        *sum += v;
    }
    #[inline(always)]
    fn add_angular(sum: &mut Vector3, w: Vector3) {
        *sum += w;
    }
    #[inline(always)]
    fn tangential_part(v: Vector3, n: Vector3, normal_part: Real) -> Vector3 {
        v - n * normal_part
    }
    #[inline(always)]
    fn from_tangent(t: Vector3, _n: Vector3) -> Vector3 {
        t
    }
    #[inline(always)]
    fn tangential_moment(n: Vector3, f: Vector3) -> Vector3 {
        n.cross(&f)
    }
    #[inline(always)]
    fn spring(stored: &Vector3) -> Vector3 {
        *stored
    }
    #[inline(always)]
    fn spring_to_3d(s: Vector3) -> Vector3 {
        s
    }
    /// The contact plane turns as the bodies roll: the spring is projected onto it and its
    /// length restored by √(|s|²/|p|²) = 1/√(1 − r), r = (n·s)²/|s|². Between two steps the
    /// normal turns by a tiny angle, r is of order 1e-12, and the series 1 + r/2 + 3r²/8 is
    /// exact to rounding; 1/|s|² does not depend on n, so the one division overlaps the
    /// distance computation instead of lengthening the chain every contact waits for.
    #[inline(always)]
    fn carry_spring(s: Vector3, n: Vector3) -> Vector3 {
        let length_sq = s.norm_squared();
        if length_sq > 0.0 {
            let inverse_length_sq = 1.0 / length_sq;
            let along_normal = n.dot(&s);
            let projected = s - n * along_normal;
            let r = along_normal * along_normal * inverse_length_sq;
            if r < SERIES_LIMIT {
                projected * (1.0 + r * (0.5 + 0.375 * r))
            } else {
                // A large turn (a spring nearly along n): the exact factor from |p|² summed
                // directly, which keeps the direction when |s|² − (n·s)² would cancel.
                let projected_sq = projected.norm_squared();
                if projected_sq > 0.0 {
                    projected * (length_sq / projected_sq).sqrt()
                } else {
                    Vector3::zeros()
                }
            }
        } else {
            s
        }
    }
}

/// Below this r = (n·s)²/|s|² the series for the length-restoring factor is exact to rounding
/// (its first omitted term, 5r³/16, is below 4e-16).
const SERIES_LIMIT: Real = 1e-5;

/// The x–z plane, rotation about y only (planar mode).
#[derive(Clone, Copy, Debug)]
pub struct Planar;

impl Space for Planar {
    const PLANAR: bool = true;
    type Linear = PlaneVector;
    type Angular = Real;
    type Tangent = Real;
    #[inline(always)]
    fn linear(v: &Vector3) -> PlaneVector {
        PlaneVector { x: v.x, z: v.z }
    }
    #[inline(always)]
    fn angular(w: &Vector3) -> Real {
        w.y
    }
    #[inline(always)]
    fn linear_to_3d(v: PlaneVector) -> Vector3 {
        Vector3::new(v.x, 0.0, v.z)
    }
    #[inline(always)]
    fn angular_to_3d(w: Real) -> Vector3 {
        Vector3::new(0.0, w, 0.0)
    }
    #[inline(always)]
    fn spin_velocity(w: Real, n: PlaneVector) -> PlaneVector {
        // (0, ω, 0) × (nx, 0, nz) = (ω nz, 0, −ω nx)
        PlaneVector {
            x: w * n.z,
            z: -(w * n.x),
        }
    }
    #[inline(always)]
    fn moment(n: PlaneVector, f: PlaneVector) -> Real {
        // (nx, 0, nz) × (fx, 0, fz) = (0, nz fx − nx fz, 0)
        n.z * f.x - n.x * f.z
    }
    #[inline(always)]
    fn rolling_part(w: Real, _n: PlaneVector) -> Real {
        // The y axis lies in every contact plane of the x–z plane.
        w
    }
    #[inline(always)]
    fn fallback_normal() -> PlaneVector {
        PlaneVector { x: 0.0, z: 1.0 }
    }
    #[inline(always)]
    fn add_linear(sum: &mut Vector3, v: PlaneVector) {
        sum.x += v.x;
        sum.z += v.z;
    }
    #[inline(always)]
    fn add_angular(sum: &mut Vector3, w: Real) {
        sum.y += w;
    }
    #[inline(always)]
    fn tangential_part(v: PlaneVector, n: PlaneVector, _normal_part: Real) -> Real {
        // t = ŷ × n = (nz, 0, −nx)
        v.x * n.z - v.z * n.x
    }
    #[inline(always)]
    fn from_tangent(t: Real, n: PlaneVector) -> PlaneVector {
        PlaneVector {
            x: t * n.z,
            z: -(t * n.x),
        }
    }
    #[inline(always)]
    fn tangential_moment(_n: PlaneVector, f: Real) -> Real {
        // n × (f t) = f (n × (ŷ × n)) = f ŷ for a unit n.
        f
    }
    /// The signed length is kept in x (y and z stay zero).
    #[inline(always)]
    fn spring(stored: &Vector3) -> Real {
        stored.x
    }
    #[inline(always)]
    fn spring_to_3d(s: Real) -> Vector3 {
        Vector3::new(s, 0.0, 0.0)
    }
    /// The tangent plane of a planar contact is a line that turns with n: a spring measured
    /// along it is carried into the new one as it is, length kept exactly.
    #[inline(always)]
    fn carry_spring(s: Real, _n: PlaneVector) -> Real {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The planar products are the 3D ones restricted to planar input.
    #[test]
    fn planar_products_match_3d() {
        let n = Vector3::new(0.6, 0.0, -0.8);
        let f = Vector3::new(-1.5, 0.0, 2.25);
        let w = Vector3::new(0.0, 3.5, 0.0);
        let (pn, pf) = (Planar::linear(&n), Planar::linear(&f));
        assert_eq!(
            Planar::linear_to_3d(Planar::spin_velocity(Planar::angular(&w), pn)),
            Space3::spin_velocity(w, n)
        );
        assert_eq!(
            Planar::angular_to_3d(Planar::moment(pn, pf)),
            Space3::moment(n, f)
        );
        assert_eq!(
            Planar::angular_to_3d(Planar::rolling_part(Planar::angular(&w), pn)),
            Space3::rolling_part(w, n)
        );
        assert_eq!(pn.dot(&pf), n.dot(&f));
    }
}
