//! The paper's findings judged from the cases' numbers: a pure function, so a test can change
//! one number (or its standard error) and see a verdict move between the three values.
//!
//! Each finding is a claim tested with [`super::significance`]: an ordering is **reproduced**
//! when every pairwise difference the claim needs exceeds t standard errors (Student's t at 95 %, Welch–Satterthwaite degrees of freedom), **contradicted**
//! when one of them is resolved the other way, and **not resolved** otherwise (with the
//! averaging that would resolve it). Finding 2 ("about equal") is an equivalence test with a
//! stated margin. The test of each finding is stated in [`Finding::test`] and in `REPORT.md`.

use serde::{Deserialize, Serialize};

use crate::math::Real;

use super::significance::{all, effort_text, equivalent, less, Estimate, Outcome, RESOLVING_Z};
use super::{
    CaseResult, EQUAL_RATE_TOLERANCE, FINDING_TITLES, V_SHAPE_MIN_DEPTH_M, V_SHAPE_SNAPSHOT,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// The claim holds and every difference it needs is resolved.
    Reproduced,
    /// The opposite of the claim is resolved.
    Contradicted,
    /// Within noise.
    NotResolved,
    /// A case the finding needs is missing.
    NotEvaluated,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Contradicted => "contradicted",
            Verdict::NotResolved => "not resolved",
            Verdict::NotEvaluated => "not evaluated",
        }
    }

    fn of(outcome: Outcome) -> Self {
        match outcome {
            Outcome::Holds => Verdict::Reproduced,
            Outcome::Opposite => Verdict::Contradicted,
            Outcome::Unresolved { .. } => Verdict::NotResolved,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Finding {
    pub title: String,
    pub verdict: Verdict,
    /// The statistical test that decides the verdict.
    #[serde(default)]
    pub test: String,
    /// The numbers behind the verdict.
    pub evidence: String,
    /// What the run suggests where it disagrees, or what would resolve it.
    pub note: String,
}

const TOLERANCE: Real = 1e-6;

pub(super) fn angle_case(cases: &[CaseResult], angle: Real) -> Option<&CaseResult> {
    cases.iter().find(|c| {
        c.vertex_angle_deg
            .is_some_and(|a| (a - angle).abs() < TOLERANCE)
            && c.insert_height_m
                .is_some_and(|h| (h - 0.06).abs() < TOLERANCE)
    })
}

pub(super) fn level_case(cases: &[CaseResult], height: Real) -> Option<&CaseResult> {
    cases.iter().find(|c| {
        c.vertex_angle_deg
            .is_some_and(|a| (a - 60.0).abs() < TOLERANCE)
            && c.insert_height_m
                .is_some_and(|h| (h - height).abs() < TOLERANCE)
    })
}

pub(super) fn baseline(cases: &[CaseResult]) -> Option<&CaseResult> {
    cases.iter().find(|c| c.vertex_angle_deg.is_none())
}

/// "90° (1.2 ± 0.1) < 30° (2.3 ± 0.2)": names and estimates ordered from low to high.
fn ordering(items: &[(&str, Estimate)], unit: &str, scale: Real, digits: usize) -> String {
    let mut sorted: Vec<(&str, Estimate)> = items.to_vec();
    sorted.sort_by(|a, b| a.1.mean.total_cmp(&b.1.mean));
    sorted
        .iter()
        .map(|(n, e)| format!("{n} ({}{unit})", estimate_text(*e, scale, digits)))
        .collect::<Vec<_>>()
        .join(" < ")
}

fn estimate_text(e: Estimate, scale: Real, digits: usize) -> String {
    match e.se {
        Some(se) => format!("{:.*} ± {:.*}", digits, e.mean * scale, digits, se * scale),
        None => format!("{:.*} ± ?", digits, e.mean * scale),
    }
}

/// The difference b − a in standard errors, for the evidence ("n/a" without an estimate).
fn z_text(a: Estimate, b: Estimate) -> String {
    match (a.se, b.se) {
        (Some(sa), Some(sb)) if sa > 0.0 || sb > 0.0 => {
            format!("{:+.1} SE", (b.mean - a.mean) / (sa * sa + sb * sb).sqrt())
        }
        (Some(_), Some(_)) => "exact".into(),
        _ => "no SE".into(),
    }
}

fn missing(title: &str, what: &str) -> Finding {
    Finding {
        title: title.to_string(),
        verdict: Verdict::NotEvaluated,
        test: String::new(),
        evidence: format!("missing case(s): {what}"),
        note: String::new(),
    }
}

/// The fewest seeds of the cases a finding compares (for the effort text).
fn seeds_of(cases: &[&CaseResult]) -> usize {
    cases.iter().map(|c| c.seeds.max(1)).min().unwrap_or(1)
}

/// The note of an unresolved finding: what would resolve it.
fn resolution_note(outcome: Outcome, seeds: usize, otherwise: String) -> String {
    match outcome {
        Outcome::Unresolved { effort } => {
            let text = effort_text(effort, seeds);
            let mut c = text.chars();
            c.next().map_or(String::new(), |f| {
                f.to_uppercase().collect::<String>() + c.as_str()
            }) + "."
        }
        _ => otherwise,
    }
}

const ORDERING_TEST: &str = "every pairwise difference the claim needs (the claimed lowest below each other case, the claimed highest above each other case) compared with the standard error of the difference √(SE₁² + SE₂²): reproduced if all exceed t SE (Student's t at 95 % two-sided, Welch–Satterthwaite degrees of freedom), contradicted if one is resolved the other way (< −t SE), else not resolved";

/// An ordering finding: `low` must be below and `high` above every other of `items`.
#[allow(clippy::too_many_arguments)]
fn extremes_finding(
    title: &str,
    items: &[(&str, Estimate)],
    (low, high): (&str, &str),
    unit: &str,
    scale: Real,
    digits: usize,
    seeds: usize,
    note_if_contradicted: String,
) -> Finding {
    let find = |name: &str| items.iter().find(|x| x.0 == name).map(|x| x.1);
    let (Some(lo), Some(hi)) = (find(low), find(high)) else {
        return missing(title, &format!("{low} or {high}"));
    };
    let mut outcomes = Vec::new();
    let mut pairs = Vec::new();
    for (name, e) in items {
        if *name != low {
            outcomes.push(less(lo, *e));
            pairs.push(format!("{name} − {low}: {}", z_text(lo, *e)));
        }
        // The pair (low, high) is already in from the branch above.
        if *name != high && *name != low {
            outcomes.push(less(*e, hi));
            pairs.push(format!("{high} − {name}: {}", z_text(*e, hi)));
        }
    }
    let outcome = all(&outcomes);
    Finding {
        title: title.to_string(),
        verdict: Verdict::of(outcome),
        test: format!("{ORDERING_TEST} (paper: lowest {low}, highest {high})"),
        evidence: format!(
            "{}; differences: {}",
            ordering(items, unit, scale, digits),
            pairs.join(", ")
        ),
        note: match outcome {
            Outcome::Opposite => note_if_contradicted,
            _ => resolution_note(outcome, seeds, String::new()),
        },
    }
}

/// A finding's judge: the finding under its title, from the cases.
type Judge = fn(&str, &Cases) -> Finding;

/// The judge of each finding, in the order of [`FINDING_TITLES`].
const JUDGES: [Judge; 7] = [
    v_shaped_interface,
    equal_outflow_rates,
    angle_low_speed_zone,
    pressure_peak_at_segment_ten,
    angle_mean_pressure,
    level_low_speed_zone,
    level_pressure,
];

const ANGLE_NAMES: [&str; 3] = ["θ = 30°", "θ = 60°", "θ = 90°"];
const LEVEL_NAMES: [&str; 4] = ["A", "B", "C", "D"];
const ANGLE_CASES: &str = "θ = 30°, 60° and 90° at 0.06 m";
const LEVEL_CASES: &str = "levels A–D at θ = 60°";

/// The cases the findings compare, found once: all of them, the three vertex angles at
/// 0.06 m and the four levels at 60° (None when one is missing), and the baseline.
struct Cases<'a> {
    all: &'a [CaseResult],
    angles: Option<Vec<&'a CaseResult>>,
    levels: Option<Vec<&'a CaseResult>>,
    base: Option<&'a CaseResult>,
}

impl<'a> Cases<'a> {
    fn of(all: &'a [CaseResult]) -> Self {
        Self {
            all,
            angles: [30.0, 60.0, 90.0]
                .iter()
                .map(|&a| angle_case(all, a))
                .collect(),
            levels: [0.04, 0.06, 0.08, 0.10]
                .iter()
                .map(|&h| level_case(all, h))
                .collect(),
            base: baseline(all),
        }
    }
}

/// `--steady`: recirculation keeps the silo full, so no case has a snapshot at 40 %
/// discharged and finding 1 is not evaluated; say that rather than "the run was too short".
pub(super) fn note_steady_v_shape(finding: &mut Finding) {
    if finding.verdict == Verdict::NotEvaluated {
        finding.note = "Steady mode (`--steady`): the silo is kept full by recirculation, so there is no snapshot of the draining bed; the V shape is judged by the draining discharge (the default mode).".into();
    }
}

/// The paper's findings, judged from the cases' numbers (a pure function), one judge per
/// finding.
pub fn verdicts(cases: &[CaseResult]) -> Vec<Finding> {
    let cases = Cases::of(cases);
    FINDING_TITLES
        .iter()
        .zip(JUDGES)
        .map(|(title, judge)| judge(title, &cases))
        .collect()
}

/// Finding 1: V-shaped interfaces in every insert case, judged at the same snapshot in every
/// case: the one at 40 % discharged, or the latest that every insert case reached.
fn v_shaped_interface(title: &str, cases: &Cases) -> Finding {
    let inserts: Vec<&CaseResult> = cases
        .all
        .iter()
        .filter(|c| c.vertex_angle_deg.is_some())
        .collect();
    let snapshot = inserts
        .iter()
        .map(|c| c.v_frames.len().saturating_sub(1))
        .min()
        .unwrap_or(0)
        .min(V_SHAPE_SNAPSHOT);
    let depth = |c: &CaseResult, k: usize| {
        c.v_frames.get(k).and_then(|f| {
            f.depth_m.map(|d| {
                // The sag's error is the seeds' spread: seeds − 1 degrees of freedom.
                let dof = f
                    .depth_dof
                    .unwrap_or(c.seeds.saturating_sub(1).max(1) as Real);
                Estimate::new(d, f.depth_se_m).with_dof(dof)
            })
        })
    };
    let mm = |d: Option<Estimate>| {
        d.map_or("n/a".into(), |d| format!("{} mm", estimate_text(d, 1e3, 1)))
    };
    if inserts.is_empty() {
        return missing(title, "any case with an insert");
    }
    let test = format!(
        "in every insert case the sag (interface height near the wall − near the axis) exceeds {:.1} mm (one large diameter) by t SE (SE from the seeds, seeds − 1 degrees of freedom): reproduced if all do, contradicted if one case is below it by t SE, else not resolved",
        1e3 * V_SHAPE_MIN_DEPTH_M
    );
    if snapshot == 0 {
        return Finding {
            title: title.to_string(),
            verdict: Verdict::NotEvaluated,
            test,
            evidence: "no flow-pattern snapshot after t = 0 in every insert case".into(),
            note: "The run was too short for 20 % of the mass to leave every silo.".into(),
        };
    }
    let parts: Vec<String> = inserts
        .iter()
        .map(|c| {
            format!(
                "{}: {} at {} (t = 0: {})",
                c.name,
                mm(depth(c, snapshot)),
                c.v_frames[snapshot].label,
                mm(depth(c, 0))
            )
        })
        .collect();
    let base_text = cases
        .base
        .and_then(|b| depth(b, snapshot).map(|d| format!("; without insert {}", mm(Some(d)))))
        .unwrap_or_default();
    let evidence = format!(
        "interface sag at snapshot {snapshot}: {}{base_text}",
        parts.join("; ")
    );
    let Some(depths) = inserts
        .iter()
        .map(|c| depth(c, snapshot))
        .collect::<Option<Vec<Estimate>>>()
    else {
        return Finding {
            title: title.to_string(),
            verdict: Verdict::NotEvaluated,
            test,
            evidence,
            note: "Some interfaces had left the bands judged (too few particles of a layer near the axis or the wall).".into(),
        };
    };
    let threshold = Estimate::exact(V_SHAPE_MIN_DEPTH_M);
    let outcome = all(&depths
        .iter()
        .map(|d| less(threshold, *d))
        .collect::<Vec<_>>());
    let shallow: Vec<&str> = inserts
        .iter()
        .zip(&depths)
        .filter(|(_, d)| less(threshold, **d) == Outcome::Opposite)
        .map(|(c, _)| c.name.as_str())
        .collect();
    Finding {
        title: title.to_string(),
        verdict: Verdict::of(outcome),
        test,
        evidence,
        note: resolution_note(
            outcome,
            seeds_of(&inserts),
            if shallow.is_empty() {
                String::new()
            } else {
                format!("Shallow interfaces in {}: there the bed descends nearly as a block (mass flow) at the snapshot judged; the V may need a later snapshot to develop.", shallow.join(", "))
            },
        ),
    }
}

/// Finding 2: Outflow rate about equal for the three angles: an equivalence test.
fn equal_outflow_rates(title: &str, cases: &Cases) -> Finding {
    let Some(a) = &cases.angles else {
        return missing(title, ANGLE_CASES);
    };
    let rates: Vec<Estimate> = a.iter().map(|c| c.rate()).collect();
    let mean = rates.iter().map(|r| r.mean).sum::<Real>() / 3.0;
    let margin = EQUAL_RATE_TOLERANCE * mean;
    let mut outcomes = Vec::new();
    let mut pairs = Vec::new();
    for i in 0..3 {
        for j in i + 1..3 {
            outcomes.push(equivalent(rates[i], rates[j], margin));
            pairs.push(format!(
                "{} − {}: {:+.0}",
                ANGLE_NAMES[j],
                ANGLE_NAMES[i],
                rates[j].mean - rates[i].mean
            ));
        }
    }
    let outcome = all(&outcomes);
    let list: Vec<String> = rates
        .iter()
        .zip(ANGLE_NAMES)
        .map(|(r, n)| format!("{n}: {} particles/s", estimate_text(*r, 1.0, 0)))
        .collect();
    let base_text = cases.base.map_or(String::new(), |b| {
        format!(
            "; without insert {} particles/s",
            estimate_text(b.rate(), 1.0, 0)
        )
    });
    let slowest = a
        .iter()
        .zip(ANGLE_NAMES)
        .min_by(|x, y| {
            x.0.discharge_rate_particles_per_s
                .total_cmp(&y.0.discharge_rate_particles_per_s)
        })
        .map_or("", |x| x.1);
    Finding {
        title: title.to_string(),
        verdict: Verdict::of(outcome),
        test: format!(
            "equivalence with a margin of {:.0} % of the mean rate ({margin:.0} particles/s), two one-sided tests per pair: reproduced if every |difference| + t SE < margin, contradicted if one |difference| − t SE > margin, else not resolved (t: Student's 97.5 % quantile)",
            100.0 * EQUAL_RATE_TOLERANCE
        ),
        evidence: format!("{}{base_text}; differences {}", list.join(", "), pairs.join(", ")),
        note: match outcome {
            Outcome::Holds => match cases.base {
                Some(b) => format!(
                    "Relative to the silo without insert the three rates differ by {}.",
                    a.iter()
                        .map(|c| format!("{:+.0} %", 100.0 * (c.discharge_rate_particles_per_s / b.discharge_rate_particles_per_s.max(1e-12) - 1.0)))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                None => String::new(),
            },
            Outcome::Opposite => format!("The rate depends on the vertex angle here (slowest: {slowest}): the insert's lower corners are close enough to the orifice to narrow the flow feeding it."),
            Outcome::Unresolved { .. } => resolution_note(outcome, seeds_of(a), String::new()),
        },
    }
}

/// Finding 3: Low-speed zone: 90° smallest, 30° largest.
fn angle_low_speed_zone(title: &str, cases: &Cases) -> Finding {
    let Some(a) = &cases.angles else {
        return missing(title, ANGLE_CASES);
    };
    let items: Vec<(&str, Estimate)> = a
        .iter()
        .zip(ANGLE_NAMES)
        .map(|(c, n)| (n, c.low_speed()))
        .collect();
    extremes_finding(
        title,
        &items,
        ("θ = 90°", "θ = 30°"),
        " %",
        100.0,
        1,
        seeds_of(a),
        "The paper's ordering of the low-speed zones is reversed beyond the seed-to-seed noise; see the per-case velocity fields for where the zones differ.".into(),
    )
}

/// Finding 4: Maximum pressure at segment 10 (the three angle cases): s10 above every other
/// segment in every case.
fn pressure_peak_at_segment_ten(title: &str, cases: &Cases) -> Finding {
    let Some(a) = &cases.angles else {
        return missing(title, ANGLE_CASES);
    };
    let last = a[0].segment_pressure_pa.len();
    if last == 0 || a.iter().any(|c| c.segment_pressure_pa.len() != last) {
        return missing(title, "segment pressures");
    }
    let mut outcomes = Vec::new();
    let mut list = Vec::new();
    for (c, n) in a.iter().zip(ANGLE_NAMES) {
        let top = c.segment(last - 1);
        let mut closest: Option<(usize, Real)> = None;
        for k in 0..last - 1 {
            outcomes.push(less(c.segment(k), top));
            let gap = top.mean - c.segment(k).mean;
            if closest.is_none_or(|(_, g)| gap < g) {
                closest = Some((k, gap));
            }
        }
        let (k, _) = closest.unwrap_or((0, 0.0));
        list.push(format!(
            "{n}: max s{}, s{last} {} Pa, closest s{} {} Pa (s{last} − s{}: {})",
            c.max_segment(),
            estimate_text(top, 1.0, 1),
            k + 1,
            estimate_text(c.segment(k), 1.0, 1),
            k + 1,
            z_text(c.segment(k), top)
        ));
    }
    let outcome = all(&outcomes);
    let others: Vec<String> = cases
        .all
        .iter()
        .filter(|c| !a.iter().any(|x| x.name == c.name))
        .map(|c| format!("{}: s{}", c.name, c.max_segment()))
        .collect();
    Finding {
        title: title.to_string(),
        verdict: Verdict::of(outcome),
        test: format!("in each angle case, s{last} above every other segment by more than t SE of the difference (Student's t, 95 % two-sided, Welch–Satterthwaite degrees of freedom; {RESOLVING_Z:.2} for many): reproduced if all are, contradicted if one segment is above s{last} by t SE, else not resolved"),
        evidence: format!(
            "{} (other cases: {})",
            list.join("; "),
            if others.is_empty() {
                "none".into()
            } else {
                others.join(", ")
            }
        ),
        note: match outcome {
            Outcome::Holds => "s10 carries the weight of the bin above the hopper–bin junction (the switch stress of a hopper).".into(),
            Outcome::Opposite => "The peak sits lower on the hopper wall: the load reaching the upper hopper is carried partly by the bin walls (Janssen) and the insert.".into(),
            Outcome::Unresolved { .. } => resolution_note(outcome, seeds_of(a), String::new()),
        },
    }
}

/// Finding 5: Mean pressure: lowest at 90°, highest at 60°.
fn angle_mean_pressure(title: &str, cases: &Cases) -> Finding {
    let Some(a) = &cases.angles else {
        return missing(title, ANGLE_CASES);
    };
    let items: Vec<(&str, Estimate)> = a
        .iter()
        .zip(ANGLE_NAMES)
        .map(|(c, n)| (n, c.mean_pressure()))
        .collect();
    extremes_finding(
        title,
        &items,
        ("θ = 90°", "θ = 60°"),
        " Pa",
        1.0,
        1,
        seeds_of(a),
        "The ordering of the mean wall pressures is resolved the other way.".into(),
    )
}

/// Finding 6: Low-speed zone: D smallest, A largest.
fn level_low_speed_zone(title: &str, cases: &Cases) -> Finding {
    let Some(l) = &cases.levels else {
        return missing(title, LEVEL_CASES);
    };
    let items: Vec<(&str, Estimate)> = l
        .iter()
        .zip(LEVEL_NAMES)
        .map(|(c, n)| (n, c.low_speed()))
        .collect();
    extremes_finding(
        title,
        &items,
        ("D", "A"),
        " %",
        100.0,
        1,
        seeds_of(l),
        "The paper's ordering of the low-speed zones over the levels is reversed beyond the seed-to-seed noise.".into(),
    )
}

/// Finding 7: Pressure: A highest, D lowest.
fn level_pressure(title: &str, cases: &Cases) -> Finding {
    let Some(l) = &cases.levels else {
        return missing(title, LEVEL_CASES);
    };
    let items: Vec<(&str, Estimate)> = l
        .iter()
        .zip(LEVEL_NAMES)
        .map(|(c, n)| (n, c.mean_pressure()))
        .collect();
    extremes_finding(
        title,
        &items,
        ("D", "A"),
        " Pa",
        1.0,
        1,
        seeds_of(l),
        "The ordering of the mean wall pressures over the levels is resolved the other way.".into(),
    )
}
