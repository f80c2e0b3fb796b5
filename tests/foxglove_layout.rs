#![cfg(feature = "record")]
//! The Foxglove layout `launch_config/foxglove/silo_dem.json` names only topics and message
//! paths that a real recording has: a short `simulate --record --record-particles-every` run,
//! read back with the Python `mcap` + `mcap-ros2-support` readers
//! (tests/python/check_foxglove_layout.py). Needs SILO_DEM_PYTHON, like tests/record_simulate.rs.

mod common;

use common::python::{python, run_python};
use common::scratch::scratch;
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_silo-dem");

fn layout() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_config/foxglove/silo_dem.json")
}

#[test]
fn every_topic_and_field_of_the_layout_is_in_a_real_recording() {
    let py = python();
    let dir = scratch("foxglove_layout");
    let file = dir.join("run.mcap");
    let cache = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/silo-dem-fills");
    let status = Command::new(BIN)
        .arg("simulate")
        .args([
            "--set=particles.count=500",
            "--set=silo.width_m=0.2",
            "--set=measure.output_interval_s=0.05",
            &format!("--set=fill.cache_dir={}", cache.display()),
            "--duration=0.3",
            "--record-particles-every=0.1",
            "--set-at=0.1:insert.vertex_angle_deg=70",
        ])
        .arg("--record")
        .arg(&file)
        .arg("--out")
        .arg(dir.join("out"))
        .env("RUST_LOG", "warn")
        .status()
        .unwrap();
    assert!(status.success());
    run_python(&py, "check_foxglove_layout.py", &[&layout(), &file], &[]);
}

#[test]
fn the_layout_plots_every_hopper_segment_of_both_walls() {
    let text = std::fs::read_to_string(layout()).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let segments = silo_dem::config::Config::paper().pressure.segments;
    let paths: Vec<String> = json["configById"]
        .as_object()
        .unwrap()
        .values()
        .filter_map(|panel| panel["paths"].as_array())
        .flatten()
        .filter_map(|p| p["value"].as_str().map(str::to_string))
        .collect();
    for wall in ["left", "right"] {
        for i in 0..segments {
            let want = format!("/silo_dem/wall_pressure.{wall}_pressure_pa[{i}]");
            assert!(paths.contains(&want), "{want} is not plotted");
        }
        let profile = format!("/silo_dem/wall_pressure.{wall}_pressure_pa[:]");
        assert!(paths.contains(&profile), "{profile} is not plotted");
    }
}
