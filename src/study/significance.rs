//! The statistical tests behind the verdicts: a measured mean with its standard error and the
//! degrees of freedom of that error, an ordering claim tested pair by pair (resolved when the
//! difference exceeds Student's t at 95 % two-sided, with Welch–Satterthwaite degrees of
//! freedom, times its standard error), an equivalence claim tested against a stated margin, and
//! for an unresolved claim the extra averaging that would resolve it from the measured
//! variance (standard errors shrink as 1/√(seeds × simulated seconds)).
//!
//! Why t and not a fixed 2 SE: with two seeds a seed-to-seed standard error has one degree of
//! freedom, and two full studies with base seeds 1 and 101 (2026-12-16) called the low-speed
//! orderings resolved in opposite ways at 2 SE (docs/study-statistics.md).

use crate::math::Real;

/// The resolving threshold for many degrees of freedom (the normal 97.5 % quantile).
pub const RESOLVING_Z: Real = 1.959_964;

/// Student's t, 97.5 % quantile, for 1 … 30 degrees of freedom.
const T_975: [Real; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// Student's t 97.5 % quantile for `dof` degrees of freedom (fractional from
/// Welch–Satterthwaite: interpolated in 1/dof between the tabulated integers, and between 30
/// and infinity; below 1 the value at 1).
pub fn t_975(dof: Real) -> Real {
    if dof.is_nan() || dof <= 1.0 {
        return T_975[0];
    }
    let lerp = |lo: Real, hi: Real, t_lo: Real, t_hi: Real| {
        let w = (1.0 / lo - 1.0 / dof) / (1.0 / lo - 1.0 / hi);
        t_lo + w * (t_hi - t_lo)
    };
    if dof >= 30.0 {
        if dof.is_infinite() {
            return RESOLVING_Z;
        }
        // 1/∞ = 0: w = (1/30 − 1/dof) / (1/30).
        return lerp(30.0, Real::INFINITY, T_975[29], RESOLVING_Z);
    }
    let lo = dof.floor();
    let hi = lo + 1.0;
    lerp(lo, hi, T_975[lo as usize - 1], T_975[hi as usize - 1])
}

/// More averaging than this factor is reported as "not resolvable by averaging".
const MAX_EFFORT: Real = 1000.0;

/// A measured mean with its standard error (`None`: no estimate, e.g. one seed of a measure
/// without batch means) and the degrees of freedom of that error (infinite: exact, or known).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub mean: Real,
    pub se: Option<Real>,
    pub dof: Real,
}

impl Estimate {
    /// A mean whose error is treated as known (infinite degrees of freedom); see
    /// [`Estimate::with_dof`].
    pub fn new(mean: Real, se: Option<Real>) -> Self {
        Self {
            mean,
            se,
            dof: Real::INFINITY,
        }
    }

    /// The same estimate with `dof` degrees of freedom in its standard error.
    pub fn with_dof(self, dof: Real) -> Self {
        Self { dof, ..self }
    }

    /// A stated number (a threshold): no uncertainty.
    pub fn exact(mean: Real) -> Self {
        Self::new(mean, Some(0.0))
    }
}

/// Welch–Satterthwaite degrees of freedom of a sum of independent variances, each given with
/// its own degrees of freedom (infinite when every variance is zero).
fn satterthwaite(parts: impl Iterator<Item = (Real, Real)> + Clone) -> Real {
    let sum: Real = parts.clone().map(|(var, _)| var).sum();
    let den: Real = parts.map(|(var, dof)| var * var / dof).sum();
    if den > 0.0 {
        sum * sum / den
    } else {
        Real::INFINITY
    }
}

