//! Bad engine input is refused with the field and the allowed range named; nothing panics.

mod common;

use common::*;
use silo_dem::config::{Config, ContactModelKind};
use silo_dem::materials::PairLaw;
use silo_dem::{vec3, Vector3, WorldBuilder};

#[test]
fn a_time_step_above_a_tenth_of_the_collision_time_is_refused() {
    let err = WorldBuilder::new(settings(1e-4, 9.81))
        .particles(particles(&[sphere(vec3(0.0, 0.0, 0.01), Vector3::zeros())]))
        .walls(one_wall(floor(0.1)))
        .materials(paper_materials())
        .build()
        .unwrap_err()
        .to_string();
    println!("{err}");
    assert!(
        err.contains("time_step_s") && err.contains("t_c") && err.contains("particle-"),
        "{err}"
    );
}

#[test]
fn negative_stiffness_and_friction_are_refused_by_name() {
    let mut pair = Config::paper().contact.particle_particle;
    pair.normal_stiffness_n_per_m = -1.0;
    let err = PairLaw::from_config(ContactModelKind::Linear, &pair, "contact.particle_particle")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("contact.particle_particle.normal_stiffness_n_per_m")
            && err.contains("(0, ∞)"),
        "{err}"
    );

    let mut pair = Config::paper().contact.particle_wall;
    pair.friction = -0.1;
    let err = PairLaw::from_config(ContactModelKind::Linear, &pair, "contact.particle_wall")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("contact.particle_wall.friction") && err.contains("[0, ∞)"),
        "{err}"
    );

    // Through the configuration too.
    let mut config = Config::paper();
    let err = config
        .apply_override("contact.particle_wall.friction=-0.2")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("contact.particle_wall.friction") && err.contains("[0, 10]"),
        "{err}"
    );
}

#[test]
fn overlapping_initial_particles_are_refused() {
    let err = WorldBuilder::new(settings(5e-6, 9.81))
        .particles(particles(&[
            sphere(vec3(0.0, 0.0, 0.01), Vector3::zeros()),
            sphere(vec3(0.004, 0.0, 0.01), Vector3::zeros()),
        ]))
        .materials(paper_materials())
        .build()
        .unwrap_err()
        .to_string();
    assert!(err.contains("particles 0 and 1 overlap"), "{err}");
}

#[test]
fn an_unstable_run_stops_with_a_diagnostic() {
    // A soft contact hit hard: the spheres pass into each other and the run stops.
    let law = linear_law(
        1.0,
        0.0,
        silo_dem::materials::NormalDamping::MassSpecific(0.0),
        0.0,
    );
    let materials = silo_dem::materials::MaterialTable::single(law, law);
    let mut world = WorldBuilder::new(settings(1e-3, 0.0))
        .particles(particles(&[
            sphere(vec3(-0.0031, 0.0, 0.0), vec3(5.0, 0.0, 0.0)),
            sphere(vec3(0.0031, 0.0, 0.0), vec3(-5.0, 0.0, 0.0)),
        ]))
        .materials(materials)
        .build()
        .unwrap();
    let err = (0..100)
        .find_map(|_| world.step().err())
        .expect("must stop")
        .to_string();
    println!("{err}");
    assert!(
        err.contains("overlap") && err.contains("particle 0") && err.contains("time step"),
        "{err}"
    );
}

/// A sphere driven far into the floor stops the run: the error names the step, the particle
/// and the likely cause, and the last state is saved, loadable, for inspection.
#[test]
fn an_unstable_run_stops_with_a_diagnostic_and_leaves_a_checkpoint() {
    let dir = std::env::temp_dir().join(format!("silo-dem-unstable-{}", std::process::id()));
    let mut solver = settings(5.2711e-6, 9.81);
    solver.failure_checkpoint_dir = Some(dir.clone());
    let mut world = WorldBuilder::new(solver)
        .particles(particles(&[
            sphere(vec3(0.0, 0.0, 0.02), Vector3::zeros()),
            // 60 m/s into the floor: the linear spring stops it only after more than a radius.
            sphere(vec3(0.03, 0.0, 0.0040), vec3(0.0, 0.0, -60.0)),
        ]))
        .walls(one_wall(floor(0.1)))
        .materials(paper_materials())
        .build()
        .unwrap();
    let err = (0..2_000)
        .try_for_each(|_| world.step())
        .unwrap_err()
        .to_string();
    println!("{err}");
    let step = world.step_count;
    assert!(step > 0 && step < 2_000, "stopped at step {step}");
    assert!(err.contains(&format!("step {step}")), "{err}");
    assert!(err.contains("particle 1"), "{err}");
    assert!(err.contains("exceeds the limit 0.5"), "{err}");
    assert!(err.contains("likely cause: time step"), "{err}");
    let saved = dir.join(format!("unstable-step-{step}.ckpt"));
    assert!(err.contains(&saved.display().to_string()), "{err}");
    let inspected = silo_dem::World::load_checkpoint(&saved, 1).unwrap();
    assert_eq!(inspected.step_count, step);
    assert!(inspected.particles.position[1].z < 0.0035 - 0.5 * 0.00375);
    std::fs::remove_dir_all(&dir).ok();
}

/// A non-finite state (here a velocity set to NaN from outside) is caught on the step it
/// appears, by particle, not printed as garbage.
#[test]
fn a_non_finite_state_is_caught_by_particle() {
    let mut world = WorldBuilder::new(settings(5.2711e-6, 9.81))
        .particles(particles(&[
            sphere(vec3(0.0, 0.0, 0.02), Vector3::zeros()),
            sphere(vec3(0.03, 0.0, 0.02), Vector3::zeros()),
            sphere(vec3(0.06, 0.0, 0.02), Vector3::zeros()),
        ]))
        .walls(one_wall(floor(0.1)))
        .materials(paper_materials())
        .build()
        .unwrap();
    for _ in 0..10 {
        world.step().unwrap();
    }
    world.particles.velocity[2].x = f64::NAN;
    let err = world.step().unwrap_err().to_string();
    println!("{err}");
    assert!(err.contains("step 10"), "{err}");
    assert!(err.contains("particle 2 has a non-finite"), "{err}");
    // No failure directory was set: nothing is claimed to be saved.
    assert!(!err.contains("saved"), "{err}");
}
