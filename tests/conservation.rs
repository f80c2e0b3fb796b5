//! Without damping and friction the scheme conserves energy (no systematic drift).

mod common;

use common::*;
use silo_dem::materials::{MaterialTable, NormalDamping};
use silo_dem::particles::{ParticleSet, ParticleSpec};
use silo_dem::walls::{Rectangle, Wall, WallGeometry, WallSet};
use silo_dem::{vec3, Vector3, WorldBuilder};

#[test]
fn elastic_frictionless_gas_in_a_closed_box_conserves_energy() {
    let law = linear_law(2.8322e4, 0.0, NormalDamping::MassSpecific(0.0), 0.0);
    let materials = MaterialTable::single(law, law);
    // A closed cube of side 0.05 m: six rectangles, active faces inwards.
    let a = 0.025;
    let mut walls = WallSet::new();
    let mut face = |name: &str, origin: Vector3, u: Vector3, v: Vector3| {
        walls.add(Wall::new(
            name,
            WallGeometry::Rectangle(Rectangle::new(origin, u, 2.0 * a, v, 2.0 * a, 1)),
            0,
        ));
    };
    face("bottom", vec3(-a, -a, -a), Vector3::x(), Vector3::y());
    face("top", vec3(-a, -a, a), Vector3::y(), Vector3::x());
    face("left", vec3(-a, -a, -a), Vector3::y(), Vector3::z());
    face("right", vec3(a, -a, -a), Vector3::z(), Vector3::y());
    face("front", vec3(-a, -a, -a), Vector3::z(), Vector3::x());
    face("back", vec3(-a, a, -a), Vector3::x(), Vector3::z());
    for w in &walls.walls {
        let WallGeometry::Rectangle(r) = &w.geometry else {
            unreachable!()
        };
        // Every normal points to the centre of the box.
        let centre = r.origin + r.u * a + r.v * a;
        assert!(
            r.normal().dot(&(-centre)) > 0.0,
            "{} faces outwards",
            w.name
        );
    }
    let mut particles = ParticleSet::new();
    let mut draw = uniform(12345);
    let mut next = move || draw() - 0.5;
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..4 {
                let p = vec3(ix as f64, iy as f64, iz as f64) * 0.01 - Vector3::repeat(0.015);
                particles.add(ParticleSpec {
                    position: p,
                    velocity: vec3(next(), next(), next()),
                    radius: RADIUS,
                    density: DENSITY,
                    material: 0,
                    layer: 0,
                });
            }
        }
    }
    let m = mass(RADIUS);
    let (tc, _) = analytic_collision(2.8322e4, m / 2.0, 0.0);
    let mut world = WorldBuilder::new(settings(tc / 50.0, 0.0))
        .particles(particles)
        .walls(walls)
        .materials(materials)
        .build()
        .unwrap();
    let energy = |w: &silo_dem::World| w.particles.kinetic_energy() + w.normal_spring_energy();
    let e0 = energy(&world);
    let mut samples = Vec::new();
    let mut collisions_seen = 0u64;
    let mut in_contact_before = vec![false; world.particles.len()];
    let mut step = 0u64;
    while collisions_seen < 2000 {
        world.step().unwrap();
        step += 1;
        // Count contact onsets (pair and wall) through the force each particle feels.
        for (i, was) in in_contact_before.iter_mut().enumerate() {
            let now = world.particles.force[i].norm() > 0.0;
            if now && !*was {
                collisions_seen += 1;
            }
            *was = now;
        }
        if step.is_multiple_of(100) {
            samples.push((world.time, energy(&world)));
        }
        assert!(step < 5_000_000, "too few collisions: {collisions_seen}");
    }
    let worst = samples
        .iter()
        .map(|(_, e)| ((e - e0) / e0).abs())
        .fold(0.0, f64::max);
    // Drift: least-squares slope of the relative error over the run.
    let n = samples.len() as f64;
    let (mt, me) = samples.iter().fold((0.0, 0.0), |(a, b), (t, e)| {
        (a + t / n, b + (e - e0) / e0 / n)
    });
    let slope = samples
        .iter()
        .map(|(t, e)| (t - mt) * ((e - e0) / e0 - me))
        .sum::<f64>()
        / samples.iter().map(|(t, _)| (t - mt).powi(2)).sum::<f64>();
    let duration = world.time;
    println!("{collisions_seen} contact onsets over {duration:.3} s: worst energy error {:.4} %, drift {:.2e} per run", worst * 100.0, slope * duration);
    assert!(worst < 1e-3, "energy error {worst}");
    assert!(
        (slope * duration).abs() < 5e-4,
        "systematic drift {}",
        slope * duration
    );
}
