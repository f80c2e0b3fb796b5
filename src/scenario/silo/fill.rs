//! The initial fill: particles on a jittered lattice (triangular in the slab, face-centred
//! cubic in the cylinder), and the cache of settled fills.

use super::geometry::insert_profile;
use super::{next_random, solver_setup, InsertShape, Silo, SiloError, SiloLayout};
use crate::config::{Config, SiloGeometry};
use crate::error::ConfigError;
use crate::math::{vec3, Real, Vector3};
use crate::particles::{ParticleSet, ParticleSpec};
use crate::walls::{ConvexProfile, ProfileSweep};

/// What both lattice fills start from: the sizes, the jitter and the random stream.
struct LatticeStart {
    count: usize,
    diameters: Vec<Real>,
    largest: Real,
    jitter: Real,
    density: Real,
    rng: u64,
}

impl LatticeStart {
    fn new(config: &Config) -> Self {
        let diameters = config.scaled_diameters_m();
        let largest = diameters.iter().cloned().fold(0.0, Real::max);
        Self {
            count: config.particles.count as usize,
            jitter: 0.02 * largest,
            largest,
            diameters,
            density: config.particles.density_kg_m3,
            rng: config.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xF111,
        }
    }

    /// The refusal when the silo is full below its top after `placed` sites.
    fn does_not_fit(&self, layout: &SiloLayout, placed: usize) -> SiloError {
        ConfigError::Infeasible {
            key: "particles.count".into(),
            reason: format!(
                "{} particles do not fit below the silo top ({} m): only {placed} placed",
                self.count, layout.height
            ),
        }
        .into()
    }

    /// Site k's particle: the diameters in turn (shuffled afterwards).
    fn particle(&self, k: usize, position: Vector3, velocity: Vector3) -> ParticleSpec {
        ParticleSpec {
            position,
            velocity,
            radius: 0.5 * self.diameters[k % self.diameters.len()],
            density: self.density,
            material: 0,
            layer: 0,
        }
    }
}

impl Silo {
    /// The particles on a loose lattice over the free space of the silo (around the insert
    /// when there is one): triangular in the planar slab, face-centred cubic in the cylinder.
    pub(super) fn lattice_fill(
        config: &Config,
        layout: &SiloLayout,
        insert: Option<InsertShape>,
    ) -> Result<ParticleSet, SiloError> {
        let start = LatticeStart::new(config);
        match config.silo.geometry {
            SiloGeometry::Planar => {
                let insert = insert.map(|s| insert_profile(&s, ProfileSweep::Extruded, 1.0));
                Self::triangular_fill(start, layout, insert)
            }
            SiloGeometry::Cylindrical => {
                let insert = insert.map(|s| insert_profile(&s, ProfileSweep::Revolved, 0.0));
                Self::cubic_fill(start, layout, insert)
            }
        }
    }

