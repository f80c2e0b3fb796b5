//! `REPORT.md` and the cross-case figures.

use std::path::Path;

use crate::math::Real;
use crate::report::{BarChart, LineChart};

use super::low_speed_figure::low_speed_cells_png;
use super::low_speed_zone::{
    LowSpeedZone, GRIDS_M, MIN_CELL_SAMPLES, MIN_OCCUPANCY, REFERENCE, THRESHOLDS,
};
use super::verdicts::{angle_case, baseline, level_case};
use super::{
    io_error, CaseResult, SteadyWindow, StudyError, StudyResult, Verdict, FULL_MAX_DISCHARGE_S,
    INSTALL_SETTLE_S,
};

/// File names of the cross-case figures.
pub const FIGURES: [&str; 5] = [
    "pressure_profile_angles.png",
    "pressure_profile_levels.png",
    "discharge_rate.png",
    "low_speed_zone.png",
    "low_speed_cells.png",
];

/// ASCII label for the figures (the bitmap font has no θ or °).
fn short_label(c: &CaseResult) -> String {
    match (c.vertex_angle_deg, c.insert_height_m) {
        (Some(a), Some(h)) => format!("{a:.0} deg, {:.0} mm", 1e3 * h),
        _ => "no insert".into(),
    }
}

pub(super) fn write_figures(dir: &Path, study: &StudyResult) -> Result<(), StudyError> {
    let cases = &study.cases;
    let profile = |name: &str, title: &str, members: Vec<(String, &CaseResult)>| {
        let mut chart = LineChart::new(
            title,
            "hopper wall segment (s1 outlet, s10 bin)",
            "mean normal pressure (Pa)",
        );
        for (label, c) in &members {
            let x: Vec<Real> = (1..=c.segment_pressure_pa.len())
                .map(|k| k as Real)
                .collect();
            chart.series(label, &x, &c.segment_pressure_pa);
        }
        chart.markers(true);
        let path = dir.join(name);
        chart.save_png(&path).map_err(io_error(&path))
    };
    let base = baseline(cases);
    let mut angles: Vec<(String, &CaseResult)> = [30.0, 60.0, 90.0]
        .iter()
        .filter_map(|&a| angle_case(cases, a).map(|c| (format!("theta = {a:.0} deg"), c)))
        .collect();
    let mut levels: Vec<(String, &CaseResult)> =
        [(0.04, "A"), (0.06, "B"), (0.08, "C"), (0.10, "D")]
            .iter()
            .filter_map(|&(h, n)| {
                level_case(cases, h).map(|c| (format!("level {n} ({:.2} m)", h), c))
            })
            .collect();
    if let Some(b) = base {
        angles.push(("no insert".into(), b));
        levels.push(("no insert".into(), b));
    }
    profile(
        FIGURES[0],
        "wall pressure: vertex angle (insert at 0.06 m)",
        angles,
    )?;
    profile(FIGURES[1], "wall pressure: insert level (60 deg)", levels)?;
    let names: Vec<String> = cases.iter().map(short_label).collect();
    let bars = |name: &str, title: &str, y: &str, group: &str, values: Vec<Real>| {
        let mut chart = BarChart::new(title, "case", y);
        chart.categories(&names).group(group, &values);
        let path = dir.join(name);
        chart.save_png(&path).map_err(io_error(&path))
    };
    bars(
        FIGURES[2],
        "discharge rate per case",
        "particles/s",
        "rate",
        cases
            .iter()
            .map(|c| c.discharge_rate_particles_per_s)
            .collect(),
    )?;
    bars(
        FIGURES[3],
        "low-speed zone (< 10 % of outlet speed)",
        "% of the filled area",
        "zone",
        cases
            .iter()
            .map(|c| 100.0 * c.low_speed_area_fraction)
            .collect(),
    )?;
    let panels: Vec<(String, &LowSpeedZone)> = cases
        .iter()
        .filter_map(|c| c.low_speed_zone.as_ref().map(|z| (short_label(c), z)))
        .collect();
    let path = dir.join(FIGURES[4]);
    low_speed_cells_png(&path, &panels).map_err(io_error(&path))?;
    Ok(())
}

/// The banner of a report written after SIGINT/SIGTERM.
fn interrupted_note(cases: &[String]) -> String {
    let which = if cases.is_empty() {
        "every case had finished".to_string()
    } else {
        format!(
            "cases {} stopped before their end, so their numbers cover only the part that ran",
            cases.join(", ")
        )
    };
    format!("> **Interrupted** (SIGINT/SIGTERM): {which}. Running the same command again resumes: finished cases are skipped, interrupted ones run again.\n\n")
}

