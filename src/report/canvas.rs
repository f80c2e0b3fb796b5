//! RGB raster with a few drawing primitives and PNG output.
//!
//! Coordinates are in pixels with the origin at the top-left corner; pixel
//! (i, j) covers the square [i, i+1) × [j, j+1), so its centre is at
//! (i + 0.5, j + 0.5). Lines and circles are anti-aliased by the distance of
//! each pixel centre from the shape's edge; rectangles and polygons are not,
//! because they are axis-aligned or outlined on top. Text is drawn by plotters
//! with the embedded font ([`super::plot`]).

use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;

use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;

use super::color::Rgb;
use super::plot;

/// Where a piece of text sits relative to its anchor point, along the reading direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HAlign {
    Left,
    Centre,
    Right,
}

/// Where a piece of text sits relative to its anchor point, across the reading direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VAlign {
    Top,
    Middle,
    Bottom,
}

/// How to draw text: size, colour, alignment and direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextStyle {
    /// Font size in pixels (ascent to descent).
    pub size: f64,
    pub color: Rgb,
    pub h_align: HAlign,
    pub v_align: VAlign,
    /// Rotated 90° anticlockwise, reading bottom to top (for y-axis labels).
    /// The alignments then apply in the rotated frame: "top" is the left side.
    pub vertical: bool,
}

impl TextStyle {
    /// Horizontal text anchored at its top-left corner.
    pub fn new(size: f64, color: Rgb) -> Self {
        TextStyle {
            size: size.max(1.0),
            color,
            h_align: HAlign::Left,
            v_align: VAlign::Top,
            vertical: false,
        }
    }

    pub fn align(mut self, h_align: HAlign, v_align: VAlign) -> Self {
        self.h_align = h_align;
        self.v_align = v_align;
        self
    }

    pub fn vertical(mut self) -> Self {
        self.vertical = true;
        self
    }
}

/// Pixel rectangle [x0, x1) × [y0, y1) outside which nothing is drawn.
#[derive(Clone, Copy, Debug)]
struct Clip {
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
}

/// An RGB image being drawn on.
#[derive(Clone, Debug)]
pub struct Canvas {
    width: u32,
    height: u32,
    /// Row-major RGB bytes, three per pixel.
    pixels: Vec<u8>,
    clip: Clip,
}

