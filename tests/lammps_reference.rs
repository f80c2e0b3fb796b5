//! The LAMMPS reference deck of the paper silo (tests/lammps/, docs/study-statistics.md,
//! "Reference: LAMMPS"): its fill is silo-dem's, the deck runs, and (behind `--ignored`)
//! silo-dem's discharge rate against the recorded LAMMPS runs.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use silo_dem::config::Config;
use silo_dem::scenario::silo::Silo;

fn lammps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lammps")
}

fn run(command: &mut Command) -> String {
    let out = command.output().expect("start the command");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{command:?} failed:\n{text}");
    text
}

/// Whether a missing `lmp` is a failure: under CI (`CI=true`, as GitHub and GitLab set it) or
/// `SILO_DEM_REQUIRE_LAMMPS=1` (which `.ci/run` may set); `SILO_DEM_REQUIRE_LAMMPS=0` wins.
fn lammps_required() -> bool {
    let set = |name: &str| {
        std::env::var(name)
            .ok()
            .map(|v| v.trim().to_ascii_lowercase())
    };
    match set("SILO_DEM_REQUIRE_LAMMPS").as_deref() {
        Some("1" | "true" | "yes") => true,
        Some("0" | "false" | "no") => false,
        _ => set("CI")
            .as_deref()
            .is_some_and(|v| v == "true" || v == "1"),
    }
}

/// `reference.py fill` writes silo-dem's unsettled planar lattice (sites, jitter, velocities,
/// size shuffle, from the same SplitMix64 stream): the LAMMPS run starts from the very state
/// `simulate` starts from with the same seed and count.
#[test]
fn the_reference_fill_is_silo_dem_s_unsettled_lattice() {
    let dir = common::scratch::scratch("lammps-reference-fill");
    let data = dir.join("fill.data");
    let (seed, count) = (7u64, 600u64);
    run(Command::new(common::python::python())
        .arg(lammps_dir().join("reference.py"))
        .args(["fill", &seed.to_string(), &count.to_string()])
        .arg(&data));
    let text = std::fs::read_to_string(&data).unwrap();
    let section = |name: &str| -> Vec<Vec<f64>> {
        text.split(name)
            .nth(1)
            .unwrap_or_else(|| panic!("no {name} section"))
            .lines()
            .skip(2)
            .take_while(|l| !l.trim().is_empty())
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let atoms = section("Atoms # sphere");
    let velocities = section("Velocities");

    let mut config = Config::paper();
    config.particles.count = count;
    config.seed = seed;
    let silo = Silo::build_unsettled(&config).unwrap();
    let p = &silo.world.particles;
    assert_eq!(atoms.len(), p.len());
    assert_eq!(velocities.len(), p.len());
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        // Atoms: id type diameter density x y z; Velocities: id vx vy vz wx wy wz.
        let (a, v) = (&atoms[i], &velocities[i]);
        assert_eq!(a[2], 2.0 * p.radius[i], "particle {i}: diameter");
        assert_eq!(a[3], config.particles.density_kg_m3);
        for (lammps, ours) in [
            (a[4], p.position[i].x),
            (a[5], p.position[i].z),
            (v[1], p.velocity[i].x),
            (v[2], p.velocity[i].z),
        ] {
            worst = worst.max((lammps - ours).abs());
        }
    }
    println!("{} particles, worst difference {worst:e}", p.len());
    assert!(worst < 1e-15, "the fills differ by up to {worst:e}");
}

