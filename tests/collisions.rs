//! Analytic checks of the contact law and integrator: head-on collisions (pair and wall),
//! a sphere at rest, rolling and sliding on an incline, sliding turning into rolling.

mod common;

use common::*;
use silo_dem::materials::{MaterialTable, NormalDamping};
use silo_dem::{vec3, Real, Vector3, WorldBuilder};

/// Simulates a head-on collision; returns (measured restitution, measured contact duration).
/// `wall`: one sphere against the floor, else two equal spheres.
fn head_on(dt_fraction: Real, wall: bool) -> (Real, Real, Real, Real) {
    let materials = paper_materials();
    let m = mass(RADIUS);
    let (kn, effective_mass, gamma) = if wall {
        (5.6645e4, m, 139.62)
    } else {
        (2.8322e4, m / 2.0, 130.48)
    };
    let (tc, e) = analytic_collision(kn, effective_mass, gamma);
    let dt = tc / dt_fraction;
    let speed = 0.5;
    let gap = 0.2 * RADIUS;
    let (specs, walls) = if wall {
        (
            vec![sphere(vec3(0.0, 0.0, RADIUS + gap), vec3(0.0, 0.0, -speed))],
            one_wall(floor(0.1)),
        )
    } else {
        (
            vec![
                sphere(
                    vec3(-RADIUS - gap / 2.0, 0.0, 0.0),
                    vec3(speed / 2.0, 0.0, 0.0),
                ),
                sphere(
                    vec3(RADIUS + gap / 2.0, 0.0, 0.0),
                    vec3(-speed / 2.0, 0.0, 0.0),
                ),
            ],
            silo_dem::walls::WallSet::new(),
        )
    };
    let mut world = WorldBuilder::new(settings(dt, 0.0))
        .particles(particles(&specs))
        .walls(walls)
        .materials(materials)
        .build()
        .unwrap();
    // overlap(t) and its rate, from the state
    let overlap = |w: &silo_dem::World| -> Real {
        if wall {
            RADIUS - w.particles.position[0].z
        } else {
            2.0 * RADIUS - (w.particles.position[1] - w.particles.position[0]).norm()
        }
    };
    let mut previous = (world.time, overlap(&world));
    let (mut start, mut end) = (None, None);
    while end.is_none() && world.time < 20.0 * tc + 1.0 {
        world.step().unwrap();
        let now = (world.time, overlap(&world));
        // Linear interpolation of the zero crossings of the overlap.
        let crossing =
            previous.0 + (now.0 - previous.0) * (0.0 - previous.1) / (now.1 - previous.1);
        if start.is_none() && previous.1 <= 0.0 && now.1 > 0.0 {
            start = Some(crossing);
        } else if start.is_some() && previous.1 > 0.0 && now.1 <= 0.0 {
            end = Some(crossing);
        }
        previous = now;
    }
    let rebound = if wall {
        world.particles.velocity[0].z / speed
    } else {
        (world.particles.velocity[1].x - world.particles.velocity[0].x) / speed
    };
    (rebound, end.unwrap() - start.unwrap(), e, tc)
}

#[test]
fn head_on_collisions_match_the_analytic_spring_dashpot() {
    for wall in [false, true] {
        let label = if wall {
            "particle-wall"
        } else {
            "particle-particle"
        };
        let mut errors = Vec::new();
        for fraction in [25.0, 50.0, 100.0, 200.0] {
            let (e_measured, duration, e, tc) = head_on(fraction, wall);
            let e_error = (e_measured - e).abs() / e;
            let t_error = (duration - tc).abs() / tc;
            println!("{label} dt = t_c/{fraction}: e = {e_measured:.5} (analytic {e:.5}, error {:.3} %), t_c = {duration:.4e} s (analytic {tc:.4e}, error {:.3} %)", 100.0 * e_error, 100.0 * t_error);
            errors.push((fraction, e_error, t_error));
        }
        let at_100 = errors.iter().find(|e| e.0 == 100.0).unwrap();
        assert!(
            at_100.1 < 0.005 && at_100.2 < 0.005,
            "{label}: error at t_c/100 {at_100:?}"
        );
        // Converging: the errors shrink as the step shrinks.
        let at_25 = errors[0];
        let at_200 = errors[3];
        assert!(
            at_200.1 + at_200.2 < at_25.1 + at_25.2,
            "{label} not converging: {errors:?}"
        );
    }
    // The paper's own time step, for the record.
    let config = silo_dem::config::Config::paper();
    let m = mass(RADIUS);
    let (tc, _) = analytic_collision(2.8322e4, m / 2.0, 130.48);
    let (e_measured, duration, e, _) = head_on(tc / config.time_step_s, false);
    println!(
        "paper dt = t_c/{:.1}: restitution error {:.2} %, duration error {:.2} %",
        tc / config.time_step_s,
        100.0 * (e_measured - e).abs() / e,
        100.0 * (duration - tc).abs() / tc
    );
}

