//! What the YAML crate must keep doing for the configuration and the ROS params files: errors
//! with line and column, duplicate keys refused, `/**:` and `/ns/node:` sections, and `.nan` /
//! `.inf` read as floats that the range checks then refuse with the key named.

use silo_dem::config::Config;

#[test]
fn syntax_errors_name_the_file_line_and_column() {
    let err = Config::from_yaml_str("silo:\n  width_m: 0.4\n  depth_m: [1, 2\n", "broken.yaml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("broken.yaml"), "{err}");
    assert!(err.contains("line 4") && err.contains("column"), "{err}");
}

#[test]
fn duplicate_keys_are_refused() {
    let err = Config::from_yaml_str("seed: 1\nseed: 2\n", "twice.yaml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("duplicate") && err.contains("\"seed\""),
        "{err}"
    );
    // Below the top level the error also says where the mapping with the duplicate starts.
    let err = Config::from_yaml_str("silo:\n  width_m: 0.4\n  width_m: 0.5\n", "twice.yaml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"width_m\"") && err.contains("line 2"),
        "{err}"
    );
}

#[test]
fn non_finite_floats_reach_the_range_checks_with_the_key_named() {
    for (text, key) in [
        ("silo:\n  hopper_angle_deg: .nan\n", "silo.hopper_angle_deg"),
        ("time_step_s: .inf\n", "time_step_s"),
        (
            "insert:\n  vertex_angle_deg: -.inf\n",
            "insert.vertex_angle_deg",
        ),
    ] {
        let err = Config::from_yaml_str(text, "nonfinite.yaml")
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{text:?}: {err}");
    }
}

#[test]
fn yaml_1_2_core_scalars_are_typed_as_before() {
    // `yes`/`on` are strings in YAML 1.2 (booleans only in 1.1): a bool key refuses them.
    let err = Config::from_yaml_str("insert:\n  enabled: yes\n", "bool.yaml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("insert.enabled"), "{err}");
    let config = Config::from_yaml_str("insert:\n  enabled: false\nseed: 0x10\n", "ok.yaml");
    let config = config.unwrap();
    assert!(!config.insert.enabled);
    assert_eq!(config.seed, 16);
}

#[cfg(feature = "ros")]
mod params_file {
    use silo_dem::ros::ros_args::parse_params_file;

    const FILE: &str = "\
/**:
  ros__parameters:
    use_sim_time: true
/demo/silo_dem:
  ros__parameters:
    insert:
      vertex_angle_deg: 75.0
/other/node:
  ros__parameters:
    seed: 3
";

    #[test]
    fn wildcard_and_namespaced_sections_apply_to_their_node() {
        let got = parse_params_file(FILE, "p.yaml", "/demo/silo_dem").unwrap();
        let keys: Vec<(&str, bool)> = got.iter().map(|o| (o.key.as_str(), o.strict)).collect();
        assert_eq!(
            keys,
            [("use_sim_time", false), ("insert.vertex_angle_deg", true)]
        );
        assert_eq!(got[1].value.as_f64(), Some(75.0));
        assert!(
            got[1].origin.contains("[/demo/silo_dem]"),
            "{}",
            got[1].origin
        );
        let other = parse_params_file(FILE, "p.yaml", "/other/node").unwrap();
        assert_eq!(other.last().unwrap().key, "seed");
    }

    #[test]
    fn a_broken_params_file_is_refused_with_its_line() {
        let err = parse_params_file(
            "/**:\n  ros__parameters:\n    a: 1\n    a: 2\n",
            "p.yaml",
            "/n",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("p.yaml") && err.contains("duplicate"), "{err}");
        assert!(err.contains("\"a\" at line 3"), "{err}");
    }
}
