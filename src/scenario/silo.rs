//! The paper's silo: a planar bin with a flat-wedge hopper, an inverted-cone insert (a
//! triangular prism in the slab), a plug under the outlet; fill, settle, discharge.
//!
//! Conventions: x across the silo (0 on the axis), z up with z = 0 at the orifice plane, y the
//! slab normal (planar mode keeps every particle at y = 0). The hopper angle is measured from
//! the horizontal; the insert height is that of its base above the orifice.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::{Config, SiloGeometry};
use crate::error::{CheckpointError, ConfigError, StepError};
use crate::materials::{MaterialTable, PairLaw};
use crate::math::{vec3, Real, Vector3};
use crate::particles::{flags, ParticleSet, ParticleSpec};
use crate::walls::{
    ConeFrustum, ConvexProfile, Cylinder, ProfileSweep, Rectangle, Wall, WallGeometry, WallSet,
};
use crate::world::{SolverSettings, World, WorldBuilder};

/// Half the y extent of the planar walls: far beyond the slab, so no sphere meets an edge.
const SLAB_HALF_EXTENT: Real = 1.0;

#[derive(Debug, Error)]
pub enum SiloError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

pub use crate::silo_geometry::{check_insert, InsertShape, SiloLayout};

/// Live insert state: what it is and where it is heading, moved at bounded rates.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct InsertKinematics {
    pub current: InsertShape,
    pub target: InsertShape,
    /// Enabled target; a disabled insert shrinks to nothing before it is switched off, and an
    /// enabled one grows from nothing, so particles are pushed and never overlapped.
    pub target_enabled: bool,
    pub max_translation_speed: Real,
    pub max_angle_rate_deg: Real,
}

/// Base radius of an insert that is "not there" yet: a sliver that touches nothing.
const VANISHED_RADIUS: Real = 1e-4;

impl InsertKinematics {
    pub fn moving(&self) -> bool {
        let (c, t) = (&self.current, &self.target_shape());
        (c.vertex_angle_deg - t.vertex_angle_deg).abs() > 1e-9
            || (c.height_above_orifice - t.height_above_orifice).abs() > 1e-12
            || (c.base_radius - t.base_radius).abs() > 1e-12
    }

    fn target_shape(&self) -> InsertShape {
        let mut target = self.target;
        if !self.target_enabled {
            target.base_radius = VANISHED_RADIUS;
        }
        target
    }

    /// Advances the current shape towards the target by one step; returns the new shape.
    fn advance(&mut self, dt: Real) -> InsertShape {
        let target = self.target_shape();
        let toward =
            |now: Real, goal: Real, rate: Real| now + (goal - now).clamp(-rate * dt, rate * dt);
        let mut next = self.current;
        next.vertex_angle_deg = toward(
            next.vertex_angle_deg,
            target.vertex_angle_deg,
            self.max_angle_rate_deg,
        );
        next.height_above_orifice = toward(
            next.height_above_orifice,
            target.height_above_orifice,
            self.max_translation_speed,
        );
        next.base_radius = toward(
            next.base_radius,
            target.base_radius,
            self.max_translation_speed,
        );
        next
    }
}

/// Discharged particles so far.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DischargeCount {
    pub particles: u64,
    pub mass: Real,
    /// (discharge time, cumulative particles, cumulative mass) at each discharge event.
    pub history: Vec<(Real, u64, Real)>,
}

/// Interval at which the settling criterion is sampled (simulated s).
const SETTLE_CHECK_S: Real = 0.01;

/// How the fill was settled (`summary.json` `fill_settling`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FillSettling {
    /// The stopping rule with its numbers.
    pub criterion: String,
    /// The rule was met (false: stopped at `fill.max_settle_time_s`, or interrupted).
    pub settled: bool,
    /// Simulated settling time, s.
    pub settle_time_s: Real,
    /// Mass-specific background damping γ while settling, 1/s (F = −γ m v); off from the end
    /// of settling, before the plug is removed.
    pub damping_per_s: Real,
    /// Mean fill height (surface) and total bin-wall normal force over the last window.
    pub fill_height_m: Real,
    pub bin_wall_force_n: Real,
    /// Their relative changes from the window before.
    pub fill_height_change: Real,
    pub bin_wall_force_change: Real,
    /// At the end, J.
    pub mean_kinetic_energy_j: Real,
}

/// The settling rule of `fill` in words.
fn settle_criterion(fill: &crate::config::FillConfig) -> String {
    format!(
        "means over consecutive {} s windows of the fill height changed by at most {} and of the bin-wall normal force by at most {}, mean kinetic energy per particle below {} J; judged from {} s, at most {} s",
        fill.settle_window_s,
        fill.settle_height_tolerance,
        fill.settle_wall_force_tolerance,
        fill.settle_kinetic_energy_j,
        fill.min_settle_time_s.min(fill.max_settle_time_s),
        fill.max_settle_time_s
    )
}

/// Mean of the last `window` samples.
fn window_mean(samples: &[Real], window: usize) -> Real {
    let last = &samples[samples.len().saturating_sub(window)..];
    last.iter().sum::<Real>() / last.len().max(1) as Real
}

/// |a − b| / max(|a|, |b|) of the means a, b of the last two windows of `window` samples (0
/// when both are 0), or `None` before there are two windows.
fn relative_change(samples: &[Real], window: usize) -> Option<Real> {
    let n = samples.len();
    if n < 2 * window {
        return None;
    }
    let last = window_mean(samples, window);
    let before = window_mean(&samples[..n - window], window);
    let scale = last.abs().max(before.abs());
    Some(if scale > 0.0 {
        (last - before).abs() / scale
    } else {
        0.0
    })
}

