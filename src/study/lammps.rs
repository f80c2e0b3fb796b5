//! The LAMMPS reference in `REPORT.md` (issue #20): the recorded runs of an established DEM code
//! on the same planar deck (`tests/lammps/`, docs/study-statistics.md "Reference: LAMMPS"),
//! read from their `result.json` files when they are present, pooled over the seeds per code as
//! the study pools its own seeds ([`combine`]), and set side by side. No number of it lives in
//! the code: without the files there is no section.

use std::path::Path;

use serde::Serialize;
use serde_json::Value as Json;

use crate::math::Real;

use super::significance::{combine, Estimate};

/// The recorded runs, relative to the working directory (the repository's root, where
/// `--cases-dir`'s default is relative to as well).
pub const LAMMPS_RESULTS_DIR: &str = "tests/lammps/results";

/// One code's recorded runs, pooled over its seeds: (mean, standard error) pairs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CodeRuns {
    /// "LAMMPS" or "silo-dem" (the first word of `result.json`'s `code`).
    pub code: String,
    pub seeds: Vec<u64>,
    pub initial_particles: u64,
    pub discharge_rate_particles_per_s: [Real; 2],
    pub hopper_mean_pressure_pa: [Real; 2],
    /// Per hopper segment, both walls, s1 at the outlet.
    pub segment_pressure_pa: Vec<[Real; 2]>,
}

/// The reference comparison as `REPORT.md` shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferenceComparison {
    pub dir: String,
    pub codes: Vec<CodeRuns>,
}

fn estimate(v: &Json) -> Option<Estimate> {
    Some(Estimate::new(v["mean"].as_f64()?, v["se"].as_f64()))
}

fn pair(e: Estimate) -> [Real; 2] {
    [e.mean, e.se.unwrap_or(Real::NAN)]
}

/// One run's numbers: rate, hopper mean pressure, each segment (mean of both walls, SE of that
/// mean), as `tests/lammps/reference.py` pools them.
fn run_numbers(r: &Json) -> Option<(Estimate, Estimate, Vec<Estimate>)> {
    let rate = estimate(&r["discharge_rate_particles_per_s"])?;
    let wall = estimate(&r["hopper_mean_pressure_pa"])?;
    let (left, right) = (
        r["segment_pressure_pa"]["left"].as_array()?,
        r["segment_pressure_pa"]["right"].as_array()?,
    );
    let segments = left
        .iter()
        .zip(right)
        .map(|(l, r)| {
            let (l, r) = (estimate(l)?, estimate(r)?);
            let se = l.se.zip(r.se).map(|(a, b)| 0.5 * a.hypot(b));
            Some(Estimate::new(0.5 * (l.mean + r.mean), se))
        })
        .collect::<Option<Vec<_>>>()?;
    Some((rate, wall, segments))
}

/// Reads `<dir>/*/result.json` and pools them per code; `None` when the directory or its
/// results are missing (a run from outside the repository), or unreadable (logged).
pub fn read_reference(dir: &Path) -> Option<ReferenceComparison> {
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| Some(e.ok()?.path().join("result.json")))
        .filter(|p| p.exists())
        .collect();
    paths.sort();
    let mut groups: Vec<(String, Vec<Json>)> = Vec::new();
    for path in paths {
        let parsed = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<Json>(&t).ok());
        let Some(json) = parsed.filter(|j| run_numbers(j).is_some()) else {
            log::warn!("{}: not a reference result, left out", path.display());
            continue;
        };
        let code = json["code"]
            .as_str()
            .and_then(|c| c.split_whitespace().next())
            .unwrap_or("?")
            .to_string();
        match groups.iter_mut().find(|g| g.0 == code) {
            Some(g) => g.1.push(json),
            None => groups.push((code, vec![json])),
        }
    }
    groups.sort_by(|a, b| a.0.cmp(&b.0));
    let codes: Vec<CodeRuns> = groups
        .into_iter()
        .map(|(code, runs)| {
            let numbers: Vec<_> = runs.iter().filter_map(run_numbers).collect();
            let segments = numbers.iter().map(|n| n.2.len()).min().unwrap_or(0);
            CodeRuns {
                code,
                seeds: runs.iter().filter_map(|r| r["seed"].as_u64()).collect(),
                initial_particles: runs[0]["initial_particles"].as_u64().unwrap_or(0),
                discharge_rate_particles_per_s: pair(combine(
                    &numbers.iter().map(|n| n.0).collect::<Vec<_>>(),
                )),
                hopper_mean_pressure_pa: pair(combine(
                    &numbers.iter().map(|n| n.1).collect::<Vec<_>>(),
                )),
                segment_pressure_pa: (0..segments)
                    .map(|k| pair(combine(&numbers.iter().map(|n| n.2[k]).collect::<Vec<_>>())))
                    .collect(),
            }
        })
        .collect();
    (!codes.is_empty()).then(|| ReferenceComparison {
        dir: dir.display().to_string(),
        codes,
    })
}

/// The difference of the first code from the second, in % and in SE of the difference.
fn difference(a: [Real; 2], b: [Real; 2]) -> String {
    let se = a[1].hypot(b[1]);
    format!(
        "{:+.1} % ({:+.1} SE)",
        100.0 * (a[0] - b[0]) / b[0],
        (a[0] - b[0]) / se
    )
}

