//! Least-squares fit of Janssen's saturation law p(h) = p_sat (1 − exp(−h/λ)) to a measured
//! wall-pressure profile (depth below the surface, pressure), and the bin pressure it is fitted
//! to once the wall friction is mobilised.

use silo_dem::measure;
use silo_dem::scenario::silo::Silo;

/// The bin-wall pressure (segment centres, left, right) of a filled silo once the wall
/// friction is mobilised: Janssen's law needs the column to have slid down along the walls, as
/// it does while a silo is filled. The plug goes down at `plug_speed` (m/s) for 0.2 s and is
/// held for `hold_s`; the pressure is then averaged over `window_s`.
pub fn mobilised_bin_pressure(
    silo: &mut Silo,
    plug_speed: f64,
    hold_s: f64,
    window_s: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let time_step_s = silo.config.time_step_s;
    let plug = silo.plug;
    silo.world.walls.get_mut(plug).velocity = silo_dem::vec3(0.0, 0.0, -plug_speed);
    for _ in 0..(0.2 / time_step_s) as usize {
        silo.step().unwrap();
    }
    silo.world.walls.get_mut(plug).velocity = silo_dem::Vector3::zeros();
    for _ in 0..(hold_s / time_step_s) as usize {
        silo.step().unwrap();
    }
    // Starts the averaging window.
    let _ = measure::bin_pressure(silo);
    for _ in 0..(window_s / time_step_s) as usize {
        silo.step().unwrap();
    }
    measure::bin_pressure(silo)
}

pub struct JanssenFit {
    /// Janssen length λ (m).
    pub length: f64,
    /// Saturation pressure (Pa).
    pub saturation_pressure: f64,
    /// Root-mean-square residual (Pa).
    pub rms: f64,
}

/// λ by a scan over 5 mm … 2 m, p_sat by linear least squares at each λ.
pub fn fit(profile: &[(f64, f64)]) -> JanssenFit {
    let residual = |lambda: f64| {
        let shape: Vec<f64> = profile
            .iter()
            .map(|(h, _)| 1.0 - (-h / lambda).exp())
            .collect();
        let p_sat = profile
            .iter()
            .zip(&shape)
            .map(|((_, p), s)| p * s)
            .sum::<f64>()
            / shape.iter().map(|s| s * s).sum::<f64>();
        let error = profile
            .iter()
            .zip(&shape)
            .map(|((_, p), s)| (p - p_sat * s).powi(2))
            .sum::<f64>();
        (error, p_sat)
    };
    let (length, (error, saturation_pressure)) = (1..400)
        .map(|k| k as f64 * 0.005)
        .map(|l| (l, residual(l)))
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .expect("non-empty scan");
    JanssenFit {
        length,
        saturation_pressure,
        rms: (error / profile.len() as f64).sqrt(),
    }
}

/// Prints the profile beside the hydrostatic pressure ρ_b g h of a column of bulk density
/// `bulk`, and returns its deepest point (depth, pressure).
pub fn report(profile: &[(f64, f64)], bulk: f64) -> (f64, f64) {
    for (depth, p) in profile {
        println!(
            "depth {depth:.3} m: {p:8.1} Pa (hydrostatic ρ_b g h = {:8.1} Pa)",
            bulk * 9.81 * depth
        );
    }
    profile
        .iter()
        .cloned()
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}
