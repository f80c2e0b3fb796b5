//! Draws every figure type, writes it as PNG, decodes it back and checks
//! that the expected pixels carry the expected colours.

use std::fs::File;
use std::path::PathBuf;

use super::canvas::{Canvas, HAlign, TextStyle, VAlign};
use super::charts::{
    nice_range, nice_ticks, BarChart, FieldPlot, Figure, LineChart, ParticleScene,
};
use super::color::{self, ColorMap, Rgb};
use super::plot;

/// A decoded RGB image.
struct Image {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Image {
    fn at(&self, x: f64, y: f64) -> Rgb {
        let (x, y) = (x.floor() as usize, y.floor() as usize);
        let i = (y * self.width as usize + x) * 3;
        Rgb(self.pixels[i], self.pixels[i + 1], self.pixels[i + 2])
    }
}

/// A fresh file path per test, so tests running in parallel never share one.
fn temp_png(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("silo-report-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}.png"))
}

fn round_trip(canvas: &Canvas, name: &str) -> Image {
    let path = temp_png(name);
    canvas.save_png(&path).unwrap();
    let decoder = png::Decoder::new(File::open(&path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    pixels.truncate(info.buffer_size());
    std::fs::remove_file(&path).unwrap();
    Image {
        width: info.width,
        height: info.height,
        pixels,
    }
}

fn figure_round_trip(figure: &Figure, name: &str) -> Image {
    let image = round_trip(&figure.canvas, name);
    assert_eq!(
        (image.width, image.height),
        (figure.canvas.width(), figure.canvas.height())
    );
    image
}

fn distance(a: Rgb, b: Rgb) -> f64 {
    let d = |p: u8, q: u8| (p as f64 - q as f64).powi(2);
    (d(a.0, b.0) + d(a.1, b.1) + d(a.2, b.2)).sqrt()
}

/// Whether some pixel within one pixel of (x, y) is nearer `color` than
/// `background`: anti-aliasing may leave no exact match on a thin line.
fn near_color(image: &Image, x: f64, y: f64, color: Rgb, background: Rgb) -> bool {
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            let p = image.at(x + dx as f64, y + dy as f64);
            distance(p, color) < distance(p, background)
        })
    })
}

fn count_not(image: &Image, x0: u32, y0: u32, x1: u32, y1: u32, background: Rgb) -> usize {
    let mut count = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            if image.at(x as f64, y as f64) != background {
                count += 1;
            }
        }
    }
    count
}

#[test]
fn embedded_font_measures_and_inks_text() {
    let narrow = plot::text_width("iii", 15.0);
    let wide = plot::text_width("WWW", 15.0);
    assert!(narrow > 3.0 && wide > 2.0 * narrow, "{narrow} vs {wide}");
    assert!((plot::text_width("WWW", 30.0) - 2.0 * wide).abs() <= 2.0);
    assert_eq!(plot::text_width("", 15.0), 0.0);
    // Antialiased: the text leaves partly covered pixels, not just ink and paper.
    let mut canvas = Canvas::new(80, 30, Rgb::WHITE);
    canvas.text(5.0, 5.0, "silo 0.25", &TextStyle::new(15.0, Rgb::BLACK));
    let mut shades = std::collections::BTreeSet::new();
    for y in 0..30 {
        for x in 0..80 {
            shades.insert(canvas.pixel(x, y).unwrap().0);
        }
    }
    assert!(shades.len() > 10, "{} grey levels", shades.len());
}

#[test]
fn canvas_primitives_land_where_asked() {
    let red = Rgb(220, 20, 20);
    let mut canvas = Canvas::new(120, 80, Rgb::WHITE);
    canvas.line(10.0, 20.5, 110.0, 20.5, 1.0, red);
    canvas.fill_circle(60.0, 50.0, 8.0, Rgb::BLACK);
    canvas.fill_polygon(&[(5.0, 75.0), (30.0, 75.0), (5.0, 50.0)], Rgb::GREY);
    canvas.fill_rect(100.0, 60.0, 10.0, 10.0, red);
    let image = round_trip(&canvas, "primitives");
    assert_eq!((image.width, image.height), (120, 80));
    assert_eq!(image.at(50.0, 20.0), red);
    assert_eq!(
        image.at(50.0, 22.0),
        Rgb::WHITE,
        "a 1-pixel line stays 1 pixel wide"
    );
    assert_eq!(image.at(60.0, 50.0), Rgb::BLACK);
    assert_eq!(image.at(60.0, 60.0), Rgb::WHITE);
    assert_eq!(image.at(10.0, 70.0), Rgb::GREY, "inside the triangle");
    assert_eq!(image.at(28.0, 55.0), Rgb::WHITE, "outside the hypotenuse");
    assert_eq!(image.at(100.0, 60.0), red);
    assert_eq!(
        image.at(110.0, 70.0),
        Rgb::WHITE,
        "rectangle ends before x + w"
    );
}

