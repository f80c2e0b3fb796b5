//! Material pairs: the contact parameters of every (particle material, particle material) and
//! (particle material, wall material) pair, with the damping conversions.

use serde::{Deserialize, Serialize};

use crate::math::Real;

/// How the normal dashpot is specified.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum NormalDamping {
    /// force = c·v (N·s/m).
    Absolute(Real),
    /// force = γ·m_eff·v (1/s), the LAMMPS gran/hooke convention.
    MassSpecific(Real),
    /// Coefficient of restitution e; the dashpot is derived per contact from m_eff and k_n
    /// through the damping ratio ζ(e), worked out once ([`NormalDamping::restitution`])
    /// rather than with a logarithm and a root in every contact.
    Restitution {
        restitution: Real,
        damping_ratio: Real,
    },
}

impl NormalDamping {
    pub fn restitution(restitution: Real) -> Self {
        Self::Restitution {
            restitution,
            damping_ratio: damping_ratio_from_restitution(restitution),
        }
    }
}

/// Damping ratio ζ = −ln e / √(π² + ln² e) of a linear spring–dashpot with restitution e.
pub fn damping_ratio_from_restitution(restitution: Real) -> Real {
    if restitution >= 1.0 {
        return 0.0;
    }
    let ln_e = restitution.ln();
    -ln_e / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt()
}

/// Which elastic law a pair uses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ElasticLaw {
    /// F_n = k_n δ, F_t = −k_t ξ.
    Linear {
        normal_stiffness: Real,
        tangential_stiffness: Real,
    },
    /// F_n = 4/3 E* √(R* δ) δ, tangential stiffness 8 G* √(R* δ) (Mindlin no-slip).
    Hertz {
        effective_youngs_modulus: Real,
        effective_shear_modulus: Real,
    },
}

/// Everything the contact law needs for one material pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairLaw {
    pub elastic: ElasticLaw,
    pub normal_damping: NormalDamping,
    /// Tangential dashpot relative to the normal one.
    pub tangential_damping_ratio: Real,
    pub friction: Real,
    pub rolling_friction: Real,
}

impl PairLaw {
    /// A frictionless, undamped linear law (tests and analytic checks).
    pub fn linear(
        normal_stiffness: Real,
        tangential_stiffness: Real,
        normal_damping: NormalDamping,
        friction: Real,
    ) -> Self {
        Self {
            elastic: ElasticLaw::Linear {
                normal_stiffness,
                tangential_stiffness,
            },
            normal_damping,
            tangential_damping_ratio: 0.0,
            friction,
            rolling_friction: 0.0,
        }
    }

    /// Duration of a binary collision for effective mass `effective_mass` and radius
    /// `effective_radius`: analytic for the linear law, Hertz's at `impact_speed` otherwise.
    /// `None` when the contact is overdamped (it never rebounds).
    pub fn collision_time(
        &self,
        effective_mass: Real,
        effective_radius: Real,
        impact_speed: Real,
    ) -> Option<Real> {
        match self.elastic {
            ElasticLaw::Linear {
                normal_stiffness, ..
            } => {
                let omega0_sq = normal_stiffness / effective_mass;
                let eta = match self.normal_damping {
                    NormalDamping::Absolute(c) => c / (2.0 * effective_mass),
                    NormalDamping::MassSpecific(gamma) => gamma / 2.0,
                    NormalDamping::Restitution { damping_ratio, .. } => {
                        damping_ratio * omega0_sq.sqrt()
                    }
                };
                let omega_sq = omega0_sq - eta * eta;
                (omega_sq > 0.0).then(|| std::f64::consts::PI / omega_sq.sqrt())
            }
            ElasticLaw::Hertz {
                effective_youngs_modulus,
                ..
            } => {
                // Elastic Hertz collision time, 2.87 (m*² / (R* E*² v))^(1/5).
                let base = effective_mass * effective_mass
                    / (effective_radius
                        * effective_youngs_modulus
                        * effective_youngs_modulus
                        * impact_speed);
                Some(2.868 * base.powf(0.2))
            }
        }
    }
}

/// The material pairs of a world: particle–particle by (material, material) and
/// particle–wall by (particle material, wall material).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MaterialTable {
    pub particle_materials: usize,
    pub wall_materials: usize,
    pub particle_particle: Vec<PairLaw>,
    pub particle_wall: Vec<PairLaw>,
}

impl MaterialTable {
    /// One particle material and one wall material.
    pub fn single(particle_particle: PairLaw, particle_wall: PairLaw) -> Self {
        Self {
            particle_materials: 1,
            wall_materials: 1,
            particle_particle: vec![particle_particle],
            particle_wall: vec![particle_wall],
        }
    }