    /// Face-centred cubic lattice (square layers of spacing s, every other layer shifted by
    /// (s/2, s/2), layers s/√2 apart: nearest neighbours exactly s apart) with random jitter,
    /// bottom up, centred on the axis, over the free volume of the cylindrical silo. Sizes
    /// are shuffled as in the planar fill. s leaves room for the largest diameter plus the
    /// jitter, so the fill never overlaps.
    fn cubic_fill(
        mut start: LatticeStart,
        layout: &SiloLayout,
        insert_profile: Option<ConvexProfile>,
    ) -> Result<ParticleSet, SiloError> {
        let (count, largest, jitter) = (start.count, start.largest, start.jitter);
        // Each site moves by up to √3·jitter (x, y and z independently).
        let spacing = largest * 1.01 + 2.0 * 3f64.sqrt() * jitter;
        let layer_height = spacing / std::f64::consts::SQRT_2;
        let room = 0.5 * largest + 3f64.sqrt() * jitter;
        let half = 0.5 * layout.width;
        let mut sites = Vec::with_capacity(count);
        let mut layer = 0usize;
        while sites.len() < count {
            let z = room + layer as Real * layer_height;
            if z + room > layout.height {
                return Err(start.does_not_fit(layout, sites.len()));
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
        let mut particles = ParticleSet::with_capacity(sites.len());
        for (k, (x, y, z, _)) in sites.into_iter().enumerate() {
            let rng = &mut start.rng;
            let mut jit = || (next_random(rng) - 0.5) * 2.0 * jitter;
            let (dx, dy, dz) = (jit(), jit(), jit());
            let velocity = vec3(
                next_random(rng) - 0.5,
                next_random(rng) - 0.5,
                next_random(rng) - 0.5,
            ) * 0.05;
            particles.add(start.particle(k, vec3(x + dx, y + dy, z + dz), velocity));
        }
        Self::shuffle_sizes(&mut particles, &mut start.rng);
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
    fn triangular_fill(
        mut start: LatticeStart,
        layout: &SiloLayout,
        insert_profile: Option<ConvexProfile>,
    ) -> Result<ParticleSet, SiloError> {
        let (count, largest, jitter) = (start.count, start.largest, start.jitter);
        // Each site moves by up to √2·jitter (x and z independently): keep that much room.
        let spacing = largest * 1.01 + 2.0 * std::f64::consts::SQRT_2 * jitter;
        let row_height = spacing * 3f64.sqrt() / 2.0;
        let mut sites = Vec::with_capacity(count);
        let mut row = 0usize;
        while sites.len() < count {
            let z = 0.5 * largest + jitter + row as Real * row_height;
            if z + 0.5 * largest > layout.height {
                return Err(start.does_not_fit(layout, sites.len()));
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
            let rng = &mut start.rng;
            let _ = next_random(rng);
            let dx = (next_random(rng) - 0.5) * 2.0 * jitter;
            let dz = (next_random(rng) - 0.5) * 2.0 * jitter;
            let velocity = vec3(next_random(rng) - 0.5, 0.0, next_random(rng) - 0.5) * 0.05;
            particles.add(start.particle(k, vec3(x + dx, 0.0, z + dz), velocity));
        }
        // Shuffled so that the two diameters mix spatially (k % 2 alternates along rows,
        // which would order them).
        Self::shuffle_sizes(&mut particles, &mut start.rng);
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
            // 9: wall candidates listed compactly (a cache of 8 does not read as this layout).
            "pressure": config.pressure, "seed": config.seed, "version": 9,
        });
        // FNV-1a 64 over the canonical JSON text.
        let text = shaping.to_string();
        let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
        format!("{hash:016x}")
    }

    /// Builds and settles the silo, or loads the settled fill from the cache.
    /// `progress` is called with (simulated settle time, the settling rule's state so far).
    pub fn filled(
        config: &Config,
        progress: impl FnMut(Real, &super::FillSettling),
    ) -> Result<Self, SiloError> {
        Self::filled_with_cache(config, progress, FillCache::READ_WRITE)
    }

    /// The file of this configuration's settled fill in `fill.cache_dir` (None: no cache).
    pub fn fill_cache_path(config: &Config) -> Option<std::path::PathBuf> {
        let config = config.fill_config().unwrap_or_else(|| config.clone());
        (!config.fill.cache_dir.is_empty()).then(|| {
            std::path::Path::new(&config.fill.cache_dir)
                .join(format!("fill-{}.ckpt", Self::fill_key(&config)))
        })
    }

    /// As [`Silo::filled`], reading and writing the cache only as `cache` allows (an MPI rank
    /// other than 0 never writes it).
    pub fn filled_with_cache(
        config: &Config,
        mut progress: impl FnMut(Real, &super::FillSettling),
        cache_use: FillCache,
    ) -> Result<Self, SiloError> {
        if let Some(fill) = config.fill_config() {
            let mut silo = Self::filled_with_cache(&fill, progress, cache_use)?;
            silo.adopt_contacts(config)?;
            return Ok(silo);
        }
        let cache = Self::fill_cache_path(config);
        let readable = cache.as_ref().filter(|p| cache_use.read && p.exists());
        if let Some(path) = readable {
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
        } else if let Some(path) = cache.filter(|_| cache_use.write) {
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
}

/// Z-order (Morton) key of a lattice cell: the bits of its three indices interleaved.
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

/// Whether a fill may load a settled fill from `fill.cache_dir` and save one there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FillCache {
    pub read: bool,
    pub write: bool,
}

impl FillCache {
    pub const READ_WRITE: FillCache = FillCache {
        read: true,
        write: true,
    };
}

#[cfg(test)]
mod tests {
    use super::morton_key;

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
