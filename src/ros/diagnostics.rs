//! The solver's health on `/diagnostics`, without middleware: one
//! `diagnostic_msgs/DiagnosticStatus` from two readings one wall second apart.
//!
//! Level ([`assess`]): ERROR once the solver has stopped on an error (the message is the
//! error); WARN when, since the previous reading, telemetry samples or shared-memory frames
//! were dropped, or the recording fell behind (messages dropped, or its queue more than
//! [`RECORDING_QUEUE_WARN_FRACTION`] full); OK otherwise. Rates (real-time factor, ns per
//! particle-step) are over the window between the two readings.

use crate::config::Preset;
use crate::ros::interfaces::{DiagnosticStatus, KeyValue};
use crate::ros::solver_health::HealthSample;

/// A recording queue fuller than this (of its capacity) is falling behind.
pub const RECORDING_QUEUE_WARN_FRACTION: f64 = 0.5;

/// The recorders' counters (all recorders of the node together).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RecordingStats {
    pub queue_depth: u64,
    pub queue_capacity: u64,
    pub bytes_written: u64,
    pub dropped: u64,
}

/// What the node reads at one diagnostics tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reading {
    pub health: HealthSample,
    /// Telemetry samples lost so far (queue overflow, or skipped by a lagging node).
    pub telemetry_dropped: u64,
    /// `None`: not recording.
    pub recording: Option<RecordingStats>,
}

/// The window between two readings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    pub wall_s: f64,
    pub time_step_s: f64,
    pub paused: bool,
    /// The `preset` the solver runs, and the pacing asked for (`real_time_factor`, 0 = none).
    pub preset: Preset,
    pub target_real_time_factor: f64,
}

/// Level and message of the status; see the module docs.
pub fn assess(prev: &Reading, now: &Reading, window: &Window) -> (u8, String) {
    if let Some(failure) = &now.health.failure {
        return (
            DiagnosticStatus::ERROR,
            format!("solver stopped: {failure}"),
        );
    }
    let mut warnings = Vec::new();
    let telemetry = now.telemetry_dropped.saturating_sub(prev.telemetry_dropped);
    if telemetry > 0 {
        warnings.push(format!(
            "{telemetry} telemetry samples dropped in the last {:.1} s: the node lags the solver",
            window.wall_s
        ));
    }
    let shm = now
        .health
        .shm_dropped
        .saturating_sub(prev.health.shm_dropped);
    if shm > 0 {
        warnings.push(format!("{shm} shared-memory frames dropped"));
    }
    if let Some(r) = &now.recording {
        let dropped = r
            .dropped
            .saturating_sub(prev.recording.map_or(0, |p| p.dropped));
        let full = r.queue_depth as f64 > RECORDING_QUEUE_WARN_FRACTION * r.queue_capacity as f64;
        if dropped > 0 || full {
            warnings.push(format!(
                "the recording falls behind: {dropped} messages dropped, queue {} of {}",
                r.queue_depth, r.queue_capacity
            ));
        }
    }
    if !warnings.is_empty() {
        return (DiagnosticStatus::WARN, warnings.join("; "));
    }
    // The solver records the bed's state with its first telemetry, right after the fill.
    let state = if now.health.particles == 0 {
        "starting (filling or loading the fill)"
    } else if window.paused {
        "paused"
    } else {
        "running"
    };
    (DiagnosticStatus::OK, state.into())
}

/// Simulated seconds per wall second over the window.
pub fn real_time_factor(prev: &Reading, now: &Reading, window: &Window) -> f64 {
    let steps = now.health.steps.saturating_sub(prev.health.steps);
    if window.wall_s <= 0.0 {
        return 0.0;
    }
    steps as f64 * window.time_step_s / window.wall_s
}

