//! Prototype: two of silo-dem's figures drawn with plotters (bitmap backend, ab_glyph text from
//! an embedded DejaVu Sans), timed. Data are synthetic but of the default run's sizes.
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::time::Instant;

const FONT: &[u8] = include_bytes!("DejaVuSans.ttf");

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn save(path: &str, buf: &[u8], w: u32, h: u32) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(buf).unwrap();
}

/// Flow pattern: discs at their true radius in two-colour layers, the silo outline, a title.
fn flow_pattern(path: &str, n: usize) {
    let (w, h) = (525u32, 800u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).unwrap();
        let (half, height, hopper) = (0.2, 0.7, 0.17);
        let mut chart = ChartBuilder::on(&root)
            .caption("t = 1.00 s (prototype)", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(-half - 0.01..half + 0.01, -0.02..height + 0.01)
            .unwrap();
        chart.configure_mesh().disable_mesh().draw().unwrap();
        let mut rng = Lcg(7);
        let px_per_m = (h as f64 - 70.0) / (height + 0.03);
        let discs: Vec<(f64, f64, f64, usize)> = (0..n)
            .map(|_| {
                let x = (rng.next() - 0.5) * 2.0 * (half - 0.004);
                let z = hopper + rng.next() * (height - hopper - 0.1);
                let r = 0.0025 + 0.001 * rng.next();
                (x, z, r, ((z - hopper) / 0.05) as usize % 2)
            })
            .collect();
        chart
            .draw_series(discs.iter().map(|&(x, z, r, layer)| {
                let c = if layer == 0 { RGBColor(40, 90, 200) } else { RGBColor(230, 160, 30) };
                Circle::new((x, z), (r * px_per_m).max(1.0) as i32, c.filled())
            }))
            .unwrap();
        let outline = vec![(-half, height), (-half, hopper), (-0.015, 0.0), (0.015, 0.0), (half, hopper), (half, height)];
        chart.draw_series(LineSeries::new(outline, BLACK.stroke_width(2))).unwrap();
        root.present().unwrap();
    }
    save(path, &buf, w, h);
}

/// Pressure per segment over time: ten lines, legend, axis labels and ticks.
fn lines(path: &str) {
    let (w, h) = (900u32, 540u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).unwrap();
        let mut chart = ChartBuilder::on(&root)
            .caption("left hopper wall pressure per segment", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..4.3, 0.0..3000.0)
            .unwrap();
        chart.configure_mesh().x_desc("t (s)").y_desc("pressure (Pa)").draw().unwrap();
        for s in 0..10 {
            let pts: Vec<(f64, f64)> = (0..86)
                .map(|i| {
                    let t = i as f64 * 0.05;
                    (t, (300.0 * (s + 1) as f64) * (1.0 - t / 5.0) * (1.0 + 0.1 * (7.0 * t + s as f64).sin()))
                })
                .collect();
            let c = Palette99::pick(s).to_rgba();
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .unwrap()
                .label(format!("s{}", s + 1))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().unwrap();
        root.present().unwrap();
    }
    save(path, &buf, w, h);
}

fn main() {
    register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| "font").unwrap();
    let out = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let reps = 30;
    let mut fp = f64::MAX;
    for _ in 0..reps { let t = Instant::now(); flow_pattern(&format!("{out}/flow_pattern_plotters.png"), 4000); fp = fp.min(t.elapsed().as_secs_f64()); }
    let mut li = f64::MAX;
    for _ in 0..reps { let t = Instant::now(); lines(&format!("{out}/lines_plotters.png")); li = li.min(t.elapsed().as_secs_f64()); }
    println!("min of {reps}: flow pattern 4000 discs: {:.1} ms; line chart 10 series: {:.1} ms", fp * 1e3, li * 1e3);
}
