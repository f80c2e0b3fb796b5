//! The world: particle and wall sets, their contacts, and `step()` as a short list of named,
//! timed stages. State lives in the sets; scratch lives in the [`Pipeline`].
//!
//! The stages live in files named for them: [`pair_stage`] (gravity, pairs and walls block by
//! block), [`particle_stage`] (deferred halves, health, closing half-kick), [`team`] (the
//! step from the drift to the closing half-kick as one team of workers, and every `unsafe`
//! of the world with its SAFETY invariant), [`checkpoint`] and [`energy`].

mod checkpoint;
mod energy;
mod pair_lanes;
mod pair_stage;
mod particle_stage;
mod team;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::contact::{Planar, Space3};
use crate::error::{StepError, WorldError};
use crate::integrator;
use crate::materials::MaterialTable;
use crate::math::{Real, Vector3};
use crate::neighbors::{ContactSet, NeighborScratch};
#[cfg(feature = "parallel")]
use crate::parallel::TeamScratch;
use crate::parallel::WorkerPool;
use crate::particles::{flags, ParticleSet};
use crate::walls::WallSet;
use pair_lanes::PlanarRecord;
use pair_stage::{BlockTally, DeferredHalf, ForceStage};
#[cfg(feature = "parallel")]
use team::TeamOutcome;

/// Solver settings that do not belong to any set.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SolverSettings {
    pub time_step: Real,
    pub gravity: Vector3,
    /// Motion in the x–z plane only, rotation about y only (LAMMPS `enforce2d`).
    pub planar: bool,
    /// Verlet skin (m).
    pub skin: Real,
    /// Overlap / smaller radius that stops the run.
    pub max_overlap_fraction: Real,
    /// Impact speed for the Hertzian collision-time estimate.
    pub impact_speed: Real,
    /// Where a run stopped as unstable leaves a checkpoint of its last state for inspection
    /// (`unstable-step-N.ckpt`); None: nowhere.
    pub failure_checkpoint_dir: Option<std::path::PathBuf>,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            time_step: 1e-5,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            planar: false,
            skin: 0.001,
            max_overlap_fraction: 0.5,
            impact_speed: 2.0,
            failure_checkpoint_dir: None,
        }
    }
}

/// The stages of one step, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    MoveWalls,
    KickDrift,
    Neighbors,
    PairForces,
    ParticleForces,
    WallTally,
    Checks,
}

impl Stage {
    pub const ALL: [Stage; 7] = [
        Stage::MoveWalls,
        Stage::KickDrift,
        Stage::Neighbors,
        Stage::PairForces,
        Stage::ParticleForces,
        Stage::WallTally,
        Stage::Checks,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::KickDrift => "kick_drift",
            Stage::MoveWalls => "move_walls",
            Stage::Neighbors => "neighbors",
            Stage::PairForces => "pair_forces",
            Stage::ParticleForces => "particle_forces_kick",
            Stage::WallTally => "wall_tally",
            Stage::Checks => "checks",
        }
    }
}

/// Accumulated wall-clock time per stage.
#[derive(Clone, Debug, Default)]
pub struct StageTimings {
    pub seconds: [f64; 7],
    pub steps: u64,
    /// Steps run from the drift to the closing half-kick as one team of workers (two or
    /// more workers, neighbour lists kept); the others ran stage by stage.
    pub team_steps: u64,
}

/// The clock of one step: each stage's time is added as it ends.
struct StageClock {
    timings: StageTimings,
    last: Instant,
}

impl StageClock {
    fn lap(&mut self, stage: Stage) {
        self.lap_at(stage, Instant::now());
    }

    /// `stage` ended at `end`.
    fn lap_at(&mut self, stage: Stage, end: Instant) {
        let end = end.max(self.last);
        self.timings.seconds[stage as usize] += (end - self.last).as_secs_f64();
        self.last = end;
    }
}

impl StageTimings {
    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }

    pub fn report(&self) -> Vec<(&'static str, f64)> {
        Stage::ALL
            .iter()
            .map(|s| (s.name(), self.seconds[*s as usize]))
            .collect()
    }
}

