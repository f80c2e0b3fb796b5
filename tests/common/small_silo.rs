//! The small cylindrical silo of the `simulate` tests: 2,000 spheres of twice the paper's
//! diameters with the insert, the time step scaled with the collision time, a 0.4 s settle,
//! outputs every 0.02 s, one thread.

use std::path::Path;

/// `simulate` of the small silo with an outlet `outlet` wide (m) for `duration` (s), its fill
/// cached in `fills`, writing to `out`.
pub fn simulate_args(fills: &Path, outlet: &str, duration: &str, out: &Path) -> Vec<String> {
    let set = |assignment: String| ["--set".to_string(), assignment];
    let mut args = vec!["simulate".to_string()];
    for assignment in [
        "silo.geometry=cylindrical".to_string(),
        "particles.size_scale=2".to_string(),
        "time_step_s=1.4909e-5".to_string(),
        "silo.width_m=0.3".to_string(),
        format!("silo.outlet_width_m={outlet}"),
        "particles.count=2000".to_string(),
        "fill.max_settle_time_s=0.4".to_string(),
        "measure.output_interval_s=0.02".to_string(),
        format!("fill.cache_dir={}", fills.display()),
    ] {
        args.extend(set(assignment));
    }
    for flag in [
        ["--threads", "1"],
        ["--duration", duration],
        ["--out", &out.display().to_string()],
    ] {
        args.extend(flag.map(String::from));
    }
    args
}

/// The checkpoints `simulate --checkpoint-every` wrote in `dir` (`checkpoint-step-N.ckpt`),
/// by step.
pub fn checkpoints(dir: &Path) -> Vec<(u64, std::path::PathBuf)> {
    let mut found: Vec<(u64, std::path::PathBuf)> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|entry| {
            let path = entry.ok()?.path();
            let name = path.file_name()?.to_str()?;
            let step = name
                .strip_prefix("checkpoint-step-")?
                .strip_suffix(".ckpt")?;
            Some((step.parse().ok()?, path))
        })
        .collect();
    found.sort();
    found
}

/// `a` and `b` hold the same bytes (else the first offset where they differ).
pub fn assert_same_bytes(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    if x != y {
        let at = x.iter().zip(&y).position(|(p, q)| p != q);
        panic!(
            "{} ({} bytes) and {} ({} bytes) differ from byte {}",
            a.display(),
            x.len(),
            b.display(),
            y.len(),
            at.unwrap_or(x.len().min(y.len()))
        );
    }
}

/// The lines of `dir`'s `timeseries.csv`: the header, then the rows after `time` (s).
pub fn time_series_after(dir: &Path, time: f64) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).expect("timeseries.csv");
    let mut lines = text.lines();
    let header = lines.next().expect("a header").to_string();
    let after = lines.filter(|row| {
        let t: f64 = row.split(',').next().unwrap().parse().unwrap();
        t > time
    });
    std::iter::once(header)
        .chain(after.map(String::from))
        .collect()
}
