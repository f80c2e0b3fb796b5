//! Synthetic study case results: numbers that agree with every finding of the paper, with
//! standard errors, so a test can move one number (or one error) and watch a verdict change.
#![allow(dead_code)]

use silo_dem::study::low_speed_zone::{CELL_FLOWING, CELL_LOW_SPEED, CELL_NOT_COUNTED};
use silo_dem::study::{CaseResult, LowSpeedZone, SeDof, VFrame};

/// Seeds the synthetic cases stand for.
pub const SEEDS: usize = 3;

/// Degrees of freedom that make Student's t the normal quantile (1.96) to 4 digits.
pub const KNOWN_DOF: f64 = 1e9;

/// Every error of a case with [`KNOWN_DOF`].
pub fn known_dof() -> SeDof {
    SeDof {
        rate: KNOWN_DOF,
        pressure: KNOWN_DOF,
        segments: vec![KNOWN_DOF; 10],
        low_speed: KNOWN_DOF,
    }
}

/// Flow-pattern snapshots whose V sag after t = 0 is `depth_mm` ± `se_mm`.
pub fn frames(depth_mm: f64, se_mm: f64) -> Vec<VFrame> {
    (0..3)
        .map(|k| VFrame {
            time_s: k as f64,
            label: format!("snapshot {k}"),
            depth_m: Some(if k == 0 { 0.0 } else { 1e-3 * depth_mm }),
            depth_se_m: Some(1e-3 * se_mm),
            depth_dof: None,
            interfaces: 3,
        })
        .collect()
}

/// A low-speed measure whose reference share is `fraction`, half of it at the 5 % threshold
/// and twice it at 20 %, on every grid; a 4 × 4 map with one low-speed cell.
pub fn zone(fraction: f64) -> LowSpeedZone {
    LowSpeedZone {
        fractions: vec![vec![0.5 * fraction, fraction, 2.0 * fraction]; 3],
        counted_cells: vec![400, 100, 25],
        samples: 30,
        mean_outlet_speed_m_per_s: 0.9,
        map: (0..16)
            .map(|k| match k {
                0 => CELL_LOW_SPEED,
                12..=15 => CELL_NOT_COUNTED,
                _ => CELL_FLOWING,
            })
            .collect(),
        map_nx: 4,
        map_nz: 4,
        map_cell_m: 0.02,
    }
}

/// A case with a rising pressure profile whose mean is `pressure` (so s10 is the maximum);
/// standard errors: rate 5 /s, every pressure 1 Pa, low-speed fraction 0.01, V sag 1 mm. The
/// errors are treated as known (KNOWN_DOF degrees of freedom: the normal threshold), the V
/// sag's as the spread of the SEEDS (SEEDS − 1).
pub fn case(
    name: &str,
    insert: Option<(f64, f64)>,
    rate: f64,
    low_speed: f64,
    pressure: f64,
) -> CaseResult {
    CaseResult {
        name: name.into(),
        label: name.into(),
        vertex_angle_deg: insert.map(|i| i.0),
        insert_height_m: insert.map(|i| i.1),
        particles: 4000,
        removed_for_insert: 0,
        discharge_rate_particles_per_s: rate,
        discharge_rate_se: Some(5.0),
        mass_rate_kg_per_s: rate * 2e-4,
        rate_window: "15-60 % of the mass discharged".into(),
        time_to_empty_s: Some(4000.0 / rate),
        simulated_discharge_s: 4000.0 / rate,
        discharged_particles: 4000,
        low_speed_area_fraction: low_speed,
        low_speed_area_fraction_se: Some(0.01),
        low_speed_zone: Some(zone(low_speed)),
        segment_pressure_pa: (1..=10).map(|k| pressure * k as f64 / 5.5).collect(),
        segment_pressure_se_pa: vec![1.0; 10],
        mean_pressure_se_pa: Some(1.0),
        seeds: SEEDS,
        se_dof: Some(known_dof()),
        v_frames: frames(20.0, 1.0),
        fill_top_m: 0.45,
        case_wall_seconds: 1.0,
        steady_settling_s: None,
    }
}

/// Numbers that agree with every finding of the paper, every difference resolved.
pub fn paper_like() -> Vec<CaseResult> {
    vec![
        case("baseline", None, 1000.0, 0.30, 800.0),
        case("theta30", Some((30.0, 0.06)), 900.0, 0.25, 700.0),
        case("theta60_B", Some((60.0, 0.06)), 910.0, 0.20, 750.0),
        case("theta90", Some((90.0, 0.06)), 905.0, 0.15, 650.0),
        case("levelA", Some((60.0, 0.04)), 880.0, 0.28, 800.0),
        case("levelC", Some((60.0, 0.08)), 920.0, 0.18, 720.0),
        case("levelD", Some((60.0, 0.10)), 930.0, 0.10, 690.0),
    ]
}

pub fn by_name<'a>(cases: &'a mut [CaseResult], name: &str) -> &'a mut CaseResult {
    cases.iter_mut().find(|c| c.name == name).unwrap()
}

/// Scales a case's pressure profile so that its mean becomes `mean`.
pub fn set_mean_pressure(case: &mut CaseResult, mean: f64) {
    let factor = mean / case.mean_pressure_pa();
    case.segment_pressure_pa
        .iter_mut()
        .for_each(|p| *p *= factor);
}