/// The silo scenario: a world plus the silo's walls, insert and discharge bookkeeping.
#[derive(Debug, Serialize, Deserialize)]
pub struct Silo {
    pub config: Config,
    pub layout: SiloLayout,
    pub world: World,
    pub left_hopper: u16,
    pub right_hopper: u16,
    pub left_bin: u16,
    pub right_bin: u16,
    pub plug: u16,
    pub insert: Option<u16>,
    pub insert_kinematics: InsertKinematics,
    pub discharge: DischargeCount,
    /// Simulation time at which the plug was removed.
    pub discharge_start: Option<Real>,
    pub initial_mass: Real,
    pub initial_count: u64,
    /// Height of the settled fill's surface.
    pub fill_top: Real,
    /// How the fill was settled.
    pub settling: FillSettling,
    /// Recirculated particles waiting for a free spot above the fill.
    pending_reinsertion: Vec<usize>,
    rng_state: u64,
}

/// SplitMix64: small, seedable, reproducible across platforms.
fn next_random(state: &mut u64) -> Real {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as Real / (1u64 << 53) as Real
}

/// A planar wall segment from `a` to `b` in (x, z), active face on the right of a→b (x to the
/// right, z up); segment 0 at `a`.
fn planar_wall(name: &str, a: (Real, Real), b: (Real, Real), segments: u16, material: u16) -> Wall {
    let along = vec3(b.0 - a.0, 0.0, b.1 - a.1);
    let length = along.norm();
    // Right of a→b: n = (dz, −dx); v = n × u makes u × v = n.
    let u = along / length;
    let normal = vec3(u.z, 0.0, -u.x);
    let v = normal.cross(&u);
    let origin = vec3(a.0, 0.0, a.1) - v * SLAB_HALF_EXTENT;
    Wall::new(
        name,
        WallGeometry::Rectangle(Rectangle::new(
            origin,
            u,
            length,
            v,
            2.0 * SLAB_HALF_EXTENT,
            segments,
        )),
        material,
    )
}

/// Solver settings and materials from the configuration.
pub fn solver_setup(config: &Config) -> Result<(SolverSettings, MaterialTable), ConfigError> {
    let pp = PairLaw::from_config(
        config.contact.model,
        &config.contact.particle_particle,
        "contact.particle_particle",
    )?;
    let pw = PairLaw::from_config(
        config.contact.model,
        &config.contact.particle_wall,
        "contact.particle_wall",
    )?;
    let settings = SolverSettings {
        time_step: config.time_step_s,
        gravity: vec3(0.0, 0.0, -config.gravity_m_per_s2),
        planar: config.silo.geometry == SiloGeometry::Planar,
        skin: config.solver.skin_fraction * config.min_diameter_m(),
        max_overlap_fraction: config.solver.max_overlap_fraction,
        impact_speed: config.contact.hertz_reference_speed_m_per_s,
        // `simulate --out DIR` puts it there instead.
        failure_checkpoint_dir: Some(std::env::temp_dir().join("silo-dem")),
    };
    Ok((settings, MaterialTable::single(pp, pw)))
}

/// The walls a silo needs to find again (both sides name the same wall in the cylinder).
struct SiloWallIds {
    left_hopper: u16,
    right_hopper: u16,
    left_bin: u16,
    right_bin: u16,
    plug: u16,
    insert: Option<u16>,
}

impl Silo {
    /// Builds the silo with its particles on a loose lattice, not yet settled.
    pub fn build_unsettled(config: &Config) -> Result<Self, SiloError> {
        config.validate()?;
        let layout = SiloLayout::new(config);
        let segments = config.pressure.segments as u16;
        let bin_segments = config.pressure.bin_segments as u16;
        let (o, w, h, top) = (
            0.5 * layout.outlet_width,
            0.5 * layout.width,
            layout.hopper_height,
            layout.height,
        );
        if config.silo.geometry == SiloGeometry::Cylindrical {
            return Self::build_unsettled_cylindrical(config, layout);
        }
        let mut walls = WallSet::new();
        // Active faces point into the silo; hopper segment 0 (s1) at the outlet.
        let left_hopper = walls.add(planar_wall("left_hopper", (-o, 0.0), (-w, h), segments, 0));
        let right_hopper = walls.add(planar_wall("right_hopper", (w, h), (o, 0.0), segments, 0));
        let left_bin = walls.add(planar_wall("left_bin", (-w, h), (-w, top), bin_segments, 0));
        let right_bin = walls.add(planar_wall("right_bin", (w, top), (w, h), bin_segments, 0));
        let plug = walls.add(planar_wall("plug", (o, 0.0), (-o, 0.0), 1, 0));
        // right_hopper and right_bin run downwards (to keep the face inwards): their segment
        // order is flipped when reported (`segment_normal_forces`), so s1 is always the lowest.
        let shape = InsertShape::from_config(config);
        let insert = config.insert.enabled.then(|| {
            walls.add(Wall::new(
                "insert",
                WallGeometry::Profile(ConvexProfile::new(
                    Vector3::zeros(),
                    ProfileSweep::Extruded,
                    shape.vertices(),
                    layout.slab_depth,
                )),
                0,
            ))
        });

        let particles = Self::lattice_fill(config, &layout, insert.map(|_| shape))?;
        let ids = SiloWallIds {
            left_hopper,
            right_hopper,
            left_bin,
            right_bin,
            plug,
            insert,
        };
        Self::assemble(config, layout, walls, ids, particles)
    }

