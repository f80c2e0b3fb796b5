//! Running the study: the shared fills, then the cases side by side (jobs), each skipped when
//! its outputs are for the same physics (resume), then the figures and the report.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;
use serde_json::Value as Json;

use crate::config::Config;
use crate::math::Real;
use crate::scenario::silo::Silo;
use crate::simulate::{simulate, SimulateOptions};

use super::install::prepare_case;
use super::replicates::{combine_seeds, seed_runs, SeedRun, DEFAULT_SEEDS, MAX_SEEDS};
use super::report::write_figures;
use super::steady::SteadyWindow;
use super::{
    beverloo_rate, io_error, load_cases, read_case, report_markdown, shared_fill_config, v_depth,
    verdicts, CaseRecord, CaseResult, CaseSpec, Finding, LowSpeedSampler, StudyError, VFrame,
    FULL_MAX_DISCHARGE_S, INSTALL_SETTLE_S, QUICK_DISCHARGE_S, QUICK_PARTICLES,
};

/// How the study runs.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    pub out_dir: PathBuf,
    pub cases_dir: PathBuf,
    pub quick: bool,
    /// Cases side by side; 0 = the default ([`default_jobs`]).
    pub jobs: usize,
    /// Independent fills per case; 0 = the default ([`DEFAULT_SEEDS`], 1 with `quick`).
    pub seeds: usize,
    /// `--base-seed`: the first seed of every case (`None`: each case's own `seed`).
    pub base_seed: Option<u64>,
    /// `--steady S`: recirculating runs measured over S s after a settling time (`None`: the
    /// draining discharge, the paper's); checked by [`SteadyWindow::new`].
    pub steady_s: Option<Real>,
}

/// The largest `--base-seed`: room for [`MAX_SEEDS`] consecutive seeds in a u64.
pub const MAX_BASE_SEED: u64 = u64::MAX - MAX_SEEDS as u64;

/// Cases run side by side by default: one per core, one solver thread each (measured faster
/// on 2 cores than one case at a time with 2 threads; see README).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The configuration with the keys that do not change the result removed (threads, cache).
fn physics_json(config: &Config) -> Json {
    let mut json = serde_json::to_value(config).expect("config serialises");
    json["solver"]["threads"] = Json::Null;
    json["fill"]["cache_dir"] = Json::Null;
    json
}

/// Per-case progress shared between the workers, for the overall log line (or, on a
/// terminal, the study's progress bar).
struct Board {
    fraction: Mutex<Vec<Real>>,
    /// Simulated discharge seconds per case, for the bar's real-time factor.
    simulated: Mutex<Vec<Real>>,
    bar: Mutex<crate::progress::Progress>,
    started: Instant,
}

impl Board {
    fn overall(&self) -> (Real, String) {
        let f = self.fraction.lock().expect("progress lock");
        let done = f.iter().sum::<Real>() / f.len().max(1) as Real;
        let wall = self.started.elapsed().as_secs_f64();
        let eta = if done > 0.01 {
            format!("ETA {:.0} s", wall * (1.0 - done) / done)
        } else {
            "ETA n/a".into()
        };
        (done, eta)
    }
}

/// Whether `dir` holds a finished case of this configuration and run mode (a resumed study
/// skips it).
fn finished_already(
    dir: &Path,
    physics: &Json,
    (duration, steady): (Option<Real>, Option<SteadyWindow>),
    quick: bool,
    who: &str,
) -> bool {
    let (Ok(text), true) = (
        std::fs::read_to_string(dir.join("case.json")),
        dir.join("summary.json").exists(),
    ) else {
        return false;
    };
    let Ok(record) = serde_json::from_str::<CaseRecord>(&text) else {
        return false;
    };
    let same = record.physics == *physics
        && !record.interrupted
        // A record from before the study's low-speed measure would mix two measures.
        && record.low_speed_zone.is_some()
        && record.duration_s == duration
        && record.quick == quick
        && record.steady == steady;
    if !same {
        log::info!("case {who}: earlier outputs are for another configuration; rerunning");
    }
    same
}

