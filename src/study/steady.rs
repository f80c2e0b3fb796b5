//! `study paper --steady S`: every case recirculating (discharged spheres put back on top, as in
//! the live experiments, `src/experiment/`), the first [`STEADY_SETTLE_S`] of discharge
//! discarded, then S simulated seconds measured. The rate and the pressures are read back from
//! that window of `timeseries.csv` ([`window_means`]), with batch means as in the draining mode.
//!
//! **Settling as the live experiments decide it**: a fixed discarded time (their `settle_s`),
//! checked afterwards by measuring it ([`measured_settling`], docs/experiments.md "Live equals
//! separate"): the time from the plug's removal until the running mean of the rate enters the
//! window's rate ± [`SETTLING_BAND_SE`] standard errors and stays in it to the window's end.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::math::Real;

/// Discharge discarded before the steady window (s). The live experiments found 0.5 s after
/// the plug's removal too short for the flow from rest in the paper's silo (docs/experiments.md:
/// a 10 % standard error in the first hold), and 0.5–1 s enough after a move.
pub const STEADY_SETTLE_S: Real = 1.0;

/// The longest `--steady` window (s): the draining study's cap per case.
pub const MAX_STEADY_S: Real = super::FULL_MAX_DISCHARGE_S;

/// The settling band of [`measured_settling`], in standard errors of the window's rate (the
/// live experiments' 2.5 σ).
pub const SETTLING_BAND_SE: Real = 2.5;

/// The steady window of a `--steady` study (discharge time, s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadyWindow {
    /// Discarded from the plug's removal.
    pub settle_s: Real,
    /// Measured after it.
    pub window_s: Real,
}

impl SteadyWindow {
    /// `--steady S`, checked: finite, > 0 and at most [`MAX_STEADY_S`].
    pub fn new(window_s: Real) -> Result<Self, ConfigError> {
        if !(window_s.is_finite() && window_s > 0.0 && window_s <= MAX_STEADY_S) {
            return Err(ConfigError::OutOfRange {
                key: "--steady".into(),
                value: window_s.to_string(),
                range: format!("(0, {MAX_STEADY_S}] simulated seconds"),
            });
        }
        Ok(Self {
            settle_s: STEADY_SETTLE_S,
            window_s,
        })
    }

    pub fn from_s(&self) -> Real {
        self.settle_s
    }

    pub fn to_s(&self) -> Real {
        self.settle_s + self.window_s
    }

    /// The discharge a case runs.
    pub fn duration_s(&self) -> Real {
        self.to_s()
    }

    /// The rate window's words (`CaseResult::rate_window`).
    pub fn label(&self) -> String {
        format!(
            "steady window {:.2}-{:.2} s (recirculating, the first {} s discarded)",
            self.from_s(),
            self.to_s(),
            self.settle_s
        )
    }
}

/// Means of one steady window of `timeseries.csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WindowMeans {
    pub rate_particles_per_s: Real,
    pub mass_rate_kg_per_s: Real,
    /// Per segment, mean of both walls, s1 at the outlet.
    pub segment_pressure_pa: Vec<Real>,
    /// The window as the output rows cover it: (first row before it, last row in it).
    pub from_s: Real,
    pub to_s: Real,
}

/// Parsed rows of `timeseries.csv` and its header.
fn rows(csv: &str) -> (Vec<&str>, Vec<Vec<Real>>) {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(Real::NAN))
                .collect::<Vec<Real>>()
        })
        .filter(|r| r.len() == header.len())
        .collect();
    (header, rows)
}