#[test]
fn clipping_keeps_drawing_inside() {
    let mut canvas = Canvas::new(50, 50, Rgb::WHITE);
    canvas.set_clip(10.0, 10.0, 20.0, 20.0);
    canvas.fill_rect(0.0, 0.0, 50.0, 50.0, Rgb::BLACK);
    canvas.reset_clip();
    canvas.fill_rect(45.0, 45.0, 5.0, 5.0, Rgb::BLACK);
    assert_eq!(canvas.pixel(5, 5), Some(Rgb::WHITE));
    assert_eq!(canvas.pixel(15, 15), Some(Rgb::BLACK));
    assert_eq!(canvas.pixel(30, 15), Some(Rgb::WHITE));
    assert_eq!(canvas.pixel(47, 47), Some(Rgb::BLACK));
    assert_eq!(canvas.pixel(50, 0), None);
}

#[test]
fn text_is_anchored_and_rotated() {
    let mut canvas = Canvas::new(200, 120, Rgb::WHITE);
    let right = TextStyle::new(16.0, Rgb::BLACK).align(HAlign::Right, VAlign::Top);
    canvas.text(150.0, 10.0, "0.25", &right);
    let up = TextStyle::new(16.0, Rgb::BLACK)
        .align(HAlign::Centre, VAlign::Top)
        .vertical();
    canvas.text(20.0, 70.0, "WWW", &up);
    let image = round_trip(&canvas, "text");
    let width = plot::text_width("0.25", 16.0) as u32;
    assert!(count_not(&image, 150 - width, 4, 150, 28, Rgb::WHITE) > 20);
    assert_eq!(
        count_not(&image, 151, 0, 200, 40, Rgb::WHITE),
        0,
        "nothing right of the anchor"
    );
    // Rotated text lies right of its anchor (its top is on the left) and runs up and down.
    let length = plot::text_width("WWW", 16.0) as u32;
    let (top, bottom) = (70 - length / 2, 70 + length / 2);
    assert!(count_not(&image, 16, top, 40, bottom, Rgb::WHITE) > 40);
    assert_eq!(count_not(&image, 0, 40, 14, 120, Rgb::WHITE), 0);
    assert_eq!(count_not(&image, 40, 40, 100, 120, Rgb::WHITE), 0);
    assert_eq!(count_not(&image, 0, bottom + 2, 100, 120, Rgb::WHITE), 0);
}

