//! The case measures: the V-shape proxy of the colour interfaces, the numbers read back from a
//! finished case (with block standard errors), and a Beverloo estimate of the rate.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use crate::config::Config;
use crate::math::Real;
use crate::measure::batch_means::standard_error;
use crate::silo_figures::ParticleFrame;

use super::low_speed_zone::LowSpeedZone;
use super::significance::Estimate;
use super::steady::{measured_settling, window_means, SteadyWindow, SETTLING_BAND_SE};
use super::{io_error, StudyError};

/// What the study remembers of a finished case, next to its summary.json (`case.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseRecord {
    pub name: String,
    pub label: String,
    pub source: String,
    pub quick: bool,
    /// Requested discharge time (`None`: until empty).
    pub duration_s: Option<Real>,
    pub physics: Json,
    pub removed_for_insert: u64,
    pub install_settle_s: Real,
    pub v_frames: Vec<VFrame>,
    pub case_wall_seconds: Real,
    pub threads: usize,
    /// Stopped by SIGINT/SIGTERM: a partial case, run again on resume.
    #[serde(default)]
    pub interrupted: bool,
    /// The study's low-speed zone ([`super::low_speed_zone`]); `None` in records of older runs.
    #[serde(default)]
    pub low_speed_zone: Option<LowSpeedZone>,
    /// `--steady`: the recirculating run's measured window (`None`: the draining discharge).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady: Option<SteadyWindow>,
}

/// The V-shape proxy at one flow-pattern snapshot.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VFrame {
    pub time_s: Real,
    pub label: String,
    /// Mean over the colour interfaces of (interface height near the wall − near the axis).
    pub depth_m: Option<Real>,
    /// Standard error of `depth_m` over the seeds (`None`: one seed).
    #[serde(default)]
    pub depth_se_m: Option<Real>,
    /// Degrees of freedom of `depth_se_m` (seeds − 1; absent in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_dof: Option<Real>,
    pub interfaces: usize,
}

/// Height that best separates layers ≤ k (below) from layers > k (above) in one column:
/// the split with the fewest particles on the wrong side. `None` with too few of either.
fn interface_height(column: &mut [(Real, usize)], k: usize) -> Option<Real> {
    let below = column.iter().filter(|c| c.1 <= k).count();
    let above = column.len() - below;
    if below < 3 || above < 3 {
        return None;
    }
    column.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Split before index s: errors = (above-class among first s) + (below-class after s).
    let mut errors = below;
    let (mut best, mut best_at) = (errors, 0usize);
    for (s, c) in column.iter().enumerate() {
        if c.1 <= k {
            errors -= 1;
        } else {
            errors += 1;
        }
        if errors < best {
            best = errors;
            best_at = s + 1;
        }
    }
    let z = |i: usize| column[i.min(column.len() - 1)].0;
    Some(if best_at == 0 {
        z(0)
    } else if best_at >= column.len() {
        z(column.len() - 1)
    } else {
        0.5 * (z(best_at - 1) + z(best_at))
    })
}

/// The V-shape proxy of a flow-pattern frame: for every colour interface that started in the
/// bin (above the hopper junction + 0.03 m, below the fill top − 0.02 m), the interface height
/// in a band near the wall (0.65–0.95 of the half-width, both sides) minus that in a band
/// around the axis (|x| < 0.25 of the half-width), averaged over the interfaces.
pub fn v_depth(
    frame: &ParticleFrame,
    fill_top: Real,
    layers: usize,
    half_width: Real,
    hopper_height: Real,
) -> (Option<Real>, usize) {
    let mut centre: Vec<(Real, usize)> = Vec::new();
    let mut wall: Vec<(Real, usize)> = Vec::new();
    for i in 0..frame.x.len() {
        let ax = frame.x[i].abs() / half_width;
        if frame.z[i] < 0.0 {
            continue;
        }
        if ax < 0.25 {
            centre.push((frame.z[i], frame.layer[i]));
        } else if (0.65..0.95).contains(&ax) {
            wall.push((frame.z[i], frame.layer[i]));
        }
    }
    let mut depths = Vec::new();
    for k in 0..layers.saturating_sub(1) {
        let start = (k + 1) as Real / layers as Real * fill_top;
        if start < hopper_height + 0.03 || start > fill_top - 0.02 {
            continue;
        }
        if let (Some(hc), Some(hw)) = (
            interface_height(&mut centre, k),
            interface_height(&mut wall, k),
        ) {
            depths.push(hw - hc);
        }
    }
    let n = depths.len();
    ((n > 0).then(|| depths.iter().sum::<Real>() / n as Real), n)
}

