//! Janssen: in a static filled bin the wall pressure grows with depth and saturates, well
//! below the hydrostatic value.

mod common;

use common::janssen_fit;

use silo_dem::config::Config;
use silo_dem::measure;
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
    janssen_band(&silo, &centres, &left, &right);
}

/// The fill that `simulate` starts from (the paper's contacts, hopper and insert, settled by
/// `fill.*` as configured; narrower and fewer particles to stay short): before the plug is
/// removed, with nothing done to the bed after settling, its bin-wall pressures follow Janssen
/// within the band above.
#[test]
fn the_settled_silo_fill_follows_janssen_before_discharge() {
    let config = reduced_silo();
    let mut silo = Silo::filled(&config, |_, _| {}).unwrap();
    let settling = silo.settling.clone();
    println!("{settling:?}");
    assert!(settling.settled, "the fill did not settle: {settling:?}");
    assert_eq!(settling.damping_per_s, config.fill.settle_damping_per_s);
    // The bed as the discharge finds it: damping off, plug in, 0.1 s of it.
    let _ = measure::bin_pressure(&mut silo);
    for _ in 0..(0.1 / config.time_step_s) as usize {
        silo.step().unwrap();
    }
    let (centres, left, right) = measure::bin_pressure(&mut silo);
    let fit = janssen_band(&silo, &centres, &left, &right);
    // At rest without the damping too: the kinetic energy stays below the settling threshold.
    let n = silo.world.particles.active_count() as f64;
    let energy = silo.world.particles.kinetic_energy() / n;
    assert!(
        energy < config.fill.settle_kinetic_energy_j,
        "the bed moves once the damping is off: {energy:.2e} J per particle"
    );
    println!(
        "λ = {:.3} m, p_sat = {:.0} Pa",
        fit.length, fit.saturation_pressure
    );
}

/// The paper's silo, 0.1 m wide and 1 m tall with a 0.06 m outlet and a 0.015 m insert at
/// 0.06 m, 1,500 particles: a column about 3 Janssen lengths deep (at 0.14 m wide it was 1.5,
/// too shallow to saturate).
fn reduced_silo() -> Config {
    let mut config = Config::paper();
    config.silo.width_m = 0.1;
    config.silo.height_m = 1.0;
    config.silo.outlet_width_m = 0.06;
    config.insert.base_radius_m = 0.015;
    config.particles.count = 1500;
    config.pressure.bin_segments = 12;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    config
}

/// Janssen's band for the bin-wall pressures (segment centres, left, right) of `silo`'s fill:
/// the fit p = p_sat (1 − exp(−h/λ)) (λ by a scan, p_sat by least squares) over the segments
/// under the surface.
fn janssen_band(
    silo: &Silo,
    centres: &[f64],
    left: &[f64],
    right: &[f64],
) -> janssen_fit::JanssenFit {
    let top = silo.fill_top;
    let layout = &silo.layout;
    let area = 0.5 * (layout.width + layout.outlet_width) * layout.hopper_height
        + layout.width * (top - layout.hopper_height);
    let bulk = silo.initial_mass / (area * layout.slab_depth);
    let profile: Vec<(f64, f64)> = centres
        .iter()
        .zip(left.iter().zip(right))
        .filter(|(z, _)| **z < top - 0.03)
        .map(|(z, (l, r))| (top - z, 0.5 * (l + r)))
        .collect();
    let deepest = janssen_fit::report(&profile, bulk);
    let fit = janssen_fit::fit(&profile);
    let mu_wall = silo.config.contact.particle_wall.friction;
    println!(
        "fill {top:.3} m, bulk density {bulk:.0} kg/m³: λ = {:.3} m, p_sat = {:.0} Pa, rms {:.0} Pa; K = W/(2 μ_w λ) = {:.2}",
        fit.length,
        fit.saturation_pressure,
        fit.rms,
        layout.width / (2.0 * mu_wall * fit.length)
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
        fit.length < 0.5 * deepest.0,
        "no saturation: λ = {} for a {} m column",
        fit.length,
        deepest.0
    );
    assert!(
        fit.rms < 0.2 * fit.saturation_pressure,
        "Janssen fit rms {} vs p_sat {}",
        fit.rms,
        fit.saturation_pressure
    );
    assert!(
        deepest.1 < 0.5 * bulk * 9.81 * deepest.0,
        "deepest pressure {} is not below half hydrostatic",
        deepest.1
    );
    fit
}