/// Runs one case (or skips it when its outputs match) and returns its record.
fn run_case(
    index: usize,
    total: usize,
    seed_run: &SeedRun,
    options: &StudyOptions,
    (duration, steady): (Option<Real>, Option<SteadyWindow>),
    board: &Board,
) -> Result<(), StudyError> {
    let case = &seed_run.spec;
    let dir = seed_run.dir.clone();
    let who = if seed_run.replicate == 0 {
        case.name.clone()
    } else {
        format!("{} seed {}", case.name, case.config.seed)
    };
    let record_path = dir.join("case.json");
    let physics = physics_json(&case.config);
    if finished_already(&dir, &physics, (duration, steady), options.quick, &who) {
        log::info!("case {who} ({}/{total}): done already, skipped", index + 1);
        board.fraction.lock().expect("progress lock")[index] = 1.0;
        return Ok(());
    }
    let clock = Instant::now();
    let (run_config, removed) = prepare_case(case, &options.out_dir)?;
    let mut run_config = run_config;
    run_config.solver.threads = case.config.solver.threads;
    let layout = crate::scenario::silo::SiloLayout::new(&run_config);
    let layers = run_config.fill.colour_layers as usize;
    let mut v_frames: Vec<VFrame> = Vec::new();
    // The window's sampler, and the whole run's for a run that never reaches the window.
    let mut zone_window = LowSpeedSampler::new(layout.width, layout.height);
    let mut zone_all = zone_window.clone();
    let mut last_log = Instant::now();
    let sim_options = SimulateOptions {
        duration,
        out_dir: Some(dir.clone()),
        vtk_every: None,
        progress: false,
        shm_service: None,
        checkpoint_every: None,
    };
    log::info!("case {who} ({}/{total}): discharging", index + 1);
    let summary = simulate(&run_config, &sim_options, |telemetry, run| {
        while v_frames.len() < run.frames.len() {
            let frame = &run.frames[v_frames.len()];
            let (depth, interfaces) = v_depth(
                frame,
                run.silo.fill_top,
                layers,
                0.5 * layout.width,
                layout.hopper_height,
            );
            v_frames.push(VFrame {
                time_s: frame.time,
                label: frame.label.clone(),
                depth_m: depth,
                depth_se_m: None,
                depth_dof: None,
                interfaces,
            });
        }
        let discharged = run.discharged_fraction();
        let in_window = match steady {
            Some(w) => run.silo.discharge_time() > w.from_s(),
            None => run.silo.config.discharge.recirculate || (0.15..=0.60).contains(&discharged),
        };
        if in_window {
            zone_window.sample(&run.silo);
        }
        zone_all.sample(&run.silo);
        let t = run.silo.discharge_time();
        let fraction = match duration {
            Some(d) => t / d,
            None => run.discharged_fraction(),
        }
        .clamp(0.0, 1.0);
        board.fraction.lock().expect("progress lock")[index] = fraction;
        board.simulated.lock().expect("progress lock")[index] = t;
        let mut bar = board.bar.lock().expect("progress lock");
        if bar.shows_bar() {
            let (overall, _) = board.overall();
            let simulated: Real = board.simulated.lock().expect("progress lock").iter().sum();
            let detail = format!("case {} ({}/{total})", case.name, index + 1);
            bar.update("study", simulated, Some(overall), &detail);
        } else if last_log.elapsed().as_secs_f64() >= 15.0 {
            last_log = Instant::now();
            let (overall, eta) = board.overall();
            log::info!(
                "case {} ({}/{total}): t = {t:.2} s, {} discharged, {} in silo ({:.0} %) | study {:.0} %, {eta}",
                who,
                index + 1,
                telemetry.discharge.cumulative_particles,
                telemetry.discharge.particles_in_silo,
                100.0 * fraction,
                100.0 * overall
            );
        }
    })?;
    board.fraction.lock().expect("progress lock")[index] = 1.0;
    let record = CaseRecord {
        name: case.name.clone(),
        label: case.label.clone(),
        source: case.source.display().to_string(),
        quick: options.quick,
        duration_s: duration,
        physics,
        removed_for_insert: removed,
        install_settle_s: INSTALL_SETTLE_S,
        v_frames,
        case_wall_seconds: clock.elapsed().as_secs_f64(),
        threads: summary.threads,
        interrupted: summary.interrupted,
        low_speed_zone: Some(if zone_window.samples() > 0 {
            zone_window.result()
        } else {
            zone_all.result()
        }),
        steady,
    };
    std::fs::write(
        &record_path,
        serde_json::to_string_pretty(&record).expect("record serialises"),
    )
    .map_err(io_error(&record_path))?;
    let (overall, eta) = board.overall();
    log::info!(
        "case {} ({}/{total}) done in {:.0} s: {:.0} particles/s, low-speed zone {:.1} % | study {:.0} %, {eta}",
        who,
        index + 1,
        record.case_wall_seconds,
        summary.discharge_rate_particles_per_s,
        100.0 * summary.low_speed_area_fraction,
        100.0 * overall
    );
    Ok(())
}

