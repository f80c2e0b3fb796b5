//! The heights the insert can take with the rest of the configuration as it is: the
//! `floating_point_range` the node's descriptor of `insert.height_above_orifice_m` carries, so
//! a client (the flow controller) reads its output limits from the descriptor instead of the
//! table's loose [0, 50] m.
//!
//! The feasible set is one interval: below it the insert touches the hopper walls or closes
//! the outlet, above it it sticks out of the silo, and the clearances grow monotonically in
//! between. Its ends are found by bisection on the same check `set_parameters` makes
//! ([`check_silo`]), so the range and the refusals cannot disagree.

use crate::config::Config;
use crate::silo_geometry::{check_silo, InsertShape, SiloLayout};

/// Bisection stops when the bracket is this narrow (m): far below a particle diameter.
const TOLERANCE_M: f64 = 1e-6;

/// `[from, to]` (m) of feasible heights, both ends feasible; `None` when the insert is
/// disabled or the current height is itself infeasible (then there is nothing to bracket).
pub fn feasible_height_range(config: &Config) -> Option<(f64, f64)> {
    if !config.insert.enabled {
        return None;
    }
    let layout = SiloLayout::new(config);
    let diameter = config.max_diameter_m();
    let mut shape = InsertShape::from_config(config);
    let mut feasible = |h: f64| {
        shape.height_above_orifice = h;
        check_silo(&layout, Some(&shape), diameter).is_ok()
    };
    let current = config.insert.height_above_orifice_m;
    if !feasible(current) {
        return None;
    }
    let from = if feasible(0.0) {
        0.0
    } else {
        bisect(0.0, current, &mut feasible)
    };
    let top = layout.height;
    let to = if feasible(top) {
        top
    } else {
        bisect(top, current, &mut feasible)
    };
    Some((from, to))
}

/// The feasible end of `[infeasible, feasible]` narrowed to TOLERANCE_M.
fn bisect(
    mut infeasible: f64,
    mut feasible_end: f64,
    feasible: &mut impl FnMut(f64) -> bool,
) -> f64 {
    while (feasible_end - infeasible).abs() > TOLERANCE_M {
        let mid = 0.5 * (infeasible + feasible_end);
        if feasible(mid) {
            feasible_end = mid;
        } else {
            infeasible = mid;
        }
    }
    feasible_end
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ParameterValue;

    fn settable(config: &Config, h: f64) -> bool {
        config
            .clone()
            .set_parameter("insert.height_above_orifice_m", &ParameterValue::Double(h))
            .is_ok()
    }

    #[test]
    fn the_ends_are_what_set_parameters_accepts() {
        let config = Config::paper();
        let (from, to) = feasible_height_range(&config).unwrap();
        assert!(from > 0.01 && from < 0.06, "{from}");
        assert!(to > 0.3 && to < config.silo.height_m, "{to}");
        for (h, ok) in [
            (from, true),
            (from - 1e-4, false),
            (to, true),
            (to + 1e-4, false),
            (0.5 * (from + to), true),
        ] {
            assert_eq!(settable(&config, h), ok, "h = {h} in [{from}, {to}]");
        }
    }

    #[test]
    fn a_disabled_insert_has_no_range() {
        let mut config = Config::paper();
        config.insert.enabled = false;
        assert_eq!(feasible_height_range(&config), None);
    }
}