/// Welch–Satterthwaite degrees of freedom of the difference of two independent estimates.
fn welch_dof(sa: Real, na: Real, sb: Real, nb: Real) -> Real {
    satterthwaite([(sa * sa, na), (sb * sb, nb)].into_iter())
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

/// The difference b − a in standard errors, and the t threshold for its degrees of freedom
/// (`None` without an error estimate).
fn z_of(a: Estimate, b: Estimate) -> Option<(Real, Real)> {
    let (sa, sb) = (a.se?, b.se?);
    let se = (sa * sa + sb * sb).sqrt();
    let d = b.mean - a.mean;
    let z = if se > 0.0 {
        d / se
    } else if d == 0.0 {
        0.0
    } else {
        d.signum() * Real::INFINITY
    };
    Some((z, t_975(welch_dof(sa, a.dof, sb, b.dof))))
}

/// The averaging factor that turns |z| into the threshold `t` (at today's degrees of freedom:
/// more seeds also lower t, so this is an upper bound).
fn effort_for(z: Real, t: Real) -> Option<Real> {
    let f = (t / z.abs()).powi(2);
    (f.is_finite() && f <= MAX_EFFORT).then_some(f)
}

/// The claim a < b.
pub fn less(a: Estimate, b: Estimate) -> Outcome {
    match z_of(a, b) {
        None => Outcome::Unresolved { effort: None },
        Some((z, t)) if z > t => Outcome::Holds,
        Some((z, t)) if z < -t => Outcome::Opposite,
        Some((z, t)) => Outcome::Unresolved {
            effort: effort_for(z, t),
        },
    }
}

/// The claim |a − b| < margin (two one-sided tests at the t threshold): holds when
/// |a − b| + t·SE < margin, opposite when |a − b| − t·SE > margin.
pub fn equivalent(a: Estimate, b: Estimate, margin: Real) -> Outcome {
    let (Some(sa), Some(sb)) = (a.se, b.se) else {
        return Outcome::Unresolved { effort: None };
    };
    let se = (sa * sa + sb * sb).sqrt();
    let t = t_975(welch_dof(sa, a.dof, sb, b.dof));
    let d = (a.mean - b.mean).abs();
    if d + t * se < margin {
        Outcome::Holds
    } else if d - t * se > margin {
        Outcome::Opposite
    } else if se > 0.0 {
        Outcome::Unresolved {
            effort: effort_for((d - margin) / se, t),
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
/// flow), so with two seeds or more the standard error is that spread over √N (N − 1 degrees
/// of freedom), but never less than the within-run part alone (√(Σ sᵢ²)/N, its degrees of
/// freedom by Welch–Satterthwaite), which protects against an accidentally small spread of few
/// seeds. With one seed only the within-run error is known.
pub fn combine(per_seed: &[Estimate]) -> Estimate {
    let n = per_seed.len();
    if n == 0 {
        return Estimate::new(Real::NAN, None);
    }
    if n == 1 {
        return per_seed[0];
    }
    let mean = per_seed.iter().map(|e| e.mean).sum::<Real>() / n as Real;
    let variances: Option<Vec<(Real, Real)>> = per_seed
        .iter()
        .map(|e| e.se.map(|s| (s * s, e.dof)))
        .collect();
    let within = variances.map(|v| {
        let sum: Real = v.iter().map(|(var, _)| var).sum();
        (sum.sqrt() / n as Real, satterthwaite(v.iter().copied()))
    });
    let var = per_seed
        .iter()
        .map(|e| (e.mean - mean).powi(2))
        .sum::<Real>()
        / (n - 1) as Real;
    let between = (var / n as Real).sqrt();
    match within {
        Some((w, dof)) if w > between => Estimate::new(mean, Some(w)).with_dof(dof),
        _ => Estimate::new(mean, Some(between)).with_dof((n - 1) as Real),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(mean: Real, se: Real) -> Estimate {
        Estimate::new(mean, Some(se))
    }

    #[test]
    fn student_t_quantiles_match_the_tables() {
        // Tabulated 97.5 % quantiles (any statistics text): 1, 2, 10, 30, 60, 120, ∞.
        for (dof, t) in [
            (1.0, 12.706),
            (2.0, 4.303),
            (10.0, 2.228),
            (30.0, 2.042),
            (60.0, 2.000),
            (120.0, 1.980),
            (Real::INFINITY, 1.960),
        ] {
            assert!(
                (t_975(dof) - t).abs() < 2e-3,
                "t({dof}) = {} vs {t}",
                t_975(dof)
            );
        }
        // Between integers it lies between their values.
        let t = t_975(2.5);
        assert!(t < 4.303 && t > 3.182, "{t}");
    }

    #[test]
    fn one_degree_of_freedom_does_not_resolve_three_standard_errors() {
        // Two seeds each: 3 SE apart, but t(≈2 dof) ≈ 4.3.
        let a = e(10.0, 1.0).with_dof(1.0);
        let b = e(14.24, 1.0).with_dof(1.0);
        assert!(matches!(less(a, b), Outcome::Unresolved { .. }));
        // The same difference with known errors is resolved.
        assert_eq!(less(e(10.0, 1.0), e(14.24, 1.0)), Outcome::Holds);
        // Welch–Satterthwaite for equal errors: the sum of the dofs.
        assert!((welch_dof(1.0, 3.0, 1.0, 3.0) - 6.0).abs() < 1e-12);
    }

    #[test]
    fn a_difference_is_resolved_beyond_two_standard_errors() {
        // SE of the difference √2 → 3 is 2.12 SE.
        assert_eq!(less(e(10.0, 1.0), e(13.0, 1.0)), Outcome::Holds);
        assert_eq!(less(e(13.0, 1.0), e(10.0, 1.0)), Outcome::Opposite);
        let Outcome::Unresolved { effort: Some(f) } = less(e(10.0, 1.0), e(11.0, 1.0)) else {
            panic!("1 is 0.71 SE: unresolved");
        };
        // (1.96 / 0.707)² = 7.68.
        assert!((f - 2.0 * RESOLVING_Z * RESOLVING_Z).abs() < 1e-9, "{f}");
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
        // Two seeds whose spread sets the error: one degree of freedom; batch errors of 3
        // dof each that set it: 6 (Welch–Satterthwaite).
        let c = combine(&[e(4.0, 0.1).with_dof(3.0), e(6.0, 0.1).with_dof(3.0)]);
        assert_eq!(c.dof, 1.0);
        let c = combine(&[e(5.0, 0.5).with_dof(3.0), e(5.1, 0.5).with_dof(3.0)]);
        assert!((c.dof - 6.0).abs() < 1e-12, "{}", c.dof);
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