    /// The cylindrical silo: a cylinder bin (rings from the junction up), a cone-frustum hopper
    /// (rings × sectors from the outlet up), a true cone insert (the meridian triangle revolved
    /// about the axis) and a square plug under the circular outlet. Both "left" and "right"
    /// hopper (bin) indices name the one hopper (bin) wall.
    fn build_unsettled_cylindrical(config: &Config, layout: SiloLayout) -> Result<Self, SiloError> {
        let (o, w, h, top) = (
            0.5 * layout.outlet_width,
            0.5 * layout.width,
            layout.hopper_height,
            layout.height,
        );
        let mut walls = WallSet::new();
        let hopper = walls.add(Wall::new(
            "hopper",
            WallGeometry::Cone(ConeFrustum {
                base_centre: Vector3::zeros(),
                axis: Vector3::z(),
                bottom_radius: o,
                top_radius: w,
                height: h,
                rings: config.pressure.segments as u16,
                sectors: config.pressure.sectors.max(1) as u16,
            }),
            0,
        ));
        let bin = walls.add(Wall::new(
            "bin",
            WallGeometry::Cylinder(Cylinder {
                base_centre: vec3(0.0, 0.0, h),
                axis: Vector3::z(),
                radius: w,
                height: top - h,
                rings: config.pressure.bin_segments as u16,
                sectors: 1,
            }),
            0,
        ));
        // A square that covers the circular outlet with a margin (the margin lies under the
        // hopper wall, where no sphere can reach).
        let side = layout.outlet_width + 2.0 * config.max_diameter_m();
        let plug = walls.add(Wall::new(
            "plug",
            WallGeometry::Rectangle(Rectangle::new(
                vec3(-0.5 * side, -0.5 * side, 0.0),
                Vector3::x(),
                side,
                Vector3::y(),
                side,
                1,
            )),
            0,
        ));
        let shape = InsertShape::from_config(config);
        // The symmetric (x, z) triangle revolved about z is the cone: for ρ ≥ 0 its closest
        // point always lies on the ρ ≥ 0 half, and the live kinematics move the same vertices.
        let insert = config.insert.enabled.then(|| {
            walls.add(Wall::new(
                "insert",
                WallGeometry::Profile(ConvexProfile::new(
                    Vector3::zeros(),
                    ProfileSweep::Revolved,
                    shape.vertices(),
                    0.0,
                )),
                0,
            ))
        });
        let particles = Self::lattice_fill_3d(config, &layout, insert.map(|_| shape))?;
        let ids = SiloWallIds {
            left_hopper: hopper,
            right_hopper: hopper,
            left_bin: bin,
            right_bin: bin,
            plug,
            insert,
        };
        Self::assemble(config, layout, walls, ids, particles)
    }

    /// The world from walls and particles (checked by the builder), and the silo around it.
    fn assemble(
        config: &Config,
        layout: SiloLayout,
        walls: WallSet,
        ids: SiloWallIds,
        particles: ParticleSet,
    ) -> Result<Self, SiloError> {
        let shape = InsertShape::from_config(config);
        let (settings, materials) = solver_setup(config)?;
        let world = WorldBuilder::new(settings)
            .particles(particles)
            .walls(walls)
            .materials(materials)
            .threads(config.solver.threads as usize)
            .build()
            .map_err(ConfigError::from)?;
        let initial_mass = world.particles.active_mass();
        let initial_count = world.particles.active_count() as u64;
        Ok(Self {
            config: config.clone(),
            layout,
            world,
            left_hopper: ids.left_hopper,
            right_hopper: ids.right_hopper,
            left_bin: ids.left_bin,
            right_bin: ids.right_bin,
            plug: ids.plug,
            insert: ids.insert,
            insert_kinematics: InsertKinematics {
                current: shape,
                target: shape,
                target_enabled: config.insert.enabled,
                max_translation_speed: config.insert.max_translation_speed_m_per_s,
                max_angle_rate_deg: config.insert.max_angle_rate_deg_per_s,
            },
            discharge: DischargeCount::default(),
            discharge_start: None,
            initial_mass,
            initial_count,
            fill_top: 0.0,
            settling: FillSettling::default(),
            pending_reinsertion: Vec::new(),
            rng_state: config.seed ^ 0x5EED,
        })
    }

    /// Face-centred cubic lattice (square layers of spacing s, every other layer shifted by
    /// (s/2, s/2), layers s/√2 apart: nearest neighbours exactly s apart) with random jitter,
    /// bottom up, centred on the axis, over the free volume of the cylindrical silo. Sizes
    /// are shuffled as in the planar fill. s leaves room for the largest diameter plus the
    /// jitter, so the fill never overlaps.
    fn lattice_fill_3d(
        config: &Config,
        layout: &SiloLayout,
        insert: Option<InsertShape>,
    ) -> Result<ParticleSet, SiloError> {
        let count = config.particles.count as usize;
        let diameters: Vec<Real> = config.scaled_diameters_m();
        let largest = diameters.iter().cloned().fold(0.0, Real::max);
        let jitter = 0.02 * largest;
        // Each site moves by up to √3·jitter (x, y and z independently).
        let spacing = largest * 1.01 + 2.0 * 3f64.sqrt() * jitter;
        let layer_height = spacing / std::f64::consts::SQRT_2;
        let room = 0.5 * largest + 3f64.sqrt() * jitter;
        let mut rng = config.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xF111;
        let insert_profile = insert.map(|s| {
            ConvexProfile::new(Vector3::zeros(), ProfileSweep::Revolved, s.vertices(), 0.0)
        });
        let half = 0.5 * layout.width;
        let mut sites = Vec::with_capacity(count);
        let mut layer = 0usize;
        while sites.len() < count {
            let z = room + layer as Real * layer_height;
            if z + room > layout.height {
                return Err(ConfigError::Infeasible {
                    key: "particles.count".into(),
                    reason: format!(
                        "{count} particles do not fit below the silo top ({} m): only {} placed",
                        layout.height,
                        sites.len()
                    ),
                }
                .into());
            }
            let offset = if layer.is_multiple_of(2) {
                0.0
            } else {
                0.5 * spacing
            };
            let columns = (half / spacing).ceil() as i64 + 1;
            // Sites of this layer, nearest the axis first, so that a partial top layer stays
            // centred.
            let mut ring: Vec<(Real, Real, [u32; 3])> = Vec::new();
            for iy in -columns..=columns {
                for ix in -columns..=columns {
                    let (x, y) = (ix as Real * spacing + offset, iy as Real * spacing + offset);
                    let rho = (x * x + y * y).sqrt();
                    if rho > half {
                        continue;
                    }
                    let clear = layout.side_clearance(rho, z) > room
                        && insert_profile.as_ref().is_none_or(|p| {
                            p.closest_point(&vec3(x, y, z), 1.0)
                                .is_none_or(|hit| hit.distance > room)
                        });
                    if clear {
                        let cell = [(ix + columns) as u32, (iy + columns) as u32, layer as u32];
                        ring.push((x, y, cell));
                    }
                }
            }
            ring.sort_by(|a, b| {
                (a.0 * a.0 + a.1 * a.1)
                    .total_cmp(&(b.0 * b.0 + b.1 * b.1))
                    .then(a.1.atan2(a.0).total_cmp(&b.1.atan2(b.0)))
            });
            for (x, y, cell) in ring {
                if sites.len() == count {
                    break;
                }
                sites.push((x, y, z, cell));
            }
            layer += 1;
        }
        // Numbered along a Z-order (Morton) curve of the lattice: neighbours get nearby
        // numbers, so most pairs fall in one force block and the particle data they touch sits
        // together in memory (layer by layer, a layer's ~2,000 sites apart, they would not).
        sites.sort_by_key(|site| morton_key(site.3));
        let mut particles = ParticleSet::new();
        for (k, (x, y, z, _)) in sites.into_iter().enumerate() {
            let mut jit = || (next_random(&mut rng) - 0.5) * 2.0 * jitter;
            let (dx, dy, dz) = (jit(), jit(), jit());
            let velocity = vec3(
                next_random(&mut rng) - 0.5,
                next_random(&mut rng) - 0.5,
                next_random(&mut rng) - 0.5,
            ) * 0.05;
            particles.add(ParticleSpec {
                position: vec3(x + dx, y + dy, z + dz),
                velocity,
                radius: 0.5 * diameters[k % diameters.len()],
                density: config.particles.density_kg_m3,
                material: 0,
                layer: 0,
            });
        }
        Self::shuffle_sizes(&mut particles, &mut rng);
        Ok(particles)
    }