#[test]
fn strong_damping_from_restitution_gives_that_restitution() {
    // e = 0.5 as input; the clamp F_n ≥ 0 ends the contact when the force vanishes, before the
    // textbook (attractive) solution would, so the rebound is that of the clamped solution.
    let law = linear_law(2.8322e4, 0.0, NormalDamping::restitution(0.5), 0.0);
    let materials = MaterialTable::single(law, law);
    let m = mass(RADIUS);
    let omega = (2.8322e4 / m).sqrt();
    let dt = std::f64::consts::PI / omega / 200.0;
    let world = WorldBuilder::new(settings(dt, 0.0))
        .particles(particles(&[sphere(
            vec3(0.0, 0.0, RADIUS * 1.1),
            vec3(0.0, 0.0, -0.3),
        )]))
        .walls(one_wall(floor(0.1)))
        .materials(materials)
        .build();
    let mut world = world.unwrap();
    for _ in 0..2000 {
        world.step().unwrap();
    }
    let e = world.particles.velocity[0].z / 0.3;
    let expected = clamped_restitution(silo_dem::materials::damping_ratio_from_restitution(0.5));
    println!("restitution input 0.5 -> measured {e:.4}, exact clamped solution {expected:.4}");
    assert!(
        (e - expected).abs() / expected < 0.005,
        "measured restitution {e} vs {expected}"
    );
    assert!(e > 0.5);
}

#[test]
fn a_sphere_resting_on_a_plane_pushes_with_its_weight() {
    let g = 9.81;
    let materials = paper_materials();
    let dt = 5.2711e-6;
    let mut world = WorldBuilder::new(settings(dt, g))
        .particles(particles(&[sphere(
            vec3(0.0, 0.0, RADIUS),
            Vector3::zeros(),
        )]))
        .walls(one_wall(floor(0.1)))
        .materials(materials)
        .build()
        .unwrap();
    // Let the light damping (ζ ≈ 0.003) settle it, then average the wall's normal force.
    for _ in 0..200_000 {
        world.step().unwrap();
    }
    let mut sum = 0.0;
    let steps = 10_000;
    for _ in 0..steps {
        world.step().unwrap();
        sum += world.walls.walls[0].segment_normal_force[0];
    }
    let weight = mass(RADIUS) * g;
    let measured = sum / steps as f64;
    println!("normal force {measured:.6e} N, weight {weight:.6e} N");
    assert!(
        (measured - weight).abs() / weight < 1e-3,
        "{measured} vs {weight}"
    );
    let total = world.walls.walls[0].total_force();
    assert!(
        (total.z + weight).abs() / weight < 1e-3,
        "wall reports {total:?}"
    );
}

