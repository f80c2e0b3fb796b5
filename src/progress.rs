//! Progress of a long phase (the fill, a discharge, a study, an experiment): an `indicatif` bar
//! on a terminal, a log line every 10 s elsewhere (CI, log files, `ros2 launch`).
//!
//! The percent and the ETA come from what ends the phase: a discharge that runs until the silo
//! is empty is measured by the mass discharged ([`discharge_fraction`]), a fill by how far its
//! settling rule is from holding ([`SettleProgress`]), each or the cap on simulated time,
//! whichever is nearer. Updates come once per telemetry interval, never from
//! the per-step force loop.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::Real;

/// Off a terminal, one log line per this many seconds.
const LOG_EVERY: Duration = Duration::from_secs(10);
/// Bar positions per phase (0.1 % steps).
const BAR_LENGTH: u64 = 1000;

/// The numbers a bar or a log line shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Done fraction in [0, 1], when the phase has a known end.
    pub fraction: Option<Real>,
    /// Simulated seconds of this phase so far.
    pub sim_time_s: Real,
    /// Simulated seconds per wall second.
    pub real_time_factor: Real,
    /// Wall seconds left at the pace so far.
    pub eta_s: Option<Real>,
}

impl Reading {
    pub fn new(sim_time_s: Real, fraction: Option<Real>, wall_s: Real) -> Self {
        let fraction = fraction.map(|f| {
            if f.is_finite() {
                f.clamp(0.0, 1.0)
            } else {
                0.0
            }
        });
        Self {
            fraction,
            sim_time_s,
            real_time_factor: sim_time_s / wall_s.max(1e-9),
            eta_s: fraction
                .filter(|&f| f > 0.0)
                .map(|f| wall_s * (1.0 - f) / f),
        }
    }

    /// The log line off a terminal: `discharge [####......]  42.0% t = … s, real-time factor … ETA … s detail`.
    pub fn log_line(&self, phase: &str, detail: &str) -> String {
        let (bar, eta) = match (self.fraction, self.eta_s) {
            (Some(f), eta) => {
                let filled = (f * 30.0) as usize;
                (
                    format!(
                        "[{}{}] {:5.1}%",
                        "#".repeat(filled),
                        ".".repeat(30 - filled),
                        100.0 * f
                    ),
                    eta.map_or(String::new(), |e| format!(" ETA {e:.0} s")),
                )
            }
            (None, _) => (String::new(), String::new()),
        };
        format!(
            "{phase} {bar} t = {:.3} s, real-time factor {:.4}{eta} {detail}",
            self.sim_time_s, self.real_time_factor
        )
    }

    /// The text beside the bar on a terminal.
    fn bar_message(&self, detail: &str) -> String {
        let eta = self
            .eta_s
            .map_or(String::new(), |e| format!(", ETA {}", clock(e)));
        format!(
            "t = {:.2} s, {:.3}× real time{eta}  {detail}",
            self.sim_time_s, self.real_time_factor
        )
    }
}

/// `1h02m`, `3m05s`, `42s`.
fn clock(seconds: Real) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, (s / 60) % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
    }
}

/// Done fraction of a discharge that stops at `cap_s` of simulated time or, when `until_empty`,
/// as soon as the silo is empty: the nearer of the two ends.
pub fn discharge_fraction(
    sim_time_s: Real,
    cap_s: Real,
    until_empty: bool,
    discharged_mass_fraction: Real,
) -> Real {
    let by_time = sim_time_s / cap_s.max(1e-12);
    let f = if until_empty {
        by_time.max(discharged_mass_fraction)
    } else {
        by_time
    };
    f.clamp(0.0, 1.0)
}

/// The fill's settling rule (`fill.settle_*`, `Silo::settle`) as the progress sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleRule {
    pub min_time_s: Real,
    pub max_time_s: Real,
    pub kinetic_energy_j: Real,
    pub height_tolerance: Real,
    pub wall_force_tolerance: Real,
}

impl SettleRule {
    pub fn of(fill: &crate::config::FillConfig) -> Self {
        Self {
            min_time_s: fill.min_settle_time_s.min(fill.max_settle_time_s),
            max_time_s: fill.max_settle_time_s,
            kinetic_energy_j: fill.settle_kinetic_energy_j,
            height_tolerance: fill.settle_height_tolerance,
            wall_force_tolerance: fill.settle_wall_force_tolerance,
        }
    }
}

/// How far `value` has come down from `peak` to `target` on a log scale: 0 at the peak, 1 at
/// or below the target (a target of 0 is reached only at 0).
fn toward(value: Real, peak: Real, target: Real) -> Real {
    if value <= target {
        1.0
    } else if target <= 0.0 || peak <= value {
        0.0
    } else {
        ((peak / value).ln() / (peak / target).ln()).clamp(0.0, 1.0)
    }
}

