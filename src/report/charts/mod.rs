//! High-level figures in data coordinates: line charts, grouped bar charts,
//! particle scenes and gridded scalar fields.
//!
//! Every figure renders to a [`Figure`]: the drawn canvas plus the mapping
//! from data to pixels, so callers can add their own marks on top and tests
//! can find where the data landed. This file holds what every chart shares
//! (plot areas, ticks, margins, axes, labels, legends); each kind of chart
//! has its file: [`line`], [`bar`], [`field`] (particle scenes and fields).
//!
//! `plotters` draws the axes (tick marks, tick labels, axis labels, grid), all
//! text, and the lines, markers and bars of line and bar charts. Our own
//! [`Canvas`] code keeps what it draws better: the particles of a flow pattern
//! as antialiased discs at their true radius (plotters' filled circles have
//! stepped edges), the silo outline and insert as antialiased polylines, the
//! field cells, arrows and colour bar. The layout (margins, equal aspect, the
//! tick values) stays ours so figures keep their sizes and tests know where
//! the data went.

mod bar;
mod field;
mod line;

use std::io;
use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::{BitMapBackend, Cartesian2d, ChartBuilder, ChartContext};
use plotters::style::TRANSPARENT;

use super::canvas::{Canvas, HAlign, TextStyle, VAlign};
use super::color::{self, ColorMap, Rgb};
use super::plot::{self, DrawResult};

/// Font size in pixels of tick labels, axis labels and legends; titles are a little larger.
const TEXT_SIZE: f64 = 15.0;
const TITLE_SIZE: f64 = 17.0;
const PAD: f64 = 12.0;
const GAP: f64 = 6.0;
const TICK_LENGTH: f64 = 5.0;
const INK: Rgb = Rgb(30, 30, 30);
const GRID: Rgb = Rgb(228, 228, 228);
const COLOR_BAR_WIDTH: f64 = 18.0;

fn text_height() -> f64 {
    TEXT_SIZE
}

fn text_width(text: &str) -> f64 {
    plot::text_width(text, TEXT_SIZE)
}

fn widest(labels: &[String]) -> f64 {
    labels.iter().map(|l| text_width(l)).fold(0.0, f64::max)
}

fn style(h_align: HAlign, v_align: VAlign) -> TextStyle {
    TextStyle::new(TEXT_SIZE, INK).align(h_align, v_align)
}

/// A linear plotters axis whose tick marks and grid lines are our [`Ticks`]
/// (plotters' own `with_key_points` has no label formatter for f64).
#[derive(Clone)]
struct TickedAxis {
    linear: RangedCoordf64,
    ticks: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.linear.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // Bold points only: no light (minor) grid lines.
        match hint.weight().allow_light_points() {
            true => Vec::new(),
            false => self.ticks.clone(),
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.linear.range()
    }
}

/// A plotters chart over a plot area, with our tick values as its key points.
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<TickedAxis, TickedAxis>>;

/// Plot-area rectangle in pixels and the data range it shows: the data range
/// spans the centres of columns `left` to `right` and rows `bottom` to `top`;
/// the frame is drawn just outside them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlotArea {
    pub left: f64,
    pub top: f64,
    pub right: f64,
    pub bottom: f64,
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

impl PlotArea {
    /// Pixel position (continuous; pixel i spans [i, i+1)) of data point (x, y).
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let fx = (x - self.x_min) / (self.x_max - self.x_min);
        let fy = (y - self.y_min) / (self.y_max - self.y_min);
        (
            self.left + 0.5 + fx * (self.right - self.left),
            self.bottom + 0.5 - fy * (self.bottom - self.top),
        )
    }

    fn clip(&self, canvas: &mut Canvas) {
        let (w, h) = (self.right - self.left + 1.0, self.bottom - self.top + 1.0);
        canvas.set_clip(self.left, self.top, w, h);
    }
}

/// A rendered figure.
#[derive(Clone, Debug)]
pub struct Figure {
    pub canvas: Canvas,
    /// Where the data went.
    pub area: PlotArea,
    /// The colour bar of a [`FieldPlot`]: x from 0 to 1 across, y the field value.
    pub color_bar: Option<PlotArea>,
}

impl Figure {
    pub fn save_png(&self, path: impl AsRef<Path>) -> io::Result<()> {
        self.canvas.save_png(path)
    }
}

/// Axis tick positions and their printed labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    pub values: Vec<f64>,
    pub labels: Vec<String>,
    pub step: f64,
}