impl Canvas {
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        let count = width as usize * height as usize;
        let pixels = [background.0, background.1, background.2].repeat(count);
        Canvas {
            width,
            height,
            pixels,
            clip: Self::full_clip(width, height),
        }
    }

    fn full_clip(width: u32, height: u32) -> Clip {
        Clip {
            x0: 0,
            y0: 0,
            x1: width as i64,
            y1: height as i64,
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Colour of pixel (x, y), or `None` outside the image.
    /// The row-major RGB bytes, for plotters' bitmap backend.
    pub(super) fn pixels_mut(&mut self) -> &mut [u8] {
        &mut self.pixels
    }

    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        Some(Rgb(self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]))
    }

    /// Restrict drawing to the rectangle at (x, y) of size w × h (edges rounded
    /// to whole pixels), for example to keep data inside a plot frame.
    pub fn set_clip(&mut self, x: f64, y: f64, w: f64, h: f64) {
        let full = Self::full_clip(self.width, self.height);
        self.clip = Clip {
            x0: (x.round() as i64).max(0),
            y0: (y.round() as i64).max(0),
            x1: ((x + w).round() as i64).min(full.x1),
            y1: ((y + h).round() as i64).min(full.y1),
        };
    }

    /// Allow drawing on the whole image again.
    pub fn reset_clip(&mut self) {
        self.clip = Self::full_clip(self.width, self.height);
    }

    /// Mix `color` into pixel (x, y) with opacity `alpha` in [0, 1].
    fn blend(&mut self, x: i64, y: i64, color: Rgb, alpha: f64) {
        let c = self.clip;
        if x < c.x0 || x >= c.x1 || y < c.y0 || y >= c.y1 || alpha <= 0.0 {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        let old = Rgb(self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]);
        let new = if alpha >= 1.0 {
            color
        } else {
            old.mix(color, alpha)
        };
        self.pixels[i..i + 3].copy_from_slice(&[new.0, new.1, new.2]);
    }

    /// Fill whole pixels [x0, x1) × [y0, y1).
    fn fill_pixels(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: Rgb) {
        let c = self.clip;
        for y in y0.max(c.y0)..y1.min(c.y1) {
            for x in x0.max(c.x0)..x1.min(c.x1) {
                self.blend(x, y, color, 1.0);
            }
        }
    }

    /// Fill the rectangle at (x, y) of size w × h; edges are rounded to whole
    /// pixels so rectangles sharing an edge neither overlap nor leave a gap.
    pub fn fill_rect(&mut self, x: f64, y: f64, w: f64, h: f64, color: Rgb) {
        let (xa, xb) = (x.min(x + w), x.max(x + w));
        let (ya, yb) = (y.min(y + h), y.max(y + h));
        if ![xa, xb, ya, yb].iter().all(|v| v.is_finite()) {
            return;
        }
        let round = |v: f64| v.round() as i64;
        self.fill_pixels(round(xa), round(ya), round(xb), round(yb), color);
    }

    /// Outline of the rectangle at (x, y) of size w × h, drawn inside it.
    pub fn rect_outline(&mut self, x: f64, y: f64, w: f64, h: f64, width: f64, color: Rgb) {
        let t = width.max(1.0).min(w / 2.0).min(h / 2.0);
        self.fill_rect(x, y, w, t, color);
        self.fill_rect(x, y + h - t, w, t, color);
        self.fill_rect(x, y, t, h, color);
        self.fill_rect(x + w - t, y, t, h, color);
    }

    /// Anti-aliased straight line with round ends.
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, width: f64, color: Rgb) {
        if ![x0, y0, x1, y1, width].iter().all(|v| v.is_finite()) {
            return;
        }
        let half = width.max(0.0) / 2.0;
        let (dx, dy) = (x1 - x0, y1 - y0);
        let length_sq = dx * dx + dy * dy;
        let reach = half + 1.0;
        let c = self.clip;
        // Only the part of the line near the clip rectangle can show; without
        // this a data point far off the axes would mean a line of 10^12 pixels.
        let bounds = [
            c.x0 as f64 - reach,
            c.y0 as f64 - reach,
            c.x1 as f64 + reach,
            c.y1 as f64 + reach,
        ];
        let Some((ta, tb)) = visible_part(x0, y0, dx, dy, bounds) else {
            return;
        };
        // A long diagonal line's bounding box is mostly empty, so the line is
        // shaded in short pieces. Each pixel belongs to the one piece holding
        // its nearest point on the line, so none is shaded twice.
        let pieces = ((tb - ta) * length_sq.sqrt() / 16.0).ceil().max(1.0) as usize;
        for k in 0..pieces {
            let t0 = ta + (tb - ta) * k as f64 / pieces as f64;
            let t1 = ta + (tb - ta) * (k + 1) as f64 / pieces as f64;
            let (ax, ay, bx, by) = (x0 + dx * t0, y0 + dy * t0, x0 + dx * t1, y0 + dy * t1);
            let px0 = ((ax.min(bx) - reach).floor() as i64).max(c.x0);
            let px1 = ((ax.max(bx) + reach).ceil() as i64).min(c.x1);
            let py0 = ((ay.min(by) - reach).floor() as i64).max(c.y0);
            let py1 = ((ay.max(by) + reach).ceil() as i64).min(c.y1);
            for py in py0..py1 {
                for px in px0..px1 {
                    let (cx, cy) = (px as f64 + 0.5, py as f64 + 0.5);
                    let t = if length_sq > 0.0 {
                        ((cx - x0) * dx + (cy - y0) * dy) / length_sq
                    } else {
                        0.0
                    };
                    let mine = (k == 0 || t >= t0) && (k + 1 == pieces || t < t1);
                    if !mine {
                        continue;
                    }
                    let tc = t.clamp(0.0, 1.0);
                    let distance = (cx - x0 - dx * tc).hypot(cy - y0 - dy * tc);
                    self.blend(px, py, color, half + 0.5 - distance);
                }
            }
        }
    }

    /// Connected line segments through `points`.
    pub fn polyline(&mut self, points: &[(f64, f64)], width: f64, color: Rgb) {
        for pair in points.windows(2) {
            self.line(pair[0].0, pair[0].1, pair[1].0, pair[1].1, width, color);
        }
    }

    /// Anti-aliased filled disc.
    pub fn fill_circle(&mut self, cx: f64, cy: f64, radius: f64, color: Rgb) {
        if ![cx, cy, radius].iter().all(|v| v.is_finite()) || radius <= 0.0 {
            return;
        }
        let c = self.clip;
        let reach = radius + 1.0;
        for py in ((cy - reach).floor() as i64).max(c.y0)..((cy + reach).ceil() as i64).min(c.y1) {
            for px in
                ((cx - reach).floor() as i64).max(c.x0)..((cx + reach).ceil() as i64).min(c.x1)
            {
                let distance = (px as f64 + 0.5 - cx).hypot(py as f64 + 0.5 - cy);
                self.blend(px, py, color, radius + 0.5 - distance);
            }
        }
    }

    /// Fill a simple or self-intersecting polygon (even-odd rule): a pixel is
    /// filled when its centre is inside.
    pub fn fill_polygon(&mut self, points: &[(f64, f64)], color: Rgb) {
        if points.len() < 3 || !points.iter().all(|p| p.0.is_finite() && p.1.is_finite()) {
            return;
        }
        let c = self.clip;
        let y_min = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let y_max = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let mut crossings = Vec::new();
        for py in (y_min.floor() as i64).max(c.y0)..(y_max.ceil() as i64).min(c.y1) {
            let yc = py as f64 + 0.5;
            crossings.clear();
            for (i, a) in points.iter().enumerate() {
                let b = points[(i + 1) % points.len()];
                if (a.1 <= yc) != (b.1 <= yc) {
                    crossings.push(a.0 + (yc - a.1) * (b.0 - a.0) / (b.1 - a.1));
                }
            }
            crossings.sort_by(f64::total_cmp);
            for span in crossings.chunks_exact(2) {
                // Pixels whose centres lie in [span[0], span[1]).
                let first = (span[0] - 0.5).ceil() as i64;
                let end = (span[1] - 0.5).ceil() as i64;
                self.fill_pixels(first, py, end, py + 1, color);
            }
        }
    }

    /// Closed outline through `points`.
    pub fn polygon_outline(&mut self, points: &[(f64, f64)], width: f64, color: Rgb) {
        self.polyline(points, width, color);
        if let (Some(first), Some(last)) = (points.first(), points.last()) {
            if points.len() > 2 {
                self.line(last.0, last.1, first.0, first.1, width, color);
            }
        }
    }

    /// Arrow from the tail (x0, y0) to the tip (x1, y1); the head size grows
    /// with the line width but never exceeds half the arrow.
    pub fn arrow(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, width: f64, color: Rgb) {
        let (dx, dy) = (x1 - x0, y1 - y0);
        let length = dx.hypot(dy);
        if length <= 0.0 || !length.is_finite() {
            return;
        }
        let head = (3.0 + 3.0 * width).min(0.5 * length);
        let (ux, uy) = (dx / length, dy / length);
        let (bx, by) = (x1 - ux * head, y1 - uy * head);
        // Stop the shaft inside the head so its round end does not poke out of the tip.
        self.line(x0, y0, bx + ux * 0.5, by + uy * 0.5, width, color);
        let spread = 0.5 * head;
        let head_points = [
            (x1, y1),
            (bx - uy * spread, by + ux * spread),
            (bx + uy * spread, by - ux * spread),
        ];
        self.fill_polygon(&head_points, color);
        // A hairline outline gives the head the same smooth edge as the shaft.
        self.polygon_outline(&head_points, 0.5, color);
    }

    /// Draw `text` anchored at (x, y) according to `style`, antialiased, with the embedded font.
    pub fn text(&mut self, x: f64, y: f64, text: &str, style: &TextStyle) {
        if text.is_empty() || !x.is_finite() || !y.is_finite() {
            return;
        }
        let h_pos = match style.h_align {
            HAlign::Left => HPos::Left,
            HAlign::Centre => HPos::Center,
            HAlign::Right => HPos::Right,
        };
        let v_pos = match style.v_align {
            VAlign::Top => VPos::Top,
            VAlign::Middle => VPos::Center,
            VAlign::Bottom => VPos::Bottom,
        };
        let mut font = plot::font(style.size, style.color).pos(Pos::new(h_pos, v_pos));
        if style.vertical {
            font = font.transform(FontTransform::Rotate270);
        }
        let at = (x.round() as i32, y.round() as i32);
        self.draw_with_plotters(|root| {
            root.draw_text(text, &font, at)?;
            Ok(())
        });
    }

    /// Write the image as an 8-bit RGB PNG.
    pub fn save_png(&self, path: impl AsRef<Path>) -> io::Result<()> {
        let file = BufWriter::new(File::create(path)?);
        let mut encoder = png::Encoder::new(file, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(io::Error::other)?;
        writer
            .write_image_data(&self.pixels)
            .map_err(io::Error::other)?;
        writer.finish().map_err(io::Error::other)
    }
}

/// Parameter range [ta, tb] within [0, 1] of the segment (x0, y0) + t·(dx, dy)
/// that lies inside `bounds` = [x_min, y_min, x_max, y_max] (Liang–Barsky).
fn visible_part(x0: f64, y0: f64, dx: f64, dy: f64, bounds: [f64; 4]) -> Option<(f64, f64)> {
    let [x_min, y_min, x_max, y_max] = bounds;
    let (mut ta, mut tb) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, x0 - x_min),
        (dx, x_max - x0),
        (-dy, y0 - y_min),
        (dy, y_max - y0),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            ta = ta.max(q / p);
        } else {
            tb = tb.min(q / p);
        }
    }
    (ta <= tb).then_some((ta, tb))
}
