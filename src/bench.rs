//! `silo-dem bench`: ns per particle-step on dense beds (figures, never assertions).

use std::time::Instant;

use serde::Serialize;

use crate::config::Config;
use crate::materials::MaterialTable;
use crate::math::{vec3, Real, Vector3};
use crate::particles::{ParticleSet, ParticleSpec};
use crate::scenario::silo::{solver_setup, Silo, SiloError};
use crate::walls::{Rectangle, Wall, WallGeometry, WallSet};
use crate::world::{World, WorldBuilder};

#[derive(Clone, Debug, Serialize)]
pub struct BenchResult {
    pub case: String,
    pub particles: usize,
    pub steps: u64,
    pub threads: usize,
    pub ns_per_particle_step: Real,
    pub particle_steps_per_s: Real,
    pub neighbor_rebuilds: u64,
    pub stage_seconds: Vec<(String, Real)>,
}

fn measure(case: &str, world: &mut World, steps: u64) -> Result<BenchResult, SiloError> {
    world.reset_timings();
    let rebuilds = world.contacts.rebuilds;
    let particles = world.particles.active_count();
    let clock = Instant::now();
    for _ in 0..steps {
        world.step()?;
    }
    let seconds = clock.elapsed().as_secs_f64();
    let particle_steps = particles as Real * steps as Real;
    Ok(BenchResult {
        case: case.to_string(),
        particles,
        steps,
        threads: world.threads(),
        ns_per_particle_step: 1e9 * seconds / particle_steps,
        particle_steps_per_s: particle_steps / seconds,
        neighbor_rebuilds: world.contacts.rebuilds - rebuilds,
        stage_seconds: world
            .timings()
            .report()
            .into_iter()
            .map(|(n, s)| (n.to_string(), s))
            .collect(),
    })
}

/// The paper's planar silo, settled (the fill is cached), plug in.
pub fn paper_planar(threads: usize, steps: u64) -> Result<BenchResult, SiloError> {
    let mut config = Config::paper();
    config.solver.threads = threads as u64;
    let mut silo = Silo::filled(&config, |_, _| {})?;
    silo.world.set_threads(threads);
    measure(
        "paper planar silo, 4000 bidisperse spheres, settled",
        &mut silo.world,
        steps,
    )
}

/// A 3D box of `count` bidisperse spheres, compacted under gravity before timing.
pub fn box_3d(count: usize, threads: usize, steps: u64) -> Result<BenchResult, SiloError> {
    let config = Config::paper();
    let (mut settings, materials): (_, MaterialTable) = solver_setup(&config)?;
    settings.planar = false;
    let spacing = 0.0075 * 1.02;
    let side = ((count as Real).powf(1.0 / 3.0) * 0.55).ceil() as usize;
    let width = side as Real * spacing;
    let mut particles = ParticleSet::new();
    let mut seed = 99u64;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as Real / (1u64 << 53) as Real
    };
    let mut k = 0;
    while particles.len() < count {
        let (ix, iy, iz) = (k % side, (k / side) % side, k / (side * side));
        k += 1;
        particles.add(ParticleSpec {
            position: vec3(
                (ix as Real + 0.5) * spacing,
                (iy as Real + 0.5) * spacing,
                (iz as Real + 0.5) * spacing,
            ),
            velocity: vec3(next() - 0.5, next() - 0.5, next() - 0.5) * 0.02,
            radius: if next() < 0.5 { 0.003 } else { 0.00375 },
            density: 1033.0,
            material: 0,
            layer: 0,
        });
    }
    let mut walls = WallSet::new();
    let h = 10.0;
    let mut add = |name: &str, origin: Vector3, u: Vector3, ul: Real, v: Vector3, vl: Real| {
        walls.add(Wall::new(
            name,
            WallGeometry::Rectangle(Rectangle::new(origin, u, ul, v, vl, 1)),
            0,
        ));
    };
    add(
        "floor",
        Vector3::zeros(),
        Vector3::x(),
        width,
        Vector3::y(),
        width,
    );
    add("x0", Vector3::zeros(), Vector3::y(), width, Vector3::z(), h);
    add(
        "x1",
        vec3(width, 0.0, 0.0),
        Vector3::z(),
        h,
        Vector3::y(),
        width,
    );
    add("y0", Vector3::zeros(), Vector3::z(), h, Vector3::x(), width);
    add(
        "y1",
        vec3(0.0, width, 0.0),
        Vector3::x(),
        width,
        Vector3::z(),
        h,
    );
    let mut world = WorldBuilder::new(settings)
        .particles(particles)
        .walls(walls)
        .materials(materials)
        .threads(threads)
        .build()?;
    for _ in 0..3000 {
        world.step()?;
    }
    measure(
        &format!("3D box, {count} bidisperse spheres, compacting under gravity"),
        &mut world,
        steps,
    )
}