/// The whole study's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct StudyResult {
    pub quick: bool,
    pub duration_s: Option<Real>,
    /// `--steady`: the recirculating window of every case (`None`: the draining discharge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steady: Option<SteadyWindow>,
    /// `--base-seed` (`None`: each case's own `seed`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_seed: Option<u64>,
    /// The recorded LAMMPS reference runs ([`super::lammps`]), when present; REPORT.md only
    /// (study.json keeps the study's own numbers).
    #[serde(skip)]
    pub lammps_reference: Option<super::lammps::ReferenceComparison>,
    pub jobs: usize,
    /// Independent fills per case.
    pub seeds: usize,
    pub wall_seconds: Real,
    pub beverloo_rate_particles_per_s: Real,
    pub cases: Vec<CaseResult>,
    pub findings: Vec<Finding>,
    /// Stopped by SIGINT/SIGTERM: the cases that did not run to their end (REPORT.md says so).
    pub interrupted_cases: Vec<String>,
    pub interrupted: bool,
}

/// Runs the paper's study: every case, then the cross-case figures and `REPORT.md`.
pub fn run_paper_study(options: &StudyOptions) -> Result<StudyResult, StudyError> {
    let clock = Instant::now();
    // Every flag is checked before any work.
    let steady = options.steady_s.map(SteadyWindow::new).transpose()?;
    let seeds = seed_count(options)?;
    check_base_seed(options.base_seed)?;
    let (cases, jobs, threads) = prepared_cases(options, steady.is_some())?;
    let duration = match steady {
        Some(w) => Some(w.duration_s()),
        None => options.quick.then_some(QUICK_DISCHARGE_S),
    };
    crate::output_path::check_dir(&options.out_dir)?;
    log::info!(
        "study paper{}: {} cases × {seeds} seed(s), {jobs} side by side with {threads} solver thread(s) each; discharge {}",
        if options.quick { " (quick)" } else { "" },
        cases.len(),
        match (steady, duration) {
            (Some(w), _) => w.label(),
            (None, Some(d)) => format!("{d} s per case"),
            (None, None) => format!("until empty (at most {FULL_MAX_DISCHARGE_S} s)"),
        }
    );
    let runs = seed_runs(&cases, seeds, options.base_seed, &options.out_dir);
    make_shared_fills(&runs, &options.out_dir)?;
    run_side_by_side(&runs, jobs, options, (duration, steady))?;
    let mut per_case: Vec<Vec<CaseResult>> = vec![Vec::new(); cases.len()];
    for run in &runs {
        per_case[run.case].push(read_case(&run.dir)?);
    }
    let results: Vec<CaseResult> = per_case
        .iter()
        .filter_map(|seeds| combine_seeds(seeds))
        .collect();
    let mut findings = verdicts(&results);
    if steady.is_some() {
        super::verdicts::note_steady_v_shape(&mut findings[0]);
    }
    let interrupted_cases: Vec<String> = runs
        .iter()
        .filter(|r| super::measure::case_interrupted(&r.dir))
        .map(|r| match r.replicate {
            0 => r.spec.name.clone(),
            _ => format!("{} (seed {})", r.spec.name, r.spec.config.seed),
        })
        .collect();
    let study = StudyResult {
        interrupted: crate::interrupt::requested() || !interrupted_cases.is_empty(),
        interrupted_cases,
        quick: options.quick,
        duration_s: duration,
        steady,
        base_seed: options.base_seed,
        lammps_reference: super::lammps::read_reference(Path::new(
            super::lammps::LAMMPS_RESULTS_DIR,
        )),
        jobs,
        seeds,
        wall_seconds: clock.elapsed().as_secs_f64(),
        beverloo_rate_particles_per_s: beverloo_rate(&cases[0].config),
        cases: results,
        findings,
    };
    write_study(&options.out_dir, &study)?;
    Ok(study)
}

/// The case files, each checked with the study's particle count (quick) and solver threads;
/// the cases side by side (jobs) and the solver threads each.
fn prepared_cases(
    options: &StudyOptions,
    recirculate: bool,
) -> Result<(Vec<CaseSpec>, usize, u64), StudyError> {
    let mut cases = load_cases(&options.cases_dir)?;
    let jobs = if options.jobs == 0 {
        default_jobs()
    } else {
        options.jobs
    }
    .clamp(1, cases.len());
    let cores = default_jobs();
    let threads = (cores / jobs).max(1) as u64;
    for case in &mut cases {
        if options.quick {
            case.config.particles.count = QUICK_PARTICLES;
        }
        case.config.solver.threads = threads;
        // `--steady`: the live experiments' recirculation (the fill does not depend on it).
        case.config.discharge.recirculate |= recirculate;
        case.config.validate()?;
    }
    Ok((cases, jobs, threads))
}