/// A sphere released on an incline of `angle`; returns (acceleration along the slope, angular acceleration).
fn incline_run(angle: Real, friction: Real) -> (Real, Real) {
    let g = 9.81;
    let law = linear_law(
        5.6645e4,
        4.5314e4,
        NormalDamping::MassSpecific(2000.0),
        friction,
    );
    let materials = MaterialTable::single(law, law);
    let (wall, down, normal) = incline(angle, 1.0);
    let m = mass(RADIUS);
    // Start at the static overlap so that no bounce disturbs the measurement.
    let overlap = m * g * angle.cos() / 5.6645e4;
    let mut world = WorldBuilder::new(settings(2e-6, g))
        .particles(particles(&[sphere(
            normal * (RADIUS - overlap),
            Vector3::zeros(),
        )]))
        .walls(one_wall(wall))
        .materials(materials)
        .build()
        .unwrap();
    let settle = 5000;
    for _ in 0..settle {
        world.step().unwrap();
    }
    let (t0, v0, w0) = (
        world.time,
        world.particles.velocity[0].dot(&down),
        world.particles.angular_velocity[0].y,
    );
    for _ in 0..50_000 {
        world.step().unwrap();
    }
    let dt = world.time - t0;
    (
        (world.particles.velocity[0].dot(&down) - v0) / dt,
        (world.particles.angular_velocity[0].y - w0) / dt,
    )
}

#[test]
fn a_sphere_on_an_incline_rolls_then_slides_as_coulomb_says() {
    let g = 9.81;
    let mu = 0.2;
    // tan α ≤ 3.5 μ: rolls without slipping at 5/7 g sin α.
    let rolling = 20f64.to_radians();
    assert!(rolling.tan() <= 3.5 * mu);
    let (a, alpha) = incline_run(rolling, mu);
    let expected = 5.0 / 7.0 * g * rolling.sin();
    println!(
        "rolling: a = {a:.5} (5/7 g sin α = {expected:.5}), α·r = {:.5}",
        alpha * RADIUS
    );
    assert!(
        (a - expected).abs() / expected < 0.01,
        "rolling acceleration {a} vs {expected}"
    );
    assert!(
        (alpha * RADIUS - a).abs() / a < 0.01,
        "no slip: α r = {} vs a = {a}",
        alpha * RADIUS
    );
    // tan α > 3.5 μ: slides at g (sin α − μ cos α), spins up at 5 μ g cos α / (2 r).
    let sliding = 45f64.to_radians();
    assert!(sliding.tan() > 3.5 * mu);
    let (a, alpha) = incline_run(sliding, mu);
    let expected = g * (sliding.sin() - mu * sliding.cos());
    let expected_alpha = 5.0 * mu * g * sliding.cos() / (2.0 * RADIUS);
    println!("sliding: a = {a:.5} (expected {expected:.5}), angular acceleration {alpha:.3} (expected {expected_alpha:.3})");
    assert!((a - expected).abs() / expected < 0.01);
    assert!((alpha - expected_alpha).abs() / expected_alpha < 0.01);
}

#[test]
fn a_sliding_sphere_ends_up_rolling_at_five_sevenths() {
    let g = 9.81;
    let law = linear_law(5.6645e4, 4.5314e4, NormalDamping::MassSpecific(2000.0), 0.3);
    let materials = MaterialTable::single(law, law);
    let m = mass(RADIUS);
    let overlap = m * g / 5.6645e4;
    let v0 = 0.5;
    let mut world = WorldBuilder::new(settings(2e-6, g))
        .particles(particles(&[sphere(
            vec3(0.0, 0.0, RADIUS - overlap),
            vec3(v0, 0.0, 0.0),
        )]))
        .walls(one_wall(floor(1.0)))
        .materials(materials)
        .build()
        .unwrap();
    // Sliding lasts 2 v0 / (7 μ g) ≈ 0.05 s; run well past it.
    while world.time < 0.15 {
        world.step().unwrap();
    }
    let v = world.particles.velocity[0].x;
    let w = world.particles.angular_velocity[0].y;
    println!(
        "final speed {v:.5} (5/7 v0 = {:.5}), ω r = {:.5}",
        5.0 / 7.0 * v0,
        w * RADIUS
    );
    assert!(
        (v - 5.0 / 7.0 * v0).abs() / (5.0 / 7.0 * v0) < 0.005,
        "final speed {v}"
    );
    assert!(
        (w * RADIUS - v).abs() / v < 0.005,
        "rolling: ω r = {}",
        w * RADIUS
    );
}
