//! Grouped bar charts over named categories.

use plotters::prelude::{Color, PathElement, Rectangle};

use super::*;

/// Groups of bars over named categories, e.g. one group per case and one
/// category per wall segment. Category `i` is centred at x = i in the
/// figure's [`PlotArea`].
#[derive(Clone, Debug)]
pub struct BarChart {
    title: String,
    x_label: String,
    y_label: String,
    categories: Vec<String>,
    groups: Vec<(String, Vec<f64>)>,
    y_range: Option<(f64, f64)>,
    width: u32,
    height: u32,
}

impl BarChart {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        BarChart {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            categories: Vec::new(),
            groups: Vec::new(),
            y_range: None,
            width: 900,
            height: 540,
        }
    }

    /// Names printed under the categories; unnamed ones are numbered from 1.
    pub fn categories(&mut self, names: &[impl AsRef<str>]) -> &mut Self {
        self.categories = names.iter().map(|n| n.as_ref().to_string()).collect();
        self
    }

    /// One bar per category; NaN leaves the slot empty.
    pub fn group(&mut self, name: &str, values: &[f64]) -> &mut Self {
        self.groups.push((name.to_string(), values.to_vec()));
        self
    }

    pub fn y_range(&mut self, min: f64, max: f64) -> &mut Self {
        self.y_range = Some(widen(min, max));
        self
    }

    /// Image size in pixels (default 900 × 540).
    pub fn size(&mut self, width: u32, height: u32) -> &mut Self {
        self.width = width;
        self.height = height;
        self
    }

    pub fn render(&self) -> Figure {
        let longest_group = self.groups.iter().map(|g| g.1.len()).max().unwrap_or(0);
        let count = self.categories.len().max(longest_group).max(1);
        let names: Vec<String> = (0..count)
            .map(|i| match self.categories.get(i) {
                Some(name) => name.clone(),
                None => (i + 1).to_string(),
            })
            .collect();
        let (y_min, y_max) = self.y_range.unwrap_or_else(|| {
            // Bars grow from zero, so zero is always on the axis.
            let values = self.groups.iter().flat_map(|g| g.1.iter().copied());
            let (low, high) = finite_range(values.chain([0.0])).unwrap_or((0.0, 1.0));
            padded_range(low, high, true)
        });
        let entries: Vec<LegendEntry> = (self.groups.iter().enumerate())
            .filter(|(_, g)| !g.0.is_empty())
            .map(|(i, g)| LegendEntry {
                name: &g.0,
                color: color::qualitative(i),
                key: Key::Swatch,
            })
            .collect();

        let (width, height) = (self.width as f64, self.height as f64);
        let top = top_margin(&self.title);
        let right = (width - 1.0 - right_margin(legend_width(&entries))).floor();
        // Category names turn vertical when they do not fit side by side; the
        // bottom margin, and so the y ticks and left margin, depend on that.
        let layout = |label_height: f64| {
            let bottom = (height - bottom_margin(&self.x_label, label_height)).floor();
            let y_ticks = fit_ticks(y_min, y_max, bottom - top, false);
            let left = left_margin(&y_ticks.labels, &self.y_label);
            (bottom, y_ticks, left)
        };
        let (mut bottom, mut y_ticks, mut left) = layout(text_height());
        let vertical = widest(&names) + GAP > (right - left) / count as f64;
        if vertical {
            (bottom, y_ticks, left) = layout(widest(&names));
        }
        let area = PlotArea {
            left,
            top,
            right,
            bottom,
            x_min: -0.5,
            x_max: count as f64 - 0.5,
            y_min,
            y_max,
        };

        let labels = Labels::new(&self.title, &self.x_label, &self.y_label);
        let size = (self.width, self.height);
        let mut canvas = canvas_with_axes(size, &area, None, &y_ticks, &labels, |chart| {
            self.draw_bars(chart, &area)
        });
        let label_style = if vertical {
            style(HAlign::Right, VAlign::Middle).vertical()
        } else {
            style(HAlign::Centre, VAlign::Top)
        };
        for (c, name) in names.iter().enumerate() {
            let px = area.to_pixel(c as f64, 0.0).0.floor();
            canvas.fill_rect(px, area.bottom + 1.0, 1.0, TICK_LENGTH, INK);
            let y = area.bottom + LABEL_DISTANCE;
            canvas.text(px + 0.5, y, name, &label_style);
        }
        finish_with_legend(canvas, area, &labels, &entries)
    }

    /// The bars (cut at the axis range, NaN left out) and the zero line, with plotters.
    fn draw_bars(&self, chart: &mut Chart, area: &PlotArea) -> DrawResult {
        let slot = 0.8 / self.groups.len().max(1) as f64;
        let clamp = |v: f64| v.clamp(area.y_min, area.y_max);
        for (g, (_, values)) in self.groups.iter().enumerate() {
            let color = plot::color(color::qualitative(g)).filled();
            let bars = values.iter().enumerate().filter(|(_, v)| v.is_finite());
            chart.draw_series(bars.map(|(c, &value)| {
                let centre = c as f64 - 0.4 + (g as f64 + 0.5) * slot;
                // A small gap between neighbouring bars keeps them apart.
                let corners = [
                    (centre - 0.45 * slot, clamp(0.0)),
                    (centre + 0.45 * slot, clamp(value)),
                ];
                Rectangle::new(corners, color)
            }))?;
        }
        if area.y_min < 0.0 && area.y_max > 0.0 {
            let zero = vec![(area.x_min, 0.0), (area.x_max, 0.0)];
            chart.draw_series(std::iter::once(PathElement::new(zero, plot::color(INK))))?;
        }
        Ok(())
    }

    pub fn save_png(&self, path: impl AsRef<Path>) -> io::Result<()> {
        self.render().save_png(path)
    }
}