/// The deck runs in the installed LAMMPS (Debian `lammps`, binary `lmp`, or `$LMP`): a
/// 300-sphere silo, two settling checks and one output interval of discharge give the files
/// `reference.py` reads, with a tally for every hopper segment. Without LAMMPS it says so and
/// checks nothing else (LAMMPS is not a build dependency), except where LAMMPS is required
/// ([`lammps_required`]): there a missing `lmp` fails, so that CI cannot pass without the deck.
#[test]
fn the_lammps_deck_runs_when_lammps_is_installed() {
    let lmp = std::env::var("LMP").unwrap_or_else(|_| "lmp".into());
    if let Err(e) = Command::new(&lmp).arg("-h").output() {
        let why = format!("{lmp} could not be started ({e}): the LAMMPS deck is not run (apt-get install lammps, or set LMP)");
        assert!(
            !lammps_required(),
            "{why}; LAMMPS is required here (CI=true or SILO_DEM_REQUIRE_LAMMPS=1)"
        );
        eprintln!("{why}; skipped (set SILO_DEM_REQUIRE_LAMMPS=1 to make this a failure)");
        return;
    }
    let dir = common::scratch::scratch("lammps-reference-deck");
    let data = dir.join("fill.data");
    run(Command::new(common::python::python())
        .arg(lammps_dir().join("reference.py"))
        .args(["fill", "3", "300"])
        .arg(&data));
    run(Command::new(&lmp)
        .current_dir(&dir)
        .env("OMP_NUM_THREADS", "1")
        .arg("-in")
        .arg(lammps_dir().join("silo.in"))
        .args(["-log", "log.lammps", "-screen", "none", "-var", "seed", "3"])
        .arg("-var")
        .arg("data")
        .arg(&data)
        .arg("-var")
        .arg("dir")
        .arg(&dir)
        .args(["-var", "max_checks", "2", "-var", "max_chunks", "1"]));
    let meta = std::fs::read_to_string(dir.join("meta.json")).unwrap();
    assert!(meta.contains("\"initial_particles\": 300"), "{meta}");
    let flow = std::fs::read_to_string(dir.join("flow.txt")).unwrap();
    let samples = flow.lines().filter(|l| !l.starts_with('#')).count();
    // 0.05 s of discharge sampled every 1 ms.
    assert!((49..=51).contains(&samples), "{samples} flow samples");
    let hopper = std::fs::read_to_string(dir.join("hopper.txt")).unwrap();
    let rows: Vec<Vec<f64>> = hopper
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 1, "{hopper}");
    // Step, then 10 left and 10 right segment forces; the settled bed already loads the
    // lowest segments of both walls.
    assert_eq!(rows[0].len(), 21);
    assert!(rows[0][1..].iter().all(|f| f.is_finite() && *f >= 0.0));
    assert!(rows[0][1] > 0.0 && rows[0][11] > 0.0, "{:?}", rows[0]);
}

/// silo-dem (seeds 1–3, run now) against the recorded LAMMPS runs
/// (tests/lammps/results/lammps-seed-*), on the same reduced silo, both reduced by
/// `reference.py` (rate window 15–60 % of the mass, 4 batch means; seeds pooled): the discharge
/// rates agree within 3 standard errors of their difference. Several minutes per seed (fill and
/// discharge until empty).
#[test]
#[ignore]
fn silo_dem_discharge_rate_agrees_with_the_recorded_lammps_runs() {
    let results = lammps_dir().join("results");
    let mut recorded: Vec<PathBuf> = std::fs::read_dir(&results)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("lammps-seed-"))
        })
        .map(|p| p.join("result.json"))
        // A run still in progress has no result yet.
        .filter(|p| p.exists())
        .collect();
    recorded.sort();
    assert!(
        !recorded.is_empty(),
        "no recorded LAMMPS runs in {results:?}"
    );
    let lammps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&recorded[0]).unwrap()).unwrap();
    let count = lammps["initial_particles"].as_u64().unwrap();
    let mut ours = Vec::new();
    for seed in 1..=3u64 {
        let mut config = Config::paper();
        config.particles.count = count;
        config.seed = seed;
        config.solver.threads = 1;
        config.fill.cache_dir = "target/silo-dem-fills".into();
        // The deck settles by the kinetic-energy rule alone (after 0.2 s, undamped): so does
        // silo-dem here, so that both discharge from beds settled alike.
        config.fill.min_settle_time_s = 0.2;
        config.fill.settle_damping_per_s = 0.0;
        config.fill.settle_height_tolerance = 1.0;
        config.fill.settle_wall_force_tolerance = 1.0;
        let dir = common::scratch::scratch(&format!("lammps-reference-silo-dem-{seed}"));
        let options = silo_dem::simulate::SimulateOptions {
            out_dir: Some(dir.clone()),
            progress: false,
            ..Default::default()
        };
        silo_dem::simulate::simulate(&config, &options, |_, _| {}).unwrap();
        run(Command::new(common::python::python())
            .arg(lammps_dir().join("reference.py"))
            .arg("reduce-silo-dem")
            .arg(&dir));
        ours.push(dir.join("result.json"));
    }
    let text = run(Command::new(common::python::python())
        .arg(lammps_dir().join("reference.py"))
        .arg("compare")
        .args(&recorded)
        .args(&ours));
    println!("{text}");
    let comparison: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rate = &comparison["rate"];
    let z = rate["z"].as_f64().unwrap();
    assert!(
        z.abs() < 3.0,
        "LAMMPS {} against silo-dem {} particles/s (mean, SE): {z:+.1} SE apart",
        rate["LAMMPS"],
        rate["silo-dem"]
    );
}
