//! Synthetic telemetry with distinct, non-round values, shared by the tests and examples.
#![allow(dead_code)]

use silo_dem::config::ParameterValue as ConfigValue;
use silo_dem::msg::{ParameterEvent, Time};
use silo_dem::snapshot::{DischargeSnapshot, InsertSnapshot, Telemetry, WallPressureSnapshot};

pub const SEGMENTS: usize = 10;

/// Output interval `i` at `dt` simulated seconds per interval.
pub fn telemetry(i: u64, dt: f64) -> Telemetry {
    let t = i as f64 * dt;
    let f = i as f64;
    let seg = |k: usize, scale: f64| {
        (0..SEGMENTS)
            .map(|s| scale * (1.0 + s as f64) + f * 0.37 + k as f64)
            .collect()
    };
    // The insert angle ramps from 60° to 90° between intervals 40 and 70: a live change.
    let target = if i >= 40 { 90.0 } else { 60.0 };
    let angle = if i < 40 {
        60.0
    } else {
        (60.0 + (i - 40) as f64).min(90.0)
    };
    Telemetry {
        step: i * 1000,
        sim_time_s: t,
        wall_pressure: WallPressureSnapshot {
            segment_centre_m: (0..SEGMENTS).map(|s| 0.0125 + 0.025 * s as f64).collect(),
            left_pressure_pa: seg(0, 101.5),
            right_pressure_pa: seg(1, 99.25),
            left_normal_force_n: seg(2, 0.0625),
            right_normal_force_n: seg(3, 0.0575),
            window_s: dt,
        },
        discharge: DischargeSnapshot {
            particles_per_s: 1200.0 + f * 0.5,
            mass_kg_per_s: 0.0123 + f * 1e-5,
            cumulative_particles: i * 61,
            cumulative_mass_kg: f * 6.15e-4,
            particles_in_silo: 20_000u64.saturating_sub(i * 61),
        },
        insert: InsertSnapshot {
            enabled: true,
            target_vertex_angle_deg: target,
            vertex_angle_deg: angle,
            target_height_above_orifice_m: 0.06,
            height_above_orifice_m: 0.06,
            base_radius_m: 0.0225,
            moving: angle != target,
            force_n: [0.125 + f * 1e-3, -9.75 - f * 1e-2, 0.0],
        },
    }
}

/// The parameter event of the change at interval 40.
pub fn angle_change_event(node: &str, t: f64) -> ParameterEvent {
    ParameterEvent::changed(
        Time::from_secs_f64(t),
        node,
        &[(
            "insert.vertex_angle_deg".to_string(),
            ConfigValue::Double(90.0),
        )],
    )
}

/// A small particle cloud for interval `i`.
pub fn particles(i: u64, n: usize) -> (Vec<[f64; 3]>, Vec<f64>, Vec<u32>) {
    let positions = (0..n)
        .map(|k| {
            [
                k as f64 * 1e-3,
                0.5 - i as f64 * 1e-3,
                (k % 7) as f64 * 1e-3,
            ]
        })
        .collect();
    let speeds = (0..n).map(|k| 0.01 * k as f64 + i as f64 * 1e-3).collect();
    let layers = (0..n).map(|k| (k / 50) as u32).collect();
    (positions, speeds, layers)
}
