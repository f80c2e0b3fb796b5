//! The statistical tests behind the verdicts: a measured mean with its standard error, an
//! ordering claim tested pair by pair (resolved when the difference exceeds
//! [`RESOLVING_Z`] standard errors), an equivalence claim tested against a stated margin, and
//! for an unresolved claim the extra averaging that would resolve it from the measured
//! variance (standard errors shrink as 1/√(seeds × simulated seconds)).

use crate::math::Real;

/// A difference is resolved when it exceeds this many standard errors of the difference
/// (≈ 95 % two-sided under a normal approximation; with few seeds the seed-to-seed standard
/// error is itself uncertain, so this is weaker than a t-test at 95 %).
pub const RESOLVING_Z: Real = 2.0;

/// More averaging than this factor is reported as "not resolvable by averaging".
const MAX_EFFORT: Real = 1000.0;

/// A measured mean with its standard error (`None`: no estimate, e.g. one seed of a measure
/// without batch means).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub mean: Real,
    pub se: Option<Real>,
}

impl Estimate {
    pub fn new(mean: Real, se: Option<Real>) -> Self {
        Self { mean, se }
    }

    /// A stated number (a threshold): no uncertainty.
    pub fn exact(mean: Real) -> Self {
        Self {
            mean,
            se: Some(0.0),
        }
    }
}

/// The outcome of one claim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    Holds,
    Opposite,
    /// Within noise: `effort` is the factor of averaging (seeds or simulated seconds) that
    /// would bring the claim to [`RESOLVING_Z`] if the means stayed as measured (`None`: no
    /// error estimate, or no difference at all to resolve).
    Unresolved {
        effort: Option<Real>,
    },
}

/// The difference b − a in standard errors (`None` without an error estimate).
fn z_of(a: Estimate, b: Estimate) -> Option<Real> {
    let se = (a.se? * a.se? + b.se? * b.se?).sqrt();
    let d = b.mean - a.mean;
    Some(if se > 0.0 {
        d / se
    } else if d == 0.0 {
        0.0
    } else {
        d.signum() * Real::INFINITY
    })
}

/// The averaging factor that turns |z| into [`RESOLVING_Z`].
fn effort_for(z: Real) -> Option<Real> {
    let f = (RESOLVING_Z / z.abs()).powi(2);
    (f.is_finite() && f <= MAX_EFFORT).then_some(f)
}

/// The claim a < b.
pub fn less(a: Estimate, b: Estimate) -> Outcome {
    match z_of(a, b) {
        None => Outcome::Unresolved { effort: None },
        Some(z) if z > RESOLVING_Z => Outcome::Holds,
        Some(z) if z < -RESOLVING_Z => Outcome::Opposite,
        Some(z) => Outcome::Unresolved {
            effort: effort_for(z),
        },
    }
}

/// The claim |a − b| < margin (two one-sided tests at [`RESOLVING_Z`]): holds when
/// |a − b| + z·SE < margin, opposite when |a − b| − z·SE > margin.
pub fn equivalent(a: Estimate, b: Estimate, margin: Real) -> Outcome {
    let (Some(sa), Some(sb)) = (a.se, b.se) else {
        return Outcome::Unresolved { effort: None };
    };
    let se = (sa * sa + sb * sb).sqrt();
    let d = (a.mean - b.mean).abs();
    if d + RESOLVING_Z * se < margin {
        Outcome::Holds
    } else if d - RESOLVING_Z * se > margin {
        Outcome::Opposite
    } else if se > 0.0 {
        Outcome::Unresolved {
            effort: effort_for((d - margin) / se),
        }
    } else {
        Outcome::Unresolved { effort: None }
    }
}

/// Several claims that must all hold: holds when every one holds, opposite when any one is
/// resolved the other way, else unresolved with the largest effort any unresolved one needs.
pub fn all(outcomes: &[Outcome]) -> Outcome {
    if outcomes.contains(&Outcome::Opposite) {
        return Outcome::Opposite;
    }
    let mut unresolved = false;
    let mut effort = Some(0.0);
    for o in outcomes {
        if let Outcome::Unresolved { effort: e } = o {
            unresolved = true;
            effort = match (effort, e) {
                (Some(a), Some(b)) => Some(Real::max(a, *b)),
                _ => None,
            };
        }
    }
    if unresolved {
        Outcome::Unresolved { effort }
    } else {
        Outcome::Holds
    }
}

/// What would resolve an unresolved claim, for the report: "about 12 seeds (now 3) or 4.0×
/// the simulated window per seed".
pub fn effort_text(effort: Option<Real>, seeds: usize) -> String {
    let seeds = seeds.max(1);
    match effort {
        Some(f) => format!(
            "resolving it needs about {f:.1}× the averaging: ≈ {} seeds (now {seeds}) or {f:.1}× the simulated window per seed, if the means stay as measured",
            // A hair below the product so that 3 × 8.000000001 reads 24.
            (seeds as Real * f - 1e-6).ceil() as u64
        ),
        None if seeds < 2 => "no standard error for this measure from one seed: run with --seeds ≥ 2 (or the difference is zero)".into(),
        None => format!(
            "the difference is below what more than {MAX_EFFORT:.0}× the averaging would resolve (or has no error estimate)"
        ),
    }
}