/// The numbers the report and the verdicts need, per case.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseResult {
    pub name: String,
    pub label: String,
    /// `None`: no insert.
    pub vertex_angle_deg: Option<Real>,
    pub insert_height_m: Option<Real>,
    pub particles: u64,
    pub removed_for_insert: u64,
    pub discharge_rate_particles_per_s: Real,
    /// Standard error of the rate from 4 blocks of the rate window, when it has enough rows.
    pub discharge_rate_se: Option<Real>,
    pub mass_rate_kg_per_s: Real,
    pub rate_window: String,
    pub time_to_empty_s: Option<Real>,
    pub simulated_discharge_s: Real,
    pub discharged_particles: u64,
    pub low_speed_area_fraction: Real,
    /// Standard error of the low-speed fraction over the seeds (`None`: one seed).
    #[serde(default)]
    pub low_speed_area_fraction_se: Option<Real>,
    /// The robust low-speed measure behind `low_speed_area_fraction` (its sensitivity table
    /// averaged over the seeds, the cell map of the first seed); `None`: summary.json's
    /// simple measure was used.
    #[serde(default)]
    pub low_speed_zone: Option<LowSpeedZone>,
    /// Mean normal pressure per hopper segment, mean of both walls, s1 at the outlet.
    pub segment_pressure_pa: Vec<Real>,
    /// Standard error per segment (empty: no estimate), like `mean_pressure_se_pa`.
    #[serde(default)]
    pub segment_pressure_se_pa: Vec<Real>,
    /// Standard error of the wall-mean pressure from 4 blocks of the rate window.
    pub mean_pressure_se_pa: Option<Real>,
    /// Independent fills (seeds) behind these numbers.
    #[serde(default = "one_seed")]
    pub seeds: usize,
    /// Degrees of freedom of the standard errors above, when combined over seeds (absent for
    /// one seed: the batch means' [`BATCH_DOF`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_dof: Option<SeDof>,
    /// V-shape proxy per flow-pattern snapshot (0: t = 0, then 20 %, 40 %, ... discharged).
    pub v_frames: Vec<VFrame>,
    pub fill_top_m: Real,
    pub case_wall_seconds: Real,
    /// `--steady`: settling measured after the run ([`super::steady::measured_settling`]; the
    /// latest over the seeds); `None` in the draining mode or when the rate never settled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_settling_s: Option<Real>,
}

fn one_seed() -> usize {
    1
}

/// Degrees of freedom of a batch-means standard error: 4 blocks.
pub const BATCH_DOF: Real = 3.0;

/// Degrees of freedom of a [`CaseResult`]'s standard errors (Student's t decides a
/// difference: `significance`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeDof {
    pub rate: Real,
    pub pressure: Real,
    pub segments: Vec<Real>,
    pub low_speed: Real,
}

impl CaseResult {
    /// The degrees of freedom `pick` reads, or one run's batch means'.
    fn dof(&self, pick: impl Fn(&SeDof) -> Option<Real>) -> Real {
        self.se_dof.as_ref().and_then(pick).unwrap_or(BATCH_DOF)
    }

    pub fn rate(&self) -> Estimate {
        Estimate::new(self.discharge_rate_particles_per_s, self.discharge_rate_se)
            .with_dof(self.dof(|d| Some(d.rate)))
    }

    pub fn mean_pressure(&self) -> Estimate {
        Estimate::new(self.mean_pressure_pa(), self.mean_pressure_se_pa)
            .with_dof(self.dof(|d| Some(d.pressure)))
    }

    /// Segment k (0-based, s1 at the outlet) with its standard error.
    pub fn segment(&self, k: usize) -> Estimate {
        Estimate::new(
            self.segment_pressure_pa
                .get(k)
                .copied()
                .unwrap_or(Real::NAN),
            self.segment_pressure_se_pa.get(k).copied(),
        )
        .with_dof(self.dof(|d| d.segments.get(k).copied()))
    }

    /// The low-speed zone: its error comes from the seeds only (seeds − 1 degrees of freedom).
    pub fn low_speed(&self) -> Estimate {
        Estimate::new(
            self.low_speed_area_fraction,
            self.low_speed_area_fraction_se,
        )
        .with_dof(self.dof(|d| Some(d.low_speed)))
    }

    /// 1-based segment of the highest mean pressure.
    pub fn max_segment(&self) -> usize {
        self.segment_pressure_pa
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(k, _)| k + 1)
    }

    /// Mean pressure over the hopper wall (all segments, both walls).
    pub fn mean_pressure_pa(&self) -> Real {
        let n = self.segment_pressure_pa.len().max(1) as Real;
        self.segment_pressure_pa.iter().sum::<Real>() / n
    }
}

