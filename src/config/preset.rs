//! `preset`: the paper's contact parameters as given (`paper`), or `live`, a documented accuracy
//! trade for real time (issue #18, validation in `docs/preset_live.md`).
//!
//! `live` scales every contact stiffness (normal and tangential, particle–particle and
//! particle–wall; Young's modulus under Hertz–Mindlin) by [`LIVE_STIFFNESS_FACTOR`]. The
//! collision time grows as 1/√factor, so the time step can grow with it: it is set to
//! t_c/[`LIVE_STEPS_PER_COLLISION`] of the fastest contact at the softened stiffness. The
//! dashpots are rescaled so that every contact keeps the paper's coefficient of restitution:
//! a mass-specific γ (1/s) or an absolute c (N·s/m) both scale as √factor, since the damping
//! ratio ζ = γ/(2ω₀) = c/(2√(k m)) and ω₀ ∝ √k; a restitution is kept as it is. Everything
//! else is the configuration's.
//!
//! The fill is settled under the paper preset's contacts ([`Config::fill_config`]): the same
//! fill, from the same cache, as a paper run's; the softened law takes over when it is settled.
//!
//! The preset is resolved once, when `simulate` or the node starts
//! ([`Config::with_preset_applied`]): the values they then report (summary, parameters) are
//! the ones the solver uses.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::materials::PairLaw;

use super::{Config, ContactPairConfig, DampingUnit};

/// Factor on every contact stiffness of the `live` preset, chosen by measurement
/// (`docs/preset_live.md`): the softest factor at which the discharge rate, hopper pressures,
/// maximum overlap and low-speed zone stay within the bounds of the paper preset.
pub const LIVE_STIFFNESS_FACTOR: f64 = 0.3;

/// The `live` time step is t_c / this, of the fastest contact at the softened stiffness: about
/// the paper's t_c/27, inside the t_c/20 warning and the t_c/10 refusal.
pub const LIVE_STEPS_PER_COLLISION: f64 = 25.0;

/// The `preset` key.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The contact parameters and time step as configured (the paper's by default).
    #[default]
    Paper,
    /// Stiffness × [`LIVE_STIFFNESS_FACTOR`], restitution kept, Δt = t_c/[`LIVE_STEPS_PER_COLLISION`].
    Live,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Live => "live",
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The contacts and time step a softened configuration was made from: the fill is settled
/// with them (the same fill as the paper preset's, and a soft contact would not survive the
/// fill's free-fall impacts), then the softened law takes over for the discharge.
#[derive(Clone, Debug, PartialEq)]
pub struct PresetBase {
    pub contact: super::ContactConfig,
    pub time_step_s: f64,
}

impl Config {
    /// The configuration the fill is made with, when it is not this one (a softened one).
    pub fn fill_config(&self) -> Option<Self> {
        self.preset_base.as_ref().map(|base| Self {
            contact: base.contact.clone(),
            time_step_s: base.time_step_s,
            preset: Preset::Paper,
            preset_base: None,
            ..self.clone()
        })
    }

    /// The configuration the solver runs: itself under `paper`, softened under `live`.
    /// Call once, after every override (a second call under `live` would soften twice).
    pub fn with_preset_applied(&self) -> Result<Self, ConfigError> {
        match self.preset {
            Preset::Paper => Ok(self.clone()),
            Preset::Live => self.softened(LIVE_STIFFNESS_FACTOR, LIVE_STEPS_PER_COLLISION),
        }
    }

