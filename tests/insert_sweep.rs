//! An insert raised while the silo flows and recirculates sweeps up through the bed, out of
//! its free surface and through the band above it where discharged spheres are put back: no
//! sphere may overlap a wall (the insert above all) by more than a small fraction of its size.
//! Before the fix, spheres were put back inside the insert when it crossed that band, and the
//! run stopped on an overlap above the radius; and an insert in the band crowded it, so the
//! spheres waiting to be put back piled up (docs/flow_control.md, "The saturation test").

use silo_dem::config::Config;
use silo_dem::scenario::silo::InsertShape;
use silo_dem::simulate::Run;

/// Worst overlap of any active sphere with any enabled wall (m). A centre inside the insert
/// counts however deep it is (the contact range would miss a deep one).
fn worst_wall_overlap(run: &Run) -> f64 {
    let silo = &run.silo;
    let p = &silo.world.particles;
    let mut worst = 0.0f64;
    for (w, wall) in silo.world.walls.walls.iter().enumerate() {
        if !wall.enabled {
            continue;
        }
        let reach = if silo.insert == Some(w as u16) {
            silo.layout.width
        } else {
            0.01
        };
        for i in (0..p.len()).filter(|&i| p.is_active(i)) {
            if let Some(hit) = wall.geometry.closest_point(&p.position[i], reach) {
                worst = worst.max(p.radius[i] - hit.distance);
            }
        }
    }
    worst
}

#[test]
fn a_rising_insert_crosses_the_reinsertion_band_without_overlapping_a_sphere() {
    // The flow controller's fast silo (600 spheres, 0.2 m wide), recirculating.
    let mut config = Config::paper();
    config.particles.count = 600;
    config.silo.width_m = 0.2;
    config.discharge.recirculate = true;
    config.solver.threads = 1;
    // Five times the default speed: the same crossing in a fifth of the time; the push of the
    // insert is still slow against the contacts (v·√(m/k) ≈ 10⁻⁵ m of overlap at 0.1 m/s).
    config.insert.max_translation_speed_m_per_s = 0.1;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    let mut run = Run::start(&config, |_, _| {}).unwrap();
    let dt = config.time_step_s;
    let diameter = config.max_diameter_m();
    let band = (
        run.silo.fill_top + diameter,
        run.silo.fill_top + 5.0 * diameter,
    );
    for _ in 0..(0.2 / dt) as usize {
        run.step().unwrap();
    }
    // Up from 0.06 m until the base is above the band.
    let goal = band.1 + 2.0 * diameter;
    let target = InsertShape {
        height_above_orifice: goal,
        ..run.silo.insert_kinematics.current
    };
    run.silo.set_insert_target(target, true);
    let small = config.min_diameter_m();
    let (mut worst, mut steps, mut put_back_in_band) = (0.0f64, 0u64, 0u64);
    let mut most_waiting = 0;
    while run.silo.insert_kinematics.moving() {
        let before = run.silo.discharge.particles;
        run.step().unwrap_or_else(|e| {
            panic!(
                "the solver stopped at height {:.4} m: {e}",
                run.silo.insert_kinematics.current.height_above_orifice
            )
        });
        steps += 1;
        let shape = run.silo.insert_kinematics.current;
        let apex = shape.height_above_orifice + shape.cone_height();
        if apex > band.0 && shape.height_above_orifice < band.1 {
            put_back_in_band += run.silo.discharge.particles - before;
        }
        most_waiting = most_waiting.max(run.silo.pending_reinsertions());
        if steps.is_multiple_of(20) {
            worst = worst.max(worst_wall_overlap(&run));
        }
        assert!(steps < 10_000_000);
    }
    println!(
        "0.06 → {goal:.4} m in {:.2} s; {put_back_in_band} spheres put back while the insert was in the band [{:.4}, {:.4}] m; worst wall overlap {:.3} % of the small diameter; at most {most_waiting} spheres waiting to be put back",
        steps as f64 * dt,
        band.0,
        band.1,
        100.0 * worst / small
    );
    // The crossing really put spheres back while the insert was in the band.
    assert!(put_back_in_band > 50, "{put_back_in_band}");
    // The feed keeps up: before the band moved above an insert in it, 170 of the 600 spheres
    // were waiting at once (default speed) and the run crawled.
    assert!(most_waiting <= 30, "{most_waiting} spheres waiting");
    assert!(
        worst < 0.05 * small,
        "wall overlap {worst} m exceeds 5 % of {small} m"
    );
}
