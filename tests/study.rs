//! `silo-dem study paper`: the verdicts follow the numbers (fast), and `--quick` through the
//! binary writes every promised file and every finding (a few minutes).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::synthetic_cases::{by_name, frames, paper_like, set_mean_pressure, SEEDS};
use silo_dem::study::{
    combine_seeds, report_markdown, verdicts, CaseResult, StudyResult, Verdict, FIGURES,
    FINDING_TITLES,
};

#[test]
fn paper_like_numbers_reproduce_every_finding_and_state_the_test() {
    let cases = paper_like();
    for (k, f) in verdicts(&cases).iter().enumerate() {
        assert_eq!(f.verdict, Verdict::Reproduced, "finding {k}: {f:?}");
        assert!(!f.evidence.is_empty());
        assert!(f.test.contains("SE"), "finding {k} states no test: {f:?}");
    }
}

/// Each finding can be reproduced, contradicted (the opposite resolved) and not resolved
/// (a difference inside the noise).
#[test]
fn every_finding_reaches_each_of_the_three_verdicts() {
    use Verdict::{Contradicted, NotResolved};
    let check = |finding: usize, expected: Verdict, change: &dyn Fn(&mut Vec<CaseResult>)| {
        let mut cases = paper_like();
        change(&mut cases);
        let f = &verdicts(&cases)[finding];
        assert_eq!(f.verdict, expected, "finding {}: {f:?}", finding + 1);
        if expected == NotResolved {
            assert!(
                f.note.contains("resolv") || f.note.contains("seeds"),
                "{f:?}"
            );
        }
    };
    // 1. A flat interface in one insert case (2 ± 1 mm), or one just at the threshold.
    check(0, Contradicted, &|c| {
        by_name(c, "levelC").v_frames = frames(2.0, 1.0)
    });
    check(0, NotResolved, &|c| {
        by_name(c, "levelC").v_frames = frames(8.0, 1.0)
    });
    // 2. One angle 20 % faster; 10 % faster with a large error; 5 % is still equal.
    check(1, Contradicted, &|c| {
        by_name(c, "theta30").discharge_rate_particles_per_s = 1100.0
    });
    check(1, NotResolved, &|c| {
        let t = by_name(c, "theta30");
        t.discharge_rate_particles_per_s = 990.0;
        t.discharge_rate_se = Some(30.0);
    });
    check(1, Verdict::Reproduced, &|c| {
        by_name(c, "theta30").discharge_rate_particles_per_s = 950.0
    });
    // 3. θ = 90° with the largest low-speed zone; next to 60° within the noise; one seed.
    check(2, Contradicted, &|c| {
        by_name(c, "theta90").low_speed_area_fraction = 0.4
    });
    check(2, NotResolved, &|c| {
        by_name(c, "theta90").low_speed_area_fraction = 0.19
    });
    check(2, NotResolved, &|c| {
        c.iter_mut().for_each(|x| {
            x.low_speed_area_fraction_se = None;
            x.seeds = 1;
        })
    });
    // 4. The maximum at s5 in one angle case; s9 1 Pa below s10 (± 1 Pa each).
    check(3, Contradicted, &|c| {
        by_name(c, "theta60_B").segment_pressure_pa[4] = 5000.0
    });
    check(3, NotResolved, &|c| {
        let p = &mut by_name(c, "theta60_B").segment_pressure_pa;
        p[8] = p[9] - 1.0;
    });
    // 5. θ = 30° with the highest mean pressure; 1 Pa below θ = 60°.
    check(4, Contradicted, &|c| {
        set_mean_pressure(by_name(c, "theta30"), 840.0)
    });
    check(4, NotResolved, &|c| {
        set_mean_pressure(by_name(c, "theta30"), 749.0)
    });
    // 6. Level A with the smallest low-speed zone; A next to B within the noise.
    check(5, Contradicted, &|c| {
        by_name(c, "levelA").low_speed_area_fraction = 0.01
    });
    check(5, NotResolved, &|c| {
        by_name(c, "levelA").low_speed_area_fraction = 0.205
    });
    // 7. Level D with the highest pressure; D 1 Pa below C.
    check(6, Contradicted, &|c| {
        set_mean_pressure(by_name(c, "levelD"), 1035.0)
    });
    check(6, NotResolved, &|c| {
        set_mean_pressure(by_name(c, "levelD"), 719.0)
    });
}

