//! The experiment's outputs: `experiment.json` (one record per step), `experiment.csv` (the
//! same, one row per step), `timeseries.csv` (the run's output intervals) and the figures
//! `rate_vs_height.png` (rate against insert height, one line per angle, ±1 standard error
//! bars), `pressure_profile.png` (mean segment pressure per step) and `timeseries.png` (the
//! rate over the whole run, each step's measured window shaded).

use std::path::Path;

use serde::Serialize;

use crate::config::Config;
use crate::math::Real;
use crate::report::{color, LineChart, Rgb};
use crate::simulate::{output_error, Row};

use super::{Experiment, ExperimentError, StepResult};

/// `experiment.json`.
#[derive(Serialize)]
struct ExperimentJson<'a> {
    steps: &'a [StepResult],
    interrupted: bool,
    simulated_discharge_s: Real,
    wall_seconds: Real,
    fill_wall_seconds: Real,
    threads: usize,
    config: &'a Config,
}

/// Writes every output into `dir`.
pub fn write_outputs(dir: &Path, experiment: &Experiment) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(output_error(dir))?;
    let run = &experiment.run;
    let json = ExperimentJson {
        steps: &experiment.steps,
        interrupted: experiment.interrupted,
        simulated_discharge_s: run.silo.discharge_time(),
        wall_seconds: experiment.wall_seconds,
        fill_wall_seconds: run.fill_wall_seconds,
        threads: run.silo.world.threads(),
        config: &run.silo.config,
    };
    write_records(dir, &json, &experiment.steps, &run.rows)?;
    run.write_csv(&dir.join("timeseries.csv"))?;
    Ok(())
}

/// What both modes write: `experiment.json` (`json`), `experiment.csv` and the figures, the
/// time series drawn from `series` (time, particles/s per output interval).
pub fn write_records(
    dir: &Path,
    json: &impl Serialize,
    steps: &[StepResult],
    series: &[Row],
) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(output_error(dir))?;
    let path = dir.join("experiment.json");
    let text = serde_json::to_string_pretty(json).expect("the experiment serialises");
    std::fs::write(&path, text).map_err(output_error(&path))?;
    let path = dir.join("experiment.csv");
    std::fs::write(&path, csv(steps)).map_err(output_error(&path))?;
    let figure = |name: &str, result: std::io::Result<()>| {
        let path = dir.join(name);
        result.map_err(output_error(&path))
    };
    figure(
        "rate_vs_height.png",
        rate_vs_height(steps, &dir.join("rate_vs_height.png")),
    )?;
    figure(
        "pressure_profile.png",
        pressure_profile(steps, &dir.join("pressure_profile.png")),
    )?;
    figure(
        "timeseries.png",
        time_series(series, steps, &dir.join("timeseries.png")),
    )?;
    Ok(())
}

/// One row per step: the set as `key=value;...`, then the measured values.
pub fn csv(steps: &[StepResult]) -> String {
    let segments = steps
        .first()
        .map_or(0, |s| s.mean_segment_pressure_pa.left.len());
    let mut text = String::from("index,set,t_set_s,t_arrived_s,t_start_s,t_end_s,discharge_rate_particles_per_s,discharge_rate_se_particles_per_s,mass_rate_kg_per_s,mass_rate_se_kg_per_s,insert_force_n,low_speed_area_fraction,vertex_angle_deg,height_above_orifice_m,base_radius_m,insert_enabled");
    for side in ["left", "right"] {
        for k in 1..=segments {
            text.push_str(&format!(",{side}_s{k}_pa"));
        }
    }
    text.push('\n');
    for s in steps {
        let set: Vec<String> = s.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
        text.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.index,
            set.join(";"),
            s.t_set_s,
            s.t_arrived_s,
            s.t_start_s,
            s.t_end_s,
            s.discharge_rate_particles_per_s,
            s.discharge_rate_se_particles_per_s,
            s.mass_rate_kg_per_s,
            s.mass_rate_se_kg_per_s,
            s.insert_force_n,
            s.low_speed_area_fraction,
            s.vertex_angle_deg,
            s.height_above_orifice_m,
            s.base_radius_m,
            s.insert_enabled
        ));
        let p = &s.mean_segment_pressure_pa;
        for v in p.left.iter().chain(&p.right) {
            text.push_str(&format!(",{v}"));
        }
        text.push('\n');
    }
    text
}

