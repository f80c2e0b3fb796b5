//! The silo's walls (planar bin and wedge hopper, or cylinder and cone frustum; plug; insert)
//! and the world built around them.

use super::{
    solver_setup, DischargeCount, FillSettling, InsertKinematics, InsertShape, Silo, SiloError,
    SiloLayout,
};
use crate::config::{Config, SiloGeometry};
use crate::error::ConfigError;
use crate::math::{vec3, Real, Vector3};
use crate::particles::ParticleSet;
use crate::walls::{
    ConeFrustum, ConvexProfile, Cylinder, ProfileSweep, Rectangle, Wall, WallGeometry, WallSet,
};
use crate::world::WorldBuilder;

/// Half the y extent of the planar walls: far beyond the slab, so no sphere meets an edge.
const SLAB_HALF_EXTENT: Real = 1.0;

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

/// The insert's meridian triangle swept into a solid: extruded over `depth` (the slab) or
/// revolved about the axis (the cone; `depth` unused).
pub(super) fn insert_profile(
    shape: &InsertShape,
    sweep: ProfileSweep,
    depth: Real,
) -> ConvexProfile {
    ConvexProfile::new(Vector3::zeros(), sweep, shape.vertices(), depth)
}

/// The insert as a wall (material 0, as every silo wall).
fn insert_wall(shape: &InsertShape, sweep: ProfileSweep, depth: Real) -> Wall {
    Wall::new(
        "insert",
        WallGeometry::Profile(insert_profile(shape, sweep, depth)),
        0,
    )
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
            walls.add(insert_wall(
                &shape,
                ProfileSweep::Extruded,
                layout.slab_depth,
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
        let insert = config
            .insert
            .enabled
            .then(|| walls.add(insert_wall(&shape, ProfileSweep::Revolved, 0.0)));
        let particles = Self::lattice_fill(config, &layout, insert.map(|_| shape))?;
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
}
