//! `low_speed_cells.png`: the reference low-speed cells of every case side by side (the
//! counted region grey, the low-speed cells dark red, cells not counted white), so that where
//! the zones differ (above the insert, in the hopper corners, near the walls) can be seen.

use std::path::Path;

use crate::report::{Canvas, HAlign, Rgb, TextStyle, VAlign};

use super::low_speed_zone::{
    LowSpeedZone, CELL_FLOWING, CELL_LOW_SPEED, GRIDS_M, REFERENCE, THRESHOLDS,
};

/// The figure's sizes in pixels: a map cell, the gap before every panel (and after the last),
/// the margins above (title, panel labels) and below (the percentages).
struct Layout {
    cell: u32,
    gap: u32,
    top: u32,
    bottom: u32,
}

impl Layout {
    /// The left edge of panel `k` when every panel is `panel_w` wide (with `k` the panel
    /// count: the figure's width).
    fn panel_left(&self, k: u32, panel_w: u32) -> u32 {
        self.gap + k * (panel_w + self.gap)
    }
}

const LAYOUT: Layout = Layout {
    cell: 8,
    gap: 24,
    top: 60,
    bottom: 40,
};
const LOW: Rgb = Rgb(160, 20, 30);
const FLOWING: Rgb = Rgb(200, 200, 200);

/// Draws the panels (label, zone) left to right.
pub fn low_speed_cells_png(path: &Path, panels: &[(String, &LowSpeedZone)]) -> std::io::Result<()> {
    let nx = panels.iter().map(|p| p.1.map_nx).max().unwrap_or(1).max(1) as u32;
    let nz = panels.iter().map(|p| p.1.map_nz).max().unwrap_or(1).max(1) as u32;
    let Layout {
        cell, top, bottom, ..
    } = LAYOUT;
    let panel_w = nx * cell;
    let width = LAYOUT.panel_left(panels.len().max(1) as u32, panel_w);
    let height = top + nz * cell + bottom;
    let mut canvas = Canvas::new(width, height, Rgb::WHITE);
    let ink = TextStyle::new(16.0, Rgb::BLACK);
    canvas.text(
        LAYOUT.gap as f64,
        8.0,
        &format!(
            "low-speed cells (< {:.0} % of outlet speed, {:.2} m grid; red), counted region grey",
            100.0 * THRESHOLDS[REFERENCE.1],
            GRIDS_M[REFERENCE.0]
        ),
        &ink,
    );
    for (k, (label, zone)) in panels.iter().enumerate() {
        let x0 = LAYOUT.panel_left(k as u32, panel_w);
        let map_bottom = top + nz * cell;
        for iz in 0..zone.map_nz {
            for ix in 0..zone.map_nx {
                let color = match zone.map[iz * zone.map_nx + ix] {
                    CELL_LOW_SPEED => LOW,
                    CELL_FLOWING => FLOWING,
                    _ => continue,
                };
                canvas.fill_rect(
                    (x0 + ix as u32 * cell) as f64,
                    (map_bottom - (iz as u32 + 1) * cell) as f64,
                    cell as f64,
                    cell as f64,
                    color,
                );
            }
        }
        canvas.rect_outline(
            x0 as f64,
            top as f64,
            (zone.map_nx as u32 * cell) as f64,
            (nz * cell) as f64,
            1.0,
            Rgb::GREY,
        );
        let centre = x0 as f64 + 0.5 * panel_w as f64;
        canvas.text(
            centre,
            (top - 6) as f64,
            label,
            &TextStyle::new(11.0, Rgb::BLACK).align(HAlign::Centre, VAlign::Bottom),
        );
        canvas.text(
            centre,
            (map_bottom + 6) as f64,
            &format!("{:.1} %", 100.0 * zone.reference().unwrap_or(0.0)),
            &TextStyle::new(16.0, Rgb::BLACK).align(HAlign::Centre, VAlign::Top),
        );
    }
    canvas.save_png(path)
}
