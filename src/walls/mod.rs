//! Walls answer one question — "distance and outward normal for this sphere" — and tally the
//! force they receive, per segment. Planes (finite rectangles), inner cylinders, cone frusta,
//! the insert (a convex profile extruded or revolved) and triangle meshes.

mod cone;
mod cylinder;
mod mesh;
mod profile;
mod rectangle;

pub use cone::ConeFrustum;
pub use cylinder::Cylinder;
pub use mesh::{MeshError, TriangleMesh};
pub use profile::{ConvexProfile, ProfileSweep};
pub use rectangle::Rectangle;

use serde::{Deserialize, Serialize};

use crate::math::{Real, Vector3};

/// Closest point of a wall to a sphere centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallPoint {
    /// Signed distance from the centre to the surface (negative: centre behind the surface).
    pub distance: Real,
    /// Unit normal from the surface towards the centre.
    pub normal: Vector3,
    /// The contact point on the surface.
    pub point: Vector3,
    /// Segment of the wall the point lies in.
    pub segment: u16,
}

/// The shape of a wall.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum WallGeometry {
    Rectangle(Rectangle),
    Cylinder(Cylinder),
    Cone(ConeFrustum),
    Profile(ConvexProfile),
    Mesh(TriangleMesh),
}

impl WallGeometry {
    /// Closest surface point to `centre` if it is within `range` of the surface.
    #[inline(always)]
    pub fn closest_point(&self, centre: &Vector3, range: Real) -> Option<WallPoint> {
        match self {
            WallGeometry::Rectangle(w) => w.closest_point(centre, range),
            WallGeometry::Cylinder(w) => w.closest_point(centre, range),
            WallGeometry::Cone(w) => w.closest_point(centre, range),
            WallGeometry::Profile(w) => w.closest_point(centre, range),
            WallGeometry::Mesh(w) => w.closest_point(centre, range),
        }
    }

    /// Number of force-tally segments.
    pub fn segment_count(&self) -> usize {
        match self {
            WallGeometry::Rectangle(w) => w.segments as usize,
            WallGeometry::Cylinder(w) => (w.rings * w.sectors) as usize,
            WallGeometry::Cone(w) => (w.rings * w.sectors) as usize,
            WallGeometry::Profile(w) => w.vertices.len(),
            WallGeometry::Mesh(_) => 1,
        }
    }

    /// Area of segment `s` for a slab of depth `depth` (planar walls) or as built (3D).
    pub fn segment_area(&self, segment: usize) -> Real {
        match self {
            WallGeometry::Rectangle(w) => w.u_length * w.v_length / w.segments as Real,
            WallGeometry::Cylinder(w) => w.segment_area(segment),
            WallGeometry::Cone(w) => w.segment_area(segment),
            WallGeometry::Profile(w) => w.face_area(segment),
            WallGeometry::Mesh(w) => w.area(),
        }
    }

    /// Velocity of the surface at `point`: rigid translation plus any deformation (the insert).
    #[inline(always)]
    pub fn surface_velocity(&self, point: &Vector3, segment: u16) -> Vector3 {
        match self {
            WallGeometry::Profile(w) => w.surface_velocity(point, segment),
            _ => Vector3::zeros(),
        }
    }

    /// Translates the wall by `displacement`.
    pub fn translate(&mut self, displacement: &Vector3) {
        match self {
            WallGeometry::Rectangle(w) => w.origin += displacement,
            WallGeometry::Cylinder(w) => w.base_centre += displacement,
            WallGeometry::Cone(w) => w.base_centre += displacement,
            WallGeometry::Profile(w) => w.origin += displacement,
            WallGeometry::Mesh(w) => w.translate(displacement),
        }
    }
}

/// One wall: shape, material, prescribed (kinematic) velocity and force tallies.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Wall {
    pub name: String,
    pub geometry: WallGeometry,
    pub material: u16,
    /// Rigid translation velocity (m/s); the wall moves by it every step.
    pub velocity: Vector3,
    /// A disabled wall has no contacts (the outlet plug after t = 0).
    pub enabled: bool,
    /// Normal force received per segment, summed over this step.
    pub segment_normal_force: Vec<Real>,
    /// Total force received per segment, this step.
    pub segment_force: Vec<Vector3>,
    /// Sums of `segment_normal_force` over the steps since the last `take_average`.
    pub accumulated_normal_force: Vec<Real>,
    pub accumulated_force: Vec<Vector3>,
    pub accumulated_steps: u64,
}

impl Wall {
    pub fn new(name: impl Into<String>, geometry: WallGeometry, material: u16) -> Self {
        let segments = geometry.segment_count();
        Self {
            name: name.into(),
            geometry,
            material,
            velocity: Vector3::zeros(),
            enabled: true,
            segment_normal_force: vec![0.0; segments],
            segment_force: vec![Vector3::zeros(); segments],
            accumulated_normal_force: vec![0.0; segments],
            accumulated_force: vec![Vector3::zeros(); segments],
            accumulated_steps: 0,
        }
    }

    /// Total force received this step.
    pub fn total_force(&self) -> Vector3 {
        self.segment_force.iter().sum()
    }

    /// Mean normal force per segment since the last call, and the number of steps averaged.
    pub fn take_average(&mut self) -> (Vec<Real>, Vector3, u64) {
        let steps = self.accumulated_steps.max(1) as Real;
        let normal = self
            .accumulated_normal_force
            .iter()
            .map(|f| f / steps)
            .collect();
        let force = self.accumulated_force.iter().sum::<Vector3>() / steps;
        let n = self.accumulated_steps;
        self.accumulated_normal_force
            .iter_mut()
            .for_each(|f| *f = 0.0);
        self.accumulated_force
            .iter_mut()
            .for_each(|f| *f = Vector3::zeros());
        self.accumulated_steps = 0;
        (normal, force, n)
    }

    /// Replaces the geometry (a reshaped insert) keeping the tallies when the segment count holds.
    pub fn set_geometry(&mut self, geometry: WallGeometry) {
        let segments = geometry.segment_count();
        self.geometry = geometry;
        if segments != self.segment_normal_force.len() {
            *self = Self {
                enabled: self.enabled,
                velocity: self.velocity,
                ..Self::new(
                    std::mem::take(&mut self.name),
                    self.geometry.clone(),
                    self.material,
                )
            };
        }
    }
}

/// All walls of a world, indexed by `u16`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct WallSet {
    pub walls: Vec<Wall>,
}

impl WallSet {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, wall: Wall) -> u16 {
        self.walls.push(wall);
        (self.walls.len() - 1) as u16
    }

    pub fn len(&self) -> usize {
        self.walls.len()
    }

    pub fn is_empty(&self) -> bool {
        self.walls.is_empty()
    }

    pub fn find(&self, name: &str) -> Option<u16> {
        self.walls
            .iter()
            .position(|w| w.name == name)
            .map(|i| i as u16)
    }

    pub fn get(&self, index: u16) -> &Wall {
        &self.walls[index as usize]
    }

    pub fn get_mut(&mut self, index: u16) -> &mut Wall {
        &mut self.walls[index as usize]
    }
}

/// Closest point on segment `a`–`b` of the plane to `p` (2D), and its parameter in [0, 1].
#[inline(always)]
pub(crate) fn closest_on_segment_2d(p: [Real; 2], a: [Real; 2], b: [Real; 2]) -> ([Real; 2], Real) {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let length_sq = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if length_sq > 0.0 {
        (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([a[0] + t * ab[0], a[1] + t * ab[1]], t)
}