    #[inline(always)]
    pub fn particle_pair(&self, a: u16, b: u16) -> &PairLaw {
        &self.particle_particle[a as usize * self.particle_materials + b as usize]
    }

    #[inline(always)]
    pub fn wall_pair(&self, particle: u16, wall: u16) -> &PairLaw {
        &self.particle_wall[particle as usize * self.wall_materials + wall as usize]
    }
}

/// Where the pair stage takes each particle pair's law from: the table, or one law known
/// when the stage starts. With one particle material, the linear law and no rolling
/// resistance (the paper's silo), the stage runs with [`UniformLinearLaw`]: the compiler then
/// sees the law's kind and drops the table lookup and the law's branches from every pair.
pub trait PairLaws: Copy {
    fn pair(&self, a: u16, b: u16) -> PairLaw;
}

impl PairLaws for &MaterialTable {
    #[inline(always)]
    fn pair(&self, a: u16, b: u16) -> PairLaw {
        *self.particle_pair(a, b)
    }
}

/// The one particle–particle law of a table with one particle material, when it is linear,
/// its dashpot mass-specific and without rolling resistance; it gives that law with the same
/// numbers, so results are the same to the bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformLinearLaw {
    pub(crate) normal_stiffness: Real,
    pub(crate) tangential_stiffness: Real,
    pub(crate) damping_per_mass: Real,
    pub(crate) tangential_damping_ratio: Real,
    pub(crate) friction: Real,
}

impl UniformLinearLaw {
    pub fn of(table: &MaterialTable) -> Option<Self> {
        if table.particle_materials != 1 {
            return None;
        }
        let law = table.particle_particle.first()?;
        match *law {
            PairLaw {
                elastic:
                    ElasticLaw::Linear {
                        normal_stiffness,
                        tangential_stiffness,
                    },
                normal_damping: NormalDamping::MassSpecific(damping_per_mass),
                tangential_damping_ratio,
                friction,
                rolling_friction: 0.0,
            } => Some(Self {
                normal_stiffness,
                tangential_stiffness,
                damping_per_mass,
                tangential_damping_ratio,
                friction,
            }),
            _ => None,
        }
    }
}

impl PairLaws for UniformLinearLaw {
    #[inline(always)]
    fn pair(&self, _: u16, _: u16) -> PairLaw {
        PairLaw {
            elastic: ElasticLaw::Linear {
                normal_stiffness: self.normal_stiffness,
                tangential_stiffness: self.tangential_stiffness,
            },
            normal_damping: NormalDamping::MassSpecific(self.damping_per_mass),
            tangential_damping_ratio: self.tangential_damping_ratio,
            friction: self.friction,
            rolling_friction: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The uniform law is taken only for the kind it stands for, and gives the table's law.
    #[test]
    fn uniform_linear_law_is_the_one_linear_law_of_the_table() {
        let mut law = PairLaw::linear(2e5, 5e4, NormalDamping::MassSpecific(80.0), 0.5);
        law.tangential_damping_ratio = 0.3;
        let table = MaterialTable::single(law, law);
        let uniform = UniformLinearLaw::of(&table).expect("linear, mass-specific, no rolling");
        assert_eq!(uniform.pair(0, 0), law);
        let refused = |table: &MaterialTable| UniformLinearLaw::of(table).is_none();
        let mut rolling = law;
        rolling.rolling_friction = 0.01;
        assert!(refused(&MaterialTable::single(rolling, law)));
        let mut restitution = law;
        restitution.normal_damping = NormalDamping::restitution(0.5);
        assert!(refused(&MaterialTable::single(restitution, law)));
        let mut hertz = law;
        hertz.elastic = ElasticLaw::Hertz {
            effective_youngs_modulus: 1e7,
            effective_shear_modulus: 4e6,
        };
        assert!(refused(&MaterialTable::single(hertz, law)));
        let two = MaterialTable {
            particle_materials: 2,
            wall_materials: 1,
            particle_particle: vec![law; 4],
            particle_wall: vec![law; 2],
        };
        assert!(refused(&two));
    }

    #[test]
    fn restitution_and_damping_ratio_round_trip() {
        for e in [0.1, 0.5, 0.9, 0.99] {
            let zeta = damping_ratio_from_restitution(e);
            // e = exp(−ζπ/√(1−ζ²))
            let back = (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
            assert!((back - e).abs() < 1e-12, "{e} -> {back}");
        }
    }
}
