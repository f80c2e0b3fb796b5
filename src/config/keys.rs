//! The key table: every dotted key's description, range and liveness ([`KEY_SPECS`]), the
//! table of [`ParameterInfo`] built from it and the defaults, and the walks of a JSON tree by
//! dotted key.

use serde_json::Value as Json;

use super::{Config, ParameterInfo, ParameterType};

struct KeySpec {
    key: &'static str,
    description: &'static str,
    range: Option<(f64, f64)>,
    choices: &'static [&'static str],
    live: bool,
}

const fn spec(
    key: &'static str,
    description: &'static str,
    range: Option<(f64, f64)>,
    live: bool,
) -> KeySpec {
    KeySpec {
        key,
        description,
        range,
        choices: &[],
        live,
    }
}

const fn choice(
    key: &'static str,
    description: &'static str,
    choices: &'static [&'static str],
) -> KeySpec {
    KeySpec {
        key,
        description,
        range: None,
        choices,
        live: false,
    }
}

pub(super) const POS: f64 = f64::MAX;

/// Description, range and liveness of every key: the single source for validation, `--help`
/// output and the ROS 2 parameter descriptors. A key missing here fails a test.
const KEY_SPECS: &[KeySpec] = &[
    choice(
        "silo.geometry",
        "planar slab (enforce2d) or cylindrical silo with conical hopper",
        &["planar", "cylindrical"],
    ),
    spec(
        "silo.width_m",
        "bin width (planar) or diameter (cylindrical), m",
        Some((0.05, 20.0)),
        false,
    ),
    spec(
        "silo.height_m",
        "total height, hopper included, m",
        Some((0.05, 50.0)),
        false,
    ),
    spec(
        "silo.hopper_angle_deg",
        "hopper wall angle measured from the horizontal, deg",
        Some((5.0, 85.0)),
        false,
    ),
    spec(
        "silo.outlet_width_m",
        "outlet width (planar) or diameter (cylindrical), m",
        Some((0.001, 10.0)),
        false,
    ),
    spec(
        "silo.depth_m",
        "planar slab depth for pressure, m (0 = one largest diameter)",
        Some((0.0, 10.0)),
        false,
    ),
    spec("insert.enabled", "inverted-cone insert present", None, true),
    spec(
        "insert.vertex_angle_deg",
        "insert vertex angle, deg",
        Some((10.0, 170.0)),
        true,
    ),
    spec(
        "insert.base_radius_m",
        "insert base half-width (planar) or radius (3D), m",
        Some((0.001, 5.0)),
        true,
    ),
    spec(
        "insert.height_above_orifice_m",
        "height of the insert base above the orifice plane, m",
        Some((0.0, 50.0)),
        true,
    ),
    choice("insert.apex", "vertex pointing up or down", &["up", "down"]),
    spec(
        "insert.max_translation_speed_m_per_s",
        "speed bound of a live height change, m/s",
        Some((1e-6, 10.0)),
        false,
    ),
    spec(
        "insert.max_angle_rate_deg_per_s",
        "rate bound of a live vertex-angle change, deg/s",
        Some((1e-6, 1000.0)),
        false,
    ),
    spec(
        "particles.count",
        "number of spheres",
        Some((1.0, 1.0e8)),
        false,
    ),
    spec(
        "particles.diameters_m",
        "sphere diameters, equal numbers of each, m",
        Some((1e-5, 1.0)),
        false,
    ),
    spec(
        "particles.density_kg_m3",
        "particle density, kg/m³",
        Some((1.0, 30000.0)),
        false,
    ),
    spec(
        "particles.size_scale",
        "factor on every diameter",
        Some((0.01, 100.0)),
        false,
    ),
    choice("contact.model", "contact law", &["linear", "hertz_mindlin"]),
    spec(
        "contact.hertz_reference_speed_m_per_s",
        "impact speed for the Hertz time-step check, m/s",
        Some((1e-3, 1000.0)),
        false,
    ),
    spec(
        "contact.particle_particle.normal_stiffness_n_per_m",
        "particle-particle normal stiffness k_n, N/m",
        Some((1e-3, 1e12)),
        false,
    ),
    spec(
        "contact.particle_particle.normal_damping",
        "particle-particle normal damping (unit in normal_damping_unit)",
        Some((0.0, 1e9)),
        false,
    ),
    choice(
        "contact.particle_particle.normal_damping_unit",
        "per_s: force = γ m_eff v; n_s_per_m: force = c v; restitution",
        &["per_s", "n_s_per_m", "restitution"],
    ),
    spec(
        "contact.particle_particle.tangential_stiffness_n_per_m",
        "particle-particle tangential stiffness k_s, N/m",
        Some((0.0, 1e12)),
        false,
    ),
    spec(
        "contact.particle_particle.tangential_damping_ratio",
        "tangential dashpot / normal dashpot",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.friction",
        "particle-particle friction coefficient μ",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.rolling_friction",
        "particle-particle rolling resistance μ_r",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_particle.youngs_modulus_pa",
        "Hertz–Mindlin Young's modulus, Pa",
        Some((1.0, 1e13)),
        false,
    ),
    spec(
        "contact.particle_particle.poisson_ratio",
        "Hertz–Mindlin Poisson ratio",
        Some((0.0, 0.5)),
        false,
    ),
    spec(
        "contact.particle_particle.restitution",
        "Hertz–Mindlin coefficient of restitution",
        Some((0.01, 1.0)),
        false,
    ),
    spec(
        "contact.particle_wall.normal_stiffness_n_per_m",
        "particle-wall normal stiffness k_n, N/m",
        Some((1e-3, 1e12)),
        false,
    ),
    spec(
        "contact.particle_wall.normal_damping",
        "particle-wall normal damping (unit in normal_damping_unit)",
        Some((0.0, 1e9)),
        false,
    ),
    choice(
        "contact.particle_wall.normal_damping_unit",
        "per_s: force = γ m_eff v; n_s_per_m: force = c v; restitution",
        &["per_s", "n_s_per_m", "restitution"],
    ),
    spec(
        "contact.particle_wall.tangential_stiffness_n_per_m",
        "particle-wall tangential stiffness k_s, N/m",
        Some((0.0, 1e12)),
        false,
    ),
    spec(
        "contact.particle_wall.tangential_damping_ratio",
        "tangential dashpot / normal dashpot",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.friction",
        "particle-wall friction coefficient μ",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.rolling_friction",
        "particle-wall rolling resistance μ_r",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "contact.particle_wall.youngs_modulus_pa",
        "Hertz–Mindlin Young's modulus, Pa",
        Some((1.0, 1e13)),
        false,
    ),
    spec(
        "contact.particle_wall.poisson_ratio",
        "Hertz–Mindlin Poisson ratio",
        Some((0.0, 0.5)),
        false,
    ),
    spec(
        "contact.particle_wall.restitution",
        "Hertz–Mindlin coefficient of restitution",
        Some((0.01, 1.0)),
        false,
    ),
    choice(
        "preset",
        "paper: contacts as configured; live: stiffness softened by a validated factor, restitution kept, dt a fixed fraction of t_c (docs/preset_live.md)",
        &["paper", "live"],
    ),
    spec(
        "time_step_s",
        "integration time step, s (refused above t_c/10)",
        Some((1e-12, 1.0)),
        false,
    ),
    spec(
        "gravity_m_per_s2",
        "gravitational acceleration (downward), m/s²",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "solver.skin_fraction",
        "Verlet skin / smallest diameter",
        Some((0.01, 2.0)),
        false,
    ),
    spec(
        "solver.max_overlap_fraction",
        "overlap / smaller radius that stops the run as unstable",
        Some((0.01, 2.0)),
        false,
    ),
    spec(
        "solver.threads",
        "worker threads (0 = all cores)",
        Some((0.0, 1024.0)),
        false,
    ),
    spec(
        "fill.settle_kinetic_energy_j",
        "settled only when mean kinetic energy per particle is also below, J",
        Some((0.0, POS)),
        false,
    ),
    spec(
        "fill.min_settle_time_s",
        "settle at least this long before the criterion is judged, s (≤ max_settle_time_s)",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.max_settle_time_s",
        "upper bound of the settling phase, s",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.settle_window_s",
        "settled when the means over two consecutive windows of this length agree, s",
        Some((1e-3, 10.0)),
        false,
    ),
    spec(
        "fill.settle_height_tolerance",
        "largest relative change of the mean fill height between the two windows",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "fill.settle_wall_force_tolerance",
        "largest relative change of the bin walls' mean normal force between the two windows",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "fill.settle_damping_per_s",
        "mass-specific background damping γ while settling (F = −γ m v; off before discharge), 1/s",
        Some((0.0, 1000.0)),
        false,
    ),
    spec(
        "fill.colour_layers",
        "alternating colour layers by initial height",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "fill.cache_dir",
        "directory of reusable settled fills ('' = off)",
        None,
        false,
    ),
    spec(
        "discharge.recirculate",
        "re-insert discharged particles at the top",
        None,
        true,
    ),
    spec(
        "discharge.removal_depth_m",
        "depth below the outlet at which a particle is discharged, m",
        Some((0.0, 10.0)),
        false,
    ),
    spec(
        "discharge.rate_window_s",
        "sliding window of the discharge rate, s",
        Some((1e-3, 1000.0)),
        false,
    ),
    spec(
        "pressure.segments",
        "segments per hopper wall, s1 at the outlet",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "pressure.sectors",
        "angular sectors per hopper ring (cylindrical)",
        Some((1.0, 360.0)),
        false,
    ),
    spec(
        "pressure.bin_segments",
        "segments per bin wall",
        Some((1.0, 1000.0)),
        false,
    ),
    spec(
        "measure.grid_cell_m",
        "velocity-field grid cell, m",
        Some((1e-4, 10.0)),
        false,
    ),
    spec(
        "measure.low_speed_fraction",
        "low-speed threshold / mean outlet speed",
        Some((0.0, 1.0)),
        false,
    ),
    spec(
        "measure.output_interval_s",
        "time-series output interval, s",
        Some((1e-5, 1000.0)),
        false,
    ),
    spec(
        "seed",
        "random seed of the fill",
        Some((0.0, 9.0e15)),
        false,
    ),
    spec(
        "publish_rate_hz",
        "topic publish rate in simulation time, Hz",
        Some((0.01, 10000.0)),
        true,
    ),
    spec(
        "real_time_factor",
        "pacing, simulated/wall seconds (0 = as fast as possible)",
        Some((0.0, 1000.0)),
        true,
    ),
    spec("paused", "solver paused", None, true),
    spec(
        "lock_parameters",
        "make every parameter read-only",
        None,
        false,
    ),
    spec(
        "lifecycle",
        "managed (lifecycle) node: configure/activate/deactivate/cleanup/shutdown",
        None,
        false,
    ),
    spec(
        "shm.enabled",
        "publish particle state over iceoryx2",
        None,
        false,
    ),
    spec(
        "shm.publish_every_steps",
        "shared-memory frame interval, steps",
        Some((1.0, 1.0e9)),
        false,
    ),
];

