//! Bad configuration is refused with the key, the value and the allowed range named.

use silo_dem::config::{Config, ParameterValue};

fn refuse(assignment: &str, must_contain: &[&str]) {
    let mut config = Config::paper();
    let err = config
        .apply_override(assignment)
        .and_then(|_| config.validate())
        .unwrap_err()
        .to_string();
    for part in must_contain {
        assert!(err.contains(part), "'{assignment}': '{err}' lacks '{part}'");
    }
}

#[test]
fn unknown_keys_wrong_types_and_ranges_are_named() {
    refuse(
        "silo.widht_m=0.4",
        &["unknown configuration key 'silo.widht_m'"],
    );
    refuse("insert.enabled=maybe", &["'insert.enabled' must be a bool"]);
    refuse(
        "particles.count=12.5",
        &["'particles.count' must be an integer"],
    );
    refuse(
        "silo.hopper_angle_deg=95",
        &["'silo.hopper_angle_deg' = 95", "[5, 85]"],
    );
    refuse(
        "insert.apex=sideways",
        &["'insert.apex'", "one of up, down"],
    );
    refuse(
        "particles.diameters_m=[0.006, -1]",
        &["'particles.diameters_m' = -1"],
    );
    refuse("time_step_s=0", &["'time_step_s' = 0"]);
}

#[test]
fn infeasible_inserts_are_refused_with_the_reason() {
    // Base on the orifice plane: its corners sit on the hopper walls.
    refuse(
        "insert.height_above_orifice_m=0.0",
        &["insert.height_above_orifice_m", "touch a wall"],
    );
    // Too wide: touches the hopper wall.
    refuse(
        "insert.base_radius_m=0.2",
        &["insert.base_radius_m", "touch a wall"],
    );
    // Out of the top.
    refuse(
        "insert.height_above_orifice_m=0.69",
        &["stick out of the top"],
    );
    // Apex down, low: its vertex would sit in the outlet.
    let mut config = Config::paper();
    let err = config
        .set_parameters(&[
            ("insert.apex".into(), ParameterValue::String("down".into())),
            (
                "insert.height_above_orifice_m".into(),
                ParameterValue::Double(0.05),
            ),
        ])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("insert.height_above_orifice_m") && err.contains("below the orifice"),
        "{err}"
    );
    // All or nothing: the refused change left the configuration as it was.
    assert_eq!(config, Config::paper());
}

#[test]
fn the_paper_cases_are_all_feasible() {
    for (angle, height) in [
        (30.0, 0.06),
        (60.0, 0.06),
        (90.0, 0.06),
        (60.0, 0.04),
        (60.0, 0.08),
        (60.0, 0.10),
    ] {
        let mut config = Config::paper();
        config
            .set_parameters(&[
                (
                    "insert.vertex_angle_deg".into(),
                    ParameterValue::Double(angle),
                ),
                (
                    "insert.height_above_orifice_m".into(),
                    ParameterValue::Double(height),
                ),
            ])
            .unwrap_or_else(|e| panic!("θ = {angle}, h = {height}: {e}"));
    }
}

#[test]
fn yaml_files_are_checked_key_by_key() {
    let err = Config::from_yaml_str("silo:\n  width_m: 0.4\n  colour: red\n", "test.yaml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("silo.colour"), "{err}");
    let err = Config::from_yaml_str("silo: [1, 2", "broken.yaml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("broken.yaml"), "{err}");
    let config = Config::from_yaml_str("insert:\n  vertex_angle_deg: 90\n", "ok.yaml").unwrap();
    assert_eq!(config.insert.vertex_angle_deg, 90.0);
    assert_eq!(config.silo, Config::paper().silo);
}

#[test]
fn the_binary_refuses_bad_flags_without_a_panic() {
    let exe = env!("CARGO_BIN_EXE_silo-dem");
    let output = std::process::Command::new(exe)
        .args([
            "simulate",
            "--set",
            "insert.vertex_angle_deg=200",
            "--out",
            "target/never-written",
        ])
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("insert.vertex_angle_deg") && stderr.contains("[10, 170]"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn the_fill_settling_keys_are_refused_out_of_range_by_name() {
    refuse(
        "fill.min_settle_time_s=5",
        &["'fill.min_settle_time_s' = 5", "fill.max_settle_time_s = 4"],
    );
    refuse(
        "fill.settle_height_tolerance=1.5",
        &["'fill.settle_height_tolerance' = 1.5", "[0, 1]"],
    );
    refuse(
        "fill.settle_damping_per_s=-1",
        &["'fill.settle_damping_per_s' = -1", "[0, 1000]"],
    );
    refuse(
        "fill.settle_window_s=0",
        &["'fill.settle_window_s' = 0", "[0.001, 10]"],
    );
    // Settling keys a run can take: the old rule (energy only) and a longer minimum.
    let mut config = Config::paper();
    for key in [
        "fill.settle_damping_per_s=0",
        "fill.min_settle_time_s=0.2",
        "fill.settle_height_tolerance=1",
        "fill.settle_wall_force_tolerance=1",
        "fill.settle_kinetic_energy_j=1e-6",
    ] {
        config.apply_override(key).unwrap();
    }
    config.validate().unwrap();
    assert!(config
        .set_parameter("fill.min_settle_time_s", &ParameterValue::Double(3.5))
        .is_ok());
}
