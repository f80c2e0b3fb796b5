//! `silo-dem bench`: ns per particle-step on dense beds (figures, never assertions).

use std::time::Instant;

use serde::Serialize;

use crate::config::Config;
use crate::error::ConfigError;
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
    /// Listed (Verlet) pairs and touching pairs per particle at the end.
    pub listed_pairs_per_particle: Real,
    /// Listed pairs that reach from one force block into another (their second half is
    /// gathered afterwards), per particle.
    pub deferred_pairs_per_particle: Real,
    pub contacts_per_particle: Real,
    /// [`World::pair_kernel`].
    pub pair_kernel: String,
    pub stage_seconds: Vec<(String, Real)>,
    /// Cylindrical case: growth of the process's resident set (VmRSS) while the world was
    /// built, and after the warm-up steps (all buffers allocated), per particle, bytes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub build_bytes_per_particle: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bytes_per_particle: Option<Real>,
    /// Cylindrical case: what the arrays hold after the timed steps (their capacities), by
    /// item, bytes per particle.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub memory_budget: Vec<(String, Real)>,
    /// The 3D cases: [`state_digest`] of the final state, in hex: equal digests, equal
    /// trajectories (one process against MPI ranks).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_digest: Option<String>,
}

/// The lines `silo-dem bench` prints for one case: speed and neighbour counts, the memory
/// figures when measured, and each stage's share of the step time.
impl std::fmt::Display for BenchResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} particles, {} threads: ns_per_particle_step {:.1}, particle_steps_per_s {:.3e} ({} neighbour rebuilds in {} steps, {:.2} listed pairs ({:.2} across force blocks) and {:.2} sticking contacts per particle; pairs: {})",
            self.case,
            self.particles,
            self.threads,
            self.ns_per_particle_step,
            self.particle_steps_per_s,
            self.neighbor_rebuilds,
            self.steps,
            self.listed_pairs_per_particle,
            self.deferred_pairs_per_particle,
            self.contacts_per_particle,
            self.pair_kernel
        )?;
        if let Some(digest) = &self.state_digest {
            write!(f, "\n    state digest: {digest}")?;
        }
        if let Some(bytes) = self.bytes_per_particle {
            write!(
                f,
                "\n    memory: {bytes:.0} bytes per particle after the warm-up ({:.0} after the build), from VmRSS",
                self.build_bytes_per_particle.unwrap_or(0.0)
            )?;
        }
        if !self.memory_budget.is_empty() {
            let total: Real = self.memory_budget.iter().map(|item| item.1).sum();
            write!(f, "\n    arrays: {total:.0} bytes per particle:")?;
            for (item, bytes) in &self.memory_budget {
                write!(f, "\n    {item:>34}: {bytes:6.1}")?;
            }
        }
        let total = self
            .stage_seconds
            .iter()
            .map(|s| s.1)
            .sum::<f64>()
            .max(1e-12);
        for (stage, seconds) in &self.stage_seconds {
            write!(f, "\n    {stage:>16}: {:5.1} %", 100.0 * seconds / total)?;
        }
        Ok(())
    }
}

pub fn measure(case: &str, world: &mut World, steps: u64) -> Result<BenchResult, SiloError> {
    world.reset_timings();
    let rebuilds = world.contacts.rebuilds;
    let particles = world.particles.active_count();
    let clock = Instant::now();
    // Inside the pool once, as a batch of steps is run: no thread hand-off per step.
    world.in_pool(|world| (0..steps).try_for_each(|_| world.step()))?;
    let seconds = clock.elapsed().as_secs_f64();
    let counts = ListCounts::of(world);
    Ok(figures(
        case, world, particles, steps, seconds, counts, rebuilds,
    ))
}

/// Listed, deferred and touching pairs (over all ranks when decomposed).
#[derive(Clone, Copy, Debug)]
pub struct ListCounts {
    pub listed: usize,
    pub deferred: usize,
    pub touching: usize,
}

impl ListCounts {
    pub fn of(world: &World) -> Self {
        let contacts = &world.contacts;
        ListCounts {
            listed: contacts.pair_count(),
            deferred: contacts.deferred_count(),
            touching: contacts
                .spring
                .iter()
                .filter(|s| s.norm_squared() > 0.0)
                .count(),
        }
    }
}

/// The figures of `steps` steps of `particles` particles timed at `seconds`, with the stage
/// times of `world` and its rebuilds since `rebuilds`.
pub fn figures(
    case: &str,
    world: &World,
    particles: usize,
    steps: u64,
    seconds: f64,
    counts: ListCounts,
    rebuilds: u64,
) -> BenchResult {
    let particle_steps = particles as Real * steps as Real;
    let per_particle = |count: usize| count as Real / particles as Real;
    BenchResult {
        case: case.to_string(),
        particles,
        steps,
        threads: world.threads(),
        ns_per_particle_step: 1e9 * seconds / particle_steps,
        particle_steps_per_s: particle_steps / seconds,
        neighbor_rebuilds: world.contacts.rebuilds - rebuilds,
        listed_pairs_per_particle: per_particle(counts.listed),
        deferred_pairs_per_particle: per_particle(counts.deferred),
        contacts_per_particle: per_particle(counts.touching),
        pair_kernel: world.pair_kernel().to_string(),
        stage_seconds: world
            .timings()
            .report()
            .into_iter()
            .map(|(n, s)| (n.to_string(), s))
            .collect(),
        build_bytes_per_particle: None,
        bytes_per_particle: None,
        memory_budget: Vec::new(),
        state_digest: None,
    }
}

