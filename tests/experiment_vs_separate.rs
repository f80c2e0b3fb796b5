//! Proof that live equals separate (issue #16): a sweep over three insert heights at 60° in
//! one recirculating run measures, at every step, the same steady discharge rate as a
//! separate recirculating run at that height: |Δ| ≤ 2.5 σ_combined, σ_combined = √(σ₁² + σ₂²)
//! with each σ the batch-means standard error of its window. The separate run at the first
//! height starts from the very fill the sweep starts from; the others from their own fill
//! (made, as `simulate` does, with the insert at that height). Also printed: the settling
//! time after each move, the time until the running mean of the rate since the insert
//! arrived enters the separate run's band (±2.5 σ_combined) and stays in it to the window's end.
//!
//! The suite runs a reduced silo (0.2 m wide, 600 spheres); `paper_silo_sweep_equals_separate_runs`
//! (ignored; `cargo test --release --test experiment_vs_separate -- --ignored --nocapture`)
//! runs the paper's 0.4 m silo with 1,500 spheres and the default insert speed, the figures
//! of docs/experiments.md.

use std::time::Instant;

use silo_dem::config::Config;
use silo_dem::experiment::{measure::Window, run_experiment, ExperimentOptions, Plan, StepResult};
use silo_dem::measure;
use silo_dem::report::{color, LineChart};
use silo_dem::simulate::Run;

struct Setup {
    /// Names the figure, target/test-out/live_vs_separate_{name}.png.
    name: &'static str,
    start_up: &'static str,
    heights: &'static [f64],
    first_settle_s: f64,
    settle_s: f64,
    hold_s: f64,
}

const REDUCED: Setup = Setup {
    name: "reduced",
    start_up: "  silo.width_m: 0.2
  silo.outlet_width_m: 0.05
  insert.base_radius_m: 0.02
  insert.max_translation_speed_m_per_s: 0.05
  particles.count: 600
  discharge.rate_window_s: 0.2
  measure.output_interval_s: 0.025
  solver.threads: 1
",
    heights: &[0.03, 0.045, 0.06],
    first_settle_s: 0.3,
    settle_s: 0.3,
    hold_s: 0.6,
};

const PAPER: Setup = Setup {
    name: "paper",
    start_up: "  particles.count: 1500
  solver.threads: 1
",
    heights: &[0.04, 0.06, 0.08],
    first_settle_s: 0.5,
    settle_s: 0.5,
    hold_s: 1.5,
};

/// A separate recirculating run at `height`: discard `warm_up_s` after the plug is removed,
/// measure for `hold_s` with the same window as the sweep's.
/// Returns the step record, the wall seconds of the whole run and of its fill (a cached fill
/// only loads).
fn separate(config: &Config, height: f64, warm_up_s: f64, hold_s: f64) -> (StepResult, f64, f64) {
    let clock = Instant::now();
    let mut config = config.clone();
    config.insert.height_above_orifice_m = height;
    let mut run = Run::start(&config, |_, _| {}).unwrap();
    while run.silo.discharge_time() < warm_up_s - 1e-12 {
        run.step().unwrap();
    }
    let mut window = Window::open(&run);
    while run.silo.discharge_time() - window.t_start < hold_s - 1e-12 {
        if run.step().unwrap().is_some() {
            let row = run.rows.last().unwrap().clone();
            window.add(&run, &row);
        }
    }
    let result = window.close(&run, 0, &[], (0.0, 0.0));
    (result, clock.elapsed().as_secs_f64(), run.fill_wall_seconds)
}