/// Done fraction of a fill that stops on its settling rule ([`SettleRule`]): the rule holds when
/// every one of its conditions does, so the fraction is that of the condition furthest from
/// holding (the time toward `min_time_s`; the mean kinetic energy and the window-to-window
/// changes of the fill height and of the bin-wall force, each on a log scale from the highest
/// seen to its threshold; a change not measured yet counts 0), or the time toward the cap
/// `max_time_s`, whichever is further. [`Progress::update`] never shows it going back.
#[derive(Clone, Debug)]
pub struct SettleProgress {
    rule: SettleRule,
    peak: [Real; 3],
}

impl SettleProgress {
    pub fn new(rule: SettleRule) -> Self {
        Self {
            rule,
            peak: [0.0; 3],
        }
    }

    /// After `elapsed` s of settling: the mean kinetic energy per particle and, once two
    /// windows have been compared, the relative changes of the fill height and bin-wall force.
    pub fn fraction(
        &mut self,
        elapsed: Real,
        mean_energy_j: Real,
        changes: Option<(Real, Real)>,
    ) -> Real {
        let r = &self.rule;
        let by_cap = elapsed / r.max_time_s.max(1e-12);
        let by_min_time = if r.min_time_s > 0.0 {
            elapsed / r.min_time_s
        } else {
            1.0
        };
        let values = [
            Some(mean_energy_j),
            changes.map(|c| c.0),
            changes.map(|c| c.1),
        ];
        let targets = [
            r.kinetic_energy_j,
            r.height_tolerance,
            r.wall_force_tolerance,
        ];
        let mut rule = by_min_time.min(1.0);
        for k in 0..3 {
            rule = rule.min(match values[k] {
                Some(v) if v.is_finite() => {
                    self.peak[k] = self.peak[k].max(v);
                    toward(v, self.peak[k], targets[k])
                }
                _ => 0.0,
            });
        }
        by_cap.max(rule).clamp(0.0, 1.0)
    }
}

/// One progress display for a sequence of phases; see the module docs.
pub struct Progress {
    enabled: bool,
    terminal: bool,
    bar: Option<ProgressBar>,
    phase: String,
    started: Instant,
    last_log: Instant,
    /// The furthest fraction of this phase: the display never goes back.
    furthest: Option<Real>,
}

impl Progress {
    /// A bar when stderr is a terminal, log lines otherwise; nothing at all when not `enabled`.
    pub fn new(enabled: bool) -> Self {
        Self::with_terminal(enabled, std::io::stderr().is_terminal())
    }

    /// A bar on a terminal and nothing elsewhere: for callers that keep their own log lines.
    pub fn terminal_only() -> Self {
        let terminal = std::io::stderr().is_terminal();
        Self::with_terminal(terminal, terminal)
    }

    pub fn with_terminal(enabled: bool, terminal: bool) -> Self {
        Self {
            enabled,
            terminal,
            bar: None,
            phase: String::new(),
            started: Instant::now(),
            last_log: Instant::now(),
            furthest: None,
        }
    }

    /// True when this shows a bar (so the caller's own log lines would only break it).
    pub fn shows_bar(&self) -> bool {
        self.enabled && self.terminal
    }

    /// Reports `sim_time_s` simulated seconds and the done `fraction` of `phase`. Returns the log
    /// line when one was written (off a terminal, at most every 10 s).
    pub fn update(
        &mut self,
        phase: &str,
        sim_time_s: Real,
        fraction: Option<Real>,
        detail: &str,
    ) -> Option<String> {
        if !self.enabled {
            return None;
        }
        if phase != self.phase {
            // A new phase starts its own clock; the first one runs from `new`.
            if !self.phase.is_empty() {
                self.finish();
            }
            self.phase = phase.to_string();
        }
        self.furthest = match (self.furthest, fraction) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => b.or(a),
        };
        let reading = Reading::new(
            sim_time_s,
            self.furthest,
            self.started.elapsed().as_secs_f64(),
        );
        if self.terminal {
            let bar = self
                .bar
                .get_or_insert_with(|| new_bar(phase, fraction.is_some()));
            if let Some(f) = reading.fraction {
                bar.set_position((f * BAR_LENGTH as Real) as u64);
            }
            bar.set_message(reading.bar_message(detail));
            return None;
        }
        if self.last_log.elapsed() < LOG_EVERY {
            return None;
        }
        self.last_log = Instant::now();
        let line = reading.log_line(phase, detail);
        log::info!("{line}");
        Some(line)
    }

    /// Ends the phase: clears the bar and starts the clock again for the next phase.
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        self.phase.clear();
        self.furthest = None;
        self.started = Instant::now();
        self.last_log = Instant::now();
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

