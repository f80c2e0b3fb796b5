//! Pictures in world coordinates (metres, equal aspect): particle scenes and
//! gridded scalar fields, with wall outlines drawn over them.

use super::*;

/// A wall outline or solid body drawn over a world-coordinate picture.
#[derive(Clone, Debug)]
struct Shape {
    points: Vec<(f64, f64)>,
    closed: bool,
    fill: Option<Rgb>,
}

fn draw_shapes(canvas: &mut Canvas, area: &PlotArea, shapes: &[Shape]) {
    for shape in shapes {
        let points: Vec<(f64, f64)> = shape
            .points
            .iter()
            .map(|p| area.to_pixel(p.0, p.1))
            .collect();
        if let Some(fill) = shape.fill {
            canvas.fill_polygon(&points, fill);
        }
        if shape.closed {
            canvas.polygon_outline(&points, 2.0, INK);
        } else {
            canvas.polyline(&points, 2.0, INK);
        }
    }
}

/// Shared world-coordinate settings (the frame of the picture) of [`ParticleScene`] and
/// [`FieldPlot`]; named apart from the crate's simulated [`crate::World`].
#[derive(Clone, Debug)]
struct WorldFrame {
    title: String,
    x_label: String,
    z_label: String,
    shapes: Vec<Shape>,
    view: Option<[f64; 4]>,
    max_width: u32,
    max_height: u32,
}

impl WorldFrame {
    fn new(title: &str) -> Self {
        WorldFrame {
            title: title.to_string(),
            x_label: "x (m)".to_string(),
            z_label: "z (m)".to_string(),
            shapes: Vec::new(),
            view: None,
            max_width: 800,
            max_height: 800,
        }
    }

    fn labels(&self) -> Labels<'_> {
        Labels::new(&self.title, &self.x_label, &self.z_label)
    }

    /// Tick marks, tick labels and axis labels around `area`, drawn by plotters (no grid: the
    /// picture is the data).
    fn draw_axes(&self, canvas: &mut Canvas, area: &PlotArea, x_ticks: &Ticks, z_ticks: &Ticks) {
        let labels = self.labels();
        let axes = Axes {
            x_ticks: Some(x_ticks),
            y_ticks: z_ticks,
            x_grid: false,
            y_grid: false,
            labels: &labels,
        };
        draw_axes(canvas, area, &axes, |_| Ok(()));
    }

    /// Bounding box of the shapes grown by the given boxes, padded by 3%.
    fn view_around(&self, boxes: impl Iterator<Item = [f64; 4]>) -> [f64; 4] {
        let points = self.shapes.iter().flat_map(|s| s.points.iter());
        let shape_boxes = points.map(|p| [p.0, p.0, p.1, p.1]);
        let all: Vec<[f64; 4]> = boxes.chain(shape_boxes).collect();
        let (x_min, x_max) =
            finite_range(all.iter().flat_map(|b| [b[0], b[1]])).unwrap_or((0.0, 1.0));
        let (z_min, z_max) =
            finite_range(all.iter().flat_map(|b| [b[2], b[3]])).unwrap_or((0.0, 1.0));
        let pad = 0.03 * (x_max - x_min).max(z_max - z_min);
        [x_min - pad, x_max + pad, z_min - pad, z_max + pad]
    }

    /// Lay out an equal-aspect view of `view` (x_min, x_max, z_min, z_max)
    /// within about max_width × max_height, keeping `extra_right` pixels free
    /// right of the frame. Returns the plot area, ticks and image size; the
    /// image is cropped to what the picture needs.
    fn layout(&self, view: [f64; 4], extra_right: f64) -> (PlotArea, Ticks, Ticks, u32, u32) {
        let (x_min, x_max) = widen(view[0], view[1]);
        let (z_min, z_max) = widen(view[2], view[3]);
        let top = top_margin(&self.title);
        let bottom_space = bottom_margin(&self.x_label, text_height());
        let right_space = right_margin(extra_right);
        // The left margin depends on the z labels, which depend on the plot
        // height, which depends on the left margin: start from typical labels.
        let guess = left_margin(&nice_ticks(z_min, z_max, 6).labels, &self.z_label);
        let free_width = self.max_width as f64 - guess - right_space - 1.0;
        let free_height = self.max_height as f64 - top - bottom_space - 1.0;
        let scale =
            (free_width.max(1.0) / (x_max - x_min)).min(free_height.max(1.0) / (z_max - z_min));
        let plot_width = ((x_max - x_min) * scale).floor().max(1.0);
        let plot_height = ((z_max - z_min) * scale).floor().max(1.0);
        let z_top = z_min + plot_height / scale;
        let z_ticks = fit_ticks(z_min, z_top, plot_height, false);
        let left = left_margin(&z_ticks.labels, &self.z_label);
        let area = PlotArea {
            left,
            top,
            right: left + plot_width,
            bottom: top + plot_height,
            // Trimmed to whole pixels so x and z keep exactly the same scale.
            x_min,
            x_max: x_min + plot_width / scale,
            y_min: z_min,
            y_max: z_top,
        };
        let x_ticks = fit_ticks(x_min, area.x_max, plot_width, true);
        let width = (area.right + 1.0 + right_space).ceil() as u32;
        let height = (area.bottom + 1.0 + bottom_space).ceil() as u32;
        (area, x_ticks, z_ticks, width, height)
    }
}

