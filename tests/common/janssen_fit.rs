//! Least-squares fit of Janssen's saturation law p(h) = p_sat (1 − exp(−h/λ)) to a measured
//! wall-pressure profile (depth below the surface, pressure).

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
