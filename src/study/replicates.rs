//! Replicate fills (`study paper --seeds N`): every case runs from N independent fills (the
//! case's `seed`, or `--base-seed`, then `seed + 1`, …), and the per-seed results combine into one
//! [`CaseResult`] whose means carry standard errors from the seeds and from the batch means
//! inside each run ([`combine`]).
//!
//! The first seed writes into `<out>/<case>/` as a single-seed study does; the others into
//! `<out>/<case>/seeds/<seed>/`, so a one-seed study and the first seed of a replicated one
//! share their outputs (and resume from each other).

use std::path::{Path, PathBuf};

use crate::math::Real;

use super::low_speed_zone::LowSpeedZone;
use super::significance::{combine, Estimate};
use super::{CaseResult, CaseSpec, SeDof, VFrame};

/// `--seeds` when not given: two fills per case keep the full study near 40 min on 2 cores
/// (one seed took 17–25 min); see `docs/study-statistics.md`.
pub const DEFAULT_SEEDS: usize = 2;

/// The most `--seeds` accepts (each seed is a full set of cases).
pub const MAX_SEEDS: usize = 64;

/// One case from one fill.
#[derive(Clone, Debug)]
pub struct SeedRun {
    /// Index of the case in the study's list.
    pub case: usize,
    /// 0 for the case's own seed.
    pub replicate: usize,
    pub spec: CaseSpec,
    pub dir: PathBuf,
}

/// Every case × every seed, the first seed of every case first (so that an interrupted
/// replicated study has whole single-seed results soonest). `base_seed` (`--base-seed`)
/// replaces every case's own `seed` as the first one: the same runs as case files that say
/// `seed: N`.
pub fn seed_runs(
    cases: &[CaseSpec],
    seeds: usize,
    base_seed: Option<u64>,
    out_dir: &Path,
) -> Vec<SeedRun> {
    let mut runs = Vec::new();
    for replicate in 0..seeds.max(1) {
        for (i, case) in cases.iter().enumerate() {
            let mut spec = case.clone();
            // `--base-seed` is checked to leave room for MAX_SEEDS replicates.
            spec.config.seed = base_seed.unwrap_or(case.config.seed) + replicate as u64;
            let dir = if replicate == 0 {
                out_dir.join(&case.name)
            } else {
                out_dir
                    .join(&case.name)
                    .join("seeds")
                    .join(spec.config.seed.to_string())
            };
            runs.push(SeedRun {
                case: i,
                replicate,
                spec,
                dir,
            });
        }
    }
    runs
}

fn mean(values: impl Iterator<Item = Real>) -> Real {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    sum / n.max(1) as Real
}

/// The sensitivity table averaged over the seeds (every seed must have one); the first
/// seed's cell map.
fn mean_zone(per_seed: &[CaseResult]) -> Option<LowSpeedZone> {
    let zones: Vec<&LowSpeedZone> = per_seed
        .iter()
        .map(|c| c.low_speed_zone.as_ref())
        .collect::<Option<_>>()?;
    let mut out = zones[0].clone();
    for (g, row) in out.fractions.iter_mut().enumerate() {
        for (t, v) in row.iter_mut().enumerate() {
            *v = mean(zones.iter().map(|z| z.fractions[g][t]));
        }
    }
    out.samples = zones.iter().map(|z| z.samples).sum();
    out.mean_outlet_speed_m_per_s = mean(zones.iter().map(|z| z.mean_outlet_speed_m_per_s));
    Some(out)
}

/// One case's results over its seeds: means, and standard errors that combine the seed
/// spread with the batch means of each run. One seed returns it unchanged.
pub fn combine_seeds(per_seed: &[CaseResult]) -> Option<CaseResult> {
    let first = per_seed.first()?;
    if per_seed.len() == 1 {
        return Some(first.clone());
    }
    let n = per_seed.len();
    let rate = combine(&per_seed.iter().map(|c| c.rate()).collect::<Vec<_>>());
    let pressure = combine(
        &per_seed
            .iter()
            .map(|c| c.mean_pressure())
            .collect::<Vec<_>>(),
    );
    let low = combine(&per_seed.iter().map(|c| c.low_speed()).collect::<Vec<_>>());
    let segments = per_seed
        .iter()
        .map(|c| c.segment_pressure_pa.len())
        .min()
        .unwrap_or(0);
    let segment: Vec<Estimate> = (0..segments)
        .map(|k| combine(&per_seed.iter().map(|c| c.segment(k)).collect::<Vec<_>>()))
        .collect();
    let frames = per_seed.iter().map(|c| c.v_frames.len()).min().unwrap_or(0);
    let v_frames = (0..frames)
        .map(|k| {
            let depths: Option<Vec<Estimate>> = per_seed
                .iter()
                .map(|c| c.v_frames[k].depth_m.map(|d| Estimate::new(d, None)))
                .collect();
            let depth = depths.map(|d| combine(&d));
            VFrame {
                time_s: mean(per_seed.iter().map(|c| c.v_frames[k].time_s)),
                label: first.v_frames[k].label.clone(),
                depth_m: depth.map(|d| d.mean),
                depth_se_m: depth.and_then(|d| d.se),
                depth_dof: depth.and_then(|d| d.se.map(|_| d.dof)),
                interfaces: per_seed
                    .iter()
                    .map(|c| c.v_frames[k].interfaces)
                    .min()
                    .unwrap_or(0),
            }
        })
        .collect();
    let round =
        |f: &dyn Fn(&CaseResult) -> u64| mean(per_seed.iter().map(|c| f(c) as Real)).round() as u64;
    Some(CaseResult {
        name: first.name.clone(),
        label: first.label.clone(),
        vertex_angle_deg: first.vertex_angle_deg,
        insert_height_m: first.insert_height_m,
        particles: round(&|c| c.particles),
        removed_for_insert: round(&|c| c.removed_for_insert),
        discharge_rate_particles_per_s: rate.mean,
        discharge_rate_se: rate.se,
        mass_rate_kg_per_s: mean(per_seed.iter().map(|c| c.mass_rate_kg_per_s)),
        rate_window: format!("{} (each of {n} seeds)", first.rate_window),
        time_to_empty_s: per_seed
            .iter()
            .map(|c| c.time_to_empty_s)
            .collect::<Option<Vec<Real>>>()
            .map(|t| mean(t.into_iter())),
        simulated_discharge_s: mean(per_seed.iter().map(|c| c.simulated_discharge_s)),
        discharged_particles: round(&|c| c.discharged_particles),
        low_speed_area_fraction: low.mean,
        low_speed_area_fraction_se: low.se,
        low_speed_zone: mean_zone(per_seed),
        segment_pressure_pa: segment.iter().map(|e| e.mean).collect(),
        segment_pressure_se_pa: segment
            .iter()
            .map(|e| e.se)
            .collect::<Option<Vec<Real>>>()
            .unwrap_or_default(),
        // The mean of the segment means is the mean of the seeds' wall means.
        mean_pressure_se_pa: pressure.se,
        seeds: n,
        se_dof: Some(SeDof {
            rate: rate.dof,
            pressure: pressure.dof,
            segments: segment.iter().map(|e| e.dof).collect(),
            low_speed: low.dof,
        }),
        v_frames,
        fill_top_m: mean(per_seed.iter().map(|c| c.fill_top_m)),
        case_wall_seconds: per_seed.iter().map(|c| c.case_wall_seconds).sum(),
        steady_settling_s: per_seed
            .iter()
            .filter_map(|c| c.steady_settling_s)
            .reduce(Real::max),
    })
}