/// Forwards the world-coordinate builder methods shared by scenes and fields.
macro_rules! world_builders {
    ($type:ty) => {
        impl $type {
            /// An open wall polyline in world coordinates, drawn on top.
            pub fn wall(&mut self, points: &[(f64, f64)]) -> &mut Self {
                self.frame.shapes.push(Shape {
                    points: points.to_vec(),
                    closed: false,
                    fill: None,
                });
                self
            }

            /// A closed outline (e.g. the insert), optionally filled, drawn on top.
            pub fn polygon(&mut self, points: &[(f64, f64)], fill: Option<Rgb>) -> &mut Self {
                self.frame.shapes.push(Shape {
                    points: points.to_vec(),
                    closed: true,
                    fill,
                });
                self
            }

            /// Show exactly this world window instead of fitting the contents.
            pub fn view(&mut self, x_min: f64, x_max: f64, z_min: f64, z_max: f64) -> &mut Self {
                self.frame.view = Some([x_min, x_max, z_min, z_max]);
                self
            }

            /// Axis labels (default "x (m)" and "z (m)").
            pub fn axis_labels(&mut self, x_label: &str, z_label: &str) -> &mut Self {
                self.frame.x_label = x_label.to_string();
                self.frame.z_label = z_label.to_string();
                self
            }

            /// Largest image size; the image is cropped to the equal-aspect picture
            /// (default 800 × 800).
            pub fn max_size(&mut self, width: u32, height: u32) -> &mut Self {
                self.frame.max_width = width;
                self.frame.max_height = height;
                self
            }

            pub fn save_png(&self, path: impl AsRef<Path>) -> io::Result<()> {
                self.render().save_png(path)
            }
        }
    };
}

#[derive(Clone, Copy, Debug)]
struct Particle {
    x: f64,
    z: f64,
    radius: f64,
    tag: usize,
}

/// Particles as discs in world coordinates (metres, equal aspect), coloured
/// by an integer tag, with walls drawn on top.
#[derive(Clone, Debug)]
pub struct ParticleScene {
    frame: WorldFrame,
    particles: Vec<Particle>,
    palette: Vec<Rgb>,
}

world_builders!(ParticleScene);

impl ParticleScene {
    pub fn new(title: &str) -> Self {
        ParticleScene {
            frame: WorldFrame::new(title),
            particles: Vec::new(),
            palette: color::LAYERS.to_vec(),
        }
    }

    /// A particle at (x, z) with `radius` in metres; `tag` picks
    /// `palette[tag % palette.len()]`.
    pub fn particle(&mut self, x: f64, z: f64, radius: f64, tag: usize) -> &mut Self {
        self.particles.push(Particle { x, z, radius, tag });
        self
    }

    /// Many particles at once; slices are paired by index up to the shortest.
    pub fn particles(&mut self, x: &[f64], z: &[f64], radius: &[f64], tag: &[usize]) -> &mut Self {
        for (((&x, &z), &radius), &tag) in x.iter().zip(z).zip(radius).zip(tag) {
            self.particle(x, z, radius, tag);
        }
        self
    }

    /// Colours chosen by tag (default [`color::LAYERS`]: dark blue, orange).
    pub fn palette(&mut self, colors: &[Rgb]) -> &mut Self {
        if !colors.is_empty() {
            self.palette = colors.to_vec();
        }
        self
    }

    pub fn render(&self) -> Figure {
        let view = self.frame.view.unwrap_or_else(|| {
            let boxes = self.particles.iter().map(|p| {
                [
                    p.x - p.radius,
                    p.x + p.radius,
                    p.z - p.radius,
                    p.z + p.radius,
                ]
            });
            self.frame.view_around(boxes)
        });
        let (area, x_ticks, z_ticks, width, height) = self.frame.layout(view, 0.0);
        let scale = (area.right - area.left) / (area.x_max - area.x_min);
        let mut canvas = Canvas::new(width, height, Rgb::WHITE);
        self.frame.draw_axes(&mut canvas, &area, &x_ticks, &z_ticks);
        area.clip(&mut canvas);
        for p in &self.particles {
            let (px, py) = area.to_pixel(p.x, p.z);
            // Never thinner than a pixel, so tiny grains stay visible.
            let radius = (p.radius * scale).max(0.7);
            canvas.fill_circle(px, py, radius, self.palette[p.tag % self.palette.len()]);
        }
        draw_shapes(&mut canvas, &area, &self.frame.shapes);
        canvas.reset_clip();
        draw_frame(&mut canvas, &area);
        draw_title(&mut canvas, &area, &self.frame.title);
        Figure {
            canvas,
            area,
            color_bar: None,
        }
    }
}

