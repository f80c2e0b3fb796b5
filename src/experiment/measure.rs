//! What one step measures over its hold window: the mean discharge rate and its batch-means
//! standard error (from count samples, the silo's discharges here, the node's published counts
//! in `--node` mode, one function: [`super::samples::rate_with_se`]), the mean
//! segment pressures and insert force of the output intervals inside the window, and the
//! low-speed-zone fraction of a velocity field sampled over the window only.

use serde::Serialize;

use crate::config::ParameterValue;
use crate::math::Real;
use crate::measure::VelocityField;
use crate::simulate::{MeanSegmentPressure, Row, Run};

use super::samples::{rate_with_se, CountSample};

/// One step's record in `experiment.json` (and a row of `experiment.csv`).
#[derive(Clone, Debug, Serialize)]
pub struct StepResult {
    pub index: usize,
    /// The step's changes, key → value.
    pub set: serde_json::Map<String, serde_json::Value>,
    /// When the step's set was applied, and when the insert reached it (discharge time).
    pub t_set_s: Real,
    pub t_arrived_s: Real,
    /// The measured window.
    pub t_start_s: Real,
    pub t_end_s: Real,
    pub discharge_rate_particles_per_s: Real,
    /// Standard error of the rate from batch means ([`super::plan::BATCHES`] equal batches of the window).
    pub discharge_rate_se_particles_per_s: Real,
    pub mass_rate_kg_per_s: Real,
    pub mass_rate_se_kg_per_s: Real,
    pub mean_segment_pressure_pa: MeanSegmentPressure,
    /// Mean vertical force on the insert (N), over the window's output intervals.
    pub insert_force_n: Real,
    pub low_speed_area_fraction: Real,
    /// The insert during the window (reached, so target = current).
    pub vertex_angle_deg: Real,
    pub height_above_orifice_m: Real,
    pub base_radius_m: Real,
    pub insert_enabled: bool,
}

impl StepResult {
    /// The log line of a measured step (the batch run and `--node` alike).
    pub fn log_measured(&self) {
        log::info!(
            "step {}: {:.1} ± {:.1} particles/s over t = {:.3}..{:.3} s",
            self.index,
            self.discharge_rate_particles_per_s,
            self.discharge_rate_se_particles_per_s,
            self.t_start_s,
            self.t_end_s
        );
    }
}

/// A step's changes as `experiment.json`'s `set` (key → value).
pub fn set_json(set: &[(String, ParameterValue)]) -> serde_json::Map<String, serde_json::Value> {
    set.iter()
        .map(|(k, v)| {
            let json = serde_json::from_str(&v.to_string()).unwrap_or_default();
            (k.clone(), json)
        })
        .collect()
}

/// Accumulates a hold window: the output intervals that close inside it and a velocity field
/// of its own.
pub struct Window {
    pub t_start: Real,
    velocity: VelocityField,
    sums: (Vec<Real>, Vec<Real>, Real),
    rows: usize,
    /// The count at the opening instant; [`Window::close`] adds every discharge after it.
    counts: Vec<CountSample>,
}

/// The silo's cumulative discharge at `t` (its discharge history).
fn count_at(silo: &crate::scenario::silo::Silo, t: Real) -> CountSample {
    let (n, m) = silo
        .discharge
        .history
        .iter()
        .rev()
        .find(|(ti, _, _)| *ti <= t)
        .map_or((0, 0.0), |(_, n, m)| (*n, *m));
    CountSample {
        t_s: t,
        cumulative_particles: n as Real,
        cumulative_mass_kg: m,
    }
}

impl Window {
    pub fn open(run: &Run) -> Self {
        let t_start = run.silo.discharge_time();
        Self {
            counts: vec![count_at(&run.silo, t_start)],
            t_start,
            velocity: VelocityField::new(&run.silo),
            sums: (Vec::new(), Vec::new(), 0.0),
            rows: 0,
        }
    }

    /// An output interval closed: its row (the run's last) and a velocity sample.
    pub fn add(&mut self, run: &Run, row: &Row) {
        if self.rows == 0 {
            self.sums.0 = vec![0.0; row.left_pressure_pa.len()];
            self.sums.1 = vec![0.0; row.right_pressure_pa.len()];
        }
        for (s, p) in self.sums.0.iter_mut().zip(&row.left_pressure_pa) {
            *s += p;
        }
        for (s, p) in self.sums.1.iter_mut().zip(&row.right_pressure_pa) {
            *s += p;
        }
        self.sums.2 += row.insert_force_z_n;
        self.rows += 1;

        self.velocity.sample(&run.silo);
    }

    /// Closes the window now.
    pub fn close(
        self,
        run: &Run,
        index: usize,
        set: &[(String, ParameterValue)],
        times: (Real, Real),
    ) -> StepResult {
        let silo = &run.silo;
        let (from, to) = (self.t_start, silo.discharge_time());
        // The batch run's count samples are the discharges themselves (the history), the
        // finest source; `--node` feeds the same function the node's published counts.
        let mut counts = self.counts;
        counts.extend(
            silo.discharge
                .history
                .iter()
                .filter(|(t, _, _)| *t > from && *t <= to)
                .map(|&(t, n, m)| CountSample {
                    t_s: t,
                    cumulative_particles: n as Real,
                    cumulative_mass_kg: m,
                }),
        );
        if counts.last().is_none_or(|c| to > c.t_s + 1e-12) {
            counts.push(count_at(silo, to));
        }
        let ((rate, rate_se), (mass_rate, mass_se)) =
            rate_with_se(&counts).unwrap_or(((Real::NAN, Real::NAN), (Real::NAN, Real::NAN)));
        let n = self.rows.max(1) as Real;
        let kin = &silo.insert_kinematics;
        StepResult {
            index,
            set: set_json(set),
            t_set_s: times.0,
            t_arrived_s: times.1,
            t_start_s: from,
            t_end_s: to,
            discharge_rate_particles_per_s: rate,
            discharge_rate_se_particles_per_s: rate_se,
            mass_rate_kg_per_s: mass_rate,
            mass_rate_se_kg_per_s: mass_se,
            mean_segment_pressure_pa: MeanSegmentPressure {
                left: self.sums.0.iter().map(|s| s / n).collect(),
                right: self.sums.1.iter().map(|s| s / n).collect(),
            },
            insert_force_n: self.sums.2 / n,
            low_speed_area_fraction: self
                .velocity
                .low_speed_area_fraction(silo.config.measure.low_speed_fraction),
            vertex_angle_deg: kin.current.vertex_angle_deg,
            height_above_orifice_m: kin.current.height_above_orifice,
            base_radius_m: kin.current.base_radius,
            insert_enabled: silo.config.insert.enabled,
        }
    }
}
