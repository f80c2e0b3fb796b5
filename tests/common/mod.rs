//! Helpers shared by the tests: small worlds for the physics tests (here), and one module
//! each for the built examples, the Python peers, scratch directories, node processes,
//! synthetic telemetry and the Janssen and Beverloo fits. A test takes them with `mod common;`.
#![allow(dead_code)]

pub mod beverloo_fit;
pub mod examples;
pub mod janssen_fit;
pub mod node_process;
pub mod python;
pub mod ranks;
pub mod scratch;
pub mod small_silo;
#[cfg(any(feature = "ros", feature = "record"))]
pub mod synthetic;
pub mod synthetic_cases;

use silo_dem::materials::{MaterialTable, NormalDamping, PairLaw};
use silo_dem::particles::{ParticleSet, ParticleSpec};
use silo_dem::walls::{Rectangle, Wall, WallGeometry, WallSet};
use silo_dem::{vec3, Real, SolverSettings, Vector3};

pub const RADIUS: Real = 0.003;
pub const DENSITY: Real = 1033.0;

/// The paper's particle–particle and particle–wall laws (Table 2, damping read as 1/s).
pub fn paper_materials() -> MaterialTable {
    let config = silo_dem::config::Config::paper();
    let pp = PairLaw::from_config(
        config.contact.model,
        &config.contact.particle_particle,
        "pp",
    )
    .unwrap();
    let pw =
        PairLaw::from_config(config.contact.model, &config.contact.particle_wall, "pw").unwrap();
    MaterialTable::single(pp, pw)
}

pub fn sphere(position: Vector3, velocity: Vector3) -> ParticleSpec {
    ParticleSpec {
        position,
        velocity,
        radius: RADIUS,
        density: DENSITY,
        material: 0,
        layer: 0,
    }
}

pub fn mass(radius: Real) -> Real {
    DENSITY * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
}

/// A horizontal floor at z = 0 (active face up), `half` metres each way.
pub fn floor(half: Real) -> Wall {
    Wall::new(
        "floor",
        WallGeometry::Rectangle(Rectangle::new(
            vec3(-half, -half, 0.0),
            Vector3::x(),
            2.0 * half,
            Vector3::y(),
            2.0 * half,
            1,
        )),
        0,
    )
}

/// An inclined plane through the origin, tilted by `angle` about y; returns (wall, down-slope unit vector, normal).
pub fn incline(angle: Real, half: Real) -> (Wall, Vector3, Vector3) {
    let down = vec3(angle.cos(), 0.0, -angle.sin());
    let across = Vector3::y();
    let normal = down.cross(&across);
    let wall = Wall::new(
        "incline",
        WallGeometry::Rectangle(Rectangle::new(
            -down * half - across * half,
            down,
            2.0 * half,
            across,
            2.0 * half,
            1,
        )),
        0,
    );
    assert!(normal.z > 0.0);
    (wall, down, normal)
}

pub fn settings(dt: Real, gravity: Real) -> SolverSettings {
    SolverSettings {
        time_step: dt,
        gravity: vec3(0.0, 0.0, -gravity),
        planar: false,
        skin: 0.5 * RADIUS,
        max_overlap_fraction: 0.5,
        impact_speed: 1.0,
        failure_checkpoint_dir: None,
    }
}

pub fn one_wall(wall: Wall) -> WallSet {
    let mut walls = WallSet::new();
    walls.add(wall);
    walls
}

pub fn particles(specs: &[ParticleSpec]) -> ParticleSet {
    let mut set = ParticleSet::new();
    for s in specs {
        set.add(*s);
    }
    set
}

pub fn linear_law(kn: Real, kt: Real, damping: NormalDamping, friction: Real) -> PairLaw {
    PairLaw::linear(kn, kt, damping, friction)
}