fn compare(setup: &Setup) {
    let heights = setup.heights;
    let mut steps = format!(
        "steps:\n  - set: {{insert.height_above_orifice_m: {}}}\n    settle_s: {}\n",
        heights[0], setup.first_settle_s
    );
    for h in &heights[1..] {
        steps.push_str(&format!(
            "  - set: {{insert.height_above_orifice_m: {h}}}\n"
        ));
    }
    let text = format!(
        "settle_s: {}\nhold_s: {}\nset:\n  insert.vertex_angle_deg: 60\n  insert.height_above_orifice_m: {}\n{}{steps}",
        setup.settle_s, setup.hold_s, heights[0], setup.start_up
    );
    let plan = Plan::from_yaml_str(&text, std::path::Path::new(".")).unwrap();
    // The sweep's fill first (the first separate run reuses it from the cache), then the
    // sweep and the separate runs side by side.
    let _ = Run::start(&plan.config, |_, _| {}).unwrap();
    let (sweep, separate_runs) = std::thread::scope(|scope| {
        let sweep = scope.spawn(|| {
            let clock = Instant::now();
            let options = ExperimentOptions::default();
            let e = run_experiment(&plan, &options, |_, _| {}, |_, _| {}).unwrap();
            (e, clock.elapsed().as_secs_f64())
        });
        let separate_runs: Vec<(StepResult, f64, f64)> = heights
            .iter()
            .enumerate()
            .map(|(k, &h)| {
                let warm_up = if k == 0 {
                    setup.first_settle_s
                } else {
                    setup.settle_s
                };
                separate(&plan.config, h, warm_up, setup.hold_s)
            })
            .collect();
        (sweep.join().unwrap(), separate_runs)
    });
    let (experiment, sweep_wall) = sweep;
    println!("| height (m) | sweep (particles/s) | separate (particles/s) | Δ/σ | move (s) | settling (s) |");
    println!("|---|---|---|---|---|---|");
    let mut failures = Vec::new();
    let mut points = Vec::new();
    for (k, (step, (alone, _, _))) in experiment.steps.iter().zip(&separate_runs).enumerate() {
        assert!((step.height_above_orifice_m - heights[k]).abs() < 1e-12);
        assert!((alone.height_above_orifice_m - heights[k]).abs() < 1e-12);
        let (a, b) = (
            step.discharge_rate_particles_per_s,
            alone.discharge_rate_particles_per_s,
        );
        let sigma = (step.discharge_rate_se_particles_per_s.powi(2)
            + alone.discharge_rate_se_particles_per_s.powi(2))
        .sqrt();
        let ratio = (a - b).abs() / sigma;
        points.push((
            heights[k],
            (a, step.discharge_rate_se_particles_per_s),
            (b, alone.discharge_rate_se_particles_per_s),
        ));
        // Settling: the running mean since arrival, on a 0.01 s grid, enters the band for good.
        let silo = &experiment.run.silo;
        let grid: Vec<f64> = (1..)
            .map(|i| step.t_arrived_s + 0.01 * i as f64)
            .take_while(|t| *t <= step.t_end_s)
            .collect();
        let inside: Vec<bool> = grid
            .iter()
            .map(|&t| {
                let (mean, _) = measure::mean_rate(silo, step.t_arrived_s, t);
                (mean - b).abs() <= 2.5 * sigma
            })
            .collect();
        let settling = match inside.iter().rposition(|ok| !ok) {
            None => Some(0.0),
            Some(last_out) if last_out + 1 < grid.len() => {
                Some(grid[last_out + 1] - step.t_arrived_s)
            }
            _ => None,
        };
        println!(
            "| {:.3} | {a:.1} ± {:.1} | {b:.1} ± {:.1} | {ratio:.2} | {:.2} | {} |",
            heights[k],
            step.discharge_rate_se_particles_per_s,
            alone.discharge_rate_se_particles_per_s,
            step.t_arrived_s - step.t_set_s,
            settling.map_or("not within the window".to_string(), |s| format!("{s:.2}")),
        );
        if ratio.is_nan() || ratio > 2.5 {
            failures.push(format!("height {}: |Δ| = {ratio:.2} σ", heights[k]));
        }
    }
    let figure = std::path::PathBuf::from("target/test-out")
        .join(format!("live_vs_separate_{}.png", setup.name));
    draw(&points, &figure);
    println!("figure: {}", figure.display());
    let separate_wall: f64 = separate_runs.iter().map(|r| r.1).sum();
    let fills: Vec<String> = separate_runs
        .iter()
        .map(|r| format!("{:.1}", r.2))
        .collect();
    println!(
        "wall clock (machine shared, runs side by side): sweep {sweep_wall:.0} s (its fill cached), simulated {:.2} s; {} separate runs {separate_wall:.0} s, fills {} s",
        experiment.run.silo.discharge_time(),
        heights.len(),
        fills.join(", ")
    );
    assert!(
        failures.is_empty(),
        "live differs from separate: {failures:?}"
    );
}

/// (rate, standard error), particles/s.
type Rate = (f64, f64);

/// Steady rate per height, the sweep's and the separate runs' side by side (the separate runs
/// a little to the right so the bars do not cover each other), ±1 standard error bars.
fn draw(points: &[(f64, Rate, Rate)], path: &std::path::Path) {
    let offset = 0.04 * (points.last().unwrap().0 - points[0].0);
    let arms = [
        (
            "one live sweep",
            0.0,
            points.iter().map(|p| p.1).collect::<Vec<_>>(),
        ),
        (
            "separate runs",
            offset,
            points.iter().map(|p| p.2).collect(),
        ),
    ];
    let mut chart = LineChart::new(
        "one sweep vs separate runs, 60 deg insert (+/-1 std. error)",
        "insert height above the orifice (m)",
        "discharge rate (particles/s)",
    );
    for (name, dx, arm) in &arms {
        let x: Vec<f64> = points.iter().map(|p| p.0 + dx).collect();
        let y: Vec<f64> = arm.iter().map(|q| q.0).collect();
        chart.series(name, &x, &y);
    }
    let (low, high) = arms
        .iter()
        .flat_map(|a| a.2.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q.0 - q.1), hi.max(q.0 + q.1))
        });
    let pad = 0.1 * (high - low);
    chart.y_range(low - pad, high + pad).markers(true);
    let mut figure = chart.render();
    for (k, (_, dx, arm)) in arms.iter().enumerate() {
        let ink = color::qualitative(k);
        for (p, &(y, se)) in points.iter().zip(arm) {
            let (px, top) = figure.area.to_pixel(p.0 + dx, y + se);
            let (_, bottom) = figure.area.to_pixel(p.0 + dx, y - se);
            figure.canvas.line(px, top, px, bottom, 1.5, ink);
            figure.canvas.line(px - 4.0, top, px + 4.0, top, 1.5, ink);
            figure
                .canvas
                .line(px - 4.0, bottom, px + 4.0, bottom, 1.5, ink);
        }
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    figure.save_png(path).unwrap();
}

#[test]
fn a_live_sweep_over_three_heights_equals_separate_runs() {
    compare(&REDUCED);
}

#[test]
#[ignore = "the paper's silo: about 15 min; the figures of docs/experiments.md"]
fn paper_silo_sweep_equals_separate_runs() {
    compare(&PAPER);
}