    /// Swaps radii (and masses, inertias) at random: sizes mix spatially, every site keeps
    /// room for the largest diameter.
    fn shuffle_sizes(particles: &mut ParticleSet, rng: &mut u64) {
        for i in (1..particles.len()).rev() {
            let j = (next_random(rng) * (i + 1) as Real) as usize;
            particles.radius.swap(i, j);
            particles.mass.swap(i, j);
            particles.inverse_mass.swap(i, j);
            particles.moment_of_inertia.swap(i, j);
            particles.inverse_inertia.swap(i, j);
        }
    }

    /// Triangular lattice with random jitter over the free area, bottom up; sizes drawn
    /// 50/50 by number (shuffled), so the bed is mixed.
    fn lattice_fill(
        config: &Config,
        layout: &SiloLayout,
        insert: Option<InsertShape>,
    ) -> Result<ParticleSet, SiloError> {
        let count = config.particles.count as usize;
        let diameters: Vec<Real> = config.scaled_diameters_m();
        let largest = diameters.iter().cloned().fold(0.0, Real::max);
        let jitter = 0.02 * largest;
        // Each site moves by up to √2·jitter (x and z independently): keep that much room.
        let spacing = largest * 1.01 + 2.0 * std::f64::consts::SQRT_2 * jitter;
        let row_height = spacing * 3f64.sqrt() / 2.0;
        let mut rng = config.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xF111;
        let insert_profile = insert.map(|s| {
            ConvexProfile::new(Vector3::zeros(), ProfileSweep::Extruded, s.vertices(), 1.0)
        });
        let mut sites = Vec::with_capacity(count);
        let mut row = 0usize;
        while sites.len() < count {
            let z = 0.5 * largest + jitter + row as Real * row_height;
            if z + 0.5 * largest > layout.height {
                return Err(ConfigError::Infeasible {
                    key: "particles.count".into(),
                    reason: format!(
                        "{count} particles do not fit below the silo top ({} m): only {} placed",
                        layout.height,
                        sites.len()
                    ),
                }
                .into());
            }
            // One global lattice (columns fixed across rows) keeps every site `spacing` apart.
            let half = 0.5 * layout.width;
            let offset = if row.is_multiple_of(2) {
                0.0
            } else {
                0.5 * spacing
            };
            let mut x = -((half / spacing).floor() * spacing) + offset;
            while x <= half && sites.len() < count {
                let clear = layout.side_clearance(x, z) > 0.5 * largest + jitter
                    && insert_profile.as_ref().is_none_or(|p| {
                        p.closest_point(&vec3(x, 0.0, z), 1.0)
                            .is_none_or(|hit| hit.distance > 0.5 * largest + jitter)
                    });
                if clear {
                    sites.push((x, z));
                }
                x += spacing;
            }
            row += 1;
        }
        let mut particles = ParticleSet::new();
        for (k, (x, z)) in sites.into_iter().enumerate() {
            let diameter = diameters[k % diameters.len()];
            let _ = next_random(&mut rng);
            let dx = (next_random(&mut rng) - 0.5) * 2.0 * jitter;
            let dz = (next_random(&mut rng) - 0.5) * 2.0 * jitter;
            particles.add(ParticleSpec {
                position: vec3(x + dx, 0.0, z + dz),
                velocity: vec3(
                    next_random(&mut rng) - 0.5,
                    0.0,
                    next_random(&mut rng) - 0.5,
                ) * 0.05,
                radius: 0.5 * diameter,
                density: config.particles.density_kg_m3,
                material: 0,
                layer: 0,
            });
        }
        // Shuffle the sizes so that the two diameters mix spatially (k % 2 alternates along rows,
        // which would order them); swapping radii keeps every site non-overlapping because each
        // site has room for the largest diameter.
        for i in (1..particles.len()).rev() {
            let j = (next_random(&mut rng) * (i + 1) as Real) as usize;
            let (ri, rj) = (particles.radius[i], particles.radius[j]);
            let (mi, mj) = (particles.mass[i], particles.mass[j]);
            let (ii, ij) = (
                particles.moment_of_inertia[i],
                particles.moment_of_inertia[j],
            );
            particles.radius[i] = rj;
            particles.radius[j] = ri;
            particles.mass[i] = mj;
            particles.mass[j] = mi;
            particles.inverse_mass[i] = 1.0 / mj;
            particles.inverse_mass[j] = 1.0 / mi;
            particles.moment_of_inertia[i] = ij;
            particles.moment_of_inertia[j] = ii;
            particles.inverse_inertia[i] = 1.0 / ij;
            particles.inverse_inertia[j] = 1.0 / ii;
        }
        Ok(particles)
    }