/// A scalar field on a regular grid drawn as a colour map with a colour bar,
/// optionally with arrows of a vector field and walls on top. Cell (ix, iz)
/// covers x in origin.0 + [ix, ix+1)·cell.0 and z likewise; iz = 0 is the
/// bottom row. NaN cells are left as background.
#[derive(Clone, Debug)]
pub struct FieldPlot {
    frame: WorldFrame,
    nx: usize,
    nz: usize,
    origin: (f64, f64),
    cell: (f64, f64),
    values: Vec<f64>,
    range: Option<(f64, f64)>,
    color_map: ColorMap,
    bar_label: String,
    vectors: Option<(Vec<f64>, Vec<f64>)>,
    arrow_color: Rgb,
}

world_builders!(FieldPlot);

impl FieldPlot {
    /// `values[iz * nx + ix]`; missing values count as NaN.
    pub fn new(
        title: &str,
        (nx, nz): (usize, usize),
        origin: (f64, f64),
        cell: (f64, f64),
        values: &[f64],
    ) -> Self {
        FieldPlot {
            frame: WorldFrame::new(title),
            nx,
            nz,
            origin,
            cell,
            values: values.to_vec(),
            range: None,
            color_map: ColorMap::Viridis,
            bar_label: String::new(),
            vectors: None,
            arrow_color: Rgb::WHITE,
        }
    }

    /// Values mapped to the ends of the colour map (default: the data range).
    pub fn range(&mut self, min: f64, max: f64) -> &mut Self {
        self.range = Some(widen(min, max));
        self
    }

    pub fn color_map(&mut self, map: ColorMap) -> &mut Self {
        self.color_map = map;
        self
    }

    pub fn color_bar_label(&mut self, label: &str) -> &mut Self {
        self.bar_label = label.to_string();
        self
    }

    /// Per-cell vector components (same layout as the values), drawn as
    /// arrows from the cell centre, the longest 0.9 of a cell.
    pub fn vectors(&mut self, u: &[f64], w: &[f64]) -> &mut Self {
        self.vectors = Some((u.to_vec(), w.to_vec()));
        self
    }

    pub fn arrow_color(&mut self, color: Rgb) -> &mut Self {
        self.arrow_color = color;
        self
    }

    fn value(values: &[f64], index: usize) -> f64 {
        values.get(index).copied().unwrap_or(f64::NAN)
    }

    pub fn render(&self) -> Figure {
        let (nx, nz) = (self.nx, self.nz);
        let ((x0, z0), (dx, dz)) = (self.origin, self.cell);
        let cells = nx * nz;
        let (v_min, v_max) = self.range.unwrap_or_else(|| {
            let values = self.values.iter().take(cells).copied();
            let (low, high) = finite_range(values).unwrap_or((0.0, 1.0));
            widen(low, high)
        });
        let view = self.frame.view.unwrap_or_else(|| {
            let grid = [x0, x0 + nx as f64 * dx, z0, z0 + nz as f64 * dz];
            self.frame.view_around(std::iter::once(grid))
        });
        // Colour bar space from typical labels; the final ticks are fitted to
        // the bar's real height below.
        let bar_space = |labels: &[String]| {
            let label = if self.bar_label.is_empty() {
                0.0
            } else {
                1.5 * GAP + text_height()
            };
            3.0 * GAP + COLOR_BAR_WIDTH + TICK_LENGTH + GAP / 2.0 + widest(labels) + label
        };
        let guess = bar_space(&nice_ticks(v_min, v_max, 6).labels);
        let (area, x_ticks, z_ticks, width, height) = self.frame.layout(view, guess);
        let bar = PlotArea {
            left: area.right + 1.0 + 3.0 * GAP,
            right: area.right + 3.0 * GAP + COLOR_BAR_WIDTH,
            x_min: 0.0,
            x_max: 1.0,
            y_min: v_min,
            y_max: v_max,
            ..area
        };
        let bar_ticks = fit_ticks(v_min, v_max, bar.bottom - bar.top, false);
        let needed = area.right + 1.0 + right_margin(bar_space(&bar_ticks.labels));
        let width = width.max(needed.ceil() as u32);

        let mut canvas = Canvas::new(width, height, Rgb::WHITE);
        self.frame.draw_axes(&mut canvas, &area, &x_ticks, &z_ticks);
        area.clip(&mut canvas);
        let fraction = |v: f64| (v - v_min) / (v_max - v_min);
        for iz in 0..nz {
            for ix in 0..nx {
                let value = Self::value(&self.values, iz * nx + ix);
                if !value.is_finite() {
                    continue;
                }
                let (xa, ya) = area.to_pixel(x0 + ix as f64 * dx, z0 + (iz + 1) as f64 * dz);
                let (xb, yb) = area.to_pixel(x0 + (ix + 1) as f64 * dx, z0 + iz as f64 * dz);
                let color = self.color_map.at(fraction(value));
                canvas.fill_rect(xa, ya, xb - xa, yb - ya, color);
            }
        }
        if let Some((u, w)) = &self.vectors {
            self.draw_arrows(&mut canvas, &area, u, w);
        }
        draw_shapes(&mut canvas, &area, &self.frame.shapes);
        canvas.reset_clip();
        draw_frame(&mut canvas, &area);
        draw_title(&mut canvas, &area, &self.frame.title);
        self.draw_color_bar(&mut canvas, &bar, &bar_ticks);
        Figure {
            canvas,
            area,
            color_bar: Some(bar),
        }
    }