#[test]
fn ticks_are_nice_and_cleanly_labelled() {
    let ticks = nice_ticks(0.0, 10.0, 5);
    assert_eq!(ticks.values, vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
    assert_eq!(ticks.labels, vec!["0", "2", "4", "6", "8", "10"]);
    let tenths = nice_ticks(-0.31, 0.3, 7);
    assert_eq!(
        tenths.labels,
        vec!["-0.3", "-0.2", "-0.1", "0", "0.1", "0.2", "0.3"]
    );
    let tiny = nice_ticks(0.0, 5e-5, 5);
    assert_eq!(tiny.labels[1], "1e-5");
    let big = nice_ticks(0.0, 3e5, 3);
    assert_eq!(big.labels, vec!["0", "1e5", "2e5", "3e5"]);
    assert_eq!(nice_range(0.3, 9.7, 5), (0.0, 10.0));
    // A flat or empty range still gives an axis.
    assert!(nice_ticks(5.0, 5.0, 5).values.len() >= 2);
    assert!(nice_ticks(f64::NAN, 1.0, 5).values.len() >= 2);
}

#[test]
fn line_chart_draws_each_series_in_its_colour() {
    let x = [0.0, 1.0, 2.0, 3.0, 4.0];
    let mut chart = LineChart::new("Pressure", "time (s)", "p (Pa)");
    chart.series("s1", &x, &[1.0; 5]);
    chart.series("s2", &x, &[3.0, 3.0, f64::NAN, 3.0, 3.0]);
    chart.y_range(0.0, 4.0).markers(true);
    let figure = chart.render();
    let image = figure_round_trip(&figure, "line");
    assert_eq!((image.width, image.height), (900, 540));
    let area = figure.area;
    assert_eq!((area.y_min, area.y_max), (0.0, 4.0));
    let (first, second) = (color::qualitative(0), color::qualitative(1));
    // Markers sit exactly on data points and are solid in the middle.
    let (px, py) = area.to_pixel(1.0, 1.0);
    assert_eq!(image.at(px, py), first);
    let (px, py) = area.to_pixel(3.0, 3.0);
    assert_eq!(image.at(px, py), second);
    // Between markers the line itself passes through.
    let (px, py) = area.to_pixel(0.5, 1.0);
    assert!(near_color(&image, px, py, first, Rgb::WHITE));
    let (px, py) = area.to_pixel(0.5, 2.0);
    assert!(!near_color(&image, px, py, first, Rgb::WHITE));
    // The NaN at x = 2 breaks the second line around it.
    let (px, py) = area.to_pixel(1.5, 3.0);
    assert!(!near_color(&image, px, py, second, Rgb::WHITE));
    // The legend, right of the plot, has ink in both series colours.
    let legend_left = area.right as u32 + 2;
    let has = |c: Rgb| {
        (legend_left..image.width).any(|x| (0..100).any(|y| image.at(x as f64, y as f64) == c))
    };
    assert!(has(first) && has(second));
}

#[test]
fn line_chart_labels_render() {
    let mut chart = LineChart::new("A title", "x label", "");
    chart.series("", &[0.0, 1.0], &[0.0, 1.0]);
    let figure = chart.render();
    let image = figure_round_trip(&figure, "labels");
    let area = figure.area;
    let below = count_not(
        &image,
        area.left as u32,
        area.bottom as u32 + 2,
        area.right as u32,
        image.height,
        Rgb::WHITE,
    );
    assert!(below > 100, "tick labels and x label under the plot");
    assert!(
        count_not(&image, 0, 0, image.width, area.top as u32 - 1, Rgb::WHITE) > 50,
        "title"
    );
    assert!(
        count_not(
            &image,
            0,
            area.top as u32,
            area.left as u32 - 6,
            area.bottom as u32,
            Rgb::WHITE
        ) > 20
    );
}

#[test]
fn bar_chart_bars_reach_their_values() {
    let mut chart = BarChart::new("Bars", "segment", "p (Pa)");
    chart.categories(&["s1", "s2", "s3"]);
    chart
        .group("case A", &[10.0, 20.0, f64::NAN])
        .group("case B", &[5.0, -5.0, 15.0]);
    let figure = chart.render();
    let image = figure_round_trip(&figure, "bars");
    let area = figure.area;
    let (a, b) = (color::qualitative(0), color::qualitative(1));
    assert!(area.y_min < -5.0 && area.y_max >= 20.0);
    // Group A's bar of category 1 sits left of the category centre.
    let (px, py) = area.to_pixel(1.0 - 0.2, 10.0);
    assert_eq!(image.at(px, py), a);
    let (px, py) = area.to_pixel(1.0 - 0.2, 21.0);
    assert_ne!(image.at(px, py), a, "bar stops at its value");
    // Group B's negative bar hangs below zero.
    let (px, py) = area.to_pixel(1.0 + 0.2, -2.5);
    assert_eq!(image.at(px, py), b);
    // The NaN slot is empty.
    let (px, py) = area.to_pixel(2.0 - 0.2, 1.0);
    assert_ne!(image.at(px, py), a);
}

#[test]
fn particle_scene_colours_by_tag_with_equal_aspect() {
    let mut scene = ParticleScene::new("Silo");
    scene.particles(&[0.02, 0.08], &[0.05, 0.25], &[0.01, 0.01], &[0, 1]);
    scene.wall(&[(0.0, 0.3), (0.0, 0.0), (0.1, 0.0), (0.1, 0.3)]);
    scene.view(-0.01, 0.11, -0.01, 0.31).max_size(600, 600);
    let figure = scene.render();
    let image = figure_round_trip(&figure, "scene");
    let area = figure.area;
    assert!(image.width <= 620 && image.height <= 600);
    let x_scale = (area.right - area.left) / (area.x_max - area.x_min);
    let z_scale = (area.bottom - area.top) / (area.y_max - area.y_min);
    assert!(
        (x_scale - z_scale).abs() < 1e-9 * x_scale,
        "{x_scale} vs {z_scale}"
    );
    let (px, py) = area.to_pixel(0.02, 0.05);
    assert_eq!(image.at(px, py), color::LAYERS[0]);
    let (px, py) = area.to_pixel(0.08, 0.25);
    assert_eq!(image.at(px, py), color::LAYERS[1]);
    // Radius 0.01 m: a point 0.015 m from the centre is outside the disc.
    let (px, py) = area.to_pixel(0.08 + 0.015, 0.25);
    assert_eq!(image.at(px, py), Rgb::WHITE);
    // The wall is drawn dark on top.
    let (px, py) = area.to_pixel(0.0, 0.15);
    assert!(near_color(&image, px, py, Rgb::BLACK, Rgb::WHITE));
}

#[test]
fn field_plot_maps_values_and_colour_bar_ends() {
    let values = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let mut field = FieldPlot::new("Field", (3, 2), (0.0, 0.0), (0.1, 0.1), &values);
    field.color_bar_label("p (Pa)");
    let figure = field.render();
    let image = figure_round_trip(&figure, "field");
    let area = figure.area;
    // Cell (ix = 1, iz = 1) holds 4 of 0..5, its centre is at (0.15, 0.15).
    let (px, py) = area.to_pixel(0.15, 0.15);
    assert_eq!(image.at(px, py), ColorMap::Viridis.at(0.8));
    let (px, py) = area.to_pixel(0.05, 0.05);
    assert_eq!(image.at(px, py), ColorMap::Viridis.at(0.0));
    let bar = figure.color_bar.expect("field plots have a colour bar");
    let middle = (bar.left + bar.right) / 2.0;
    assert_eq!(image.at(middle, bar.bottom), ColorMap::Viridis.at(0.0));
    assert_eq!(image.at(middle, bar.top), ColorMap::Viridis.at(1.0));
    // Colour bar tick labels are drawn to its right.
    let labels = count_not(
        &image,
        bar.right as u32 + 2,
        bar.top as u32,
        image.width,
        bar.bottom as u32,
        Rgb::WHITE,
    );
    assert!(labels > 50);
}

#[test]
fn all_nan_field_draws_only_background() {
    let values = [f64::NAN; 12];
    let mut field = FieldPlot::new("Empty", (4, 3), (0.0, 0.0), (0.1, 0.1), &values);
    field.vectors(&values, &values);
    let figure = field.render();
    let image = figure_round_trip(&figure, "nan");
    let area = figure.area;
    let (x0, y0) = (area.left as u32 + 1, area.top as u32 + 1);
    assert_eq!(
        count_not(
            &image,
            x0,
            y0,
            area.right as u32,
            area.bottom as u32,
            Rgb::WHITE
        ),
        0
    );
}

#[test]
fn field_arrows_point_along_the_vectors() {
    let values = [1.0; 4];
    let mut field = FieldPlot::new("", (2, 2), (0.0, 0.0), (0.1, 0.1), &values);
    // Every cell flows to +x; white arrows on a single colour.
    field.vectors(&[1.0; 4], &[0.0; 4]).arrow_color(Rgb::WHITE);
    let figure = field.render();
    let image = figure_round_trip(&figure, "arrows");
    let area = figure.area;
    let (cx, cy) = area.to_pixel(0.05, 0.05);
    let cell = (area.right - area.left) / 2.0;
    let white_at = |dx: f64, dy: f64| {
        near_color(
            &image,
            cx + dx * cell,
            cy + dy * cell,
            Rgb::WHITE,
            ColorMap::Viridis.at(0.5),
        )
    };
    assert!(white_at(0.0, 0.0) && white_at(0.3, 0.0) && white_at(-0.3, 0.0));
    assert!(
        !white_at(0.0, 0.3) && !white_at(0.0, -0.3),
        "horizontal arrow has no vertical extent"
    );
}

#[test]
fn far_off_data_and_tiny_images_do_not_hang_or_panic() {
    let mut chart = LineChart::new("t", "x", "y");
    chart
        .series("far", &[0.0, 1.0, 2.0], &[0.5, 1e12, -1e15])
        .y_range(0.0, 1.0);
    let start = std::time::Instant::now();
    let figure = chart.render();
    assert!(
        start.elapsed().as_secs() < 5,
        "clipping keeps far-off segments cheap"
    );
    let (px, py) = figure.area.to_pixel(0.0, 0.5);
    assert!(near_color(
        &round_trip(&figure.canvas, "far"),
        px,
        py,
        color::qualitative(0),
        Rgb::WHITE
    ));
    chart.size(10, 10).render();
    BarChart::new("", "", "").size(5, 5).render();
    ParticleScene::new("").max_size(3, 3).render();
    FieldPlot::new("", (0, 0), (0.0, 0.0), (0.1, 0.1), &[]).render();
}

#[test]
fn figures_are_byte_stable_for_the_same_input() {
    let png_bytes = |figure: &Figure, name: &str| {
        let path = temp_png(name);
        figure.save_png(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
    };
    let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
    let y: Vec<f64> = x.iter().map(|t| (3.0 * t).sin()).collect();
    let mut chart = LineChart::new("stable", "t (s)", "y");
    chart.series("sin", &x, &y);
    let mut bars = BarChart::new("stable", "segment", "p (Pa)");
    bars.group("a", &[1.0, 2.0, 3.0]);
    let mut scene = ParticleScene::new("stable");
    scene.particles(&[0.0, 0.05], &[0.0, 0.05], &[0.01, 0.02], &[0, 1]);
    let renders: [(&str, &dyn Fn() -> Figure); 3] = [
        ("stable_line", &|| chart.render()),
        ("stable_bar", &|| bars.render()),
        ("stable_scene", &|| scene.render()),
    ];
    for (name, render) in renders {
        let first = png_bytes(&render(), &format!("{name}_1"));
        assert_eq!(first, png_bytes(&render(), &format!("{name}_2")), "{name}");
    }
}

#[test]
fn axes_put_grid_lines_ticks_and_labels_at_the_tick_values() {
    // Plotters draws the axes at our tick values: they must land where the plot area says.
    let mut chart = LineChart::new("", "x", "y");
    chart.series("", &[0.0, 20.0], &[0.0, 0.0]);
    chart.x_range(0.0, 20.0).y_range(0.0, 20.0);
    let figure = chart.render();
    let image = figure_round_trip(&figure, "axes");
    let area = figure.area;
    let grid = Rgb(228, 228, 228);
    // 10 is a multiple of every nice step this axis can get (1, 2, 5, 10); 10.5 of none.
    let (px, py) = area.to_pixel(3.3, 10.0);
    assert!(
        near_color(&image, px, py, grid, Rgb::WHITE),
        "grid at y = 10"
    );
    let (px, py) = area.to_pixel(3.3, 10.5);
    assert_eq!(image.at(px, py), Rgb::WHITE, "no grid between ticks");
    let (px, py) = area.to_pixel(10.0, 13.3);
    assert!(
        near_color(&image, px, py, grid, Rgb::WHITE),
        "grid at x = 10"
    );
    // The tick mark under the frame and its label below it.
    let x = area.to_pixel(10.0, 0.0).0;
    assert!(near_color(
        &image,
        x,
        area.bottom + 4.0,
        Rgb::BLACK,
        Rgb::WHITE
    ));
    let label = count_not(
        &image,
        x as u32 - 12,
        area.bottom as u32 + 8,
        x as u32 + 12,
        area.bottom as u32 + 30,
        Rgb::WHITE,
    );
    assert!(label > 20, "label under the tick: {label} inked pixels");
    let (mid_x, _) = area.to_pixel(10.5, 0.0);
    assert!(!near_color(
        &image,
        mid_x,
        area.bottom + 4.0,
        Rgb::BLACK,
        Rgb::WHITE
    ));
}