/// The sensitivity table of one group of cases (names, cases, the paper's lowest and highest).
fn sensitivity_table(s: &mut String, members: &[(&str, &CaseResult)], (low, high): (&str, &str)) {
    let zones: Option<Vec<&LowSpeedZone>> = members
        .iter()
        .map(|(_, c)| c.low_speed_zone.as_ref())
        .collect();
    let Some(zones) = zones else {
        s.push_str("(a case of this group has no low-speed measure)\n\n");
        return;
    };
    s.push_str("| grid (m) | threshold |");
    for (n, _) in members {
        s.push_str(&format!(" {n} (%) |"));
    }
    s.push_str(" order, low → high | paper's lowest and highest |\n|---|---|");
    for _ in members {
        s.push_str("---|");
    }
    s.push_str("---|---|\n");
    let mut agree = 0;
    for (g, grid) in GRIDS_M.iter().enumerate() {
        for (t, threshold) in THRESHOLDS.iter().enumerate() {
            let values: Vec<Real> = zones.iter().map(|z| z.fractions[g][t]).collect();
            let mut order: Vec<(usize, Real)> = values.iter().copied().enumerate().collect();
            order.sort_by(|a, b| a.1.total_cmp(&b.1));
            let names: Vec<&str> = order.iter().map(|(i, _)| members[*i].0).collect();
            let holds = names.first() == Some(&low) && names.last() == Some(&high);
            agree += usize::from(holds);
            let mark = if (g, t) == REFERENCE {
                " (reference)"
            } else {
                ""
            };
            s.push_str(&format!("| {grid:.2} | {:.0} %{mark} |", 100.0 * threshold));
            for v in &values {
                s.push_str(&format!(" {:.1} |", 100.0 * v));
            }
            s.push_str(&format!(
                " {} | {} |\n",
                names.join(" < "),
                if holds { "hold" } else { "do not hold" }
            ));
        }
    }
    s.push_str(&format!(
        "\nThe paper's extremes ({low} lowest, {high} highest) hold in {agree} of {} choices.\n\n",
        GRIDS_M.len() * THRESHOLDS.len()
    ));
}

/// `REPORT.md`'s section on the low-speed measure's choices.
fn low_speed_sensitivity(s: &mut String, cases: &[CaseResult]) {
    s.push_str("## Low-speed zone: how the choices change it\n\n");
    s.push_str(&format!(
        "Share of the counted cells slower than the threshold × the mean outlet speed, over the steady window, per grid and threshold (means over the seeds). A cell is counted when it averaged at least {MIN_CELL_SAMPLES} particle velocities and held material in at least {:.0} % of the window's samples (the region that holds material for the whole window; the stray sphere above the free surface and the descending surface are outside it). The verdicts use the reference choice. Cell maps side by side: [low_speed_cells.png](low_speed_cells.png).\n\n",
        100.0 * MIN_OCCUPANCY
    ));
    let angles: Vec<(&str, &CaseResult)> =
        [(30.0, "θ = 30°"), (60.0, "θ = 60°"), (90.0, "θ = 90°")]
            .iter()
            .filter_map(|&(a, n)| angle_case(cases, a).map(|c| (n, c)))
            .collect();
    if angles.len() == 3 {
        s.push_str("Vertex angle (insert at 0.06 m):\n\n");
        sensitivity_table(s, &angles, ("θ = 90°", "θ = 30°"));
    }
    let levels: Vec<(&str, &CaseResult)> = [(0.04, "A"), (0.06, "B"), (0.08, "C"), (0.10, "D")]
        .iter()
        .filter_map(|&(h, n)| level_case(cases, h).map(|c| (n, c)))
        .collect();
    if levels.len() == 4 {
        s.push_str("Insert level (θ = 60°):\n\n");
        sensitivity_table(s, &levels, ("D", "A"));
    }
}

/// The steady mode's paragraph (`--steady`): its window, and the settling measured per case.
fn steady_text(study: &StudyResult, w: SteadyWindow, n: u64) -> String {
    let settled: Vec<String> = study
        .cases
        .iter()
        .map(|c| {
            c.steady_settling_s
                .map_or(format!("{} not settled", c.name), |t| {
                    format!("{} {t:.2} s", c.name)
                })
        })
        .collect();
    let late = study
        .cases
        .iter()
        .any(|c| c.steady_settling_s.is_none_or(|t| t > w.from_s()));
    format!(
        "This run is in **steady mode** (`--steady {}`): every case recirculates (each discharged sphere is put back on top, as in the live experiments), the first {} s of discharge is discarded (settling) and the **steady window {:.2}–{:.2} s** is measured: rate, pressures and low-speed zone are means over it, with batch means (4 blocks) inside it, with {n} particles per silo{}. The default mode drains the silo instead (the paper's discharge; see docs/study-statistics.md). Settling, measured as in the live experiments (the time from the plug's removal from which the running mean of the rate stays within {} SE of the window's rate): {}.{}\n\n",
        w.window_s,
        w.settle_s,
        w.from_s(),
        w.to_s(),
        if study.quick { " (`--quick`: a lower fill)" } else { "" },
        super::steady::SETTLING_BAND_SE,
        settled.join(", "),
        if late {
            " **Caution:** in at least one case the running mean had not settled by the window's start (or not at all). It carries the start-up deficit as t₀/t, so this is conservative, but the window may still hold part of the flow's start: compare the window's batch rates, or run a longer `--steady`."
        } else {
            ""
        }
    )
}

