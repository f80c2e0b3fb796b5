//! `silo-dem study paper`: the verdicts follow the numbers (fast), and `--quick` through the
//! binary writes every promised file and every finding (a few minutes).

use std::path::{Path, PathBuf};
use std::process::Command;

use silo_dem::study::{
    report_markdown, verdicts, CaseResult, StudyResult, VFrame, Verdict, FIGURES, FINDING_TITLES,
};

fn frames(depth_mm: f64) -> Vec<VFrame> {
    (0..3)
        .map(|k| VFrame {
            time_s: k as f64,
            label: format!("snapshot {k}"),
            depth_m: Some(if k == 0 { 0.0 } else { 1e-3 * depth_mm }),
            interfaces: 3,
        })
        .collect()
}

/// A case with a rising pressure profile scaled by `pressure` (so s10 is the maximum).
fn case(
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
        segment_pressure_pa: (1..=10).map(|k| pressure * k as f64 / 5.5).collect(),
        mean_pressure_se_pa: Some(1.0),
        v_frames: frames(20.0),
        fill_top_m: 0.45,
        case_wall_seconds: 1.0,
    }
}

/// Numbers that agree with every finding of the paper.
fn paper_like() -> Vec<CaseResult> {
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

fn verdict_of(cases: &[CaseResult], finding: usize) -> Verdict {
    let findings = verdicts(cases);
    assert_eq!(findings.len(), FINDING_TITLES.len());
    assert_eq!(findings[finding].title, FINDING_TITLES[finding]);
    findings[finding].verdict
}

fn by_name<'a>(cases: &'a mut [CaseResult], name: &str) -> &'a mut CaseResult {
    cases.iter_mut().find(|c| c.name == name).unwrap()
}

#[test]
fn paper_like_numbers_reproduce_every_finding() {
    let cases = paper_like();
    for (k, f) in verdicts(&cases).iter().enumerate() {
        assert_eq!(f.verdict, Verdict::Reproduced, "finding {k}: {f:?}");
        assert!(!f.evidence.is_empty());
    }
}

#[test]
fn changing_one_number_flips_its_verdict() {
    // 1. A flat interface in one insert case.
    let mut cases = paper_like();
    by_name(&mut cases, "levelC").v_frames = frames(2.0);
    assert_eq!(verdict_of(&cases, 0), Verdict::NotReproduced);

    // 2. One angle discharges 20 % faster.
    let mut cases = paper_like();
    by_name(&mut cases, "theta30").discharge_rate_particles_per_s = 1100.0;
    assert_eq!(verdict_of(&cases, 1), Verdict::NotReproduced);
    // ... while 5 % is still "about equal".
    by_name(&mut cases, "theta30").discharge_rate_particles_per_s = 950.0;
    assert_eq!(verdict_of(&cases, 1), Verdict::Reproduced);

    // 3. θ = 90° gets the largest low-speed zone.
    let mut cases = paper_like();
    by_name(&mut cases, "theta90").low_speed_area_fraction = 0.4;
    assert_eq!(verdict_of(&cases, 2), Verdict::NotReproduced);

    // 4. The maximum moves to s5 in one angle case.
    let mut cases = paper_like();
    by_name(&mut cases, "theta60_B").segment_pressure_pa[4] = 5000.0;
    assert_eq!(verdict_of(&cases, 3), Verdict::NotReproduced);

    // 5. θ = 30° gets the highest mean pressure.
    let mut cases = paper_like();
    let p = &mut by_name(&mut cases, "theta30").segment_pressure_pa;
    p.iter_mut().for_each(|x| *x *= 1.2);
    assert_eq!(verdict_of(&cases, 4), Verdict::NotReproduced);

    // 6. Level A gets the smallest low-speed zone.
    let mut cases = paper_like();
    by_name(&mut cases, "levelA").low_speed_area_fraction = 0.01;
    assert_eq!(verdict_of(&cases, 5), Verdict::NotReproduced);

    // 7. Level D gets the highest pressure.
    let mut cases = paper_like();
    let p = &mut by_name(&mut cases, "levelD").segment_pressure_pa;
    p.iter_mut().for_each(|x| *x *= 1.5);
    assert_eq!(verdict_of(&cases, 6), Verdict::NotReproduced);
}