/// Independent fills per case: `--seeds`, or the default.
fn seed_count(options: &StudyOptions) -> Result<usize, StudyError> {
    Ok(match options.seeds {
        0 if options.quick => 1,
        0 => DEFAULT_SEEDS,
        n if n > MAX_SEEDS => {
            return Err(StudyError::Config(crate::error::ConfigError::OutOfRange {
                key: "--seeds".into(),
                value: n.to_string(),
                range: format!("1..={MAX_SEEDS}"),
            }))
        }
        n => n,
    })
}

/// `--base-seed` leaves room for every replicate's seed.
fn check_base_seed(base_seed: Option<u64>) -> Result<(), StudyError> {
    match base_seed {
        Some(n) if n > MAX_BASE_SEED => {
            Err(StudyError::Config(crate::error::ConfigError::OutOfRange {
                key: "--base-seed".into(),
                value: n.to_string(),
                range: format!("0..={MAX_BASE_SEED}"),
            }))
        }
        _ => Ok(()),
    }
}

/// The shared fills first, with every core (one per distinct fill configuration and seed).
fn make_shared_fills(runs: &[SeedRun], out_dir: &Path) -> Result<(), StudyError> {
    let mut seen: Vec<String> = Vec::new();
    for run in runs {
        let mut base = shared_fill_config(&run.spec.config);
        if base.fill.cache_dir.is_empty() {
            base.fill.cache_dir = out_dir.join("fills").display().to_string();
        }
        let key = Silo::fill_key(&base);
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        base.solver.threads = 0;
        let started = Instant::now();
        let mut last = Instant::now();
        let mut bar = crate::progress::Progress::terminal_only();
        let mut settle =
            crate::progress::SettleProgress::new(crate::progress::SettleRule::of(&base.fill));
        let silo = Silo::filled(&base, |t, s| {
            if bar.shows_bar() {
                let done = settle.fraction(
                    t,
                    s.mean_kinetic_energy_j,
                    crate::simulate::settle_changes(s),
                );
                bar.update(
                    "fill",
                    t,
                    Some(done),
                    &format!("shared fill, {}", crate::simulate::settle_detail(s)),
                );
            } else if last.elapsed().as_secs_f64() >= 15.0 {
                last = Instant::now();
                log::info!(
                    "shared fill: settled {t:.2} s, {}",
                    crate::simulate::settle_detail(s)
                );
            }
        })?;
        bar.finish();
        log::info!(
            "shared fill without insert, seed {}: {} particles, top {:.3} m ({:.0} s)",
            run.spec.config.seed,
            silo.initial_count,
            silo.fill_top,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// Every run, `jobs` side by side, each worker taking the next; the first error, once all
/// have stopped.
fn run_side_by_side(
    runs: &[SeedRun],
    jobs: usize,
    options: &StudyOptions,
    mode: (Option<Real>, Option<SteadyWindow>),
) -> Result<(), StudyError> {
    let board = Board {
        fraction: Mutex::new(vec![0.0; runs.len()]),
        simulated: Mutex::new(vec![0.0; runs.len()]),
        bar: Mutex::new(crate::progress::Progress::terminal_only()),
        started: Instant::now(),
    };
    let next = AtomicUsize::new(0);
    let errors: Mutex<Vec<StudyError>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(run) = runs.get(i) else { break };
                if let Err(e) = run_case(i, runs.len(), run, options, mode, &board) {
                    log::error!(
                        "case {} (seed {}) failed: {e}",
                        run.spec.name,
                        run.spec.config.seed
                    );
                    errors.lock().expect("error lock").push(StudyError::InCase {
                        case: format!("{} (seed {})", run.spec.name, run.spec.config.seed),
                        source: Box::new(e),
                    });
                }
            });
        }
    });
    board.bar.lock().expect("progress lock").finish();
    match errors.into_inner().expect("error lock").into_iter().next() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The cross-case figures, `REPORT.md` and `study.json`.
fn write_study(out_dir: &Path, study: &StudyResult) -> Result<(), StudyError> {
    write_figures(out_dir, study)?;
    let report = out_dir.join("REPORT.md");
    std::fs::write(&report, report_markdown(study)).map_err(io_error(&report))?;
    let json = out_dir.join("study.json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(study).expect("study serialises"),
    )
    .map_err(io_error(&json))?;
    log::info!(
        "study done in {:.0} s: {}",
        study.wall_seconds,
        report.display()
    );
    Ok(())
}