/// Scratch of the step: buffers, the worker pool and the stage timers.
#[derive(Debug, Default)]
pub struct Pipeline {
    pool: WorkerPool,
    neighbor_scratch: NeighborScratch,
    deferred: Vec<DeferredHalf<Space3>>,
    /// The same in planar mode: half the size.
    planar_deferred: Vec<DeferredHalf<Planar>>,
    /// The particles as the planar lanes read them (empty when they do not run).
    planar_records: Vec<PlanarRecord>,
    wall_tally: BlockTally,
    /// Worst overlap of each particle this step: in metres after the pair stage, then as a
    /// fraction of the radius (NaN: non-finite force).
    health: Vec<Real>,
    #[cfg(feature = "parallel")]
    team: TeamScratch,
    pub timings: StageTimings,
}

impl Pipeline {
    pub fn new(threads: usize) -> Self {
        Self {
            pool: WorkerPool::new(threads),
            ..Self::default()
        }
    }

    pub fn threads(&self) -> usize {
        self.pool.threads()
    }
}

/// What the force stages borrow of a [`World`] at once ([`World::force_parts`]).
struct ForceParts<'a> {
    stage: ForceStage<'a>,
    particles: &'a mut ParticleSet,
    contacts: &'a mut ContactSet,
    deferred: &'a mut Vec<DeferredHalf<Space3>>,
    planar_deferred: &'a mut Vec<DeferredHalf<Planar>>,
    planar_records: &'a mut Vec<PlanarRecord>,
    health: &'a mut Vec<Real>,
    wall_tally: &'a mut BlockTally,
    #[cfg(feature = "parallel")]
    team: &'a mut TeamScratch,
    /// The worker pool's threads: the team's members.
    #[cfg(feature = "parallel")]
    threads: usize,
    /// The largest overlap allowed, as a fraction of the radius.
    limit: Real,
    planar: bool,
}

/// Sets up a world: particles, walls, materials, settings; checks them on `build`.
#[derive(Default)]
pub struct WorldBuilder {
    particles: ParticleSet,
    walls: WallSet,
    materials: MaterialTable,
    settings: SolverSettings,
    threads: usize,
}

impl WorldBuilder {
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    pub fn particles(mut self, particles: ParticleSet) -> Self {
        self.particles = particles;
        self
    }

    pub fn walls(mut self, walls: WallSet) -> Self {
        self.walls = walls;
        self
    }

    pub fn materials(mut self, materials: MaterialTable) -> Self {
        self.materials = materials;
        self
    }

    /// Worker threads; 0 = all cores.
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Checks the time step against the collision time and refuses overlapping particles.
    pub fn build(self) -> Result<World, WorldError> {
        integrator::check_time_step(
            self.settings.time_step,
            &self.particles,
            &self.materials,
            self.settings.impact_speed,
        )?;
        for (i, &m) in self.particles.material.iter().enumerate() {
            if m as usize >= self.materials.particle_materials {
                return Err(WorldError::OutOfRange {
                    key: format!("particle {i} material"),
                    value: m.to_string(),
                    range: format!("[0, {})", self.materials.particle_materials),
                });
            }
        }
        let mut world = World {
            particles: self.particles,
            walls: self.walls,
            contacts: ContactSet::new(self.settings.skin),
            materials: self.materials,
            settings: self.settings,
            time: 0.0,
            step_count: 0,
            pipeline: Pipeline::new(self.threads),
        };
        if world.settings.planar {
            integrator::enforce_planar(&mut world.particles);
        }
        world
            .refresh_contacts()
            .map_err(|e| WorldError::Infeasible {
                key: "particles".into(),
                reason: e.to_string(),
            })?;
        if let Some((i, j, overlap)) = world.worst_pair_overlap() {
            return Err(WorldError::Infeasible {
                key: "particles".into(),
                reason: format!("initial particles {i} and {j} overlap by {overlap:e} m; insert them without overlap"),
            });
        }
        Ok(world)
    }
}

