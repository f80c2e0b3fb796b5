//! `silo-dem experiment` on the real binary (issue #16): a small two-step sweep writes
//! experiment.json with exactly the keys and physical values, experiment.csv, the
//! figures and a recording; a bad plan is refused before the fill, naming the step and the key.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

mod common;
use common::scratch::scratch;

const BIN: &str = env!("CARGO_BIN_EXE_silo-dem");

/// A reduced silo (0.2 m wide, 600 spheres, the insert buried), so the run takes seconds.
const SMALL: &str = "set:
  silo.width_m: 0.2
  silo.outlet_width_m: 0.05
  insert.base_radius_m: 0.02
  insert.height_above_orifice_m: 0.03
  insert.max_translation_speed_m_per_s: 0.05
  particles.count: 600
  discharge.rate_window_s: 0.2
  measure.output_interval_s: 0.025
  solver.threads: 1
  fill.cache_dir: target/silo-dem-fills
";

fn write_plan(dir: &Path, body: &str) -> std::path::PathBuf {
    let path = dir.join("plan.yaml");
    std::fs::write(&path, format!("settle_s: 0.1\nhold_s: 0.3\n{SMALL}{body}")).unwrap();
    path
}

const STEP_KEYS: [&str; 10] = [
    "index",
    "set",
    "t_start_s",
    "t_end_s",
    "discharge_rate_particles_per_s",
    "discharge_rate_se_particles_per_s",
    "mass_rate_kg_per_s",
    "mean_segment_pressure_pa",
    "insert_force_n",
    "low_speed_area_fraction",
];

#[test]
fn a_small_experiment_writes_physical_step_records() {
    let dir = scratch("experiment_small");
    let plan = write_plan(
        &dir,
        "steps:
  - set: {insert.height_above_orifice_m: 0.045}
  - set: {insert.height_above_orifice_m: 0.03, insert.vertex_angle_deg: 70}
    settle_s: 0.15
",
    );
    let out = dir.join("out");
    let mut command = Command::new(BIN);
    command.arg("experiment").arg(&plan).arg("--out").arg(&out);
    if cfg!(feature = "record") {
        command.arg("--record").arg(dir.join("run.mcap"));
    }
    let result = command.output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("experiment.json")).unwrap())
            .unwrap();
    assert_eq!(json["interrupted"], false);
    let steps = json["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 2);
    // Sphere masses: 6 and 7.5 mm at 1033 kg/m³.
    let mass = |d: f64| 1033.0 * std::f64::consts::PI / 6.0 * d.powi(3);
    let targets = [(60.0, 0.045, 0.1), (70.0, 0.03, 0.15)];
    let mut last_end = 0.0;
    for (i, step) in steps.iter().enumerate() {
        for key in STEP_KEYS {
            assert!(step.get(key).is_some(), "step {i} lacks {key}: {step}");
        }
        let num = |k: &str| step[k].as_f64().unwrap();
        assert_eq!(step["index"], i);
        let (angle, height, settle) = targets[i];
        assert_eq!(step["set"]["insert.height_above_orifice_m"], height);
        // The window opens once the insert has arrived and settle_s has passed, and lasts hold_s.
        assert!((num("vertex_angle_deg") - angle).abs() < 1e-9, "{step}");
        assert!(
            (num("height_above_orifice_m") - height).abs() < 1e-12,
            "{step}"
        );
        assert!(
            num("t_arrived_s") > num("t_set_s"),
            "the insert moved: {step}"
        );
        assert!(
            num("t_start_s") >= num("t_arrived_s") + settle - 1e-9,
            "{step}"
        );
        assert!(
            (num("t_end_s") - num("t_start_s") - 0.3).abs() < 1e-4,
            "{step}"
        );
        assert!(num("t_set_s") >= last_end - 1e-9, "windows in order");
        last_end = num("t_end_s");
        let rate = num("discharge_rate_particles_per_s");
        let se = num("discharge_rate_se_particles_per_s");
        assert!(rate > 50.0 && rate < 5000.0, "rate {rate}");
        assert!(se > 0.0 && se < 0.5 * rate, "se {se} of {rate}");
        let per_particle = num("mass_rate_kg_per_s") / rate;
        assert!(
            (mass(0.006)..=mass(0.0075)).contains(&per_particle),
            "mass per discharged particle {per_particle}"
        );
        for side in ["left", "right"] {
            let p: Vec<f64> = step["mean_segment_pressure_pa"][side]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(p.len(), 10, "{side}");
            assert!(
                p.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{side}: {p:?}"
            );
            assert!(p.iter().any(|v| *v > 1.0), "{side}: {p:?}");
        }
        // The bed presses the insert down.
        assert!(num("insert_force_n") < -0.01, "{step}");
        let low = num("low_speed_area_fraction");
        assert!((0.0..=1.0).contains(&low), "{low}");
    }
    let csv = std::fs::read_to_string(out.join("experiment.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.starts_with("index,set,"), "{csv}");
    for name in [
        "timeseries.csv",
        "rate_vs_height.png",
        "pressure_profile.png",
        "timeseries.png",
    ] {
        assert!(out.join(name).exists(), "{name} missing");
    }
    if cfg!(feature = "record") {
        let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
        assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "not an MCAP file");
        assert!(bytes.ends_with(b"\x89MCAP0\r\n"), "recording not finished");
    }
}

#[test]
fn a_bad_plan_is_refused_before_the_fill_naming_the_step_and_the_key() {
    let dir = scratch("experiment_bad_plan");
    for (body, named) in [
        (
            "steps:\n  - set: {insert.height_above_orifice_m: 0.045}\n  - set: {particles.count: 10}\n",
            "step 1, particles.count",
        ),
        (
            "steps:\n  - set: {insert.height_above_orifice_m: 0.045}\n    hold_s: 0.05\n",
            "step 0, hold_s",
        ),
        (
            "grid:\n  insert.height_above_orifice_m: [0.03, 0.9]\n",
            "step 1, insert.height_above_orifice_m",
        ),
    ] {
        let plan = write_plan(&dir, body);
        let out = dir.join("out");
        let result = Command::new(BIN)
            .arg("experiment")
            .arg(&plan)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{body}");
        assert!(stderr.contains(named), "{body}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists(), "nothing may run or be written: {body}");
    }
}

/// SIGINT after the first step is measured: exit 130, outputs with the full steps only.
#[cfg(all(feature = "record", unix))]
#[test]
fn sigint_mid_sweep_writes_the_steps_measured_and_exits_130() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let dir = scratch("experiment_sigint");
    let plan = write_plan(
        &dir,
        "steps:
  - set: {insert.height_above_orifice_m: 0.045}
  - set: {insert.height_above_orifice_m: 0.03}
  - set: {insert.height_above_orifice_m: 0.045}
",
    );
    let out = dir.join("out");
    let mut child = Command::new(BIN)
        .arg("experiment")
        .arg(&plan)
        .arg("--out")
        .arg(&out)
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // The log line of a measured step: "step 0: R ± SE particles/s over ...".
    let measured = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|line| line.contains("step 0: ") && line.contains("particles/s over"));
    assert!(measured, "step 0 never reported");
    let status = Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    // Keep the pipe drained until the exit.
    let drain = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());
    let exit = child.wait().unwrap();
    let rest = drain.join().unwrap().join("\n");
    assert_eq!(exit.code(), Some(130), "{rest}");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("experiment.json")).unwrap())
            .unwrap();
    assert_eq!(json["interrupted"], true);
    assert_eq!(json["steps"].as_array().unwrap().len(), 1, "{json}");
}
