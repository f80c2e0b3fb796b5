//! The paper's silo: a short default run, mass conservation, and a live insert change.

use silo_dem::config::Config;
use silo_dem::scenario::silo::InsertShape;
use silo_dem::simulate::{Run, SimulateOptions};

#[test]
fn the_default_run_flows_steadily_and_loads_the_insert() {
    let mut config = Config::paper();
    config.fill.cache_dir = "target/silo-dem-fills".into();
    let dir = std::path::PathBuf::from("target/test-out/default-run");
    let options = SimulateOptions {
        duration: Some(1.2),
        out_dir: Some(dir.clone()),
        vtk_every: Some(0.6),
        progress: false,
        ..SimulateOptions::default()
    };
    let summary = silo_dem::simulate::simulate(&config, &options, |_, _| {}).unwrap();
    println!(
        "rate {:.1} particles/s, {:.4} kg/s, {} discharged, insert {:.4} N, {:.1} ns/particle-step, fill {:.1} s wall",
        summary.discharge_rate_particles_per_s, summary.mass_rate_kg_per_s, summary.discharged_particles, summary.mean_insert_force_n, summary.ns_per_particle_step, summary.fill_wall_seconds
    );
    // Steady: the rate over the second half matches the rate over the first within 25 %.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let at = |t: f64| rows.iter().find(|r| r[0] >= t).unwrap()[1];
    let first = (at(0.7) - at(0.3)) / 0.4;
    let second = (at(1.15) - at(0.75)) / 0.4;
    println!("rate 0.3–0.7 s: {first:.0}/s, 0.75–1.15 s: {second:.0}/s");
    assert!(first > 100.0, "the silo must discharge: {first}");
    assert!(
        (second - first).abs() / first < 0.25,
        "not steady: {first} vs {second}"
    );
    // The insert carries load (downward force from the particles on it).
    assert!(
        summary.mean_insert_force_n < -0.01,
        "insert force {}",
        summary.mean_insert_force_n
    );
    let all: Vec<f64> = summary
        .mean_segment_pressure_pa
        .left
        .iter()
        .chain(&summary.mean_segment_pressure_pa.right)
        .cloned()
        .collect();
    assert_eq!(all.len(), 20);
    assert!(all.iter().all(|p| p.is_finite() && *p >= 0.0), "{all:?}");
    assert!(all.iter().any(|p| *p > 0.0));
    // Every output file is there.
    for name in [
        "summary.json",
        "timeseries.csv",
        "silo.png",
        "flow_pattern_0.png",
        "velocity_field.png",
        "pressure_segments.png",
        "pressure_profile.png",
        "discharge_rate.png",
        "vtk/particles_00000.vtk",
    ] {
        assert!(dir.join(name).exists(), "{name} missing");
    }
    // Every particle is counted: in the silo + falling out below the orifice + discharged.
    assert!(
        summary.particles_in_transit > 0,
        "a flowing silo has particles in transit"
    );
    assert_eq!(
        summary.discharged_particles + summary.particles_remaining + summary.particles_in_transit,
        summary.initial_particles
    );
    let rel = (summary.remaining_mass_kg + summary.discharged_mass_kg - summary.initial_mass_kg)
        .abs()
        / summary.initial_mass_kg;
    assert!(rel < 1e-12, "mass balance off by {rel}");
}

#[test]
fn a_live_insert_change_pushes_particles_and_never_overlaps_them() {
    let mut config = Config::paper();
    config.particles.count = 1500;
    config.discharge.recirculate = true;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    let mut run = Run::start(&config, |_, _| {}).unwrap();
    for _ in 0..20_000 {
        run.step().unwrap();
    }
    // 60° → 90° and 0.06 → 0.08 m while the silo flows.
    let target = InsertShape {
        vertex_angle_deg: 90.0,
        height_above_orifice: 0.08,
        ..run.silo.insert_kinematics.current
    };
    run.silo.set_insert_target(target, true);
    let small = config.min_diameter_m();
    let mut worst = 0.0f64;
    let mut steps = 0;
    while run.silo.insert_kinematics.moving() {
        run.step().unwrap();
        steps += 1;
        let w = &run.silo.world;
        for k in 0..w.contacts.pair_count() {
            let (i, j) = (w.contacts.first[k] as usize, w.contacts.second[k] as usize);
            let overlap = w.particles.radius[i] + w.particles.radius[j]
                - (w.particles.position[i] - w.particles.position[j]).norm();
            worst = worst.max(overlap);
        }
        let insert = run.silo.world.walls.get(run.silo.insert.unwrap());
        for i in 0..w.particles.len() {
            if let Some(hit) = insert
                .geometry
                .closest_point(&w.particles.position[i], w.particles.radius[i])
            {
                worst = worst.max(w.particles.radius[i] - hit.distance);
            }
        }
        assert!(steps < 2_000_000);
    }
    let now = run.silo.insert_kinematics.current;
    println!(
        "change took {steps} steps ({:.2} s); worst overlap {:.2} % of the small diameter",
        steps as f64 * config.time_step_s,
        100.0 * worst / small
    );
    assert!(
        (now.vertex_angle_deg - 90.0).abs() < 1e-9
            && (now.height_above_orifice - 0.08).abs() < 1e-12
    );
    assert!(
        worst < 0.1 * small,
        "overlap {worst} exceeds 10 % of {small}"
    );
}

/// A cached fill is reused for settings that do not shape it, and then runs with this run's
/// settings: the insert's rate limits come from the configuration, not from the cache.
#[test]
fn a_cached_fill_takes_the_insert_rate_limits_of_this_run() {
    let cache = std::env::temp_dir().join(format!("silo-dem-fill-reuse-{}", std::process::id()));
    let mut config = silo_dem::config::Config::paper();
    config.particles.count = 300;
    config.silo.width_m = 0.2;
    config.fill.cache_dir = cache.display().to_string();
    let first = silo_dem::scenario::silo::Silo::filled(&config, |_, _| {}).unwrap();
    assert_eq!(first.insert_kinematics.max_angle_rate_deg, 20.0);
    config.insert.max_angle_rate_deg_per_s = 300.0;
    config.insert.max_translation_speed_m_per_s = 0.5;
    let key = silo_dem::scenario::silo::Silo::fill_key(&config);
    assert!(
        cache.join(format!("fill-{key}.ckpt")).exists(),
        "the fill is cached under the same key"
    );
    let second = silo_dem::scenario::silo::Silo::filled(&config, |_, _| {}).unwrap();
    assert_eq!(second.insert_kinematics.max_angle_rate_deg, 300.0);
    assert_eq!(second.insert_kinematics.max_translation_speed, 0.5);
    std::fs::remove_dir_all(&cache).ok();
}