/// Textbook linear spring–dashpot collision: (t_c, e).
pub fn analytic_collision(kn: Real, effective_mass: Real, gamma_per_s: Real) -> (Real, Real) {
    let omega0_sq = kn / effective_mass;
    let eta = gamma_per_s / 2.0;
    let tc = std::f64::consts::PI / (omega0_sq - eta * eta).sqrt();
    (tc, (-eta * tc).exp())
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants): each call advances `state`
/// and returns a value in [0, 1). Tests need repeatable draws, not good ones.
pub fn uniform(mut state: u64) -> impl FnMut() -> f64 {
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A dense random bed of `n` spheres dropped into a box with four side walls and a floor.
pub fn dense_bed(n: usize, seed: u64, planar: bool) -> (ParticleSet, WallSet) {
    dense_bed_of_width(n, seed, planar, 0.06)
}

/// [`dense_bed`] in a box `width` wide.
pub fn dense_bed_of_width(n: usize, seed: u64, planar: bool, width: f64) -> (ParticleSet, WallSet) {
    let mut next = uniform(seed);
    next(); // the bed's draws start from the seed mixed once
    let spacing = 2.2 * 0.00375;
    let per_row = (width / spacing) as usize - 1;
    let mut set = ParticleSet::new();
    for k in 0..n {
        let (col, row) = (k % per_row, k / per_row);
        let (y, layer_row) = if planar {
            (0.0, row)
        } else {
            (
                (row % per_row) as f64 * spacing - width / 2.0 + spacing,
                row / per_row,
            )
        };
        let radius = if next() < 0.5 { 0.003 } else { 0.00375 };
        set.add(ParticleSpec {
            position: vec3(
                col as f64 * spacing - width / 2.0 + spacing,
                y,
                0.005 + layer_row as f64 * spacing,
            ),
            velocity: vec3(
                next() - 0.5,
                if planar { 0.0 } else { next() - 0.5 },
                next() - 0.5,
            ) * 0.2,
            radius,
            density: DENSITY,
            material: 0,
            layer: 0,
        });
    }
    let mut walls = WallSet::new();
    walls.add(floor(1.0));
    let h = 2.0;
    let side = |name: &str, origin: Vector3, u: Vector3, v: Vector3| {
        Wall::new(
            name,
            WallGeometry::Rectangle(Rectangle::new(origin, u, h, v, h, 1)),
            0,
        )
    };
    let a = width / 2.0;
    // Each side's active face points into the box: u × v = inward normal.
    walls.add(side(
        "left",
        vec3(-a, -1.0, 0.0),
        Vector3::y(),
        Vector3::z(),
    ));
    walls.add(side(
        "right",
        vec3(a, -1.0, 0.0),
        Vector3::z(),
        Vector3::y(),
    ));
    if !planar {
        walls.add(side(
            "front",
            vec3(-1.0, -a, 0.0),
            Vector3::z(),
            Vector3::x(),
        ));
        walls.add(side("back", vec3(-1.0, a, 0.0), Vector3::x(), Vector3::z()));
    }
    for w in &walls.walls[1..] {
        let WallGeometry::Rectangle(r) = &w.geometry else {
            unreachable!()
        };
        assert!(
            r.normal().dot(&-r.origin.xy().push(0.0)) > 0.0,
            "{} faces outwards",
            w.name
        );
    }
    (set, walls)
}

/// Exact rebound of the linear spring–dashpot with the force clamped at F_n ≥ 0: the contact
/// ends when k δ + c δ̇ = 0, before δ returns to zero. Returns the restitution for damping ratio ζ.
pub fn clamped_restitution(zeta: Real) -> Real {
    let eta = zeta;
    let omega = (1.0 - eta * eta).sqrt();
    let overlap = |t: Real| (-eta * t).exp() * (omega * t).sin() / omega;
    let rate = |t: Real| (-eta * t).exp() * ((omega * t).cos() - eta / omega * (omega * t).sin());
    let force = |t: Real| overlap(t) + 2.0 * eta * rate(t);
    let (mut lo, mut hi) = (
        0.5 * std::f64::consts::PI / omega,
        std::f64::consts::PI / omega,
    );
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if force(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    -rate(lo)
}
