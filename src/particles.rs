//! The particle set: structure-of-arrays state of every sphere.

use serde::{Deserialize, Serialize};

use crate::math::{Real, Vector3};

/// Flag bits stored per particle in [`ParticleSet::flags`].
pub mod flags {
    /// The particle takes part in the simulation (inside the silo or falling out of it).
    pub const ACTIVE: u8 = 1;
    /// The particle left through the outlet and was removed.
    pub const DISCHARGED: u8 = 2;
    /// The particle has been re-inserted at the top at least once.
    pub const RECIRCULATED: u8 = 4;
}

/// Everything needed to add one sphere.
#[derive(Clone, Copy, Debug)]
pub struct ParticleSpec {
    pub position: Vector3,
    pub velocity: Vector3,
    pub radius: Real,
    pub density: Real,
    pub material: u16,
    /// Colour layer (paper Fig. 2a); 0 when unused.
    pub layer: u8,
}

/// Structure of arrays: index `i` in every vector is particle `i`. Indices are stable for the
/// life of a world: discharged particles are deactivated, never removed, so that contact
/// history keyed by index stays valid.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ParticleSet {
    pub position: Vec<Vector3>,
    pub velocity: Vec<Vector3>,
    pub angular_velocity: Vec<Vector3>,
    pub force: Vec<Vector3>,
    pub torque: Vec<Vector3>,
    pub radius: Vec<Real>,
    pub mass: Vec<Real>,
    pub inverse_mass: Vec<Real>,
    /// Solid sphere: I = 2/5 m r².
    pub moment_of_inertia: Vec<Real>,
    pub inverse_inertia: Vec<Real>,
    pub material: Vec<u16>,
    /// Permanent identifier (the insertion order).
    pub tag: Vec<u32>,
    pub layer: Vec<u8>,
    pub flags: Vec<u8>,
}

impl ParticleSet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Room for `n` spheres in every array: the set is filled once to its final size, and
    /// growth by doubling would leave up to half of each array unused.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            angular_velocity: Vec::with_capacity(n),
            force: Vec::with_capacity(n),
            torque: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            inverse_mass: Vec::with_capacity(n),
            moment_of_inertia: Vec::with_capacity(n),
            inverse_inertia: Vec::with_capacity(n),
            material: Vec::with_capacity(n),
            tag: Vec::with_capacity(n),
            layer: Vec::with_capacity(n),
            flags: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Adds a sphere and returns its index.
    pub fn add(&mut self, spec: ParticleSpec) -> usize {
        let index = self.len();
        let volume = 4.0 / 3.0 * std::f64::consts::PI * spec.radius.powi(3);
        let mass = spec.density * volume;
        let inertia = 0.4 * mass * spec.radius * spec.radius;
        self.position.push(spec.position);
        self.velocity.push(spec.velocity);
        self.angular_velocity.push(Vector3::zeros());
        self.force.push(Vector3::zeros());
        self.torque.push(Vector3::zeros());
        self.radius.push(spec.radius);
        self.mass.push(mass);
        self.inverse_mass.push(1.0 / mass);
        self.moment_of_inertia.push(inertia);
        self.inverse_inertia.push(1.0 / inertia);
        self.material.push(spec.material);
        self.tag.push(index as u32);
        self.layer.push(spec.layer);
        self.flags.push(flags::ACTIVE);
        index
    }

    #[inline(always)]
    pub fn is_active(&self, i: usize) -> bool {
        self.flags[i] & flags::ACTIVE != 0
    }

    /// Number of particles that take part in the simulation.
    pub fn active_count(&self) -> usize {
        self.flags
            .iter()
            .filter(|f| **f & flags::ACTIVE != 0)
            .count()
    }

    /// Takes a particle out of the simulation (it keeps its index).
    pub fn deactivate(&mut self, i: usize) {
        self.flags[i] = (self.flags[i] & !flags::ACTIVE) | flags::DISCHARGED;
        self.velocity[i] = Vector3::zeros();
        self.angular_velocity[i] = Vector3::zeros();
        self.force[i] = Vector3::zeros();
        self.torque[i] = Vector3::zeros();
    }

    /// Total mass of the active particles.
    pub fn active_mass(&self) -> Real {
        (0..self.len())
            .filter(|&i| self.is_active(i))
            .map(|i| self.mass[i])
            .sum()
    }

    /// Translational plus rotational kinetic energy of the active particles.
    pub fn kinetic_energy(&self) -> Real {
        (0..self.len())
            .filter(|&i| self.is_active(i))
            .map(|i| {
                0.5 * self.mass[i] * self.velocity[i].norm_squared()
                    + 0.5 * self.moment_of_inertia[i] * self.angular_velocity[i].norm_squared()
            })
            .sum()
    }

    /// Bytes the arrays hold (their capacity), for the memory budget.
    pub fn heap_bytes(&self) -> usize {
        fn bytes<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        bytes(&self.position)
            + bytes(&self.velocity)
            + bytes(&self.angular_velocity)
            + bytes(&self.force)
            + bytes(&self.torque)
            + bytes(&self.radius)
            + bytes(&self.mass)
            + bytes(&self.inverse_mass)
            + bytes(&self.moment_of_inertia)
            + bytes(&self.inverse_inertia)
            + bytes(&self.material)
            + bytes(&self.tag)
            + bytes(&self.layer)
            + bytes(&self.flags)
    }

    pub fn max_radius(&self) -> Real {
        self.radius.iter().cloned().fold(0.0, Real::max)
    }

    pub fn min_radius(&self) -> Real {
        self.radius.iter().cloned().fold(Real::INFINITY, Real::min)
    }
}