/// Beverloo-type estimate of the planar outflow rate (particles/s): C·(φ/a)·√g·(D − k·d)^1.5
/// with C = 0.6, k = 1.5, φ = 0.82 (packing of the discs in the slab), a the mean disc area
/// and d the mean diameter. An order-of-magnitude check, not a fit.
pub fn beverloo_rate(config: &Config) -> Real {
    let diameters: Vec<Real> = config.scaled_diameters_m();
    let n = diameters.len().max(1) as Real;
    let d = diameters.iter().sum::<Real>() / n;
    let area = diameters
        .iter()
        .map(|d| std::f64::consts::PI * d * d / 4.0)
        .sum::<Real>()
        / n;
    let open = (config.silo.outlet_width_m - 1.5 * d).max(0.0);
    0.6 * (0.82 / area) * config.gravity_m_per_s2.sqrt() * open.powf(1.5)
}

/// Reads a finished case back: summary.json, case.json and the time series.
/// Whether the case in `dir` was stopped by SIGINT/SIGTERM (its `case.json` says so).
pub fn case_interrupted(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("case.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<CaseRecord>(&text).ok())
        .is_some_and(|record| record.interrupted)
}

pub fn read_case(dir: &Path) -> Result<CaseResult, StudyError> {
    let read = |name: &str| -> Result<String, StudyError> {
        let path = dir.join(name);
        std::fs::read_to_string(&path).map_err(io_error(&path))
    };
    let format = |name: &str, message: String| StudyError::Format {
        path: dir.join(name).display().to_string(),
        message,
    };
    let summary: Json = serde_json::from_str(&read("summary.json")?)
        .map_err(|e| format("summary.json", e.to_string()))?;
    let record: CaseRecord = serde_json::from_str(&read("case.json")?)
        .map_err(|e| format("case.json", e.to_string()))?;
    let num = |v: &Json| v.as_f64().unwrap_or(Real::NAN);
    let list = |v: &Json| -> Vec<Real> {
        v.as_array()
            .map_or(Vec::new(), |a| a.iter().map(num).collect())
    };
    let left = list(&summary["mean_segment_pressure_pa"]["left"]);
    let right = list(&summary["mean_segment_pressure_pa"]["right"]);
    let segment_pressure_pa: Vec<Real> = left
        .iter()
        .zip(&right)
        .map(|(a, b)| 0.5 * (a + b))
        .collect();
    let config = &summary["config"];
    let enabled = config["insert"]["enabled"].as_bool().unwrap_or(false);
    let window = list(&summary["rate_window_s"]);
    // A steady run's window is the study's, not summary.json's whole recirculating run.
    let steady = match record.steady {
        Some(w) => {
            let csv = read("timeseries.csv")?;
            let means = window_means(&csv, w.from_s(), w.to_s()).ok_or_else(|| {
                format(
                    "timeseries.csv",
                    format!("no rows span the steady window {}", w.label()),
                )
            })?;
            let errors = block_errors(&csv, means.from_s, means.to_s);
            let settling = errors.rate.and_then(|se| {
                measured_settling(
                    &csv,
                    means.rate_particles_per_s,
                    SETTLING_BAND_SE * se,
                    w.to_s(),
                )
            });
            Some((w, means, errors, settling))
        }
        None => None,
    };
    let errors = match (&steady, window.len()) {
        (Some((_, _, errors, _)), _) => errors.clone(),
        (None, 2) => block_errors(&read("timeseries.csv")?, window[0], window[1]),
        _ => BlockErrors::default(),
    };
    let segment_pressure_pa = match &steady {
        Some((_, means, _, _)) => means.segment_pressure_pa.clone(),
        None => segment_pressure_pa,
    };
    Ok(CaseResult {
        name: record.name.clone(),
        label: record.label.clone(),
        vertex_angle_deg: enabled.then(|| num(&config["insert"]["vertex_angle_deg"])),
        insert_height_m: enabled.then(|| num(&config["insert"]["height_above_orifice_m"])),
        particles: summary["initial_particles"].as_u64().unwrap_or(0),
        removed_for_insert: record.removed_for_insert,
        discharge_rate_particles_per_s: steady.as_ref().map_or_else(
            || num(&summary["discharge_rate_particles_per_s"]),
            |s| s.1.rate_particles_per_s,
        ),
        discharge_rate_se: errors.rate,
        mass_rate_kg_per_s: steady.as_ref().map_or_else(
            || num(&summary["mass_rate_kg_per_s"]),
            |s| s.1.mass_rate_kg_per_s,
        ),
        rate_window: steady.as_ref().map_or_else(
            || summary["rate_window"].as_str().unwrap_or("").to_string(),
            |s| s.0.label(),
        ),
        time_to_empty_s: summary["time_to_empty_s"].as_f64(),
        simulated_discharge_s: num(&summary["simulated_discharge_s"]),
        discharged_particles: summary["discharged_particles"].as_u64().unwrap_or(0),
        low_speed_area_fraction: record
            .low_speed_zone
            .as_ref()
            .and_then(|z| z.reference())
            .unwrap_or_else(|| num(&summary["low_speed_area_fraction"])),
        low_speed_area_fraction_se: None,
        low_speed_zone: record.low_speed_zone.clone(),
        segment_pressure_pa,
        segment_pressure_se_pa: errors.segments,
        mean_pressure_se_pa: errors.mean_pressure,
        seeds: 1,
        se_dof: None,
        v_frames: record.v_frames.clone(),
        fill_top_m: num(&summary["fill_top_m"]),
        case_wall_seconds: record.case_wall_seconds,
        steady_settling_s: steady.and_then(|s| s.3),
    })
}

/// Batch-means standard errors of one run.
#[derive(Clone, Debug, Default, PartialEq)]
struct BlockErrors {
    rate: Option<Real>,
    mean_pressure: Option<Real>,
    /// Per segment, mean of both walls (empty: no estimate).
    segments: Vec<Real>,
}

/// Standard errors of the rate, of the wall-mean pressure and of each segment's pressure
/// (both walls) from 4 equal blocks of the rows in (from, to].
fn block_errors(csv: &str, from: Real, to: Real) -> BlockErrors {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let pressure_cols: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| {
            h.ends_with("_pa") && (h.starts_with("left_s") || h.starts_with("right_s"))
        })
        .map(|(i, _)| i)
        .collect();
    // Segment k's two columns: left_s{k}_pa and right_s{k}_pa.
    let segments: Vec<[usize; 2]> = (1..)
        .map_while(|k| {
            Some([
                col(&format!("left_s{k}_pa"))?,
                col(&format!("right_s{k}_pa"))?,
            ])
        })
        .collect();
    let (Some(t_col), Some(n_col)) = (col("time_s"), col("discharged_particles")) else {
        return BlockErrors::default();
    };
    let rows: Vec<Vec<Real>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(Real::NAN))
                .collect()
        })
        .filter(|r: &Vec<Real>| r.len() == header.len() && r[t_col] > from && r[t_col] <= to)
        .collect();
    if rows.len() < 8 || pressure_cols.is_empty() {
        return BlockErrors::default();
    }
    let blocks = 4;
    let size = rows.len() / blocks;
    let mut rates = Vec::new();
    let mut pressures = Vec::new();
    let mut per_segment: Vec<Vec<Real>> = vec![Vec::new(); segments.len()];
    for b in 0..blocks {
        let chunk = &rows[b * size..(b + 1) * size];
        let (first, last) = (&chunk[0], &chunk[chunk.len() - 1]);
        let span = last[t_col] - first[t_col];
        if span > 0.0 {
            rates.push((last[n_col] - first[n_col]) / span);
        }
        let block_mean = |f: &dyn Fn(&Vec<Real>) -> Real| {
            chunk.iter().map(f).sum::<Real>() / chunk.len() as Real
        };
        pressures.push(block_mean(&|r| {
            pressure_cols.iter().map(|&c| r[c]).sum::<Real>() / pressure_cols.len() as Real
        }));
        for (k, [l, r]) in segments.iter().enumerate() {
            per_segment[k].push(block_mean(&|row| 0.5 * (row[*l] + row[*r])));
        }
    }
    BlockErrors {
        rate: (rates.len() == blocks)
            .then(|| standard_error(&rates))
            .flatten(),
        mean_pressure: standard_error(&pressures),
        segments: per_segment
            .iter()
            .map(|v| standard_error(v))
            .collect::<Option<Vec<_>>>()
            .unwrap_or_default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interface_height_separates_the_layers() {
        let mut column: Vec<(Real, usize)> = (0..20)
            .map(|i| (i as Real * 0.01, usize::from(i >= 12)))
            .collect();
        let h = interface_height(&mut column, 0).unwrap();
        assert!((h - 0.115).abs() < 1e-9, "{h}");
    }

    #[test]
    fn block_errors_cover_every_segment() {
        // Two segments; s2 alternates between blocks (±1 Pa on both walls), s1 is constant.
        let mut csv = String::from(
            "time_s,discharged_particles,left_s1_pa,left_s2_pa,right_s1_pa,right_s2_pa\n",
        );
        for i in 0..16 {
            let s2 = if (i / 4) % 2 == 0 { 9.0 } else { 11.0 };
            csv.push_str(&format!(
                "{},{},5,{s2},5,{s2}\n",
                0.1 * (i + 1) as Real,
                10 * i
            ));
        }
        let e = block_errors(&csv, 0.0, 10.0);
        assert_eq!(e.segments.len(), 2);
        assert_eq!(e.segments[0], 0.0);
        // Block means 9, 11, 9, 11: sd 1.155, SE 0.577.
        assert!(
            (e.segments[1] - (4.0 / 3.0 as Real).sqrt() / 2.0).abs() < 1e-12,
            "{e:?}"
        );
        assert!(e.rate.is_some() && e.mean_pressure.is_some());
    }
}
