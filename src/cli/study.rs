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
}

pub fn run(args: StudyArgs) -> Result<()> {
    let StudyArgs {
        which: _,
        out,
        quick,
        cases_dir,
        jobs,
        seeds,
    } = args;
    let options = silo_dem::study::StudyOptions {
        out_dir: out.clone(),
        cases_dir,
        quick,
        jobs,
        seeds: seeds as usize,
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
