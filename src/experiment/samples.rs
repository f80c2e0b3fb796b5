//! A step's measurement from per-interval samples (stamp, cumulative discharge, pressures,
//! insert force), as `experiment --node` receives them from the node's topics
//! (`~/discharge_rate`, `~/wall_pressure`, `~/insert`). The rate of the window is the count
//! discharged between its first and last sample over their time span; its standard error is
//! the batch-means one ([`BATCHES`] equal batches, the cumulative count interpolated linearly
//! at the batch edges), as the batch mode computes from the silo's history.

use crate::config::ParameterValue;
use crate::math::Real;
use crate::measure::batch_means;
use crate::simulate::MeanSegmentPressure;

use super::measure::StepResult;
use super::plan::BATCHES;

/// One closed output interval as the node published it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CountSample {
    /// Simulated time (s) of the message stamp.
    pub t_s: Real,
    pub cumulative_particles: Real,
    pub cumulative_mass_kg: Real,
}

/// The insert as reached during the window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InsertReached {
    pub vertex_angle_deg: Real,
    pub height_above_orifice_m: Real,
    pub base_radius_m: Real,
    pub enabled: bool,
}

/// Cumulative (particles, kg) at `t`, linear between the samples around it.
fn cumulative_at(samples: &[CountSample], t: Real) -> (Real, Real) {
    let k = samples
        .partition_point(|s| s.t_s < t)
        .clamp(1, samples.len() - 1);
    let (a, b) = (samples[k - 1], samples[k]);
    let span = b.t_s - a.t_s;
    let f = if span > 0.0 { (t - a.t_s) / span } else { 1.0 };
    (
        a.cumulative_particles + f * (b.cumulative_particles - a.cumulative_particles),
        a.cumulative_mass_kg + f * (b.cumulative_mass_kg - a.cumulative_mass_kg),
    )
}

/// Mean rates (particles/s, kg/s) over the window of `counts` and their batch-means standard
/// errors: `((rate, se), (mass_rate, mass_se))`. `None` with fewer than two samples.
pub fn rate_with_se(counts: &[CountSample]) -> Option<((Real, Real), (Real, Real))> {
    let (first, last) = (counts.first()?, counts.last()?);
    let span = last.t_s - first.t_s;
    if counts.len() < 2 || span <= 0.0 {
        return None;
    }
    let rate = (last.cumulative_particles - first.cumulative_particles) / span;
    let mass = (last.cumulative_mass_kg - first.cumulative_mass_kg) / span;
    let width = span / BATCHES as Real;
    let batches: Vec<(Real, Real)> = (0..BATCHES)
        .map(|b| {
            let a = first.t_s + b as Real * width;
            let (n0, m0) = cumulative_at(counts, a);
            let (n1, m1) = cumulative_at(counts, a + width);
            ((n1 - n0) / width, (m1 - m0) / width)
        })
        .collect();
    let se = |pick: fn(&(Real, Real)) -> Real| {
        let values: Vec<Real> = batches.iter().map(pick).collect();
        batch_means::standard_error(&values).unwrap_or(Real::NAN)
    };
    Some(((rate, se(|b| b.0)), (mass, se(|b| b.1))))
}

/// Element-wise mean of equally long vectors (empty when there are none).
pub fn mean_profile(profiles: &[Vec<Real>]) -> Vec<Real> {
    let Some(n) = profiles.first().map(Vec::len) else {
        return Vec::new();
    };
    let mut sum = vec![0.0; n];
    for p in profiles.iter().filter(|p| p.len() == n) {
        for (s, v) in sum.iter_mut().zip(p) {
            *s += v;
        }
    }
    let count = profiles.iter().filter(|p| p.len() == n).count() as Real;
    sum.iter().map(|s| s / count).collect()
}

/// What a window of node samples gives one step. The low-speed-zone fraction is not
/// published by the node: NaN, written as `null` in experiment.json.
#[allow(clippy::too_many_arguments)]
pub fn step_from_samples(
    index: usize,
    set: &[(String, ParameterValue)],
    times: (Real, Real),
    counts: &[CountSample],
    pressures: (&[Vec<Real>], &[Vec<Real>]),
    insert_force_z_n: &[Real],
    insert: InsertReached,
) -> Option<StepResult> {
    let ((rate, se), (mass, mass_se)) = rate_with_se(counts)?;
    let force = if insert_force_z_n.is_empty() {
        Real::NAN
    } else {
        insert_force_z_n.iter().sum::<Real>() / insert_force_z_n.len() as Real
    };
    Some(StepResult {
        index,
        set: super::measure::set_json(set),
        t_set_s: times.0,
        t_arrived_s: times.1,
        t_start_s: counts[0].t_s,
        t_end_s: counts[counts.len() - 1].t_s,
        discharge_rate_particles_per_s: rate,
        discharge_rate_se_particles_per_s: se,
        mass_rate_kg_per_s: mass,
        mass_rate_se_kg_per_s: mass_se,
        mean_segment_pressure_pa: MeanSegmentPressure {
            left: mean_profile(pressures.0),
            right: mean_profile(pressures.1),
        },
        insert_force_n: force,
        low_speed_area_fraction: Real::NAN,
        vertex_angle_deg: insert.vertex_angle_deg,
        height_above_orifice_m: insert.height_above_orifice_m,
        base_radius_m: insert.base_radius_m,
        insert_enabled: insert.enabled,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steady(rate: Real, n: usize, dt: Real) -> Vec<CountSample> {
        (0..n)
            .map(|k| CountSample {
                t_s: 1.0 + k as Real * dt,
                cumulative_particles: rate * k as Real * dt,
                cumulative_mass_kg: 0.001 * rate * k as Real * dt,
            })
            .collect()
    }

    #[test]
    fn a_steady_count_gives_its_rate_and_no_spread() {
        let ((rate, se), (mass, _)) = rate_with_se(&steady(250.0, 41, 0.025)).unwrap();
        assert!((rate - 250.0).abs() < 1e-9, "{rate}");
        assert!((mass - 0.25).abs() < 1e-12, "{mass}");
        assert!(se.abs() < 1e-9, "{se}");
    }

    #[test]
    fn an_uneven_count_has_a_positive_se_and_the_end_to_end_rate() {
        let mut s = steady(100.0, 41, 0.025);
        // First half twice as fast as the second: 1.0 s window, 75 particles + 25 = 100.
        for (k, x) in s.iter_mut().enumerate() {
            let t = k as Real * 0.025;
            x.cumulative_particles = if t <= 0.5 {
                150.0 * t
            } else {
                75.0 + 50.0 * (t - 0.5)
            };
        }
        let ((rate, se), _) = rate_with_se(&s).unwrap();
        assert!((rate - 100.0).abs() < 1e-9, "{rate}");
        assert!(se > 10.0, "{se}");
        assert!(rate_with_se(&s[..1]).is_none());
    }

    #[test]
    fn profiles_average_element_wise() {
        let p = vec![vec![1.0, 2.0], vec![3.0, 6.0]];
        assert_eq!(mean_profile(&p), vec![2.0, 4.0]);
        assert!(mean_profile(&[]).is_empty());
    }
}
