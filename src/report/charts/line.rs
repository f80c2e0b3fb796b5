//! Line charts: named (x, y) series.

use super::*;

#[derive(Clone, Debug)]
struct Series {
    name: String,
    x: Vec<f64>,
    y: Vec<f64>,
    color: Option<Rgb>,
}

/// Several named (x, y) series as lines, optionally with markers. A NaN in
/// either coordinate breaks the line.
#[derive(Clone, Debug)]
pub struct LineChart {
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    markers: bool,
    line_width: f64,
    width: u32,
    height: u32,
}

impl LineChart {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        LineChart {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            markers: false,
            line_width: 1.5,
            width: 900,
            height: 540,
        }
    }

    /// Add a series coloured from the qualitative palette by its position.
    /// Points pair up `x[i]` with `y[i]`; the longer slice's extra values are ignored.
    pub fn series(&mut self, name: &str, x: &[f64], y: &[f64]) -> &mut Self {
        self.push_series(name, x, y, None)
    }

    pub fn series_with_color(&mut self, name: &str, x: &[f64], y: &[f64], color: Rgb) -> &mut Self {
        self.push_series(name, x, y, Some(color))
    }

    fn push_series(&mut self, name: &str, x: &[f64], y: &[f64], color: Option<Rgb>) -> &mut Self {
        let n = x.len().min(y.len());
        self.series.push(Series {
            name: name.to_string(),
            x: x[..n].to_vec(),
            y: y[..n].to_vec(),
            color,
        });
        self
    }

    /// Fix the x axis instead of fitting it to the data.
    pub fn x_range(&mut self, min: f64, max: f64) -> &mut Self {
        self.x_range = Some(widen(min, max));
        self
    }

    /// Fix the y axis instead of fitting it to the data.
    pub fn y_range(&mut self, min: f64, max: f64) -> &mut Self {
        self.y_range = Some(widen(min, max));
        self
    }

    /// Draw a dot at every data point (for profiles with few points).
    pub fn markers(&mut self, on: bool) -> &mut Self {
        self.markers = on;
        self
    }

    pub fn line_width(&mut self, width: f64) -> &mut Self {
        self.line_width = width;
        self
    }

    /// Image size in pixels (default 900 × 540).
    pub fn size(&mut self, width: u32, height: u32) -> &mut Self {
        self.width = width;
        self.height = height;
        self
    }

    fn color_of(&self, index: usize) -> Rgb {
        self.series[index]
            .color
            .unwrap_or_else(|| color::qualitative(index))
    }

    pub fn render(&self) -> Figure {
        let x_values = self.series.iter().flat_map(|s| s.x.iter().copied());
        let (x_low, x_high) = finite_range(x_values).unwrap_or((0.0, 1.0));
        // Time axes fit the data exactly; markers need room at the ends.
        let (x_min, x_max) = self.x_range.unwrap_or_else(|| match self.markers {
            true => padded_range(x_low, x_high, false),
            false => tight_range(x_low, x_high),
        });
        let y_values = self.series.iter().flat_map(|s| s.y.iter().copied());
        let (y_low, y_high) = finite_range(y_values).unwrap_or((0.0, 1.0));
        let (y_min, y_max) = self
            .y_range
            .unwrap_or_else(|| padded_range(y_low, y_high, false));
        let entries: Vec<LegendEntry> = (self.series.iter().enumerate())
            .filter(|(_, s)| !s.name.is_empty())
            .map(|(i, s)| LegendEntry {
                name: &s.name,
                color: self.color_of(i),
                key: Key::Line {
                    markers: self.markers,
                },
            })
            .collect();

        let (width, height) = (self.width as f64, self.height as f64);
        let top = top_margin(&self.title);
        let bottom = (height - bottom_margin(&self.x_label, text_height())).floor();
        let y_ticks = fit_ticks(y_min, y_max, bottom - top, false);
        let left = left_margin(&y_ticks.labels, &self.y_label);
        let right = (width - 1.0 - right_margin(legend_width(&entries))).floor();
        let x_ticks = fit_ticks(x_min, x_max, right - left, true);
        let area = PlotArea {
            left,
            top,
            right,
            bottom,
            x_min,
            x_max,
            y_min,
            y_max,
        };

        let labels = Labels::new(&self.title, &self.x_label, &self.y_label);
        let size = (self.width, self.height);
        let mut canvas =
            canvas_with_axes(size, &area, Some(&x_ticks), &y_ticks, &labels, |_| Ok(()));
        self.draw_data(&mut canvas, &area);
        finish_with_legend(canvas, area, &labels, &entries)
    }

    /// The lines (broken at NaN) and markers, antialiased at their true width by our canvas:
    /// plotters strokes 1 px antialiased or wider lines as unantialiased polygons of uneven width.
    fn draw_data(&self, canvas: &mut Canvas, area: &PlotArea) {
        area.clip(canvas);
        for (i, series) in self.series.iter().enumerate() {
            let color = self.color_of(i);
            let mut run = Vec::new();
            for (&x, &y) in series.x.iter().zip(&series.y) {
                if x.is_finite() && y.is_finite() {
                    run.push(area.to_pixel(x, y));
                } else {
                    canvas.polyline(&run, self.line_width, color);
                    run.clear();
                }
            }
            canvas.polyline(&run, self.line_width, color);
            if self.markers {
                for (&x, &y) in series.x.iter().zip(&series.y) {
                    let (px, py) = area.to_pixel(x, y);
                    canvas.fill_circle(px, py, 2.0 + self.line_width, color);
                }
            }
        }
        canvas.reset_clip();
    }

    pub fn save_png(&self, path: impl AsRef<Path>) -> io::Result<()> {
        self.render().save_png(path)
    }
}
