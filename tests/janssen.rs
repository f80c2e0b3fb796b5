//! Janssen: in a static filled bin the wall pressure grows with depth and saturates, well
//! below the hydrostatic value.

mod common;

use common::janssen_fit;

use silo_dem::config::Config;
use silo_dem::scenario::silo::Silo;

#[test]
fn bin_wall_pressure_saturates_with_depth() {
    let mut config = Config::paper();
    config.silo.width_m = 0.1;
    config.silo.height_m = 1.0;
    config.silo.outlet_width_m = 0.06;
    config.insert.enabled = false;
    config.particles.count = 1500;
    config.pressure.bin_segments = 12;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    config.fill.max_settle_time_s = 1.5;
    let mut silo = Silo::filled(&config, |_, _| {}).unwrap();
    // Lower the plug by 2 mm (a quarter of a diameter, so nothing leaks past it), then hold it.
    let (centres, left, right) = janssen_fit::mobilised_bin_pressure(&mut silo, 0.01, 0.2, 0.2);
    let top = silo.fill_top;
    let layout = silo.layout.clone();
    let area = 0.5 * (layout.width + layout.outlet_width) * layout.hopper_height
        + layout.width * (top - layout.hopper_height);
    let bulk = silo.initial_mass / (area * layout.slab_depth);
    // (depth below the surface, mean pressure of both walls) for the segments under the surface.
    let profile: Vec<(f64, f64)> = centres
        .iter()
        .zip(left.iter().zip(&right))
        .filter(|(z, _)| **z < top - 0.03)
        .map(|(z, (l, r))| (top - z, 0.5 * (l + r)))
        .collect();
    let deepest = janssen_fit::report(&profile, bulk);
    // Janssen fit p = p_sat (1 − exp(−h/λ)), λ by a scan, p_sat by least squares.
    let janssen_fit::JanssenFit {
        length: lambda,
        saturation_pressure: p_sat,
        rms,
    } = janssen_fit::fit(&profile);
    let mu_wall = config.contact.particle_wall.friction;
    println!(
        "fill {top:.3} m, bulk density {bulk:.0} kg/m³: λ = {lambda:.3} m, p_sat = {p_sat:.0} Pa, rms {rms:.0} Pa; K = W/(2 μ_w λ) = {:.2}",
        layout.width / (2.0 * mu_wall * lambda)
    );
    assert!(profile.len() >= 5, "too few segments under the surface");
    // Grows with depth near the top...
    assert!(profile
        .iter()
        .rev()
        .take(3)
        .collect::<Vec<_>>()
        .windows(2)
        .all(|w| w[1].1 >= w[0].1 * 0.9));
    // ... saturates: the Janssen length is well inside the fill, the fit is good, and the
    // deepest pressure is far below hydrostatic.
    assert!(
        lambda < 0.5 * deepest.0,
        "no saturation: λ = {lambda} for a {} m column",
        deepest.0
    );
    assert!(rms < 0.2 * p_sat, "Janssen fit rms {rms} vs p_sat {p_sat}");
    assert!(
        deepest.1 < 0.5 * bulk * 9.81 * deepest.0,
        "deepest pressure {} is not below half hydrostatic",
        deepest.1
    );
}