/// `REPORT.md`'s section: the rate and the hopper pressures of each code, mean ± SE.
pub(super) fn reference_section(c: &ReferenceComparison) -> String {
    let mut s = String::from("## Reference: LAMMPS on the same deck\n\n");
    let who: Vec<String> = c
        .codes
        .iter()
        .map(|r| {
            let seeds: Vec<String> = r.seeds.iter().map(|s| s.to_string()).collect();
            format!(
                "{} (seeds {}, {} spheres)",
                r.code,
                seeds.join(", "),
                r.initial_particles
            )
        })
        .collect();
    s.push_str(&format!(
        "The recorded runs in `{}` ({}), read when this report was written: the planar silo of the paper preset in LAMMPS (`gran/hooke/history`, `fix enforce2d`) and in silo-dem from the same lattice, each reduced by `tests/lammps/reference.py` over 15–60 % of the mass discharged, with 4 batch means per run and seeds pooled as in this study. These are a reduced silo's runs, not this study's cases; the deck and the agreement are described in docs/study-statistics.md.\n\n",
        c.dir,
        who.join("; ")
    ));
    s.push_str("| quantity |");
    for r in &c.codes {
        s.push_str(&format!(" {} |", r.code));
    }
    let two = c.codes.len() == 2;
    if two {
        s.push_str(&format!(" {} − {} |", c.codes[0].code, c.codes[1].code));
    }
    s.push_str(&format!(
        "\n|---|{}",
        "---|".repeat(c.codes.len() + usize::from(two))
    ));
    s.push('\n');
    let segments = c
        .codes
        .iter()
        .map(|r| r.segment_pressure_pa.len())
        .min()
        .unwrap_or(0);
    let column = |pick: &dyn Fn(&CodeRuns) -> [Real; 2]| -> Vec<[Real; 2]> {
        c.codes.iter().map(pick).collect()
    };
    let mut rows: Vec<(String, Vec<[Real; 2]>)> = vec![
        (
            "discharge rate (particles/s)".into(),
            column(&|r| r.discharge_rate_particles_per_s),
        ),
        (
            "hopper mean pressure (Pa)".into(),
            column(&|r| r.hopper_mean_pressure_pa),
        ),
    ];
    for k in 0..segments {
        rows.push((
            format!("segment s{} (Pa)", k + 1),
            column(&|r| r.segment_pressure_pa[k]),
        ));
    }
    for (label, values) in &rows {
        s.push_str(&format!("| {label} |"));
        for [m, e] in values {
            s.push_str(&format!(" {m:.1} ± {e:.1} |"));
        }
        if two {
            s.push_str(&format!(" {} |", difference(values[0], values[1])));
        }
        s.push('\n');
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(code: &str, seed: u64, rate: Real, se: Real) -> String {
        let seg = |m: Real| format!("{{\"mean\": {m}, \"se\": 2.0}}");
        format!(
            "{{\"code\": \"{code} seed {seed}\", \"seed\": {seed}, \"initial_particles\": 2000, \"discharge_rate_particles_per_s\": {{\"mean\": {rate}, \"se\": {se}}}, \"hopper_mean_pressure_pa\": {{\"mean\": 500, \"se\": 10}}, \"segment_pressure_pa\": {{\"left\": [{}, {}], \"right\": [{}, {}]}}}}",
            seg(100.0), seg(200.0), seg(300.0), seg(400.0)
        )
    }

    #[test]
    fn the_reference_runs_are_pooled_per_code_and_compared() {
        let dir = std::env::temp_dir().join(format!("silo-dem-lammps-ref-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (name, text) in [
            ("lammps-seed-1", result("LAMMPS", 1, 900.0, 10.0)),
            ("lammps-seed-2", result("LAMMPS", 2, 1000.0, 10.0)),
            ("silo-dem-seed-1", result("silo-dem", 1, 950.0, 20.0)),
            ("junk", "{\"code\": \"x\"}".into()),
        ] {
            std::fs::create_dir_all(dir.join(name)).unwrap();
            std::fs::write(dir.join(name).join("result.json"), text).unwrap();
        }
        let c = read_reference(&dir).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(c.codes.len(), 2);
        let (lammps, ours) = (&c.codes[0], &c.codes[1]);
        assert_eq!(
            (lammps.code.as_str(), ours.code.as_str()),
            ("LAMMPS", "silo-dem")
        );
        assert_eq!(lammps.seeds, vec![1, 2]);
        // Seed means 900 and 1000: SE of the mean 50, above the within-run √200/2.
        assert_eq!(lammps.discharge_rate_particles_per_s, [950.0, 50.0]);
        assert_eq!(ours.discharge_rate_particles_per_s, [950.0, 20.0]);
        // Segment s1: both walls (100 + 300)/2, SE ½√(2² + 2²) for one seed.
        assert_eq!(
            ours.segment_pressure_pa[0],
            [200.0, 0.5 * (8.0 as Real).sqrt()]
        );
        let text = reference_section(&c);
        assert!(
            text.contains(
                "| discharge rate (particles/s) | 950.0 ± 50.0 | 950.0 ± 20.0 | +0.0 % (+0.0 SE) |"
            ),
            "{text}"
        );
        assert!(text.contains("segment s2 (Pa)"), "{text}");
        assert!(read_reference(&dir).is_none());
    }
}
