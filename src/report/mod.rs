//! Figures for the simulator's reports, written as PNG files with `plotters`
//! (bitmap backend) and a font embedded in the binary: no system font or
//! library is needed (CI machines have neither).
//!
//! - [`canvas`]: an RGB raster with antialiased drawing primitives and PNG output;
//! - [`plot`]: the bridge to plotters (the embedded font, text measurement);
//! - [`color`]: colours, the qualitative palette and colour maps;
//! - [`charts`]: line charts, bar charts, particle scenes and field plots in
//!   data coordinates, with nice axis ticks, labels and legends.

pub mod canvas;
pub mod charts;
pub mod color;
pub mod plot;

pub use canvas::{Canvas, HAlign, TextStyle, VAlign};
pub use charts::{
    nice_range, nice_step, nice_ticks, BarChart, FieldPlot, Figure, LineChart, ParticleScene,
    PlotArea, Ticks,
};
pub use color::{ColorMap, Rgb};

#[cfg(test)]
mod tests;