    /// Key of the configuration that shapes the fill: same key, same settled state.
    pub fn fill_key(config: &Config) -> String {
        let shaping = serde_json::json!({
            "silo": config.silo, "insert": {
                "enabled": config.insert.enabled, "vertex_angle_deg": config.insert.vertex_angle_deg,
                "base_radius_m": config.insert.base_radius_m, "height_above_orifice_m": config.insert.height_above_orifice_m,
                "apex": config.insert.apex },
            "particles": config.particles, "contact": config.contact, "time_step_s": config.time_step_s,
            "gravity": config.gravity_m_per_s2, "solver": { "skin": config.solver.skin_fraction },
            "fill": { "ke": config.fill.settle_kinetic_energy_j, "min": config.fill.min_settle_time_s,
                "max": config.fill.max_settle_time_s, "window": config.fill.settle_window_s,
                "height": config.fill.settle_height_tolerance, "force": config.fill.settle_wall_force_tolerance,
                "damping": config.fill.settle_damping_per_s, "layers": config.fill.colour_layers },
            // 8: settled until the bed stops compacting (issue #20), the settling record kept.
            "pressure": config.pressure, "seed": config.seed, "version": 8,
        });
        // FNV-1a 64 over the canonical JSON text.
        let text = shaping.to_string();
        let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
        format!("{hash:016x}")
    }

    /// Builds and settles the silo, or loads the settled fill from the cache.
    /// `progress` is called with (simulated settle time, mean kinetic energy per particle).
    pub fn filled(
        config: &Config,
        mut progress: impl FnMut(Real, Real),
    ) -> Result<Self, SiloError> {
        if let Some(fill) = config.fill_config() {
            let mut silo = Self::filled(&fill, progress)?;
            silo.adopt_contacts(config)?;
            return Ok(silo);
        }
        let cache = (!config.fill.cache_dir.is_empty()).then(|| {
            std::path::Path::new(&config.fill.cache_dir)
                .join(format!("fill-{}.ckpt", Self::fill_key(config)))
        });
        if let Some(path) = cache.as_ref().filter(|p| p.exists()) {
            match Self::load(path, config) {
                Ok(silo) => {
                    log::info!("reusing the settled fill {}", path.display());
                    return Ok(silo);
                }
                Err(e) => log::warn!("ignoring the cached fill {}: {e}", path.display()),
            }
        }
        let mut silo = Self::build_unsettled(config)?;
        silo.settle(&mut progress)?;
        if crate::interrupt::requested() {
            // Half a fill under the key of a settled one would be reused as settled.
            log::warn!("fill interrupted: not cached");
        } else if let Some(path) = cache {
            if let Err(e) = silo.save(&path) {
                log::warn!("could not cache the settled fill: {e}");
            }
        }
        Ok(silo)
    }

    /// Takes over the contact laws and time step of `config` (a softened preset, after a fill
    /// made with the paper's), with the solver's time-step check.
    fn adopt_contacts(&mut self, config: &Config) -> Result<(), SiloError> {
        let (settings, materials) = solver_setup(config)?;
        crate::integrator::check_time_step(
            settings.time_step,
            &self.world.particles,
            &materials,
            settings.impact_speed,
        )
        .map_err(ConfigError::from)?;
        self.world.materials = materials;
        self.world.settings.time_step = settings.time_step;
        self.config = config.clone();
        Ok(())
    }

