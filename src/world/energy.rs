//! Energies of a world, for conservation checks.

use crate::materials::ElasticLaw;
use crate::math::Real;

use super::World;

impl World {
    /// Elastic energy stored in the normal springs of the linear law (for energy checks).
    pub fn normal_spring_energy(&self) -> Real {
        let mut energy = 0.0;
        for (i, j, overlap) in self.pair_overlaps() {
            if overlap > 0.0 {
                if let ElasticLaw::Linear {
                    normal_stiffness, ..
                } = self
                    .materials
                    .particle_pair(self.particles.material[i], self.particles.material[j])
                    .elastic
                {
                    energy += 0.5 * normal_stiffness * overlap * overlap;
                }
            }
        }
        for i in 0..self.particles.len() {
            if !self.particles.is_active(i) {
                continue;
            }
            for wall in &self.walls.walls {
                if !wall.enabled {
                    continue;
                }
                if let Some(hit) = wall
                    .geometry
                    .closest_point(&self.particles.position[i], self.particles.radius[i])
                {
                    let overlap = self.particles.radius[i] - hit.distance;
                    if overlap > 0.0 {
                        if let ElasticLaw::Linear {
                            normal_stiffness, ..
                        } = self
                            .materials
                            .wall_pair(self.particles.material[i], wall.material)
                            .elastic
                        {
                            energy += 0.5 * normal_stiffness * overlap * overlap;
                        }
                    }
                }
            }
        }
        energy
    }

    /// Gravitational potential energy of the active particles (zero at z = 0).
    pub fn gravitational_energy(&self) -> Real {
        (0..self.particles.len())
            .filter(|&i| self.particles.is_active(i))
            .map(|i| {
                -self.particles.mass[i] * self.settings.gravity.dot(&self.particles.position[i])
            })
            .sum()
    }
}