    /// Every contact stiffness × `factor`, the dashpots rescaled to keep each contact's
    /// restitution, and the time step t_c/`steps_per_collision` of the fastest contact after
    /// softening. The building block of the `live` preset, public so that other factors can be
    /// measured against it (the validation sweep of `docs/preset_live.md`).
    pub fn softened(&self, factor: f64, steps_per_collision: f64) -> Result<Self, ConfigError> {
        if !(factor > 0.0 && factor <= 1.0) {
            return Err(ConfigError::OutOfRange {
                key: "preset (stiffness factor)".into(),
                value: factor.to_string(),
                range: "(0, 1]".into(),
            });
        }
        if !(steps_per_collision.is_finite() && steps_per_collision >= 10.0) {
            return Err(ConfigError::OutOfRange {
                key: "preset (steps per collision)".into(),
                value: steps_per_collision.to_string(),
                range: "[10, ∞): the time step is refused above t_c/10".into(),
            });
        }
        let mut soft = self.clone();
        soft.preset_base = Some(self.preset_base.clone().unwrap_or(PresetBase {
            contact: self.contact.clone(),
            time_step_s: self.time_step_s,
        }));
        let damping_scale = factor.sqrt();
        let soften = |pair: &mut ContactPairConfig| {
            pair.normal_stiffness_n_per_m *= factor;
            pair.tangential_stiffness_n_per_m *= factor;
            pair.youngs_modulus_pa *= factor;
            match pair.normal_damping_unit {
                DampingUnit::PerS | DampingUnit::NSPerM => pair.normal_damping *= damping_scale,
                DampingUnit::Restitution => {}
            }
        };
        soften(&mut soft.contact.particle_particle);
        soften(&mut soft.contact.particle_wall);
        let collision_time = soft.shortest_collision_time()?;
        soft.time_step_s = collision_time / steps_per_collision;
        Ok(soft)
    }