/// The mean normal pressure per hopper segment, one row per case.
fn segment_table(s: &mut String, cases: &[CaseResult], segments: usize) {
    s.push_str(
        "\nMean normal pressure per hopper segment (Pa, both walls), s1 at the outlet:\n\n| case |",
    );
    for k in 1..=segments {
        s.push_str(&format!(" s{k} |"));
    }
    s.push_str("\n|---|");
    for _ in 0..segments {
        s.push_str("---|");
    }
    s.push('\n');
    for c in cases {
        s.push_str(&format!("| {} |", c.name));
        for (k, p) in c.segment_pressure_pa.iter().enumerate() {
            match c.segment_pressure_se_pa.get(k) {
                Some(e) => s.push_str(&format!(" {p:.1} ± {e:.1} |")),
                None => s.push_str(&format!(" {p:.1} |")),
            }
        }
        s.push('\n');
    }
}

/// `REPORT.md` from the study's numbers.
pub fn report_markdown(study: &StudyResult) -> String {
    let mut s = String::new();
    let cases = &study.cases;
    s.push_str(
        "# The paper's study (section 3): inverted-cone insert, vertex angle and position\n\n",
    );
    if study.interrupted {
        s.push_str(&interrupted_note(&study.interrupted_cases));
    }
    s.push_str(&format!(
        "Mode: **{}**, {} cases × {} seed(s) (independent fills; `--seeds`), {} side by side; the cases took {:.0} s of wall time added up (preparation and discharge, as recorded when each ran; side by side, the study takes less); this invocation took {:.0} s.\n\n",
        match (study.quick, study.steady.is_some()) {
            (true, false) => "quick",
            (false, false) => "full",
            (true, true) => "quick, steady (recirculating)",
            (false, true) => "full, steady (recirculating)",
        },
        cases.len(),
        study.seeds,
        study.jobs,
        cases.iter().map(|c| c.case_wall_seconds).sum::<Real>(),
        study.wall_seconds
    ));
    s.push_str("## Simulated durations\n\n");
    let n = cases
        .first()
        .map_or(0, |c| c.particles + c.removed_for_insert);
    let bev = study.beverloo_rate_particles_per_s;
    s.push_str(&format!(
        "The paper plots the first 80 s of discharge, but 4,000 particles through a 0.08 m outlet empty in seconds: a Beverloo-type estimate for this planar silo gives about {bev:.0} particles/s, i.e. {:.1} s for 4,000 particles. ",
        4000.0 / bev.max(1e-9)
    ));
    match (study.steady, study.duration_s) {
        (Some(w), _) => s.push_str(&steady_text(study, w, n)),
        (None, Some(d)) => s.push_str(&format!(
            "This **quick** run used {n} particles per silo (same silo and inserts, a lower fill) and {d} s of discharge per case, so it covers the start of the discharge only; its pressures and low-speed zones are averages over that part. The full study (`silo-dem study paper` without `--quick`) runs 4,000 particles until the silo is empty (at most {FULL_MAX_DISCHARGE_S} s).\n\n"
        )),
        (None, None) => s.push_str(&format!(
            "This run discharged each case until the silo was empty (at most {FULL_MAX_DISCHARGE_S} s), with {n} particles; the paper's 80 s window would be mostly an empty silo here. Means (rate, pressures, velocity field) are taken over the steady part, 15–60 % of the mass discharged.\n\n"
        )),
    }
    let times: Vec<String> = cases
        .iter()
        .map(|c| format!("{} {:.2} s", c.name, c.simulated_discharge_s))
        .collect();
    s.push_str(&format!(
        "Simulated discharge per case: {}.\n\n",
        times.join(", ")
    ));
    s.push_str("## Method\n\n");
    s.push_str(&format!(
        "One fill without an insert is shared by all cases (same seed, same bed). For each case the insert is put into that settled bed: the particles overlapping the insert are taken out (column *removed*) and the bed settles {INSTALL_SETTLE_S} s with the outlet closed before the plug is removed. The colour layers are re-tagged by height after that settling. Pressures are the mean normal force per hopper segment over the rate window divided by the segment area (segment length × slab depth), averaged over both walls. The low-speed zone is the share of the counted 0.02 m grid cells whose mean speed over the steady window is below 10 % of the mean outlet speed (counted: enough samples, and material for the whole window; see the sensitivity section).\n\n"
    ));
    s.push_str("**V-shape proxy.** At each flow-pattern snapshot, for every colour interface that started in the bin, the interface height (the split that best separates the lower from the upper layers) is found in a band around the axis (|x| < 0.05 m) and in bands near the walls (0.13 m < |x| < 0.19 m); the proxy is the mean of (height near the wall − height near the axis). A V has a positive proxy; the finding needs at least one large particle diameter (7.5 mm) at the snapshot at 40 % discharged (or the latest snapshot that every insert case reached in a shorter run); the same snapshot is judged in every case.\n\n");
    s.push_str("## Cases\n\n");
    let segments = cases.first().map_or(0, |c| c.segment_pressure_pa.len());
    s.push_str("| case | label | particles (removed) | discharge rate (particles/s) | mass rate (kg/s) | time to empty (s) | low-speed zone (%) | segment of max pressure | mean wall pressure (Pa) |");
    s.push('\n');
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for c in cases {
        s.push_str(&format!(
            "| {} | {} | {} ({}) | {:.0}{} | {:.4} | {} | {:.1}{} | s{} | {:.1}{} |\n",
            c.name,
            c.label,
            c.particles,
            c.removed_for_insert,
            c.discharge_rate_particles_per_s,
            c.discharge_rate_se
                .map_or(String::new(), |e| format!(" ± {e:.0}")),
            c.mass_rate_kg_per_s,
            c.time_to_empty_s.map_or(
                format!("not empty after {:.2}", c.simulated_discharge_s),
                |t| format!("{t:.2}")
            ),
            100.0 * c.low_speed_area_fraction,
            c.low_speed_area_fraction_se
                .map_or(String::new(), |e| format!(" ± {:.1}", 100.0 * e)),
            c.max_segment(),
            c.mean_pressure_pa(),
            c.mean_pressure_se_pa
                .map_or(String::new(), |e| format!(" ± {e:.1}")),
        ));
    }
    segment_table(&mut s, cases, segments);
    s.push_str("\nRate window per case: ");
    s.push_str(
        &cases
            .iter()
            .map(|c| format!("{}: {}", c.name, c.rate_window))
            .collect::<Vec<_>>()
            .join("; "),
    );
    s.push_str(".\n\n");
    low_speed_sensitivity(&mut s, cases);
    s.push_str("## The paper's findings\n\n");
    s.push_str(&format!("Each finding is a claim about means of the cases, decided by the test stated under it: **reproduced** when every difference the claim needs is resolved ({}), **contradicted** when one is resolved the other way, **not resolved** when the noise hides it (with the averaging that would resolve it, from the measured variance). Standard errors: batch means (4 blocks of the rate window, 3 degrees of freedom) inside a run, and the spread of the seeds when there are several (`--seeds`, seeds − 1 degrees of freedom).\n\n", "difference > t standard errors of the difference, t Student's 97.5 % quantile for the Welch–Satterthwaite degrees of freedom of the two errors (12.7 for one, 1.96 for many: a seed spread of two seeds has one), or for finding 2 an equivalence test with a stated margin"));
    for (k, f) in study.findings.iter().enumerate() {
        s.push_str(&format!(
            "{}. **{}** — **{}**.  \n   Evidence: {}.",
            k + 1,
            f.title,
            f.verdict.text(),
            f.evidence
        ));
        if !f.test.is_empty() {
            s.push_str(&format!("  \n   Test: {}.", f.test));
        }
        if !f.note.is_empty() {
            s.push_str(&format!("  \n   {}", f.note));
        }
        s.push_str("\n\n");
    }
    let count = |v: Verdict| study.findings.iter().filter(|f| f.verdict == v).count();
    s.push_str(&format!(
        "Of {} findings: {} reproduced, {} contradicted, {} not resolved, {} not evaluated.\n\n",
        study.findings.len(),
        count(Verdict::Reproduced),
        count(Verdict::Contradicted),
        count(Verdict::NotResolved),
        count(Verdict::NotEvaluated)
    ));
    if let Some(reference) = &study.lammps_reference {
        s.push_str(&super::lammps::reference_section(reference));
    }
    s.push_str("## Figures\n\n");
    for f in FIGURES {
        s.push_str(&format!("- [{f}]({f})\n"));
    }
    s.push_str("- per case (`<case>/`): `flow_pattern_<k>.png` (snapshots at 0/20/40/60/80 % of the mass discharged, as far as the run went), `velocity_field.png`, `pressure_segments.png`, `pressure_profile.png`, `discharge_rate.png`, `timeseries.csv`, `summary.json`, `case.json`\n");
    s
}