    /// Runs with the plug in until the bed has stopped compacting: the means of the fill
    /// height and of the bin walls' normal force over the last `fill.settle_window_s` differ
    /// from those over the window before by less than their tolerances, and the mean kinetic
    /// energy per particle is below `fill.settle_kinetic_energy_j`; judged from
    /// `fill.min_settle_time_s`, given up at `fill.max_settle_time_s`, or stopped when asked
    /// ([`crate::interrupt`], checked before every step). `fill.settle_damping_per_s` damps
    /// every particle meanwhile and is off when this returns. The result is in
    /// [`Silo::settling`].
    pub fn settle(&mut self, progress: &mut impl FnMut(Real, Real)) -> Result<(), SiloError> {
        let fill = self.config.fill.clone();
        let dt = self.world.settings.time_step;
        let check_every = (SETTLE_CHECK_S / dt).max(1.0) as u64;
        let window = ((fill.settle_window_s / (check_every as Real * dt)).round() as usize).max(1);
        let min_time = fill.min_settle_time_s.min(fill.max_settle_time_s);
        // The drag −γ m v integrated exactly over a step: v ← v e^(−γ Δt), after the step.
        let damping = (-fill.settle_damping_per_s * dt).exp();
        let started = self.world.time;
        // What the bin walls saw before settling is not part of the first window.
        self.take_bin_wall_force();
        let (mut heights, mut forces) = (Vec::new(), Vec::new());
        let mut record = FillSettling {
            criterion: if fill.max_settle_time_s < 2.0 * fill.settle_window_s {
                format!(
                    "a fixed {} s (shorter than two windows)",
                    fill.max_settle_time_s
                )
            } else {
                settle_criterion(&fill)
            },
            damping_per_s: fill.settle_damping_per_s,
            ..FillSettling::default()
        };
        loop {
            self.world.in_pool(|world| {
                (0..check_every)
                    .take_while(|_| !crate::interrupt::requested())
                    .try_for_each(|_| {
                        world.step()?;
                        if damping < 1.0 {
                            world
                                .particles
                                .velocity
                                .iter_mut()
                                .for_each(|v| *v *= damping);
                        }
                        Ok::<(), StepError>(())
                    })
            })?;
            let n = self.world.particles.active_count().max(1) as Real;
            let mean = self.world.particles.kinetic_energy() / n;
            let elapsed = self.world.time - started;
            heights.push(self.surface_height());
            forces.push(self.take_bin_wall_force());
            record.settle_time_s = elapsed;
            record.mean_kinetic_energy_j = mean;
            record.fill_height_m = window_mean(&heights, window);
            record.bin_wall_force_n = window_mean(&forces, window);
            let changes = relative_change(&heights, window).zip(relative_change(&forces, window));
            if let Some((dh, df)) = changes {
                record.fill_height_change = dh;
                record.bin_wall_force_change = df;
            }
            log::debug!(
                "settling {elapsed:.3} s: fill height {:.5} m, bin-wall force {:.4} N, window changes {:.2e} and {:.2e}, mean kinetic energy {mean:.3e} J",
                heights.last().copied().unwrap_or(0.0),
                forces.last().copied().unwrap_or(0.0),
                record.fill_height_change,
                record.bin_wall_force_change
            );
            if crate::interrupt::requested() {
                log::warn!("fill interrupted after {elapsed:.3} s of settling (mean kinetic energy {mean:.3e} J)");
                break;
            }
            progress(elapsed, mean);
            record.settled = elapsed >= min_time
                && mean < fill.settle_kinetic_energy_j
                && changes.is_some_and(|(dh, df)| {
                    dh <= fill.settle_height_tolerance && df <= fill.settle_wall_force_tolerance
                });
            if record.settled || elapsed >= fill.max_settle_time_s {
                // Shorter than two windows (the study's brief settle after an insert is put
                // in) is a fixed time: there was no rule to meet.
                if !record.settled && fill.max_settle_time_s >= 2.0 * fill.settle_window_s {
                    log::warn!(
                        "fill not settled after {elapsed:.2} s (fill height change {:.1e}, bin-wall force change {:.1e}, mean kinetic energy {mean:.3e} J; {}); going on",
                        record.fill_height_change, record.bin_wall_force_change, record.criterion
                    );
                }
                break;
            }
        }
        self.settling = record;
        self.tag_layers();
        self.world.time = 0.0;
        self.world.step_count = 0;
        Ok(())
    }

    /// Which spheres touch another one (a sphere in flight does not).
    fn resting(&self) -> Vec<bool> {
        let mut resting = vec![false; self.world.particles.len()];
        let contacts = &self.world.contacts;
        let p = &self.world.particles;
        for k in 0..contacts.pair_count() {
            let (i, j) = (contacts.first[k] as usize, contacts.second[k] as usize);
            let reach = p.radius[i] + p.radius[j];
            if (p.position[i] - p.position[j]).norm_squared() < reach * reach {
                resting[i] = true;
                resting[j] = true;
            }
        }
        resting
    }

    /// Mean height of the free surface: the top of the highest resting sphere in each column
    /// two largest diameters wide (across x), averaged over the columns that hold one. A
    /// bouncing sphere lifts one column at most, and only while it touches another.
    fn surface_height(&self) -> Real {
        let resting = self.resting();
        let p = &self.world.particles;
        let column = 2.0 * self.config.max_diameter_m();
        let half = 0.5 * self.layout.width;
        let columns = ((self.layout.width / column).ceil() as usize).max(1);
        let mut top = vec![0.0 as Real; columns];
        for i in (0..p.len()).filter(|&i| p.is_active(i) && resting[i]) {
            let k = ((p.position[i].x + half) / column).floor().max(0.0) as usize;
            let k = k.min(columns - 1);
            top[k] = top[k].max(p.position[i].z + p.radius[i]);
        }
        let filled: Vec<Real> = top.into_iter().filter(|&t| t > 0.0).collect();
        filled.iter().sum::<Real>() / filled.len().max(1) as Real
    }

    /// Total normal force on the bin walls (N), averaged since the last call.
    fn take_bin_wall_force(&mut self) -> Real {
        let mut take =
            |w: u16| -> Real { self.world.walls.get_mut(w).take_average().0.iter().sum() };
        let left = take(self.left_bin);
        // The cylinder's one bin wall is both sides.
        if self.right_bin == self.left_bin {
            left
        } else {
            left + take(self.right_bin)
        }
    }

    /// Alternating colour layers by height (paper Fig. 2a).
    fn tag_layers(&mut self) {
        // The surface is the top of the highest sphere that rests on another one: with the
        // paper's nearly elastic contacts (e ≈ 0.99) a few surface spheres may still bounce,
        // and one in flight must not lift the fill top.
        let resting = self.resting();
        let p = &self.world.particles;
        let top_of = |only_resting: bool| {
            (0..p.len())
                .filter(|&i| p.is_active(i) && (resting[i] || !only_resting))
                .map(|i| p.position[i].z + p.radius[i])
                .fold(0.0, Real::max)
        };
        let top = match top_of(true) {
            t if t > 0.0 => t,
            _ => top_of(false),
        };
        let p = &mut self.world.particles;
        self.fill_top = top;
        let layers = self.config.fill.colour_layers.max(1) as Real;
        for i in 0..p.len() {
            let fraction = (p.position[i].z / top).clamp(0.0, 0.999_999);
            p.layer[i] = (fraction * layers) as u8;
        }
    }

    /// Removes the plug: discharge starts now (t = 0 of the discharge).
    pub fn start_discharge(&mut self) {
        self.world.set_wall_enabled(self.plug, false);
        self.discharge_start = Some(self.world.time);
    }