/// A step of 1, 2 or 5 times a power of ten, near `span / target`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span.abs() / target.max(1) as f64;
    if raw <= 0.0 || !raw.is_finite() {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let fraction = raw / magnitude;
    let nice = match fraction {
        f if f <= 1.0 => 1.0,
        f if f <= 2.0 => 2.0,
        f if f <= 5.0 => 5.0,
        _ => 10.0,
    };
    nice * magnitude
}

/// Ticks at multiples of a nice step lying inside [min, max].
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Ticks {
    let (min, max) = widen(min, max);
    let step = nice_step(max - min, target);
    // The small slack keeps a tick that sits on an end despite rounding.
    let first = (min / step - 1e-9).ceil() as i64;
    let last = (max / step + 1e-9).floor() as i64;
    let values: Vec<f64> = (first..=last).map(|k| k as f64 * step).collect();
    let largest = values.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    let scientific = largest >= 1e5 || step < 1e-3;
    let labels = values
        .iter()
        .map(|&v| format_tick(v, step, scientific))
        .collect();
    Ticks {
        values,
        labels,
        step,
    }
}

/// [min, max] grown outwards to multiples of a nice step.
pub fn nice_range(min: f64, max: f64, target: usize) -> (f64, f64) {
    let (min, max) = widen(min, max);
    let step = nice_step(max - min, target);
    (
        (min / step + 1e-9).floor() * step,
        (max / step - 1e-9).ceil() * step,
    )
}

/// Axis range for data spanning [low, high]: padded by 4% on each side so
/// lines and markers stay clear of the frame, then rounded out to a fine
/// nice step. With `keep_zero`, an end at exactly zero stays there (bars).
fn padded_range(low: f64, high: f64, keep_zero: bool) -> (f64, f64) {
    let (low, high) = widen(low, high);
    let span = high - low;
    let fine = nice_step(span, 20);
    let grow = |v: f64, direction: f64| {
        if keep_zero && v == 0.0 {
            0.0
        } else {
            v + direction * 0.04 * span
        }
    };
    (
        (grow(low, -1.0) / fine + 1e-9).floor() * fine,
        (grow(high, 1.0) / fine - 1e-9).ceil() * fine,
    )
}

/// Axis range hugging the data, except that an end within 2% of the span
/// from a nice value moves out to it (so 0..9.995 s shows as 0..10 s).
fn tight_range(low: f64, high: f64) -> (f64, f64) {
    let (low, high) = widen(low, high);
    let span = high - low;
    let fine = nice_step(span, 20);
    let snap = |v: f64, rounded: f64| {
        if (rounded - v).abs() <= 0.02 * span {
            rounded
        } else {
            v
        }
    };
    (
        snap(low, (low / fine).floor() * fine),
        snap(high, (high / fine).ceil() * fine),
    )
}

/// A usable axis range: ordered, finite and not empty.
fn widen(min: f64, max: f64) -> (f64, f64) {
    if !min.is_finite() || !max.is_finite() {
        return (0.0, 1.0);
    }
    let (low, high) = (min.min(max), min.max(max));
    if high - low > high.abs().max(low.abs()) * 1e-12 {
        return (low, high);
    }
    let margin = if low == 0.0 { 1.0 } else { low.abs() * 0.1 };
    (low - margin, high + margin)
}

/// Smallest and largest finite value, if any.
fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |range, v| match range {
            None => Some((v, v)),
            Some((low, high)) => Some((v.min(low), v.max(high))),
        })
}

fn format_tick(value: f64, step: f64, scientific: bool) -> String {
    // Snap values that are zero up to rounding, so no "-0" or "1e-17" appears.
    if value.abs() < step * 1e-6 {
        return "0".to_string();
    }
    let step_exponent = step.log10().floor() as i32;
    if scientific {
        let exponent = value.abs().log10().floor() as i32;
        let digits = (exponent - step_exponent).clamp(0, 6) as usize;
        format!("{value:.digits$e}")
    } else {
        let decimals = (-step_exponent).max(0) as usize;
        format!("{value:.decimals$}")
    }
}

/// Ticks for an axis `length` pixels long: as many as fit without labels touching.
fn fit_ticks(min: f64, max: f64, length: f64, horizontal: bool) -> Ticks {
    let (min, max) = widen(min, max);
    let spacing_goal = if horizontal { 75.0 } else { 50.0 };
    let mut target = ((length / spacing_goal).round() as usize).clamp(2, 10);
    loop {
        let ticks = nice_ticks(min, max, target);
        let spacing = ticks.step / (max - min) * length;
        let needed = if horizontal {
            widest(&ticks.labels) + 2.0 * GAP
        } else {
            text_height() + GAP
        };
        if spacing >= needed || target <= 2 {
            return ticks;
        }
        target -= 1;
    }
}

