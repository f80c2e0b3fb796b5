//! The insert's live kinematics: moved towards its target at bounded rates, grown from and
//! shrunk to nothing when it is switched on and off.

use serde::{Deserialize, Serialize};

use super::{InsertShape, Silo};
use crate::math::Real;
use crate::walls::WallGeometry;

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

impl Silo {
    /// Sets the insert's vertex velocities so that the solver moves it one bounded step
    /// towards the target (the contact law then sees the surface velocity).
    pub(crate) fn drive_insert(&mut self) {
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
}
