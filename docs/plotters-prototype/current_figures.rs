//! Times silo-dem's own figure stack on the same synthetic data as the plotters prototype.
use silo_dem::config::Config;
use silo_dem::silo_figures::{flow_pattern_png, lines_png, ParticleFrame};
use silo_dem::scenario::silo::SiloLayout;
use std::path::Path;
use std::time::Instant;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn main() {
    let out = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let layout = SiloLayout::new(&Config::paper());
    let (half, height, hopper) = (0.5 * layout.width, layout.height, layout.hopper_height);
    let mut rng = Lcg(7);
    let mut frame = ParticleFrame { time: 1.0, label: "t = 1.00 s (current stack)".into(), ..Default::default() };
    for _ in 0..4000 {
        let z = hopper + rng.next() * (height - hopper - 0.1);
        frame.x.push((rng.next() - 0.5) * 2.0 * (half - 0.004));
        frame.z.push(z);
        frame.radius.push(0.0025 + 0.001 * rng.next());
        frame.layer.push(((z - hopper) / 0.05) as usize % 2);
    }
    let x: Vec<f64> = (0..86).map(|i| i as f64 * 0.05).collect();
    let series: Vec<(String, Vec<f64>)> = (0..10)
        .map(|s| (format!("s{}", s + 1), x.iter().map(|t| 300.0 * (s + 1) as f64 * (1.0 - t / 5.0) * (1.0 + 0.1 * (7.0 * t + s as f64).sin())).collect()))
        .collect();
    let reps = 30;
    let mut fp = f64::MAX;
    for _ in 0..reps { let t = Instant::now(); flow_pattern_png(&Path::new(&out).join("flow_pattern_current.png"), &layout, &frame).unwrap(); fp = fp.min(t.elapsed().as_secs_f64()); }
    let mut li = f64::MAX;
    for _ in 0..reps { let t = Instant::now(); lines_png(&Path::new(&out).join("lines_current.png"), "left hopper wall pressure per segment", "t (s)", "pressure (Pa)", &x, &series, false).unwrap(); li = li.min(t.elapsed().as_secs_f64()); }
    println!("min of {reps}: flow pattern 4000 discs: {:.1} ms; line chart 10 series: {:.1} ms", fp * 1e3, li * 1e3);
}
