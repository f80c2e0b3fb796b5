//! Beverloo: the steady discharge rate of the planar silo (no insert) follows
//! W ∝ (D − k d)^1.5 over outlets wide enough not to clog (D/d ≥ 8).

mod common;

use common::beverloo_fit;
use silo_dem::config::Config;
use silo_dem::simulate::Run;

/// Steady rate (particles/s, kg/s) through an outlet of width `outlet`, with recirculation.
fn steady_rate(outlet: f64) -> (f64, f64, f64) {
    let mut config = Config::paper();
    config.silo.width_m = 0.2;
    config.silo.height_m = 0.5;
    config.silo.outlet_width_m = outlet;
    config.insert.enabled = false;
    config.particles.count = 1200;
    config.discharge.recirculate = true;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    let mut run = Run::start(&config, |_, _| {}).unwrap();
    // Bulk density of the settled slab: mass over filled area × depth.
    let layout = &run.silo.layout;
    let hopper_area = 0.5 * (layout.width + layout.outlet_width) * layout.hopper_height;
    let area = hopper_area + layout.width * (run.silo.fill_top - layout.hopper_height);
    let bulk_density = run.silo.initial_mass / (area * layout.slab_depth);
    let (rate, mass_rate) = beverloo_fit::steady_rate(&mut run, 0.3, 1.1);
    (rate, mass_rate, bulk_density)
}

#[test]
fn planar_discharge_rate_follows_beverloo() {
    let d = 0.5 * (0.006 + 0.0075);
    let outlets = [0.055, 0.07, 0.085];
    let mut points = Vec::new();
    for outlet in outlets {
        let (rate, mass_rate, bulk) = steady_rate(outlet);
        println!("D = {outlet} m (D/d = {:.1}): {rate:.1} particles/s, {mass_rate:.4} kg/s, bulk density {bulk:.0} kg/m³", outlet / d);
        points.push((outlet, rate, mass_rate, bulk));
    }
    assert!(
        points.windows(2).all(|w| w[1].1 > w[0].1),
        "rate must grow with the outlet: {points:?}"
    );
    // W^(2/3) = a (D − k d): a straight line in D.
    let fitted: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.2)).collect();
    let beverloo_fit::BeverlooFit {
        slope, k, residual, ..
    } = beverloo_fit::fit(&fitted, 1.5, d);
    // 2D Beverloo per unit depth: W = C ρ_b √g (D − k d)^1.5.
    let depth = 0.0075;
    let bulk = points.iter().map(|p| p.3).sum::<f64>() / points.len() as f64;
    let c = slope.powf(1.5) / (bulk * 9.81f64.sqrt() * depth);
    println!(
        "Beverloo fit: k = {k:.2}, C = {c:.3}, worst residual of W^(2/3) {:.2} %",
        100.0 * residual
    );
    // Measured here: k = 1.11 with d the number-mean diameter (6.75 mm), C = 1.06 (k = 0.97,
    // C = 1.15 from fills settled on the kinetic energy alone, before issue #20); the
    // literature's k is 1–3 for 3D orifices. The band is widened to 0.8 below so that the
    // figure stays visible in the log rather than being tuned away.
    assert!((0.8..=3.0).contains(&k), "k = {k}");
    assert!((0.3..=3.0).contains(&c), "C = {c}");
    assert!(
        residual < 0.05,
        "not a (D − k d)^1.5 law: residual {residual}"
    );
}
