//! The silo's pure geometry: its outline in the x–z plane ([`SiloLayout`]), the insert's
//! shape ([`InsertShape`]) and the checks that a silo can be built and its insert leaves the
//! outlet open. Numbers in, numbers out: the configuration and the scenario both use it, and it
//! uses neither.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::math::Real;

/// Which way the insert's vertex points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Apex {
    Up,
    Down,
}

/// The silo's outline in the x–z plane (derived from the configuration by `SiloLayout::new`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SiloLayout {
    pub width: Real,
    pub height: Real,
    pub outlet_width: Real,
    pub hopper_angle_from_horizontal: Real,
    /// Height of the hopper–bin junction above the orifice.
    pub hopper_height: Real,
    pub slab_depth: Real,
}

impl SiloLayout {
    /// Length of one hopper wall, outlet edge to junction.
    pub fn hopper_wall_length(&self) -> Real {
        0.5 * (self.width - self.outlet_width) / self.hopper_angle_from_horizontal.cos()
    }

    /// Half-width of the silo at height z (hopper or bin).
    pub fn half_width_at(&self, z: Real) -> Real {
        if z >= self.hopper_height {
            0.5 * self.width
        } else {
            0.5 * self.outlet_width + z.max(0.0) / self.hopper_angle_from_horizontal.tan()
        }
    }

    /// Clearance of a point from the side walls (positive inside).
    pub fn side_clearance(&self, x: Real, z: Real) -> Real {
        let a = self.hopper_angle_from_horizontal;
        let bin = 0.5 * self.width - x.abs();
        // Distance to the hopper line through (outlet/2, 0) at angle a.
        let hopper = (x.abs() - 0.5 * self.outlet_width) * -a.sin() + z * a.cos();
        bin.min(hopper)
    }

    /// The outline as polylines (left wall, right wall) for drawings.
    pub fn outline(&self) -> [Vec<(Real, Real)>; 2] {
        let (w, o, h, top) = (
            0.5 * self.width,
            0.5 * self.outlet_width,
            self.hopper_height,
            self.height,
        );
        [
            vec![(-o, 0.0), (-w, h), (-w, top)],
            vec![(o, 0.0), (w, h), (w, top)],
        ]
    }
}

/// The insert's shape parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InsertShape {
    pub vertex_angle_deg: Real,
    pub base_radius: Real,
    pub height_above_orifice: Real,
    pub apex: Apex,
}

impl InsertShape {
    /// Height of the apex above (apex up) or below (apex down) the base.
    pub fn cone_height(&self) -> Real {
        self.base_radius / (0.5 * self.vertex_angle_deg.to_radians()).tan()
    }

    /// Counter-clockwise vertices in (x, z): base corners and apex.
    pub fn vertices(&self) -> Vec<[Real; 2]> {
        let (r, h, c) = (
            self.base_radius,
            self.height_above_orifice,
            self.cone_height(),
        );
        match self.apex {
            Apex::Up => vec![[-r, h], [r, h], [0.0, h + c]],
            Apex::Down => vec![[-r, h], [0.0, h - c], [r, h]],
        }
    }
}

/// The refusal of an infeasible `key`, and why.
fn infeasible(key: &str, reason: String) -> Result<(), ConfigError> {
    Err(ConfigError::Infeasible {
        key: key.into(),
        reason,
    })
}

/// Refuses `key` when `size` is not below the silo's own `bound`: "`refused` than the silo
/// (`bound` m)".
fn within_silo(key: &str, size: Real, bound: Real, refused: String) -> Result<(), ConfigError> {
    if size >= bound {
        return infeasible(key, format!("{refused} than the silo ({bound} m)"));
    }
    Ok(())
}

/// Refuses a silo that cannot be built and an insert (when there is one) that would touch a
/// wall, stick out of the silo or close the outlet; `diameter` is the largest particle's.
pub fn check_silo(
    layout: &SiloLayout,
    insert: Option<&InsertShape>,
    diameter: Real,
) -> Result<(), ConfigError> {
    // The cylindrical silo is checked in its meridian half-plane (ρ, z): the same outline
    // (width = bin diameter, outlet width = outlet diameter) and the same insert profile,
    // with the side clearance measured in ρ.
    within_silo(
        "silo.outlet_width_m",
        layout.outlet_width,
        layout.width,
        format!("outlet {} m must be narrower", layout.outlet_width),
    )?;
    within_silo(
        "silo.hopper_angle_deg",
        layout.hopper_height,
        layout.height,
        format!(
            "the hopper would be {:.3} m tall, taller",
            layout.hopper_height
        ),
    )?;
    if layout.outlet_width < 3.0 * diameter {
        return infeasible("silo.outlet_width_m", format!("outlet {} m is narrower than 3 particle diameters ({:.4} m): it would clog at once", layout.outlet_width, 3.0 * diameter));
    }
    if let Some(insert) = insert {
        check_insert(layout, insert, diameter)?;
    }
    Ok(())
}

/// The insert must stay inside, keep a passage of 3 diameters to every wall and the outlet
/// edges, and not reach below the orifice.
pub fn check_insert(
    layout: &SiloLayout,
    shape: &InsertShape,
    diameter: Real,
) -> Result<(), ConfigError> {
    let passage = 3.0 * diameter;
    let describe = |v: &[Real; 2]| format!("({:.4}, {:.4}) m", v[0], v[1]);
    let vertices = shape.vertices();
    for v in &vertices {
        if v[1] < 0.0 {
            return infeasible(
                "insert.height_above_orifice_m",
                format!(
                    "the insert would reach below the orifice (vertex at {})",
                    describe(v)
                ),
            );
        }
        if v[1] > layout.height {
            return infeasible(
                "insert.height_above_orifice_m",
                format!(
                    "the insert would stick out of the top of the silo (vertex at {})",
                    describe(v)
                ),
            );
        }
    }
    // The clearance depends on angle, radius and height together: name all three.
    let key = "insert.vertex_angle_deg/insert.base_radius_m/insert.height_above_orifice_m";
    for v in &vertices {
        let clearance = layout.side_clearance(v[0], v[1]);
        if clearance < diameter {
            return infeasible(key, format!(
                    "the insert would touch a wall: vertex {} is {:.4} m from it, less than one particle diameter ({diameter:.4} m)",
                    describe(v),
                    clearance
                ));
        }
        if clearance < passage {
            return infeasible(key, format!(
                    "the insert would close the outlet: the passage at vertex {} is {:.4} m, less than 3 particle diameters ({passage:.4} m)",
                    describe(v),
                    clearance
                ));
        }
        let to_edge = ((v[0].abs() - 0.5 * layout.outlet_width).powi(2) + v[1].powi(2)).sqrt();
        if to_edge < passage && v[0].abs() <= 0.5 * layout.outlet_width + passage {
            return infeasible(key, format!("the insert would close the outlet: vertex {} is {to_edge:.4} m from the outlet edge, less than 3 particle diameters", describe(v)));
        }
    }
    Ok(())
}