#[test]
fn seeds_combine_into_means_with_standard_errors() {
    let mut a = paper_like().remove(1);
    let mut b = a.clone();
    a.seeds = 1;
    b.seeds = 1;
    a.discharge_rate_particles_per_s = 880.0;
    b.discharge_rate_particles_per_s = 920.0;
    a.low_speed_area_fraction = 0.20;
    b.low_speed_area_fraction = 0.30;
    a.low_speed_area_fraction_se = None;
    b.low_speed_area_fraction_se = None;
    let c = combine_seeds(&[a.clone(), b]).unwrap();
    assert_eq!(c.seeds, 2);
    assert!((c.discharge_rate_particles_per_s - 900.0).abs() < 1e-9);
    // Spread ±20 → sd 28.3, SE 20 (more than the batch part √(5² + 5²)/2 = 3.5).
    assert!((c.discharge_rate_se.unwrap() - 20.0).abs() < 1e-9, "{c:?}");
    assert!((c.low_speed_area_fraction - 0.25).abs() < 1e-12);
    assert!((c.low_speed_area_fraction_se.unwrap() - 0.05).abs() < 1e-12);
    assert_eq!(c.segment_pressure_se_pa.len(), 10);
    assert!(c.v_frames[1].depth_se_m.is_some());
    // One seed is unchanged.
    assert_eq!(
        combine_seeds(&[a.clone()]).unwrap().discharge_rate_se,
        a.discharge_rate_se
    );
}

#[test]
fn the_report_shows_whether_the_low_speed_ordering_depends_on_grid_and_threshold() {
    let study = |cases: Vec<CaseResult>| StudyResult {
        interrupted: false,
        interrupted_cases: Vec::new(),
        quick: false,
        duration_s: None,
        steady: None,
        base_seed: None,
        lammps_reference: None,
        jobs: 2,
        seeds: SEEDS,
        wall_seconds: 1.0,
        beverloo_rate_particles_per_s: 800.0,
        findings: verdicts(&cases),
        cases,
    };
    let report = report_markdown(&study(paper_like()));
    assert!(
        report.contains("Low-speed zone: how the choices change it"),
        "{report}"
    );
    assert!(report.contains("(θ = 90° lowest, θ = 30° highest) hold in 9 of 9 choices"));
    assert!(report.contains("(D lowest, A highest) hold in 9 of 9 choices"));
    // θ = 90° the largest on the coarse grid only: 3 choices of 9 break the ordering.
    let mut cases = paper_like();
    let z = by_name(&mut cases, "theta90")
        .low_speed_zone
        .as_mut()
        .unwrap();
    z.fractions[2] = vec![0.9, 0.9, 0.9];
    let report = report_markdown(&study(cases));
    assert!(report.contains("(θ = 90° lowest, θ = 30° highest) hold in 6 of 9 choices"));
    assert!(
        report.contains(
            "| 0.04 | 10 % | 25.0 | 20.0 | 90.0 | θ = 60° < θ = 30° < θ = 90° | do not hold |"
        ),
        "{report}"
    );
}