/// Rate against height, one line per vertex angle (steps without an insert left out), with
/// ±1 standard error bars drawn over the rendered chart.
fn rate_vs_height(steps: &[StepResult], path: &Path) -> std::io::Result<()> {
    let mut angles: Vec<Real> = steps
        .iter()
        .filter(|s| s.insert_enabled)
        .map(|s| s.vertex_angle_deg)
        .collect();
    angles.sort_by(|a, b| a.total_cmp(b));
    angles.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut chart = LineChart::new(
        "discharge rate per insert setting (bars: +/-1 standard error)",
        "insert height above the orifice (m)",
        "particles/s",
    );
    let mut points: Vec<Vec<(Real, Real, Real)>> = Vec::new();
    for angle in &angles {
        let mut p: Vec<(Real, Real, Real)> = steps
            .iter()
            .filter(|s| s.insert_enabled && (s.vertex_angle_deg - angle).abs() < 1e-9)
            .map(|s| {
                (
                    s.height_above_orifice_m,
                    s.discharge_rate_particles_per_s,
                    s.discharge_rate_se_particles_per_s,
                )
            })
            .collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        let x: Vec<Real> = p.iter().map(|q| q.0).collect();
        let y: Vec<Real> = p.iter().map(|q| q.1).collect();
        chart.series(&format!("{angle:.0} deg"), &x, &y);
        points.push(p);
    }
    let (low, high) = points
        .iter()
        .flatten()
        .filter(|q| q.2.is_finite())
        .fold((Real::INFINITY, Real::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q.1 - q.2), hi.max(q.1 + q.2))
        });
    if low.is_finite() && high > low {
        let pad = 0.1 * (high - low);
        chart.y_range(low - pad, high + pad);
    }
    chart.markers(true);
    let mut figure = chart.render();
    for (k, series) in points.iter().enumerate() {
        let ink = color::qualitative(k);
        for &(x, y, se) in series.iter().filter(|q| q.2.is_finite()) {
            let (px, top) = figure.area.to_pixel(x, y + se);
            let (_, bottom) = figure.area.to_pixel(x, y - se);
            figure.canvas.line(px, top, px, bottom, 1.5, ink);
            figure.canvas.line(px - 4.0, top, px + 4.0, top, 1.5, ink);
            figure
                .canvas
                .line(px - 4.0, bottom, px + 4.0, bottom, 1.5, ink);
        }
    }
    figure.save_png(path)
}

fn step_label(s: &StepResult) -> String {
    if s.insert_enabled {
        format!(
            "{}: {:.0} deg, {:.3} m",
            s.index, s.vertex_angle_deg, s.height_above_orifice_m
        )
    } else {
        format!("{}: no insert", s.index)
    }
}

/// The mean pressure (both walls) per segment, one line per step.
fn pressure_profile(steps: &[StepResult], path: &Path) -> std::io::Result<()> {
    let mut chart = LineChart::new(
        "mean normal pressure along the hopper wall, per step",
        "segment (s1 at the outlet)",
        "pressure (Pa)",
    );
    for s in steps {
        let p = &s.mean_segment_pressure_pa;
        let mean: Vec<Real> = p
            .left
            .iter()
            .zip(&p.right)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        let x: Vec<Real> = (1..=mean.len()).map(|k| k as Real).collect();
        chart.series(&step_label(s), &x, &mean);
    }
    chart.markers(true);
    chart.save_png(path)
}

/// The rate of every output interval over the whole run, each step's measured window shaded
/// (the background inside the window tinted, so the curve and the grid stay on top).
fn time_series(series: &[Row], steps: &[StepResult], path: &Path) -> std::io::Result<()> {
    let t: Vec<Real> = series.iter().map(|r| r.time_s).collect();
    let rate: Vec<Real> = series.iter().map(|r| r.particles_per_s).collect();
    let mut chart = LineChart::new(
        "discharge rate over the run (shaded: the measured windows)",
        "time (s)",
        "particles/s",
    );
    chart.series("particles/s", &t, &rate);
    let mut figure = chart.render();
    let area = figure.area;
    let tint = Rgb(255, 255, 255).mix(color::qualitative(1), 0.18);
    for s in steps {
        let (x0, _) = area.to_pixel(s.t_start_s.max(area.x_min), area.y_max);
        let (x1, _) = area.to_pixel(s.t_end_s.min(area.x_max), area.y_max);
        for y in (area.top as u32 + 1)..(area.bottom as u32) {
            for x in (x0.max(area.left + 1.0) as u32)..(x1.min(area.right) as u32) {
                if figure.canvas.pixel(x, y) == Some(Rgb::WHITE) {
                    figure.canvas.fill_rect(x as f64, y as f64, 1.0, 1.0, tint);
                }
            }
        }
    }
    figure.save_png(path)
}