#[test]
fn a_missing_case_is_not_evaluated_and_the_report_names_every_finding() {
    let mut cases = paper_like();
    cases.retain(|c| c.name != "levelD");
    let findings = verdicts(&cases);
    assert_eq!(findings[5].verdict, Verdict::NotEvaluated);
    assert_eq!(findings[6].verdict, Verdict::NotEvaluated);
    assert_eq!(findings[1].verdict, Verdict::Reproduced);
    let study = StudyResult {
        quick: true,
        duration_s: Some(0.8),
        jobs: 2,
        wall_seconds: 1.0,
        beverloo_rate_particles_per_s: 800.0,
        cases,
        findings,
        interrupted_cases: Vec::new(),
        interrupted: false,
    };
    let report = report_markdown(&study);
    assert!(!report.contains("Interrupted"));
    let interrupted = StudyResult {
        interrupted_cases: vec!["baseline".into()],
        interrupted: true,
        ..study.clone()
    };
    let text = report_markdown(&interrupted);
    assert!(
        text.contains("**Interrupted** (SIGINT/SIGTERM): cases baseline stopped before their end"),
        "{text}"
    );
    for title in FINDING_TITLES {
        assert!(report.contains(title), "{title} missing");
    }
    assert!(report.contains("not evaluated"));
    assert!(report.contains("80 s"));
}

fn finding_lines(report: &str) -> Vec<&str> {
    FINDING_TITLES
        .iter()
        .map(|t| {
            report
                .lines()
                .find(|l| l.contains(t))
                .unwrap_or_else(|| panic!("no line for {t}"))
        })
        .collect()
}

#[test]
fn quick_study_through_the_binary_writes_every_file_and_resumes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = root.join("target/test-out/study-quick");
    let _ = std::fs::remove_dir_all(&out);
    let run = || {
        let clock = std::time::Instant::now();
        let output = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
            .current_dir(root)
            .args(["study", "paper", "--quick", "--out"])
            .arg(&out)
            .args(["--cases-dir", "launch_config/paper_cases"])
            .output()
            .expect("runs silo-dem");
        let log = String::from_utf8_lossy(&output.stderr).to_string();
        assert!(
            output.status.success(),
            "study failed:\n{log}\n{}",
            String::from_utf8_lossy(&output.stdout)
        );
        (log, clock.elapsed().as_secs_f64())
    };
    let (_, first) = run();
    println!("quick study: {first:.0} s");
    let cases: Vec<PathBuf> = std::fs::read_dir(root.join("launch_config/paper_cases"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    assert_eq!(cases.len(), 7, "7 case files");
    for case in &cases {
        let dir = out.join(case.file_stem().unwrap());
        for name in [
            "summary.json",
            "case.json",
            "timeseries.csv",
            "flow_pattern_0.png",
            "flow_pattern_1.png",
            "velocity_field.png",
            "pressure_segments.png",
            "pressure_profile.png",
        ] {
            assert!(dir.join(name).exists(), "{}/{name} missing", dir.display());
        }
    }
    for name in FIGURES.iter().chain(&["REPORT.md", "study.json"]) {
        let path = out.join(name);
        assert!(path.exists(), "{name} missing");
        assert!(std::fs::metadata(&path).unwrap().len() > 0, "{name} empty");
    }
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for line in finding_lines(&report) {
        assert!(
            line.contains("reproduced") || line.contains("not evaluated"),
            "no verdict: {line}"
        );
    }
    for c in &cases {
        let name = c.file_stem().unwrap().to_string_lossy().to_string();
        assert!(
            report.contains(&format!("| {name} |")),
            "{name} not in the table"
        );
    }
    assert!(report.contains("80 s") && report.contains("Beverloo"));

    // An interrupted study resumes: done cases are skipped; one removed case runs again.
    std::fs::remove_file(out.join("baseline/summary.json")).unwrap();
    let (log, second) = run();
    println!("resumed study: {second:.0} s");
    assert_eq!(log.matches("done already, skipped").count(), 6, "{log}");
    assert!(out.join("baseline/summary.json").exists());
    let again = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert_eq!(finding_lines(&again).len(), FINDING_TITLES.len());
}
