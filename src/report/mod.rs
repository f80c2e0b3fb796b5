//! Figures for the simulator's reports, written as PNG files with no system
//! fonts or plotting libraries (CI machines have neither).
//!
//! - [`canvas`]: an RGB raster with drawing primitives and PNG output;
//! - [`font`]: the embedded 5x7 bitmap font;
//! - [`color`]: colours, the qualitative palette and colour maps;
//! - [`charts`]: line charts, bar charts, particle scenes and field plots in
//!   data coordinates, with nice axis ticks, labels and legends.

pub mod canvas;
pub mod charts;
pub mod color;
pub mod font;
pub mod output;

pub use canvas::{Canvas, HAlign, TextStyle, VAlign};
pub use charts::{
    nice_range, nice_step, nice_ticks, BarChart, FieldPlot, Figure, LineChart, ParticleScene,
    PlotArea, Ticks,
};
pub use color::{ColorMap, Rgb};

#[cfg(test)]
mod tests;