    /// Collision time of the fastest contact: the lightest sphere against its like (m/2, r/2)
    /// or a wall (m, r), as the solver's time-step check takes it.
    pub fn shortest_collision_time(&self) -> Result<f64, ConfigError> {
        let radius = 0.5 * self.min_diameter_m();
        let mass = self.particles.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let speed = self.contact.hertz_reference_speed_m_per_s;
        let law = |pair: &ContactPairConfig, key: &str| {
            PairLaw::from_config(self.contact.model, pair, key)
        };
        let pp = law(&self.contact.particle_particle, "contact.particle_particle")?;
        let pw = law(&self.contact.particle_wall, "contact.particle_wall")?;
        [
            pp.collision_time(mass / 2.0, radius / 2.0, speed),
            pw.collision_time(mass, radius, speed),
        ]
        .into_iter()
        .flatten()
        .reduce(f64::min)
        .ok_or_else(|| ConfigError::OutOfRange {
            key: "contact.particle_particle.normal_damping".into(),
            value: self.contact.particle_particle.normal_damping.to_string(),
            range: "underdamped contacts (an overdamped one has no collision time to scale the time step by)"
                .into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ContactModelKind;
    use crate::materials::NormalDamping;

    /// Restitution of a linear contact of effective mass m: e = exp(−η t_c).
    fn restitution(config: &Config, wall: bool) -> f64 {
        let pair = if wall {
            &config.contact.particle_wall
        } else {
            &config.contact.particle_particle
        };
        let law = PairLaw::from_config(config.contact.model, pair, "k").unwrap();
        let radius = 0.003;
        let mass = 1033.0 * 4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius;
        let m = if wall { mass } else { mass / 2.0 };
        let tc = law.collision_time(m, radius, 1.0).unwrap();
        let eta = match law.normal_damping {
            NormalDamping::MassSpecific(g) => g / 2.0,
            NormalDamping::Absolute(c) => c / (2.0 * m),
            NormalDamping::Restitution { restitution, .. } => return restitution,
        };
        (-eta * tc).exp()
    }

    #[test]
    fn live_softens_the_stiffness_and_keeps_the_restitution() {
        let paper = Config::paper();
        let mut live = paper.clone();
        live.preset = Preset::Live;
        let live = live.with_preset_applied().unwrap();
        let f = LIVE_STIFFNESS_FACTOR;
        let (p, l) = (&paper.contact, &live.contact);
        for (a, b) in [
            (&p.particle_particle, &l.particle_particle),
            (&p.particle_wall, &l.particle_wall),
        ] {
            assert!((b.normal_stiffness_n_per_m / a.normal_stiffness_n_per_m - f).abs() < 1e-12);
            assert!(
                (b.tangential_stiffness_n_per_m / a.tangential_stiffness_n_per_m - f).abs() < 1e-12
            );
            assert_eq!(a.friction, b.friction);
        }
        for wall in [false, true] {
            let (ep, el) = (restitution(&paper, wall), restitution(&live, wall));
            assert!(
                ep < 1.0 && (ep - el).abs() < 1e-12,
                "wall {wall}: e {ep} -> {el}"
            );
        }
        // Everything but the contact stiffness, damping and time step is the paper's.
        let mut rest = live.clone();
        rest.contact = paper.contact.clone();
        rest.time_step_s = paper.time_step_s;
        rest.preset = Preset::Paper;
        rest.preset_base = None;
        assert_eq!(rest, paper);
        // The fill is the paper's, also after a key was set.
        assert_eq!(live.fill_config().unwrap(), paper);
        let mut changed = live.clone();
        changed
            .set_parameter("solver.threads", &crate::config::ParameterValue::Integer(1))
            .unwrap();
        assert!(changed.fill_config().is_some());
        assert!(paper.fill_config().is_none());
    }

    #[test]
    fn live_time_step_is_the_stated_fraction_of_the_new_collision_time() {
        let mut live = Config::paper();
        live.preset = Preset::Live;
        let live = live.with_preset_applied().unwrap();
        let tc = live.shortest_collision_time().unwrap();
        assert!((tc / live.time_step_s - LIVE_STEPS_PER_COLLISION).abs() < 1e-9);
        // t_c ∝ 1/√k: the step grows by 1/√factor, times the change of fraction (paper t_c/27).
        let paper = Config::paper();
        let paper_tc = paper.shortest_collision_time().unwrap();
        assert!((tc / paper_tc - LIVE_STIFFNESS_FACTOR.powf(-0.5)).abs() < 1e-6);
        assert!(live.time_step_s > paper.time_step_s);
    }

    #[test]
    fn paper_is_the_configuration_as_given() {
        let mut config = Config::paper();
        config.contact.particle_particle.normal_stiffness_n_per_m = 1.0e5;
        assert_eq!(config.with_preset_applied().unwrap(), config);
    }

    #[test]
    fn restitution_dashpots_and_hertz_are_softened_too() {
        let mut config = Config::paper();
        config.contact.particle_particle.normal_damping_unit = DampingUnit::Restitution;
        config.contact.particle_particle.normal_damping = 0.8;
        let soft = config.softened(0.1, 25.0).unwrap();
        assert_eq!(soft.contact.particle_particle.normal_damping, 0.8);
        config.contact.model = ContactModelKind::HertzMindlin;
        let soft = config.softened(0.1, 25.0).unwrap();
        let ratio = soft.contact.particle_wall.youngs_modulus_pa
            / config.contact.particle_wall.youngs_modulus_pa;
        assert!((ratio - 0.1).abs() < 1e-12);
        assert!(soft.time_step_s > 0.0);
    }

    #[test]
    fn a_factor_out_of_range_is_refused_by_name() {
        let config = Config::paper();
        for f in [0.0, -1.0, 1.5, f64::NAN] {
            let e = config.softened(f, 25.0).unwrap_err().to_string();
            assert!(
                e.contains("stiffness factor") && e.contains("(0, 1]"),
                "{e}"
            );
        }
        let e = config.softened(0.1, 5.0).unwrap_err().to_string();
        assert!(e.contains("t_c/10"), "{e}");
    }

    #[test]
    fn the_preset_key_takes_paper_or_live_only() {
        let mut config = Config::paper();
        config.apply_override("preset=live").unwrap();
        assert_eq!(config.preset, Preset::Live);
        let e = config
            .apply_override("preset=fast")
            .unwrap_err()
            .to_string();
        assert!(e.contains("preset") && e.contains("paper, live"), "{e}");
        assert!(!Config::parameter_info("preset").unwrap().live);
    }
}