    /// Simulation time since the plug was removed.
    pub fn discharge_time(&self) -> Real {
        self.discharge_start.map_or(0.0, |t0| self.world.time - t0)
    }

    /// One step: the insert's kinematics, the solver, then the discharge bookkeeping.
    pub fn step(&mut self) -> Result<(), SiloError> {
        self.drive_insert();
        self.world.step()?;
        self.collect_discharged();
        Ok(())
    }

    /// Sets the insert's vertex velocities so that the solver moves it one bounded step
    /// towards the target (the contact law then sees the surface velocity).
    fn drive_insert(&mut self) {
        let Some(index) = self.insert else { return };
        let dt = self.world.settings.time_step;
        let kin = &mut self.insert_kinematics;
        let wall = self.world.walls.get_mut(index);
        let WallGeometry::Profile(profile) = &mut wall.geometry else {
            return;
        };
        if !kin.moving() {
            profile
                .vertex_velocities
                .iter_mut()
                .for_each(|v| *v = [0.0; 2]);
            if !kin.target_enabled && wall.enabled {
                wall.enabled = false;
                self.world.contacts.valid = false;
            }
            return;
        }
        if kin.target_enabled && !wall.enabled {
            wall.enabled = true;
            self.world.contacts.valid = false;
        }
        let next = kin.advance(dt);
        for ((v, now), goal) in profile
            .vertex_velocities
            .iter_mut()
            .zip(&profile.vertices)
            .zip(next.vertices())
        {
            *v = [(goal[0] - now[0]) / dt, (goal[1] - now[1]) / dt];
        }
        kin.current = next;
    }

    /// A new insert target (validated by the caller's configuration check).
    pub fn set_insert_target(&mut self, shape: InsertShape, enabled: bool) {
        let kin = &mut self.insert_kinematics;
        if self.insert.is_none() {
            log::warn!("this silo was built without an insert; insert changes are ignored");
            return;
        }
        if enabled && !kin.target_enabled && !self.world.walls.get(self.insert.unwrap()).enabled {
            // Grow from nothing.
            kin.current.base_radius = VANISHED_RADIUS;
        }
        kin.target = shape;
        kin.target_enabled = enabled;
    }

    /// Removes (or queues for re-insertion at the top) the particles that fell below the
    /// removal depth.
    fn collect_discharged(&mut self) {
        let Some(t0) = self.discharge_start else {
            return;
        };
        let limit = -self.config.discharge.removal_depth_m;
        let n = self.world.particles.len();
        for i in 0..n {
            if self.world.particles.flags[i] & flags::ACTIVE == 0
                || self.world.particles.position[i].z > limit
            {
                continue;
            }
            let mass = self.world.particles.mass[i];
            self.discharge.particles += 1;
            self.discharge.mass += mass;
            self.discharge.history.push((
                self.world.time - t0,
                self.discharge.particles,
                self.discharge.mass,
            ));
            self.world.deactivate(i);
            if self.config.discharge.recirculate {
                self.pending_reinsertion.push(i);
            }
        }
        if !self.pending_reinsertion.is_empty() {
            self.reinsert_pending();
        }
    }

    /// Puts waiting particles back in a band above the settled fill where there is room, in
    /// queue order; once one finds no room the band is full for this step and the rest wait
    /// for the next (never into an overlap). Stopping there bounds a step's search to one
    /// failed particle: trying every waiting one, every step, made a crowded band cost
    /// waiting × 8 × N distance checks per step and the run crawl.
    fn reinsert_pending(&mut self) {
        let mut waiting = std::mem::take(&mut self.pending_reinsertion);
        let mut placed = 0;
        for &i in &waiting {
            let Some(position) = self.reinsertion_site(i) else {
                break;
            };
            self.world
                .reinsert(i, position, Vector3::new(0.0, 0.0, -0.1));
            placed += 1;
        }
        waiting.drain(..placed);
        self.pending_reinsertion = waiting;
    }

    /// Lowest and highest z of the insert while it is there.
    fn insert_extent(&self) -> Option<(Real, Real)> {
        let index = self.insert?;
        if !self.world.walls.get(index).enabled {
            return None;
        }
        let z = self
            .insert_kinematics
            .current
            .vertices()
            .into_iter()
            .map(|v| v[1]);
        Some(z.fold((Real::INFINITY, Real::NEG_INFINITY), |(lo, hi), z| {
            (lo.min(z), hi.max(z))
        }))
    }

    /// A spot in the band above the settled fill where particle `i` is clear, by a tenth of its
    /// radius, of every active particle and every enabled wall; `None` after 8 tries. An insert
    /// raised into the band (it rises through it on its way up, or parks there above the bed)
    /// would fill much of it: the band then starts one diameter above the insert's top instead,
    /// and the spheres fall onto the insert and slide off into the bed.
    fn reinsertion_site(&mut self, i: usize) -> Option<Vector3> {
        let p = &self.world.particles;
        let radius = p.radius[i];
        let diameter = self.config.max_diameter_m();
        let mut low = self.fill_top + diameter;
        if let Some((bottom, top)) = self.insert_extent() {
            if top > low - diameter && bottom < low + 5.0 * diameter {
                low = top + diameter;
            }
        }
        let low = low.min(self.layout.height - 2.0 * diameter);
        let high = (low + 4.0 * diameter).min(self.layout.height - radius);
        let half = 0.5 * self.layout.width - 1.5 * radius;
        let clearance = radius + 0.1 * radius;
        let free = |candidate: &Vector3| {
            (0..p.len()).all(|j| {
                !p.is_active(j) || (p.position[j] - candidate).norm() > p.radius[j] + clearance
            }) && clear_of_walls(
                &self.world.walls,
                self.insert,
                candidate,
                clearance,
                self.layout.width,
            )
        };
        let cylindrical = self.config.silo.geometry == SiloGeometry::Cylindrical;
        for _ in 0..8 {
            let candidate = if cylindrical {
                // Uniform over the disk of radius `half`.
                let rho = half * next_random(&mut self.rng_state).sqrt();
                let phi = std::f64::consts::TAU * next_random(&mut self.rng_state);
                let z = low + next_random(&mut self.rng_state) * (high - low);
                vec3(rho * phi.cos(), rho * phi.sin(), z)
            } else {
                let x = (next_random(&mut self.rng_state) * 2.0 - 1.0) * half;
                let z = low + next_random(&mut self.rng_state) * (high - low);
                vec3(x, 0.0, z)
            };
            if free(&candidate) {
                return Some(candidate);
            }
        }
        None
    }

