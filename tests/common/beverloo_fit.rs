//! Beverloo's law W = C ρ_b √g (D − k d)^n fitted to steady discharge rates measured over a few
//! outlet widths D: W^(1/n) is a straight line in D, whose root is k d.

use silo_dem::measure;
use silo_dem::simulate::Run;

/// Runs the discharge to `end` (discharge time, s); the mean (particles/s, kg/s) from
/// `warm_up` to `end`.
pub fn steady_rate(run: &mut Run, warm_up: f64, end: f64) -> (f64, f64) {
    while run.silo.discharge_time() < end {
        run.step().unwrap();
    }
    measure::mean_rate(&run.silo, warm_up, end)
}

/// The least-squares line W^(1/n) = slope D + intercept, its k (in units of `d`) and the worst
/// relative residual of W^(1/n).
#[derive(Debug)]
pub struct BeverlooFit {
    pub slope: f64,
    pub intercept: f64,
    pub k: f64,
    pub residual: f64,
}

/// Fits `points` (D, W) with exponent `n`; `d` is the particle diameter.
pub fn fit(points: &[(f64, f64)], n: f64, d: f64) -> BeverlooFit {
    let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.1.powf(1.0 / n)).collect();
    let count = xs.len() as f64;
    let (mx, my) = (
        xs.iter().sum::<f64>() / count,
        ys.iter().sum::<f64>() / count,
    );
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    let intercept = my - slope * mx;
    let residual = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (y - (slope * x + intercept)).abs() / y)
        .fold(0.0, f64::max);
    BeverlooFit {
        slope,
        intercept,
        k: -intercept / slope / d,
        residual,
    }
}