fn new_bar(phase: &str, bounded: bool) -> ProgressBar {
    let bar = if bounded {
        ProgressBar::with_draw_target(Some(BAR_LENGTH), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
    };
    let template = if bounded {
        "{prefix:>9} [{bar:20}] {percent:>3}% {wide_msg}"
    } else {
        "{prefix:>9} {spinner} {wide_msg}"
    };
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("#>."));
    }
    bar.set_prefix(phase.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_until_empty_is_measured_by_mass_not_by_the_cap() {
        // The default simulate: 30 s cap, silo empty after about 4.3 s.
        assert_eq!(discharge_fraction(4.0, 30.0, true, 0.95), 0.95);
        // Early, the slow end (the cap) is not the nearer one either.
        assert_eq!(discharge_fraction(1.0, 30.0, true, 0.2), 0.2);
        // A run that must last its duration is measured by time only.
        assert_eq!(discharge_fraction(3.0, 30.0, false, 0.95), 0.1);
        // A clog: the mass stops, the cap takes over.
        assert!((discharge_fraction(27.0, 30.0, true, 0.4) - 0.9).abs() < 1e-12);
    }

    #[test]
    fn the_log_line_shows_percent_and_eta_from_the_fraction() {
        // Half the mass out after 20 s of wall time: 20 s to go, whatever the cap is.
        let reading = Reading::new(2.0, Some(discharge_fraction(2.0, 30.0, true, 0.5)), 20.0);
        assert_eq!(reading.eta_s, Some(20.0));
        assert_eq!(reading.real_time_factor, 0.1);
        let line = reading.log_line("discharge", "100 discharged");
        assert_eq!(
            line,
            "discharge [###############...............]  50.0% t = 2.000 s, real-time factor 0.1000 ETA 20 s 100 discharged"
        );
        let open = Reading::new(1.0, None, 2.0).log_line("node", "");
        assert_eq!(open, "node  t = 1.000 s, real-time factor 0.5000 ");
    }

    #[test]
    fn a_fill_is_measured_by_the_condition_of_its_rule_furthest_from_holding() {
        let rule = SettleRule {
            min_time_s: 0.3,
            max_time_s: 10.0,
            kinetic_energy_j: 1e-6,
            height_tolerance: 1e-3,
            wall_force_tolerance: 1e-2,
        };
        let mut p = SettleProgress::new(rule);
        // Before two windows are compared only the time toward the cap counts.
        assert_eq!(p.fraction(1.0, 1e-2, None), 0.1);
        // Changes at their first (peak) values: still the cap.
        assert_eq!(p.fraction(2.0, 1e-4, Some((1e-1, 1e0))), 0.2);
        // Energy half way down (log scale), height change half way (1e-1 → 1e-2 of 1e-3),
        // the force change already below its tolerance: the rule is half way.
        let f = p.fraction(2.5, 1e-4, Some((1e-2, 1e-3)));
        assert!((f - 0.5).abs() < 1e-12, "{f}");
        // Every condition met: done, even long before the cap.
        assert_eq!(p.fraction(3.0, 1e-7, Some((1e-4, 1e-3))), 1.0);
        // The kinetic energy alone (the old measure) is not enough: the bed still compacts.
        let mut q = SettleProgress::new(rule);
        q.fraction(0.1, 1e-2, Some((1e-1, 1e-1)));
        assert!(q.fraction(0.4, 1e-8, Some((1e-1, 1e-1))) < 0.05);
        // min_time_s not reached yet holds it back.
        let mut r = SettleProgress::new(SettleRule {
            min_time_s: 4.0,
            ..rule
        });
        assert_eq!(r.fraction(2.0, 1e-8, Some((0.0, 0.0))), 0.5);
    }

    #[test]
    fn off_a_terminal_lines_come_at_most_every_ten_seconds_and_never_go_back() {
        let mut p = Progress::with_terminal(true, false);
        assert_eq!(p.update("discharge", 0.1, Some(0.1), ""), None);
        p.last_log -= LOG_EVERY;
        p.started -= Duration::from_secs(10);
        let line = p.update("discharge", 0.5, Some(0.5), "x").unwrap();
        assert!(
            line.contains(" 50.0%") && line.contains("ETA 10 s"),
            "{line}"
        );
        p.last_log -= LOG_EVERY;
        let line = p.update("discharge", 0.6, Some(0.4), "x").unwrap();
        assert!(line.contains(" 50.0%"), "{line}");
        let mut off = Progress::with_terminal(false, false);
        off.last_log -= LOG_EVERY;
        assert_eq!(off.update("discharge", 1.0, Some(1.0), ""), None);
    }
}