/// What a part of a decomposed world does between the drift and the forces
/// ([`World::step_with`]; the MPI engine's is `domain::Domain`).
pub trait StepHook {
    /// `must_rebuild`: this part's verdict on its lists after the drift. Returns the verdict
    /// of all parts; when it is a rebuild, the particles have been handed over by then: the
    /// hook writes the springs of those it took over into the old lists, for the rebuild to
    /// carry.
    fn after_drift(
        &mut self,
        particles: &mut ParticleSet,
        contacts: &mut ContactSet,
        must_rebuild: bool,
    ) -> Result<bool, StepError>;
}

/// The simulated world.
#[derive(Debug, Serialize, Deserialize)]
pub struct World {
    pub particles: ParticleSet,
    pub walls: WallSet,
    pub contacts: ContactSet,
    pub materials: MaterialTable,
    pub settings: SolverSettings,
    pub time: Real,
    pub step_count: u64,
    #[serde(skip)]
    pipeline: Pipeline,
}

impl World {
    /// Advances by one time step.
    pub fn step(&mut self) -> Result<(), StepError> {
        let pool = self.pipeline.pool.clone();
        pool.install(|| self.step_stages())
    }

    /// The worker pool (a handle: clones share the threads), for callers that run a loop of
    /// steps inside it with [`WorkerPool::install`].
    pub(crate) fn pool(&self) -> WorkerPool {
        self.pipeline.pool.clone()
    }

    /// Takes `pool` as the world's worker pool (a world reloaded inside a loop that runs in
    /// its predecessor's pool keeps that pool).
    #[cfg_attr(not(feature = "ros"), allow(dead_code))]
    pub(crate) fn set_pool(&mut self, pool: WorkerPool) {
        self.pipeline.pool = pool;
    }

