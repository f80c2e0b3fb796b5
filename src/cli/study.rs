//! `silo-dem study paper`: the paper's section 3 and its REPORT.md.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct StudyArgs {
    /// Which study.
    #[arg(value_parser = ["paper"])]
    pub which: String,
    /// Output directory.
    #[arg(long, default_value = "out/study-paper")]
    pub out: PathBuf,
    /// Reduced version (fewer particles, short discharge), a few minutes.
    #[arg(long)]
    pub quick: bool,
    /// Directory of the case files (partial configurations, one per case).
    #[arg(long = "cases-dir", default_value = "launch_config/paper_cases")]
    pub cases_dir: PathBuf,
    /// Cases run side by side (0 = one per core, one solver thread each).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Independent fills (seeds) per case; means with standard errors over them
    /// (0 = 2, 1 with --quick).
    #[arg(long, default_value_t = 0,
          value_parser = clap::value_parser!(u64).range(0..=silo_dem::study::MAX_SEEDS as u64))]
    pub seeds: u64,
    /// The first seed of every case (replacing the case files' `seed`; then N+1, … for
    /// --seeds). Default: each case's own seed.
    #[arg(long = "base-seed", value_name = "N", allow_hyphen_values = true,
          value_parser = parse_base_seed)]
    pub base_seed: Option<u64>,
    /// Steady mode: every case recirculates, the first 1 s of discharge is discarded and the
    /// next S simulated seconds are measured (default: the draining discharge, the paper's).
    #[arg(long, value_name = "S", allow_hyphen_values = true, value_parser = parse_steady)]
    pub steady: Option<f64>,
}

/// `--base-seed`: a whole number that leaves room for every replicate's seed.
fn parse_base_seed(text: &str) -> Result<u64, String> {
    let max = silo_dem::study::MAX_BASE_SEED;
    match text.trim().parse::<u64>() {
        Ok(n) if n <= max => Ok(n),
        _ => Err(format!("allowed a whole number in 0..={max}")),
    }
}

/// `--steady`: a number of simulated seconds in the range of [`silo_dem::study::SteadyWindow`].
fn parse_steady(text: &str) -> Result<f64, String> {
    let value: f64 = text.trim().parse().map_err(|_| {
        format!(
            "not a number; allowed (0, {}] simulated seconds",
            silo_dem::study::MAX_STEADY_S
        )
    })?;
    silo_dem::study::SteadyWindow::new(value)
        .map(|_| value)
        .map_err(|e| e.to_string())
}

pub fn run(args: StudyArgs) -> Result<()> {
    let StudyArgs {
        which: _,
        out,
        quick,
        cases_dir,
        jobs,
        seeds,
        base_seed,
        steady,
    } = args;
    let options = silo_dem::study::StudyOptions {
        out_dir: out.clone(),
        cases_dir,
        quick,
        jobs,
        seeds: seeds as usize,
        base_seed,
        steady_s: steady,
    };
    #[cfg(any(feature = "record", feature = "ros"))]
    silo_dem::interrupt::install()?;
    let study = silo_dem::study::run_paper_study(&options)?;
    for finding in &study.findings {
        println!("{}: {}", finding.title, finding.verdict.text());
    }
    println!("report: {}", out.join("REPORT.md").display());
    super::exit_if_interrupted();
    Ok(())
}