/// Combines the per-seed means and their within-run (batch-means) standard errors into one
/// estimate. The spread of the seed means holds both sources of noise (the fill and the
/// flow), so with two seeds or more the standard error is that spread over √N, but never less
/// than the within-run part alone (√(Σ sᵢ²)/N), which protects against an accidentally small
/// spread of few seeds. With one seed only the within-run error is known.
pub fn combine(per_seed: &[Estimate]) -> Estimate {
    let n = per_seed.len();
    if n == 0 {
        return Estimate::new(Real::NAN, None);
    }
    let mean = per_seed.iter().map(|e| e.mean).sum::<Real>() / n as Real;
    let within = per_seed
        .iter()
        .map(|e| e.se.map(|s| s * s))
        .sum::<Option<Real>>()
        .map(|s| s.sqrt() / n as Real);
    if n == 1 {
        return Estimate::new(mean, within);
    }
    let var = per_seed
        .iter()
        .map(|e| (e.mean - mean).powi(2))
        .sum::<Real>()
        / (n - 1) as Real;
    let between = (var / n as Real).sqrt();
    Estimate::new(mean, Some(within.map_or(between, |w| w.max(between))))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(mean: Real, se: Real) -> Estimate {
        Estimate::new(mean, Some(se))
    }

    #[test]
    fn a_difference_is_resolved_beyond_two_standard_errors() {
        // SE of the difference √2 → 3 is 2.12 SE.
        assert_eq!(less(e(10.0, 1.0), e(13.0, 1.0)), Outcome::Holds);
        assert_eq!(less(e(13.0, 1.0), e(10.0, 1.0)), Outcome::Opposite);
        let Outcome::Unresolved { effort: Some(f) } = less(e(10.0, 1.0), e(11.0, 1.0)) else {
            panic!("1 is 0.71 SE: unresolved");
        };
        // (2 / 0.707)² = 8.
        assert!((f - 8.0).abs() < 1e-9, "{f}");
        assert_eq!(
            less(e(10.0, 1.0), Estimate::new(11.0, None)),
            Outcome::Unresolved { effort: None }
        );
    }

    #[test]
    fn equivalence_needs_the_whole_interval_inside_the_margin() {
        assert_eq!(
            equivalent(e(100.0, 1.0), e(102.0, 1.0), 10.0),
            Outcome::Holds
        );
        assert_eq!(
            equivalent(e(100.0, 1.0), e(120.0, 1.0), 10.0),
            Outcome::Opposite
        );
        assert!(matches!(
            equivalent(e(100.0, 3.0), e(105.0, 3.0), 10.0),
            Outcome::Unresolved { effort: Some(_) }
        ));
    }

    #[test]
    fn all_claims_combine_to_the_weakest() {
        let u = Outcome::Unresolved { effort: Some(3.0) };
        let v = Outcome::Unresolved { effort: Some(5.0) };
        assert_eq!(all(&[Outcome::Holds, Outcome::Holds]), Outcome::Holds);
        assert_eq!(
            all(&[Outcome::Holds, u, v]),
            Outcome::Unresolved { effort: Some(5.0) }
        );
        assert_eq!(all(&[u, Outcome::Opposite]), Outcome::Opposite);
        assert_eq!(
            all(&[u, Outcome::Unresolved { effort: None }]),
            Outcome::Unresolved { effort: None }
        );
    }

    #[test]
    fn seeds_combine_spread_and_batch_errors() {
        // One seed: the batch-means error.
        assert_eq!(combine(&[e(5.0, 0.5)]), e(5.0, 0.5));
        // Four seeds spread ±1 (sd 1.155, /2 = 0.577) beat small batch errors (0.1/2·... = 0.05).
        let c = combine(&[e(4.0, 0.1), e(6.0, 0.1), e(4.0, 0.1), e(6.0, 0.1)]);
        assert!((c.mean - 5.0).abs() < 1e-12);
        assert!((c.se.unwrap() - (4.0 / 3.0_f64).sqrt() / 2.0).abs() < 1e-12);
        // Identical seeds do not make the error vanish: the batch part stays (√4·0.2/4 = 0.1).
        let c = combine(&[e(5.0, 0.2); 4]);
        assert!((c.se.unwrap() - 0.1).abs() < 1e-12);
        // Seeds without batch errors: the spread alone.
        let c = combine(&[Estimate::new(1.0, None), Estimate::new(3.0, None)]);
        assert!((c.se.unwrap() - 1.0).abs() < 1e-12);
    }
}