#[test]
fn an_unresolved_finding_says_how_many_seeds_would_resolve_it() {
    let mut cases = paper_like();
    // θ = 30° 1 Pa below θ = 60° (± 1 Pa each, known errors): 0.71 SE,
    // (1.96 / 0.71)² = 7.7× the averaging, ≈ 23.05 → 24 seeds.
    set_mean_pressure(by_name(&mut cases, "theta30"), 749.0);
    let f = &verdicts(&cases)[4];
    assert_eq!(f.verdict, Verdict::NotResolved);
    assert!(f.note.contains("7.7×"), "{}", f.note);
    assert!(
        f.note.contains(&format!("≈ 24 seeds (now {SEEDS})")),
        "{}",
        f.note
    );
}

#[test]
fn with_two_seeds_a_seed_spread_needs_students_t_not_two_standard_errors() {
    // θ = 90° 3 SE below θ = 60° in the low-speed zone (finding 3): resolved with known errors,
    // not with the one degree of freedom of a two-seed spread (t = 12.7 for each alone, 4.3
    // for their Welch–Satterthwaite sum).
    let mut cases = paper_like();
    let reference = by_name(&mut cases, "theta60_B").low_speed_area_fraction;
    by_name(&mut cases, "theta90").low_speed_area_fraction = reference - 3.0 * 0.01 * 2f64.sqrt();
    by_name(&mut cases, "theta30").low_speed_area_fraction = reference + 3.0 * 0.01 * 2f64.sqrt();
    assert_eq!(verdicts(&cases)[2].verdict, Verdict::Reproduced);
    for c in cases.iter_mut() {
        c.seeds = 2;
        c.se_dof.as_mut().unwrap().low_speed = 1.0;
    }
    let f = &verdicts(&cases)[2];
    assert_eq!(f.verdict, Verdict::NotResolved, "{f:?}");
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
        steady: None,
        base_seed: None,
        lammps_reference: None,
        jobs: 2,
        seeds: 1,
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
fn too_many_seeds_are_refused_with_the_flag_and_its_range() {
    let out = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .args(["study", "paper", "--seeds", "65", "--out"])
        .arg(concat!(env!("CARGO_TARGET_TMPDIR"), "/study_never_written"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("--seeds") && stderr.contains("0..=64"),
        "{stderr}"
    );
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
            [
                "reproduced",
                "contradicted",
                "not resolved",
                "not evaluated"
            ]
            .iter()
            .any(|v| line.contains(v)),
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

/// `--steady` and `--base-seed` refuse bad values before any work, naming the flag and the
/// allowed range (no output directory is made).
#[test]
fn bad_steady_and_base_seed_values_are_refused_with_the_flag_and_its_range() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("study_steady_never_written");
    let _ = std::fs::remove_dir_all(&out);
    for (flag, value, expected) in [
        ("--steady", "0", "(0, 30]"),
        ("--steady", "-1", "(0, 30]"),
        ("--steady", "nan", "(0, 30]"),
        ("--steady", "inf", "(0, 30]"),
        ("--steady", "30.5", "(0, 30]"),
        ("--steady", "two", "not a number"),
        ("--base-seed", "-1", "0..=18446744073709551551"),
        ("--base-seed", "1.5", "0..=18446744073709551551"),
        (
            "--base-seed",
            "18446744073709551615",
            "18446744073709551551",
        ),
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
            .args(["study", "paper", "--quick", flag, value, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{flag} {value} accepted");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(
            stderr.contains(flag) && stderr.contains(expected),
            "{flag} {value}: {stderr}"
        );
    }
    assert!(!out.exists(), "a refused study wrote {}", out.display());
}

/// `--base-seed N` is the same study as case files that say `seed: N`: the same runs (every
/// case's configuration, hence its fill, and its output directory), seeds N, N+1, … .
#[test]
fn base_seed_is_the_same_as_the_seed_in_the_case_files() {
    use silo_dem::study::{load_cases, seed_runs};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cases = load_cases(&root.join("launch_config/paper_cases")).unwrap();
    let mut seeded = cases.clone();
    for c in &mut seeded {
        c.config.seed = 101;
    }
    let out = Path::new("out/study-paper");
    let by_flag = seed_runs(&cases, 2, Some(101), out);
    let by_files = seed_runs(&seeded, 2, None, out);
    assert_eq!(by_flag.len(), 2 * cases.len());
    for (a, b) in by_flag.iter().zip(&by_files) {
        assert_eq!(a.spec.config, b.spec.config, "{}", a.spec.name);
        assert_eq!(a.dir, b.dir);
        assert_eq!(
            silo_dem::scenario::silo::Silo::fill_key(&a.spec.config),
            silo_dem::scenario::silo::Silo::fill_key(&b.spec.config)
        );
        assert_eq!(a.spec.config.seed, 101 + a.replicate as u64);
    }
    // Without the flag every case keeps its own seed.
    let own = seed_runs(&cases, 1, None, out);
    assert!(own
        .iter()
        .zip(&cases)
        .all(|(r, c)| r.spec.config.seed == c.config.seed));
}

/// `--quick --steady S` through the binary (two cases, to keep it short): every case
/// recirculates, REPORT.md says the mode and its window, and the rate is the window's
/// (1.0–1.5 s of `timeseries.csv`), not the whole run's.
#[test]
fn quick_steady_study_measures_the_steady_window() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = root.join("target/test-out/study-steady");
    let cases_dir = root.join("target/test-out/study-steady-cases");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&cases_dir);
    std::fs::create_dir_all(&cases_dir).unwrap();
    // Kept between runs: the fills do not depend on recirculation.
    let fills = root.join("target/test-out/study-steady-fills");
    for name in ["baseline", "theta60_h006_levelB"] {
        let text =
            std::fs::read_to_string(root.join(format!("launch_config/paper_cases/{name}.yaml")))
                .unwrap();
        std::fs::write(
            cases_dir.join(format!("{name}.yaml")),
            format!("{text}\nfill:\n  cache_dir: {}\n", fills.display()),
        )
        .unwrap();
    }
    let output = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .current_dir(root)
        .args(["study", "paper", "--quick", "--steady", "0.5", "--out"])
        .arg(&out)
        .arg("--cases-dir")
        .arg(&cases_dir)
        .output()
        .expect("runs silo-dem");
    let log = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(output.status.success(), "study failed:\n{log}");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(
        report.contains("Mode: **quick, steady (recirculating)**"),
        "{report}"
    );
    assert!(
        report.contains("`--steady 0.5`") && report.contains("**steady window 1.00–1.50 s**"),
        "{report}"
    );
    assert!(report.contains("steady window 1.00-1.50 s (recirculating"));
    assert!(report.contains("the silo is kept full by recirculation"));
    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(study["steady"]["window_s"], 0.5);
    for name in ["baseline", "theta60_h006_levelB"] {
        let dir = out.join(name);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["config"]["discharge"]["recirculate"], true);
        assert!((summary["simulated_discharge_s"].as_f64().unwrap() - 1.5).abs() < 0.01);
        // The window's count difference, read here independently of the study.
        let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        let at = |t: f64| -> f64 {
            csv.lines()
                .skip(1)
                .map(|l| l.split(',').take(2).map(|v| v.parse().unwrap()).collect())
                .filter(|r: &Vec<f64>| r[0] <= t + 1e-9)
                .last()
                .map(|r| r[1])
                .unwrap()
        };
        let rate = (at(1.5) - at(1.0)) / 0.5;
        let case = study["cases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap();
        let reported = case["discharge_rate_particles_per_s"].as_f64().unwrap();
        println!(
            "{name}: {reported:.1} particles/s over 1.0-1.5 s, whole run {:.1}, settled at {}",
            summary["discharge_rate_particles_per_s"], case["steady_settling_s"]
        );
        assert!(rate > 100.0, "{name}: {rate}");
        assert!(
            (reported - rate).abs() < 0.02 * rate,
            "{name}: {reported} vs {rate}"
        );
        assert!(case["discharge_rate_se"].as_f64().is_some(), "{case}");
    }
}