/// Wall ns per particle-step inside the steps, over the window (over the whole run when no
/// step was taken in it, e.g. while paused; 0 before the first step).
pub fn ns_per_particle_step(prev: &Reading, now: &Reading) -> f64 {
    let (a, b) = (&prev.health, &now.health);
    let particle_steps = b.particle_steps.saturating_sub(a.particle_steps);
    if particle_steps > 0 {
        b.step_ns.saturating_sub(a.step_ns) as f64 / particle_steps as f64
    } else if b.particle_steps > 0 {
        b.step_ns as f64 / b.particle_steps as f64
    } else {
        0.0
    }
}

/// The whole status: `name` (e.g. "silo_dem: solver"), `hardware_id` (the node).
pub fn solver_status(
    name: &str,
    hardware_id: &str,
    prev: &Reading,
    now: &Reading,
    window: &Window,
) -> DiagnosticStatus {
    let (level, message) = assess(prev, now, window);
    let h = &now.health;
    let kv = |key: &str, value: String| KeyValue {
        key: key.into(),
        value,
    };
    let contacts_per_particle = if h.particles_in_silo > 0 {
        h.contacts as f64 / h.particles_in_silo as f64
    } else {
        0.0
    };
    let recording = now.recording.unwrap_or_default();
    DiagnosticStatus {
        level,
        name: name.into(),
        message,
        hardware_id: hardware_id.into(),
        values: vec![
            kv(
                "real-time factor",
                format!("{:.4}", real_time_factor(prev, now, window)),
            ),
            kv(
                "target real-time factor",
                format!("{:.4}", window.target_real_time_factor),
            ),
            kv("preset", window.preset.to_string()),
            kv(
                "ns per particle-step",
                format!("{:.1}", ns_per_particle_step(prev, now)),
            ),
            kv("particles in the silo", h.particles_in_silo.to_string()),
            kv("particles", h.particles.to_string()),
            kv(
                "contacts per particle",
                format!("{contacts_per_particle:.3}"),
            ),
            kv("kinetic energy (J)", format!("{:.6e}", h.kinetic_energy_j)),
            kv("steps since start", h.steps.to_string()),
            kv(
                "simulated time since start (s)",
                format!("{:.6}", h.steps as f64 * window.time_step_s),
            ),
            kv(
                "telemetry samples dropped",
                now.telemetry_dropped.to_string(),
            ),
            kv(
                "shared-memory frames published",
                h.shm_published.to_string(),
            ),
            kv("shared-memory frames dropped", h.shm_dropped.to_string()),
            kv(
                "recording",
                if now.recording.is_some() { "on" } else { "off" }.into(),
            ),
            kv("recording queue depth", recording.queue_depth.to_string()),
            kv(
                "recording bytes written",
                recording.bytes_written.to_string(),
            ),
            kv("recording messages dropped", recording.dropped.to_string()),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WINDOW: Window = Window {
        wall_s: 1.0,
        time_step_s: 1e-5,
        paused: false,
        preset: Preset::Live,
        target_real_time_factor: 1.0,
    };

    fn reading(steps: u64) -> Reading {
        Reading {
            health: HealthSample {
                steps,
                particle_steps: steps * 600,
                step_ns: steps * 600 * 40,
                particles: 600,
                particles_in_silo: 590,
                contacts: 885,
                kinetic_energy_j: 2e-3,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        &s.values.iter().find(|kv| kv.key == key).unwrap().value
    }

    #[test]
    fn ok_while_running_with_the_window_rates() {
        let (prev, now) = (reading(1000), reading(11_000));
        let s = solver_status("silo_dem: solver", "/silo_dem", &prev, &now, &WINDOW);
        assert_eq!(s.level, DiagnosticStatus::OK);
        assert_eq!(s.message, "running");
        // 10,000 steps of 10 µs in one wall second.
        assert_eq!(value(&s, "real-time factor"), "0.1000");
        assert_eq!(value(&s, "target real-time factor"), "1.0000");
        assert_eq!(value(&s, "preset"), "live");
        assert_eq!(value(&s, "ns per particle-step"), "40.0");
        assert_eq!(value(&s, "contacts per particle"), "1.500");
        assert_eq!(value(&s, "particles in the silo"), "590");
        assert_eq!(value(&s, "steps since start"), "11000");
        assert_eq!(value(&s, "recording"), "off");
        assert_eq!(s.hardware_id, "/silo_dem");
    }

    #[test]
    fn paused_and_starting_are_ok_with_no_rate() {
        let now = reading(500);
        let paused = Window {
            paused: true,
            ..WINDOW
        };
        let (level, message) = assess(&now, &now, &paused);
        assert_eq!((level, message.as_str()), (DiagnosticStatus::OK, "paused"));
        assert_eq!(real_time_factor(&now, &now, &paused), 0.0);
        // No step in the window: the run's figure.
        assert_eq!(ns_per_particle_step(&now, &now), 40.0);
        let start = Reading::default();
        assert!(assess(&start, &start, &WINDOW).1.starts_with("starting"));
        // Filled and paused at t = 0: paused, not starting.
        let filled = reading(0);
        assert_eq!(assess(&filled, &filled, &paused).1, "paused");
        assert_eq!(ns_per_particle_step(&start, &start), 0.0);
    }

    #[test]
    fn new_drops_warn_old_ones_do_not() {
        let prev = Reading {
            telemetry_dropped: 3,
            ..reading(10)
        };
        let mut now = Reading {
            telemetry_dropped: 3,
            ..reading(20)
        };
        assert_eq!(assess(&prev, &now, &WINDOW).0, DiagnosticStatus::OK);
        now.telemetry_dropped = 5;
        let (level, message) = assess(&prev, &now, &WINDOW);
        assert_eq!(level, DiagnosticStatus::WARN);
        assert!(message.contains("2 telemetry samples dropped"), "{message}");
        now.telemetry_dropped = 3;
        now.health.shm_dropped = 1;
        let (level, message) = assess(&prev, &now, &WINDOW);
        assert_eq!(level, DiagnosticStatus::WARN);
        assert!(
            message.contains("1 shared-memory frames dropped"),
            "{message}"
        );
    }

    #[test]
    fn a_recording_that_falls_behind_warns() {
        let stats = RecordingStats {
            queue_depth: 10,
            queue_capacity: 4096,
            bytes_written: 1 << 20,
            dropped: 7,
        };
        let prev = Reading {
            recording: Some(stats),
            ..reading(10)
        };
        let mut now = Reading {
            recording: Some(stats),
            ..reading(20)
        };
        assert_eq!(assess(&prev, &now, &WINDOW).0, DiagnosticStatus::OK);
        let s = solver_status("n", "h", &prev, &now, &WINDOW);
        assert_eq!(value(&s, "recording bytes written"), "1048576");
        assert_eq!(value(&s, "recording queue depth"), "10");
        now.recording = Some(RecordingStats {
            queue_depth: 3000,
            ..stats
        });
        let (level, message) = assess(&prev, &now, &WINDOW);
        assert_eq!(level, DiagnosticStatus::WARN);
        assert!(message.contains("queue 3000 of 4096"), "{message}");
        now.recording = Some(RecordingStats {
            dropped: 8,
            ..stats
        });
        assert_eq!(assess(&prev, &now, &WINDOW).0, DiagnosticStatus::WARN);
    }

    #[test]
    fn a_stopped_solver_is_an_error_with_its_message() {
        let mut now = Reading {
            telemetry_dropped: 9,
            ..reading(20)
        };
        now.health.failure = Some("step 12: overlap of 0.600 exceeds the limit 0.5".into());
        let (level, message) = assess(&reading(10), &now, &WINDOW);
        assert_eq!(level, DiagnosticStatus::ERROR);
        assert!(
            message.contains("solver stopped: step 12: overlap"),
            "{message}"
        );
    }
}