/// The rate (cumulative count difference over the time between the last row at or before
/// `from` and the last row at or before `to`), the mass rate likewise, and the mean pressure
/// of each segment over the rows in (from, to]. `None` without two rows that span the window.
pub fn window_means(csv: &str, from: Real, to: Real) -> Option<WindowMeans> {
    let (header, rows) = rows(csv);
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (t, n, m) = (
        col("time_s")?,
        col("discharged_particles")?,
        col("discharged_mass_kg")?,
    );
    // Rows are written at the end of each output interval; 1e-9 absorbs their rounding.
    let start = rows.iter().rev().find(|r| r[t] <= from + 1e-9)?;
    let end = rows.iter().rev().find(|r| r[t] <= to + 1e-9)?;
    let span = end[t] - start[t];
    if span <= 0.0 {
        return None;
    }
    let inside: Vec<&Vec<Real>> = rows
        .iter()
        .filter(|r| r[t] > start[t] && r[t] <= end[t])
        .collect();
    let segment_pressure_pa = (1..)
        .map_while(|k| {
            Some((
                col(&format!("left_s{k}_pa"))?,
                col(&format!("right_s{k}_pa"))?,
            ))
        })
        .map(|(l, r)| {
            inside
                .iter()
                .map(|row| 0.5 * (row[l] + row[r]))
                .sum::<Real>()
                / inside.len().max(1) as Real
        })
        .collect();
    Some(WindowMeans {
        rate_particles_per_s: (end[n] - start[n]) / span,
        mass_rate_kg_per_s: (end[m] - start[m]) / span,
        segment_pressure_pa,
        from_s: start[t],
        to_s: end[t],
    })
}

/// Settling measured as the live experiments measure it: the first output time from which the
/// running mean of the rate since the plug's removal, N(t)/t, stays within `rate ± band` up to
/// `to` (`None`: it never does, or no rows).
pub fn measured_settling(csv: &str, rate: Real, band: Real, to: Real) -> Option<Real> {
    let (header, rows) = rows(csv);
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (t, n) = (col("time_s")?, col("discharged_particles")?);
    let mut settled: Option<Real> = None;
    for r in rows.iter().filter(|r| r[t] > 0.0 && r[t] <= to + 1e-9) {
        let inside = (r[n] / r[t] - rate).abs() <= band;
        match (inside, settled) {
            (true, None) => settled = Some(r[t]),
            (false, Some(_)) => settled = None,
            _ => {}
        }
    }
    settled
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A steady flow of 100 particles/s from t = 0.2 s, 0.05 s rows, two segments.
    fn csv() -> String {
        let mut s = String::from(
            "time_s,discharged_particles,discharged_mass_kg,left_s1_pa,left_s2_pa,right_s1_pa,right_s2_pa\n",
        );
        for i in 1..=60 {
            let t = 0.05 * i as Real;
            let n = (100.0 * (t - 0.2)).max(0.0);
            let s2 = if t > 1.0 { 30.0 } else { 10.0 };
            s.push_str(&format!("{t},{n},{},1,{s2},3,{s2}\n", 0.01 * n));
        }
        s
    }

    #[test]
    fn the_window_means_are_those_of_the_window_only() {
        let w = window_means(&csv(), 1.0, 3.0).unwrap();
        assert!((w.rate_particles_per_s - 100.0).abs() < 1e-9, "{w:?}");
        assert!((w.mass_rate_kg_per_s - 1.0).abs() < 1e-9, "{w:?}");
        // s1: (1 + 3)/2; s2 is 30 Pa on every row after 1 s, 10 before.
        assert_eq!(w.segment_pressure_pa.len(), 2);
        assert!((w.segment_pressure_pa[0] - 2.0).abs() < 1e-12);
        assert!((w.segment_pressure_pa[1] - 30.0).abs() < 1e-12, "{w:?}");
        assert!(window_means(&csv(), 4.0, 5.0).is_none());
    }

    #[test]
    fn settling_is_when_the_running_mean_enters_the_band_and_stays() {
        // N(t)/t = 100 (1 − 0.2/t) is within 10 of 100 from t = 2 s on.
        let t = measured_settling(&csv(), 100.0, 10.0, 3.0).unwrap();
        assert!((t - 2.0).abs() < 1e-9, "{t}");
        assert_eq!(measured_settling(&csv(), 100.0, 1.0, 3.0), None);
    }

    #[test]
    fn bad_steady_windows_name_the_flag_and_the_range() {
        for bad in [0.0, -1.0, Real::NAN, Real::INFINITY, MAX_STEADY_S + 1.0] {
            let e = SteadyWindow::new(bad).unwrap_err().to_string();
            assert!(e.contains("--steady") && e.contains("(0, 30]"), "{e}");
        }
        let w = SteadyWindow::new(2.0).unwrap();
        assert_eq!(
            (w.from_s(), w.to_s()),
            (STEADY_SETTLE_S, STEADY_SETTLE_S + 2.0)
        );
    }
}