    fn draw_arrows(&self, canvas: &mut Canvas, area: &PlotArea, u: &[f64], w: &[f64]) {
        let (nx, nz) = (self.nx, self.nz);
        let ((x0, z0), (dx, dz)) = (self.origin, self.cell);
        let cells = nx * nz;
        let magnitude = |i| Self::value(u, i).hypot(Self::value(w, i));
        let largest = (0..cells)
            .map(magnitude)
            .filter(|m| m.is_finite())
            .fold(0.0, f64::max);
        if largest <= 0.0 {
            return;
        }
        let scale = (area.right - area.left) / (area.x_max - area.x_min);
        let cell_pixels = dx.abs().min(dz.abs()) * scale;
        let width = (cell_pixels / 16.0).clamp(1.0, 2.0);
        for i in 0..cells {
            let (ux, wz) = (Self::value(u, i), Self::value(w, i));
            let length = magnitude(i) / largest * 0.9 * cell_pixels;
            // Arrows shorter than a couple of pixels would be mere specks.
            if !length.is_finite() || length < 2.0 {
                continue;
            }
            let (ix, iz) = (i % nx, i / nx);
            let centre_x = x0 + (ix as f64 + 0.5) * dx;
            let centre_z = z0 + (iz as f64 + 0.5) * dz;
            let (cx, cy) = area.to_pixel(centre_x, centre_z);
            // Screen y grows downwards, so the z component flips sign.
            let (ex, ey) = (ux / magnitude(i) * length, -wz / magnitude(i) * length);
            canvas.arrow(
                cx - ex / 2.0,
                cy - ey / 2.0,
                cx + ex / 2.0,
                cy + ey / 2.0,
                width,
                self.arrow_color,
            );
        }
    }

    fn draw_color_bar(&self, canvas: &mut Canvas, bar: &PlotArea, ticks: &Ticks) {
        let span = bar.bottom - bar.top;
        let mut row = bar.top;
        while row <= bar.bottom {
            let color = self.color_map.at((bar.bottom - row) / span);
            canvas.fill_rect(bar.left, row, COLOR_BAR_WIDTH, 1.0, color);
            row += 1.0;
        }
        // The outline sits outside the bar so both end rows show the end colours.
        canvas.rect_outline(
            bar.left - 1.0,
            bar.top - 1.0,
            COLOR_BAR_WIDTH + 2.0,
            span + 3.0,
            1.0,
            INK,
        );
        let tick_x = bar.left + COLOR_BAR_WIDTH + 1.0;
        let label_x = tick_x + TICK_LENGTH + GAP / 2.0;
        for (&value, label) in ticks.values.iter().zip(&ticks.labels) {
            let py = bar.to_pixel(0.0, value).1.floor();
            canvas.fill_rect(tick_x, py, TICK_LENGTH, 1.0, INK);
            canvas.text(
                label_x,
                py + 0.5,
                label,
                &style(HAlign::Left, VAlign::Middle),
            );
        }
        let label_column = label_x + widest(&ticks.labels) + 1.5 * GAP;
        let title_style = style(HAlign::Centre, VAlign::Top).vertical();
        canvas.text(
            label_column,
            (bar.top + bar.bottom) / 2.0,
            &self.bar_label,
            &title_style,
        );
    }
}