pub(super) fn lookup<'a>(tree: &'a Json, key: &str) -> Option<&'a Json> {
    key.split('.').try_fold(tree, |node, part| node.get(part))
}

pub(super) fn lookup_mut<'a>(tree: &'a mut Json, key: &str) -> Option<&'a mut Json> {
    key.split('.')
        .try_fold(tree, |node, part| node.get_mut(part))
}

pub(super) fn flatten(prefix: &str, node: &Json, out: &mut Vec<(String, Json)>) {
    match node {
        Json::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        leaf => out.push((prefix.to_string(), leaf.clone())),
    }
}

fn json_type(value: &Json) -> ParameterType {
    match value {
        Json::Bool(_) => ParameterType::Bool,
        Json::Number(n) if n.is_f64() => ParameterType::Double,
        Json::Number(_) => ParameterType::Integer,
        Json::Array(_) => ParameterType::DoubleArray,
        _ => ParameterType::String,
    }
}

impl Config {
    /// Every key with its type, description, range and liveness.
    pub fn parameter_table() -> Vec<ParameterInfo> {
        parameter_index().0.clone()
    }

    /// Built once: the table is the same for every configuration.
    fn build_parameter_table() -> Vec<ParameterInfo> {
        let defaults = Self::default().to_json();
        let mut leaves = Vec::new();
        flatten("", &defaults, &mut leaves);
        leaves
            .into_iter()
            .map(|(key, value)| {
                let spec = KEY_SPECS.iter().find(|s| s.key == key);
                ParameterInfo {
                    parameter_type: json_type(&value),
                    description: spec.map_or("", |s| s.description),
                    range: spec.and_then(|s| s.range),
                    choices: spec.map_or(&[], |s| s.choices),
                    live: spec.is_some_and(|s| s.live),
                    key,
                }
            })
            .collect()
    }