    /// Runs `f` with the worker pool entered once: the steps inside pay no per-step thread
    /// hand-off (a few µs each with two or more workers).
    pub fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut World) -> R + Send) -> R {
        let pool = self.pipeline.pool.clone();
        pool.install(|| f(self))
    }

    /// Advances by one time step as one part of a decomposed world: `hook` is told, after
    /// the drift, whether this part's lists must be rebuilt, and answers for all parts
    /// (migrating particles first when they must). The stages run one by one (no team path),
    /// so that the hook sits between the drift and the rebuild, on the calling thread: the
    /// hook (a communicator) need not be sent to a worker, and a rank has one worker.
    pub fn step_with(&mut self, hook: &mut dyn StepHook) -> Result<(), StepError> {
        self.step_stages_with(Some(hook))
    }

    fn step_stages(&mut self) -> Result<(), StepError> {
        self.step_stages_with(None)
    }

    fn step_stages_with(&mut self, mut hook: Option<&mut dyn StepHook>) -> Result<(), StepError> {
        let dt = self.settings.time_step;
        let planar = self.settings.planar;
        let n = self.particles.len();
        let chunk = self.pipeline.pool.chunk(n);
        let mut clock = StageClock {
            timings: std::mem::take(&mut self.pipeline.timings),
            last: Instant::now(),
        };

        // Walls first, so that the drift can check every particle against what is left of
        // the skin in the same pass.
        self.move_walls(dt);
        clock.lap(Stage::MoveWalls);

        // With two or more workers, a step that keeps its neighbour lists runs from the
        // drift to the closing half-kick as one team; one that must rebuild them (known
        // only after the drift) goes on stage by stage.
        let limit_sq = self.contacts.displacement_watch(n).map(|w| w.limit_sq);
        let mut must_rebuild = limit_sq.is_none();
        #[cfg_attr(not(feature = "parallel"), allow(unused_mut))]
        let mut drifted = false;
        #[cfg(feature = "parallel")]
        if let (Some(limit_sq), true, None) = (limit_sq, self.pipeline.pool.threads() > 1, &hook) {
            match self.team_stages(limit_sq, &mut clock) {
                TeamOutcome::Finished { unhealthy } => {
                    clock.timings.team_steps += 1;
                    // The team has added up the wall tally's rows.
                    return self.finish_step(dt, unhealthy, clock, true);
                }
                TeamOutcome::MustRebuild => (must_rebuild, drifted) = (true, true),
            }
        }
        if !drifted {
            let watch = self.contacts.displacement_watch(n);
            must_rebuild |=
                integrator::kick_and_drift(&mut self.particles, dt, planar, chunk, watch);
            clock.lap(Stage::KickDrift);
        }
        if let Some(hook) = hook.as_mut() {
            must_rebuild =
                hook.after_drift(&mut self.particles, &mut self.contacts, must_rebuild)?;
        }

        if must_rebuild {
            self.refresh_contacts()?;
        }
        clock.lap(Stage::Neighbors);

        let unhealthy = self.force_stages(|stage| clock.lap(stage));
        self.finish_step(dt, unhealthy, clock, false)
    }

    /// The stages after the forces: the wall tally (its rows already added up when
    /// `rows_added`) and the health checks.
    fn finish_step(
        &mut self,
        dt: Real,
        unhealthy: bool,
        mut clock: StageClock,
        rows_added: bool,
    ) -> Result<(), StepError> {
        self.tally_walls(rows_added);
        clock.lap(Stage::WallTally);

        let checked = if unhealthy {
            self.check_health()
        } else {
            Ok(())
        };
        clock.lap(Stage::Checks);
        clock.timings.steps += 1;
        self.pipeline.timings = clock.timings;
        checked.map_err(|error| self.keep_failed_state(error))?;

        self.time += dt;
        self.step_count += 1;
        Ok(())
    }

    /// Prescribed wall motion: translation, and the insert's vertex motion.
    fn move_walls(&mut self, dt: Real) {
        let mut largest: Real = 0.0;
        for wall in &mut self.walls.walls {
            let speed = wall.velocity.norm();
            if speed > 0.0 {
                let displacement = wall.velocity * dt;
                wall.geometry.translate(&displacement);
            }
            let mut vertex_speed: Real = 0.0;
            if let crate::walls::WallGeometry::Profile(profile) = &mut wall.geometry {
                for (v, u) in profile.vertices.iter_mut().zip(&profile.vertex_velocities) {
                    v[0] += u[0] * dt;
                    v[1] += u[1] * dt;
                    vertex_speed = vertex_speed.max((u[0] * u[0] + u[1] * u[1]).sqrt());
                }
            }
            if wall.enabled {
                largest = largest.max((speed + vertex_speed) * dt);
            }
        }
        self.contacts.wall_motion += largest;
    }

    /// The two force stages: gravity, the pair and wall forces block by block, then each
    /// particle's deferred halves, health and closing half-kick (with one worker the first
    /// stage finishes the particles itself). `lap` times each stage. Returns whether some
    /// particle is unhealthy.
    fn force_stages(&mut self, mut lap: impl FnMut(Stage)) -> bool {
        let f = self.force_parts();
        let unhealthy = if f.planar {
            let finished = f.stage.pairs::<Planar>(
                f.particles,
                f.contacts,
                f.planar_deferred,
                f.planar_records,
                f.health,
                f.wall_tally,
                f.limit,
            );
            lap(Stage::PairForces);
            finished.unwrap_or_else(|| {
                f.stage.particles::<Planar>(
                    f.particles,
                    f.contacts,
                    f.planar_deferred,
                    f.health,
                    f.limit,
                )
            })
        } else {
            let finished = f.stage.pairs::<Space3>(
                f.particles,
                f.contacts,
                f.deferred,
                f.planar_records,
                f.health,
                f.wall_tally,
                f.limit,
            );
            lap(Stage::PairForces);
            finished.unwrap_or_else(|| {
                f.stage
                    .particles::<Space3>(f.particles, f.contacts, f.deferred, f.health, f.limit)
            })
        };
        lap(Stage::ParticleForces);
        unhealthy
    }

    /// The world split for the force stages: the stage (walls, materials, settings) beside
    /// the particles, the contacts and the pipeline's scratch, all borrowed at once.
    fn force_parts(&mut self) -> ForceParts<'_> {
        let World {
            particles,
            walls,
            contacts,
            materials,
            settings,
            pipeline,
            ..
        } = self;
        let stage = ForceStage::new(walls, materials, settings, &pipeline.pool, particles.len());
        ForceParts {
            stage,
            particles,
            contacts,
            deferred: &mut pipeline.deferred,
            planar_deferred: &mut pipeline.planar_deferred,
            planar_records: &mut pipeline.planar_records,
            health: &mut pipeline.health,
            wall_tally: &mut pipeline.wall_tally,
            #[cfg(feature = "parallel")]
            team: &mut pipeline.team,
            #[cfg(feature = "parallel")]
            threads: pipeline.pool.threads(),
            limit: settings.max_overlap_fraction,
            planar: settings.planar,
        }
    }

    /// Per-segment wall forces: the force blocks' sums (made in the pair stage), added in block
    /// order (deterministic), all segments of all walls in one pass over the blocks' rows
    /// (done by the team when a team ran the step).
    fn tally_walls(&mut self, rows_added: bool) {
        let tally = &mut self.pipeline.wall_tally;
        if !rows_added {
            tally.add_rows();
        }
        for (wall, &start) in self.walls.walls.iter_mut().zip(&tally.segment_start) {
            let count = wall.segment_normal_force.len();
            wall.segment_normal_force
                .copy_from_slice(&tally.total_normal_force[start..start + count]);
            wall.segment_force
                .copy_from_slice(&tally.total_force[start..start + count]);
        }
        for wall in &mut self.walls.walls {
            for (acc, f) in wall
                .accumulated_normal_force
                .iter_mut()
                .zip(&wall.segment_normal_force)
            {
                *acc += f;
            }
            for (acc, f) in wall.accumulated_force.iter_mut().zip(&wall.segment_force) {
                *acc += f;
            }
            wall.accumulated_steps += 1;
        }
    }

    fn check_health(&self) -> Result<(), StepError> {
        let limit = self.settings.max_overlap_fraction;
        let Some(i) = self
            .pipeline
            .health
            .iter()
            .position(|h| h.is_nan() || *h > limit)
        else {
            return Ok(());
        };
        let cause = self.likely_cause();
        let health = self.pipeline.health[i];
        if health.is_nan() {
            return Err(StepError::NonFinite {
                step: self.step_count,
                particle: i,
                quantity: "force or position",
                cause,
                checkpoint: String::new(),
            });
        }
        Err(StepError::ExcessiveOverlap {
            step: self.step_count,
            between: format!(
                "particle {i} and a neighbour or wall (position {:?})",
                self.particles.position[i].as_slice()
            ),
            overlap_fraction: health,
            limit,
            cause,
            checkpoint: String::new(),
        })
    }

    fn likely_cause(&self) -> String {
        match integrator::shortest_collision_time(&self.particles, &self.materials, self.settings.impact_speed) {
            Some((tc, pair)) => format!(
                "time step {:e} s is t_c/{:.1} of the {pair} contact; reduce time_step_s or raise the normal stiffness (soft contacts let particles pass through each other under load)",
                self.settings.time_step,
                tc / self.settings.time_step
            ),
            None => "no contact law".to_string(),
        }
    }

    /// Rebuilds the neighbour lists now (after particles were added, moved or removed).
    pub fn refresh_contacts(&mut self) -> Result<(), StepError> {
        self.contacts.rebuild(
            &self.particles,
            &self.walls,
            self.settings.planar,
            &mut self.pipeline.neighbor_scratch,
            self.step_count,
        )?;
        self.clear_newly_idle_blocks();
        Ok(())
    }

    /// Marks the force blocks without an active particle for lists not made by a rebuild
    /// (restricted to a rank's particles): without it a decomposed world would step every
    /// other rank's block until its first rebuild.
    #[cfg_attr(not(feature = "mpi"), allow(dead_code))]
    pub(crate) fn mark_idle_blocks(&mut self) {
        let n = self.particles.len();
        self.contacts.mark_idle_blocks(&self.particles.flags[..n]);
        self.clear_newly_idle_blocks();
    }

    /// The pair stage skips idle blocks: leaves theirs as a step would (inactive: zero).
    fn clear_newly_idle_blocks(&mut self) {
        let block = self.contacts.block_size.max(1);
        let n = self.particles.len();
        for &b in &self.contacts.newly_idle {
            let r = b as usize * block..((b as usize + 1) * block).min(n);
            self.particles.force[r.clone()].fill(Vector3::zeros());
            self.particles.torque[r.clone()].fill(Vector3::zeros());
            if let Some(health) = self.pipeline.health.get_mut(r) {
                health.fill(0.0);
            }
        }
    }

    /// The most overlapping pair, if any pair overlaps.
    pub fn worst_pair_overlap(&self) -> Option<(usize, usize, Real)> {
        let mut worst: Option<(usize, usize, Real)> = None;
        for (i, j, overlap) in self.pair_overlaps() {
            if overlap > 0.0 && worst.is_none_or(|(_, _, w)| overlap > w) {
                worst = Some((i, j, overlap));
            }
        }
        worst
    }

    /// Every listed pair (i, j) with its overlap (negative when apart), in list order.
    pub(super) fn pair_overlaps(&self) -> impl Iterator<Item = (usize, usize, Real)> + '_ {
        (0..self.contacts.pair_count()).map(|k| {
            let (i, j) = (
                self.contacts.first[k] as usize,
                self.contacts.second[k] as usize,
            );
            let overlap = self.particles.radius[i] + self.particles.radius[j]
                - (self.particles.position[i] - self.particles.position[j]).norm();
            (i, j, overlap)
        })
    }

    /// Takes particle i out of the simulation (discharged).
    pub fn deactivate(&mut self, i: usize) {
        self.particles.deactivate(i);
        self.contacts.valid = false;
    }

    /// Puts particle i back at `position` with `velocity` (recirculation).
    pub fn reinsert(&mut self, i: usize, position: Vector3, velocity: Vector3) {
        self.particles.position[i] = position;
        self.particles.velocity[i] = velocity;
        self.particles.angular_velocity[i] = Vector3::zeros();
        self.particles.flags[i] =
            (self.particles.flags[i] | flags::ACTIVE | flags::RECIRCULATED) & !flags::DISCHARGED;
        self.contacts.valid = false;
    }

    /// Switches a wall on or off (the outlet plug).
    pub fn set_wall_enabled(&mut self, wall: u16, enabled: bool) {
        self.walls.get_mut(wall).enabled = enabled;
        self.contacts.valid = false;
    }

    pub fn timings(&self) -> &StageTimings {
        &self.pipeline.timings
    }

    pub fn reset_timings(&mut self) {
        self.pipeline.timings = StageTimings::default();
    }

    /// Bytes held by the particle arrays, the contact lists and the step's scratch (their
    /// capacities), by item: where the memory per particle goes.
    pub fn memory_budget(&self) -> Vec<(&'static str, usize)> {
        use crate::neighbors::heap;
        let p = &self.pipeline;
        let mut items = vec![("particle arrays", self.particles.heap_bytes())];
        items.extend(self.contacts.heap_items());
        items.extend(p.neighbor_scratch.heap_items());
        items.push((
            "deferred halves",
            heap(&p.deferred) + heap(&p.planar_deferred),
        ));
        items.push(("planar pair records", heap(&p.planar_records)));
        items.push((
            "overlaps and wall tally",
            heap(&p.health) + heap(&p.wall_tally.normal_force) + heap(&p.wall_tally.force),
        ));
        items
    }

    pub fn threads(&self) -> usize {
        self.pipeline.threads()
    }

    /// Which kernel runs the pairs: `"avx lanes"` (four planar pairs at a time, the paper's
    /// law, on a CPU with AVX unless `SILO_DEM_NO_SIMD` is set) or `"scalar"`; the same
    /// numbers either way.
    pub fn pair_kernel(&self) -> &'static str {
        let uniform = crate::materials::UniformLinearLaw::of(&self.materials).is_some();
        if self.settings.planar && uniform && pair_lanes::Avx::detect().is_some() {
            "avx lanes"
        } else {
            "scalar"
        }
    }

    /// Replaces the worker pool.
    pub fn set_threads(&mut self, threads: usize) {
        self.pipeline.pool = WorkerPool::new(threads);
    }
}
