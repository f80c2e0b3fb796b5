//! The bridge to `plotters`: the embedded font, text measurement, and drawing with plotters
//! straight into a [`Canvas`]'s pixels (its bitmap backend over our RGB buffer, no copy).

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, IntoDrawingArea, IntoFont, RGBColor};
use plotters::style::{register_font, FontStyle};

use super::canvas::Canvas;
use super::color::Rgb;

/// DejaVu Sans 2.37, unmodified (licence: `assets/fonts/LICENSE-DejaVu.txt`), embedded so that
/// figures need no system font (CI machines have none).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// The whole image as a plotters drawing area.
pub type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// What a plotters drawing step returns; errors are logged by [`Canvas::draw_with_plotters`].
pub type DrawResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            log::error!("the embedded figure font could not be read: figures will have no text");
        }
    });
}

pub fn color(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// The embedded font at `size` pixels (ascent to descent) in `c`.
pub fn font(size: f64, c: Rgb) -> plotters::style::TextStyle<'static> {
    register();
    (FAMILY, size).into_font().color(&color(c))
}

/// Width in pixels of `text` at `size`, by the font's advances.
pub fn text_width(text: &str, size: f64) -> f64 {
    register();
    let font = (FAMILY, size).into_font();
    font.box_size(text)
        .map(|(w, _)| w as f64)
        .unwrap_or(0.6 * size * text.len() as f64)
}

impl Canvas {
    /// Runs `draw` with plotters on this canvas's pixels. Plotters ignores the clip rectangle.
    /// A drawing error (none is expected from an in-memory bitmap) is logged, not raised, so a
    /// figure never stops a run.
    pub fn draw_with_plotters(&mut self, draw: impl FnOnce(&Root) -> DrawResult) {
        let (width, height) = (self.width(), self.height());
        if width == 0 || height == 0 {
            return;
        }
        let root =
            BitMapBackend::with_buffer(self.pixels_mut(), (width, height)).into_drawing_area();
        let result = draw(&root).and_then(|()| root.present().map_err(Into::into));
        if let Err(e) = result {
            log::error!("drawing a figure: {e}");
        }
    }
}