    /// Particles waiting to be recirculated.
    pub fn pending_reinsertions(&self) -> usize {
        self.pending_reinsertion.len()
    }

    /// Mean normal force per segment of (left, right) walls since the last call, lowest segment
    /// first, and the steps averaged. Resets the walls' accumulators.
    pub fn take_segment_forces(&mut self, left: u16, right: u16) -> (Vec<Real>, Vec<Real>, u64) {
        let (left_force, _, steps) = self.world.walls.get_mut(left).take_average();
        let (mut right_force, _, _) = self.world.walls.get_mut(right).take_average();
        right_force.reverse();
        (left_force, right_force, steps)
    }

    /// Particles inside the silo (above the orifice plane).
    pub fn particles_in_silo(&self) -> u64 {
        let p = &self.world.particles;
        (0..p.len())
            .filter(|&i| p.is_active(i) && p.position[i].z > 0.0)
            .count() as u64
    }

    /// Particles below the orifice plane that have not reached the removal depth yet.
    pub fn particles_in_transit(&self) -> u64 {
        let p = &self.world.particles;
        (0..p.len())
            .filter(|&i| p.is_active(i) && p.position[i].z <= 0.0)
            .count() as u64
    }

    pub fn save(&self, path: &std::path::Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let bytes = bincode::serialize(self).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let partial = path.with_extension("partial");
        std::fs::write(&partial, bytes).map_err(io)?;
        std::fs::rename(&partial, path).map_err(io)
    }

    /// Loads a saved silo; the live settings of `config` (recirculation, threads, output) apply.
    pub fn load(path: &std::path::Path, config: &Config) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut silo: Silo = bincode::deserialize(&bytes).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        silo.world.set_threads(config.solver.threads as usize);
        // The fill key leaves out what does not shape the fill: take those from this run's
        // configuration, not from the run that cached the fill.
        silo.insert_kinematics.max_translation_speed = config.insert.max_translation_speed_m_per_s;
        silo.insert_kinematics.max_angle_rate_deg = config.insert.max_angle_rate_deg_per_s;
        silo.config = config.clone();
        Ok(silo)
    }
}

/// Z-order (Morton) key of a lattice cell: the bits of its three indices interleaved.
/// Whether a sphere centred at `centre` keeps `clearance` from every enabled wall. A raised
/// insert can sit in the reinsertion band (it rises through it on its way up, or hovers there
/// above the bed); a sphere dropped inside it would start behind its surface, where the contact
/// law has no valid answer (the run stopped on an excessive overlap), or, deeper than its
/// contact range, would not touch it at all. So the insert, a solid, is also asked from `reach`
/// away, which covers its whole interior.
fn clear_of_walls(
    walls: &WallSet,
    insert: Option<u16>,
    centre: &Vector3,
    clearance: Real,
    reach: Real,
) -> bool {
    walls.walls.iter().enumerate().all(|(w, wall)| {
        let range = if insert == Some(w as u16) {
            reach
        } else {
            clearance
        };
        !wall.enabled
            || wall
                .geometry
                .closest_point(centre, range)
                .is_none_or(|hit| hit.distance > clearance)
    })
}

fn morton_key(cell: [u32; 3]) -> u64 {
    // Spreads the low 21 bits of v to every third bit.
    fn spread(v: u32) -> u64 {
        let mut x = u64::from(v) & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    spread(cell[0]) | spread(cell[1]) << 1 | spread(cell[2]) << 2
}

#[cfg(test)]
mod tests {
    use super::{morton_key, relative_change};

    #[test]
    fn relative_change_compares_the_last_two_windows() {
        assert_eq!(relative_change(&[1.0, 1.0, 1.0], 2), None);
        // Windows [2, 2] and [1, 1, ...]: means 1 → 2, change 1/2.
        assert_eq!(relative_change(&[5.0, 1.0, 1.0, 2.0, 2.0], 2), Some(0.5));
        assert_eq!(relative_change(&[0.0, 0.0], 1), Some(0.0));
        let settled = [0.40, 0.41, 0.405, 0.4051, 0.4049, 0.4050];
        let change = relative_change(&settled, 2).unwrap();
        assert!((change - 0.0001 / 0.40505).abs() < 1e-12, "{change}");
    }

    #[test]
    fn morton_key_interleaves_the_three_indices() {
        assert_eq!(morton_key([1, 0, 0]), 1);
        assert_eq!(morton_key([0, 1, 0]), 2);
        assert_eq!(morton_key([0, 0, 1]), 4);
        assert_eq!(morton_key([3, 3, 3]), 63);
        assert_eq!(morton_key([0, 0, 2]), 32);
        // The largest index kept (21 bits) lands in the top bits.
        let top = (1u32 << 21) - 1;
        assert_eq!(morton_key([top, top, top]), (1u64 << 63) - 1);
        // An aligned 2×2×2 cube is one run of 8 consecutive keys.
        let mut cube: Vec<u64> = (0..8)
            .map(|k| morton_key([2 + (k & 1), 4 + ((k >> 1) & 1), 6 + ((k >> 2) & 1)]))
            .collect();
        cube.sort_unstable();
        assert!(cube.windows(2).all(|w| w[1] == w[0] + 1), "{cube:?}");
    }
}