/// Title and axis labels; empty strings are left out.
struct Labels<'a> {
    title: &'a str,
    x: &'a str,
    y: &'a str,
}

impl<'a> Labels<'a> {
    fn new(title: &'a str, x: &'a str, y: &'a str) -> Self {
        Labels { title, x, y }
    }
}

fn top_margin(title: &str) -> f64 {
    if title.is_empty() {
        // Room for the top y tick label, which is centred on the frame.
        PAD + text_height() / 2.0
    } else {
        PAD + TITLE_SIZE + 2.0 * GAP
    }
}

/// Plotters puts tick labels twice the tick length away from the axis.
const LABEL_DISTANCE: f64 = 2.0 * TICK_LENGTH;

/// From the bottom row of the plot area to the bottom edge of the image.
fn bottom_margin(x_label: &str, tick_label_height: f64) -> f64 {
    let label = if x_label.is_empty() {
        0.0
    } else {
        GAP + text_height()
    };
    (1.0 + LABEL_DISTANCE + tick_label_height + label + PAD).ceil()
}

fn left_margin(tick_labels: &[String], y_label: &str) -> f64 {
    let label = if y_label.is_empty() {
        0.0
    } else {
        text_height() + GAP
    };
    (PAD + label + widest(tick_labels) + LABEL_DISTANCE + 1.0).ceil()
}

/// Room right of the frame: the legend, or at least half of the last x label.
fn right_margin(extra: f64) -> f64 {
    PAD + extra.max(text_width("00000") / 2.0)
}

/// What the axes of a chart show: ticks (`None` for x when the caller labels
/// the x axis itself, as bar charts do), grid lines, axis labels.
struct Axes<'a> {
    x_ticks: Option<&'a Ticks>,
    y_ticks: &'a Ticks,
    x_grid: bool,
    y_grid: bool,
    labels: &'a Labels<'a>,
}

/// The white canvas of a bar or line chart with its axes drawn around `area`: y grid lines
/// always, x ticks and grid lines when `x_ticks` is given; `data` draws inside the frame.
fn canvas_with_axes(
    size: (u32, u32),
    area: &PlotArea,
    x_ticks: Option<&Ticks>,
    y_ticks: &Ticks,
    labels: &Labels,
    data: impl FnOnce(&mut Chart) -> DrawResult,
) -> Canvas {
    let axes = Axes {
        x_ticks,
        y_ticks,
        x_grid: x_ticks.is_some(),
        y_grid: true,
        labels,
    };
    let mut canvas = Canvas::new(size.0, size.1, Rgb::WHITE);
    draw_axes(&mut canvas, area, &axes, data);
    canvas
}

fn tick_label(ticks: &Ticks, value: f64) -> String {
    let index = ticks.values.iter().position(|&v| v == value);
    index.map(|i| ticks.labels[i].clone()).unwrap_or_default()
}

/// Draws with plotters the axes around `area` (tick marks and labels at our
/// tick values, axis labels, grid), then `data` on the chart, whose data
/// coordinates map onto `area`. Nothing is clipped: `data` keeps to the
/// axis ranges itself. The frame goes on last ([`draw_frame`]).
fn draw_axes(
    canvas: &mut Canvas,
    area: &PlotArea,
    axes: &Axes,
    data: impl FnOnce(&mut Chart) -> DrawResult,
) {
    let (width, height) = (canvas.width() as f64, canvas.height() as f64);
    let right = width - 1.0 - area.right;
    let bottom = height - 1.0 - area.bottom - PAD;
    // An image too small for its margins gets no axes rather than a broken layout.
    if area.right <= area.left || area.bottom <= area.top || right < 0.0 || bottom < 0.0 {
        return;
    }
    let left = (area.left - PAD).max(0.0);
    let x_values = axes.x_ticks.map(|t| t.values.clone()).unwrap_or_default();
    let y_values = axes.y_ticks.values.clone();
    let x_format = |v: &f64| axes.x_ticks.map(|t| tick_label(t, *v)).unwrap_or_default();
    let y_format = |v: &f64| tick_label(axes.y_ticks, *v);
    let grid = plot::color(GRID);
    let ink = plot::color(INK);
    canvas.draw_with_plotters(|root| {
        let mut chart = ChartBuilder::on(root)
            .margin_top(area.top as u32)
            .margin_right(right as u32)
            .margin_bottom(PAD as u32)
            .margin_left((area.left - left) as u32)
            .x_label_area_size(bottom as u32)
            .y_label_area_size(left as u32)
            .build_cartesian_2d(
                TickedAxis {
                    linear: (area.x_min..area.x_max).into(),
                    ticks: x_values,
                },
                TickedAxis {
                    linear: (area.y_min..area.y_max).into(),
                    ticks: y_values,
                },
            )?;
        let mut mesh = chart.configure_mesh();
        mesh.x_label_formatter(&x_format)
            .y_label_formatter(&y_format)
            .bold_line_style(grid)
            .light_line_style(TRANSPARENT)
            .axis_style(ink)
            .set_all_tick_mark_size(TICK_LENGTH as i32)
            .label_style(plot::font(TEXT_SIZE, INK))
            .axis_desc_style(plot::font(TEXT_SIZE, INK));
        if !axes.labels.x.is_empty() {
            mesh.x_desc(axes.labels.x);
        }
        if !axes.labels.y.is_empty() {
            mesh.y_desc(axes.labels.y);
        }
        if !axes.x_grid {
            mesh.disable_x_mesh();
        }
        if !axes.y_grid {
            mesh.disable_y_mesh();
        }
        mesh.draw()?;
        data(&mut chart)
    });
}

