//! Files a `simulate` run leaves behind: figures of the silo (flow pattern, velocity field, the
//! silo drawing, time series) and VTK particle files. Silo-specific, so kept out of [`crate::report`],
//! which is a plotting library that knows nothing of the scenario.

use std::io::Write;
use std::path::Path;

use crate::math::Real;
use crate::report::{FieldPlot, LineChart, ParticleScene, Rgb};
use crate::scenario::silo::{InsertShape, SiloLayout};

/// Particle positions at one instant, enough to draw the flow pattern.
#[derive(Clone, Debug, Default)]
pub struct ParticleFrame {
    pub time: Real,
    pub label: String,
    pub x: Vec<Real>,
    pub z: Vec<Real>,
    pub radius: Vec<Real>,
    pub layer: Vec<usize>,
    pub insert: Option<InsertShape>,
}

/// Two-colour layers, like the paper's flow-pattern figures.
pub fn flow_pattern_png(
    path: &Path,
    layout: &SiloLayout,
    frame: &ParticleFrame,
) -> std::io::Result<()> {
    let mut scene = ParticleScene::new(&frame.label);
    scene.particles(&frame.x, &frame.z, &frame.radius, &frame.layer);
    for wall in layout.outline() {
        scene.wall(&wall);
    }
    if let Some(shape) = frame.insert {
        let polygon: Vec<(Real, Real)> = shape.vertices().iter().map(|v| (v[0], v[1])).collect();
        scene.polygon(&polygon, Some(Rgb(150, 150, 150)));
    }
    let w = 0.5 * layout.width;
    scene.view(-w - 0.01, w + 0.01, -0.02, layout.height + 0.01);
    scene.save_png(path)
}

/// Speed field with velocity arrows (like the paper's Fig. 5).
#[allow(clippy::too_many_arguments)]
pub fn velocity_field_png(
    path: &Path,
    title: &str,
    layout: &SiloLayout,
    insert: Option<InsertShape>,
    grid: (usize, usize),
    origin: (Real, Real),
    cell: Real,
    u: &[Real],
    w: &[Real],
) -> std::io::Result<()> {
    let speed: Vec<Real> = u
        .iter()
        .zip(w)
        .map(|(u, w)| (u * u + w * w).sqrt())
        .collect();
    let mut plot = FieldPlot::new(title, grid, origin, (cell, cell), &speed);
    plot.color_bar_label("speed (m/s)").vectors(u, w);
    for wall in layout.outline() {
        plot.wall(&wall);
    }
    if let Some(shape) = insert {
        let polygon: Vec<(Real, Real)> = shape.vertices().iter().map(|v| (v[0], v[1])).collect();
        plot.polygon(&polygon, Some(Rgb(150, 150, 150)));
    }
    plot.save_png(path)
}

/// One line per series over a shared x axis.
pub fn lines_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: &[Real],
    series: &[(String, Vec<Real>)],
    markers: bool,
) -> std::io::Result<()> {
    let mut chart = LineChart::new(title, x_label, y_label);
    for (name, y) in series {
        chart.series(name, x, y);
    }
    chart.markers(markers);
    chart.save_png(path)
}

/// A labelled drawing of the silo's geometry and conventions.
pub fn silo_drawing_png(
    path: &Path,
    layout: &SiloLayout,
    insert: Option<InsertShape>,
) -> std::io::Result<()> {
    let mut scene = ParticleScene::new(&format!(
        "silo {:.2} m x {:.2} m, hopper {:.0} deg from horizontal, outlet {:.3} m",
        layout.width,
        layout.height,
        layout.hopper_angle_from_horizontal.to_degrees(),
        layout.outlet_width
    ));
    for wall in layout.outline() {
        scene.wall(&wall);
    }
    // Segment ticks s1..s10 along the hopper walls would clutter the drawing; mark the junction.
    scene.wall(&[
        (-0.5 * layout.width, layout.hopper_height),
        (0.5 * layout.width, layout.hopper_height),
    ]);
    if let Some(shape) = insert {
        let polygon: Vec<(Real, Real)> = shape.vertices().iter().map(|v| (v[0], v[1])).collect();
        scene.polygon(&polygon, Some(Rgb(150, 150, 150)));
    }
    let w = 0.5 * layout.width;
    scene.view(-w - 0.02, w + 0.02, -0.02, layout.height + 0.02);
    scene.save_png(path)
}

/// Legacy-VTK polydata of the particles, for ParaView (points with radius, velocity, layer).
pub fn write_vtk(
    path: &Path,
    positions: &[[Real; 3]],
    velocities: &[[Real; 3]],
    radius: &[Real],
    layer: &[u8],
) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        out,
        "# vtk DataFile Version 3.0\nsilo-dem particles\nASCII\nDATASET POLYDATA"
    )?;
    writeln!(out, "POINTS {} double", positions.len())?;
    for p in positions {
        writeln!(out, "{} {} {}", p[0], p[1], p[2])?;
    }
    writeln!(
        out,
        "POINT_DATA {}\nSCALARS radius double 1\nLOOKUP_TABLE default",
        positions.len()
    )?;
    for r in radius {
        writeln!(out, "{r}")?;
    }
    writeln!(out, "SCALARS layer int 1\nLOOKUP_TABLE default")?;
    for l in layer {
        writeln!(out, "{l}")?;
    }
    writeln!(out, "VECTORS velocity double")?;
    for v in velocities {
        writeln!(out, "{} {} {}", v[0], v[1], v[2])?;
    }
    out.flush()
}