/// FNV-1a over the bits of the positions, velocities and angular velocities of the particles
/// `include` takes, in index (global id) order.
pub fn state_digest(particles: &ParticleSet, include: impl Fn(usize) -> bool) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for i in (0..particles.len()).filter(|&i| include(i)) {
        let vectors = [
            &particles.position[i],
            &particles.velocity[i],
            &particles.angular_velocity[i],
        ];
        for c in vectors.into_iter().flat_map(|v| v.iter()) {
            for byte in c.to_bits().to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    format!("{hash:016x}")
}

/// The process's resident set size (VmRSS of /proc/self/status), bytes; None off Linux.
pub fn resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The cylindrical silo at the paper's size (0.4 m cylinder, 30° conical hopper to a 0.08 m
/// outlet, 60° cone insert at 0.06 m) filled with `count` bidisperse 6/7.5 mm spheres on the
/// fill lattice, plug in; `warm_up` steps let the lattice start to collapse before timing.
/// Memory per particle from the VmRSS growth.
pub fn cylinder(
    count: usize,
    threads: usize,
    warm_up: u64,
    steps: u64,
) -> Result<BenchResult, SiloError> {
    let before = resident_bytes();
    let mut silo = cylinder_silo(count, threads)?;
    let built = resident_bytes();
    for _ in 0..warm_up {
        silo.world.step()?;
    }
    let warm = resident_bytes();
    let n = silo.world.particles.len() as Real;
    let per = |after: Option<u64>| {
        before
            .zip(after)
            .map(|(b, a)| a.saturating_sub(b) as Real / n)
    };
    let mut result = measure(&cylinder_case(count, warm_up), &mut silo.world, steps)?;
    result.state_digest = Some(state_digest(&silo.world.particles, |i| {
        silo.world.particles.is_active(i)
    }));
    result.build_bytes_per_particle = per(built);
    result.bytes_per_particle = per(warm);
    result.memory_budget = silo
        .world
        .memory_budget()
        .into_iter()
        .map(|(item, bytes)| (item.to_string(), bytes as Real / n))
        .collect();
    Ok(result)
}

/// The cylinder case's silo, built (lattice fill, plug in), not stepped.
pub fn cylinder_silo(count: usize, threads: usize) -> Result<Silo, SiloError> {
    let mut config = Config::paper();
    config.silo.geometry = crate::config::SiloGeometry::Cylindrical;
    config.silo.height_m = 0.7f64.max(0.7 * (count as Real / 100_000.0));
    config.particles.count = count as u64;
    config.pressure.sectors = 4;
    config.solver.threads = threads as u64;
    Silo::build_unsettled(&config)
}

/// The case line of the cylinder.
pub fn cylinder_case(count: usize, warm_up: u64) -> String {
    format!("cylindrical silo (paper size, cone insert), {count} bidisperse spheres, lattice fill collapsing after {warm_up} steps")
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

/// Steps the box case compacts before it is timed.
pub const BOX_SETTLE_STEPS: u64 = 3000;

/// A 3D box of `count` bidisperse spheres, compacted under gravity before timing.
pub fn box_3d(count: usize, threads: usize, steps: u64) -> Result<BenchResult, SiloError> {
    let mut world = box_world(count, threads)?;
    for _ in 0..BOX_SETTLE_STEPS {
        world.step()?;
    }
    let mut result = measure(&box_case(count), &mut world, steps)?;
    result.state_digest = Some(state_digest(&world.particles, |i| {
        world.particles.is_active(i)
    }));
    Ok(result)
}

/// The case line of the box.
pub fn box_case(count: usize) -> String {
    format!("3D box, {count} bidisperse spheres, compacting under gravity")
}

/// The box case's world: `count` spheres on a loose lattice with random velocities, in an
/// open-topped box, not stepped.
pub fn box_world(count: usize, threads: usize) -> Result<World, SiloError> {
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
    Ok(WorldBuilder::new(settings)
        .particles(particles)
        .walls(walls)
        .materials(materials)
        .threads(threads)
        .build()
        .map_err(ConfigError::from)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_prints_its_speed_memory_and_stage_shares() {
        let mut case = BenchResult {
            case: "box".into(),
            particles: 10,
            steps: 5,
            threads: 2,
            ns_per_particle_step: 12.34,
            particle_steps_per_s: 8.1e7,
            neighbor_rebuilds: 1,
            listed_pairs_per_particle: 3.0,
            deferred_pairs_per_particle: 0.5,
            contacts_per_particle: 2.0,
            pair_kernel: "scalar".into(),
            stage_seconds: vec![("forces".into(), 3.0), ("integrate".into(), 1.0)],
            build_bytes_per_particle: None,
            bytes_per_particle: None,
            memory_budget: Vec::new(),
            state_digest: None,
        };
        let text = case.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert!(
            lines[0].starts_with("box: 10 particles, 2 threads: ns_per_particle_step 12.3, particle_steps_per_s 8.100e7 (1 neighbour rebuilds in 5 steps"),
            "{text}"
        );
        assert_eq!(lines[1], "              forces:  75.0 %");
        assert_eq!(lines[2], "           integrate:  25.0 %");
        case.bytes_per_particle = Some(500.0);
        case.build_bytes_per_particle = Some(400.0);
        let text = case.to_string();
        assert_eq!(
            text.lines().nth(1),
            Some("    memory: 500 bytes per particle after the warm-up (400 after the build), from VmRSS")
        );
        case.memory_budget = vec![("particle arrays".into(), 168.0), ("pairs".into(), 100.04)];
        let text = case.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[2], "    arrays: 268 bytes per particle:");
        assert_eq!(lines[3], "                       particle arrays:  168.0");
        assert_eq!(lines[4], "                                 pairs:  100.0");
        assert_eq!(lines[5], "              forces:  75.0 %");
    }
}