/// The frame: one pixel just outside the plot area, over plotters' axis lines.
fn draw_frame(canvas: &mut Canvas, area: &PlotArea) {
    let (w, h) = (area.right - area.left + 3.0, area.bottom - area.top + 3.0);
    canvas.rect_outline(area.left - 1.0, area.top - 1.0, w, h, 1.0, INK);
}

/// The title, centred over the plot area.
fn draw_title(canvas: &mut Canvas, area: &PlotArea, title: &str) {
    let middle_x = (area.left + area.right) / 2.0;
    let style = TextStyle::new(TITLE_SIZE, INK).align(HAlign::Centre, VAlign::Top);
    canvas.text(middle_x, PAD, title, &style);
}

/// The closing of a line or bar chart: title and axis labels, the legend right of the plot.
fn finish_with_legend(
    mut canvas: Canvas,
    area: PlotArea,
    labels: &Labels,
    entries: &[LegendEntry],
) -> Figure {
    draw_frame(&mut canvas, &area);
    draw_title(&mut canvas, &area, labels.title);
    draw_legend(&mut canvas, area.right + 1.0 + 2.0 * GAP, area.top, entries);
    Figure {
        canvas,
        area,
        color_bar: None,
    }
}

/// How a legend entry shows its colour.
enum Key {
    Line { markers: bool },
    Swatch,
}

struct LegendEntry<'a> {
    name: &'a str,
    color: Rgb,
    key: Key,
}

const LEGEND_KEY_WIDTH: f64 = 24.0;

fn legend_width(entries: &[LegendEntry]) -> f64 {
    if entries.is_empty() {
        return 0.0;
    }
    let names = entries
        .iter()
        .map(|e| text_width(e.name))
        .fold(0.0, f64::max);
    2.0 * GAP + LEGEND_KEY_WIDTH + GAP + names
}

/// Legend as a column starting at (x, y), outside the plot so it never hides data.
fn draw_legend(canvas: &mut Canvas, x: f64, y: f64, entries: &[LegendEntry]) {
    let row_height = text_height() + GAP;
    for (i, entry) in entries.iter().enumerate() {
        // On a pixel centre, so a 2-pixel line is crisp.
        let cy = (y + text_height() / 2.0 + i as f64 * row_height).floor() + 0.5;
        match entry.key {
            Key::Line { markers } => {
                canvas.line(x, cy, x + LEGEND_KEY_WIDTH, cy, 2.0, entry.color);
                if markers {
                    canvas.fill_circle(x + LEGEND_KEY_WIDTH / 2.0, cy, 3.5, entry.color);
                }
            }
            Key::Swatch => {
                let side = text_height();
                let left = x + (LEGEND_KEY_WIDTH - side) / 2.0;
                canvas.fill_rect(left, cy - side / 2.0, side, side, entry.color);
            }
        }
        let text_x = x + LEGEND_KEY_WIDTH + GAP;
        canvas.text(text_x, cy, entry.name, &style(HAlign::Left, VAlign::Middle));
    }
}

pub use bar::BarChart;
pub use field::{FieldPlot, ParticleScene};
pub use line::LineChart;