    pub fn parameter_info(key: &str) -> Option<ParameterInfo> {
        let (table, index) = parameter_index();
        index.get(key).map(|&i| table[i].clone())
    }

    /// Whether `prefix` is a section: some key starts with `prefix.`.
    pub(super) fn parameter_index_has_prefix(prefix: &str) -> bool {
        let dotted = format!("{prefix}.");
        parameter_index()
            .0
            .iter()
            .any(|p| p.key.starts_with(&dotted))
    }
}

/// The parameter table and its index by key, built on first use.
pub(super) fn parameter_index(
) -> &'static (Vec<ParameterInfo>, std::collections::HashMap<String, usize>) {
    static INDEX: std::sync::OnceLock<(
        Vec<ParameterInfo>,
        std::collections::HashMap<String, usize>,
    )> = std::sync::OnceLock::new();
    INDEX.get_or_init(|| {
        let table = Config::build_parameter_table();
        let index = table
            .iter()
            .enumerate()
            .map(|(i, p)| (p.key.clone(), i))
            .collect();
        (table, index)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_has_a_spec_and_every_spec_a_key() {
        let table = Config::parameter_table();
        for info in &table {
            assert!(
                KEY_SPECS.iter().any(|s| s.key == info.key),
                "no KeySpec for {}",
                info.key
            );
        }
        for spec in KEY_SPECS {
            assert!(
                table.iter().any(|p| p.key == spec.key),
                "KeySpec {} names no key",
                spec.key
            );
        }
    }

    #[test]
    fn fixed_names_exist() {
        for key in [
            "silo.width_m",
            "silo.height_m",
            "silo.hopper_angle_deg",
            "silo.outlet_width_m",
            "silo.depth_m",
            "insert.enabled",
            "insert.vertex_angle_deg",
            "insert.base_radius_m",
            "insert.height_above_orifice_m",
            "insert.apex",
            "particles.count",
            "particles.diameters_m",
            "particles.density_kg_m3",
            "time_step_s",
            "pressure.segments",
            "discharge.recirculate",
            "seed",
        ] {
            assert!(Config::parameter_info(key).is_some(), "{key}");
        }
    }
}
