//! 3D Beverloo: the steady discharge rate of the cylindrical silo (no insert) follows
//! W = C ρ_b √g (D − k d)^2.5 over outlets wide enough not to clog (D/d ≥ 5).

mod common;

use common::beverloo_fit;
use silo_dem::config::{Config, SiloGeometry};
use silo_dem::simulate::Run;

const SCALE: f64 = 2.0;

/// Steady (particles/s, kg/s, bulk density) through a circular outlet of diameter `outlet`,
/// with recirculation, one solver thread.
fn steady_rate(outlet: f64) -> (f64, f64, f64) {
    let mut config = Config::paper();
    config.silo.geometry = SiloGeometry::Cylindrical;
    config.particles.size_scale = SCALE;
    config.time_step_s *= SCALE.powf(1.5);
    config.silo.width_m = 0.2;
    config.silo.height_m = 0.4;
    config.silo.outlet_width_m = outlet;
    config.insert.enabled = false;
    config.particles.count = 3000;
    config.discharge.recirculate = true;
    config.solver.threads = 1;
    config.fill.max_settle_time_s = 0.5;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    let mut run = Run::start(&config, |_, _| {}).unwrap();
    let layout = &run.silo.layout;
    let (r, o, h) = (
        0.5 * layout.width,
        0.5 * layout.outlet_width,
        layout.hopper_height,
    );
    let volume = std::f64::consts::PI
        * (h / 3.0 * (r * r + r * o + o * o) + r * r * (run.silo.fill_top - h));
    let bulk_density = run.silo.initial_mass / volume;
    let (rate, mass_rate) = beverloo_fit::steady_rate(&mut run, 0.25, 0.85);
    (rate, mass_rate, bulk_density)
}

#[test]
fn cylindrical_discharge_rate_follows_beverloo() {
    let d = 0.5 * (0.006 + 0.0075) * SCALE;
    let outlets = [5.0 * d, 6.5 * d, 8.0 * d];
    // The outlets run side by side (one solver thread each).
    let points: Vec<(f64, f64, f64, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = outlets
            .iter()
            .map(|&outlet| s.spawn(move || (outlet, steady_rate(outlet))))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                let (outlet, (rate, mass_rate, bulk)) = h.join().unwrap();
                (outlet, rate, mass_rate, bulk)
            })
            .collect()
    });
    for (outlet, rate, mass_rate, bulk) in &points {
        println!("D = {outlet:.4} m (D/d = {:.1}): {rate:.1} particles/s, {mass_rate:.4} kg/s, bulk density {bulk:.0} kg/m³", outlet / d);
    }
    assert!(
        points.windows(2).all(|w| w[1].1 > w[0].1),
        "rate must grow with the outlet: {points:?}"
    );
    // W^(1/2.5) = a (D − k d): a straight line in D.
    let fitted: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.2)).collect();
    let beverloo_fit::BeverlooFit {
        slope, k, residual, ..
    } = beverloo_fit::fit(&fitted, 2.5, d);
    let bulk = points.iter().map(|p| p.3).sum::<f64>() / points.len() as f64;
    let c = slope.powf(2.5) / (bulk * 9.81f64.sqrt());
    println!("3D Beverloo fit: k = {k:.2}, C = {c:.3} (literature C ≈ 0.58, k ≈ 1.5), worst residual of W^0.4 {:.2} %", 100.0 * residual);
    assert!((1.0..=3.0).contains(&k), "k = {k}");
    assert!((0.3..=1.0).contains(&c), "C = {c}");
    assert!(
        residual < 0.05,
        "not a (D − k d)^2.5 law: residual {residual}"
    );
}
