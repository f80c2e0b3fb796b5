//! The PI law of the flow controller (examples/flow_controller.rs), without middleware: mass
//! flow error in, insert height out, limited to the height descriptor's range.
//!
//! `u = I + kp·e`, `I += ki·e·dt`, with e = setpoint − measured (kg/s) and u the height (m):
//! a higher insert opens the annulus, so the gains are positive. Anti-windup by clamping the
//! integrator to the output limits: while the command is saturated the integrator cannot run
//! beyond the limit, so the command leaves the limit as soon as the error changes sign instead
//! of first unwinding a store of past error.

/// Gains and limits; see docs/flow_control.md for the values and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PiGains {
    /// m per kg/s.
    pub kp_m_s_per_kg: f64,
    /// m per kg/s per s of simulated time.
    pub ki_m_per_kg: f64,
}

#[derive(Clone, Debug)]
pub struct FlowPi {
    pub gains: PiGains,
    /// Output limits (m): the command never leaves [min, max].
    pub min_m: f64,
    pub max_m: f64,
    integral_m: f64,
}

/// One step's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PiOutput {
    pub command_m: f64,
    /// The unclamped command was outside the limits.
    pub saturated: bool,
}

impl FlowPi {
    /// Starts at `initial_m` (the insert's current height), so switching on does not move it.
    pub fn new(gains: PiGains, min_m: f64, max_m: f64, initial_m: f64) -> FlowPi {
        FlowPi {
            gains,
            min_m,
            max_m,
            integral_m: initial_m.clamp(min_m, max_m),
        }
    }

    pub fn integral_m(&self) -> f64 {
        self.integral_m
    }

    /// One sample: `error` = setpoint − measured (kg/s), `dt_s` since the previous sample
    /// (simulated time; a non-positive or non-finite dt integrates nothing).
    pub fn update(&mut self, error: f64, dt_s: f64) -> PiOutput {
        if error.is_finite() && dt_s.is_finite() && dt_s > 0.0 {
            self.integral_m = (self.integral_m + self.gains.ki_m_per_kg * error * dt_s)
                .clamp(self.min_m, self.max_m);
        }
        let raw = if error.is_finite() {
            self.integral_m + self.gains.kp_m_s_per_kg * error
        } else {
            self.integral_m
        };
        let command_m = raw.clamp(self.min_m, self.max_m);
        PiOutput {
            command_m,
            saturated: raw != command_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: PiGains = PiGains {
        kp_m_s_per_kg: 0.2,
        ki_m_per_kg: 0.5,
    };

    #[test]
    fn starts_where_the_insert_is_and_integrates_the_error() {
        let mut pi = FlowPi::new(GAINS, 0.03, 0.6, 0.06);
        assert_eq!(pi.update(0.0, 0.1).command_m, 0.06);
        let out = pi.update(0.01, 0.1);
        // I = 0.06 + 0.5·0.01·0.1, u = I + 0.2·0.01.
        assert!((out.command_m - (0.0605 + 0.002)).abs() < 1e-12, "{out:?}");
        assert!(!out.saturated);
    }

    #[test]
    fn saturates_at_the_limit_and_leaves_it_at_once_when_the_error_turns() {
        let mut pi = FlowPi::new(GAINS, 0.03, 0.6, 0.06);
        for _ in 0..10_000 {
            let out = pi.update(1.0, 0.1);
            assert!(out.command_m <= 0.6);
        }
        let out = pi.update(1.0, 0.1);
        assert_eq!(out.command_m, 0.6);
        assert!(out.saturated);
        // The integrator stopped at the limit: a small negative error moves the command off it
        // on the very next sample (a wound-up integrator would hold it there for ages).
        assert_eq!(pi.integral_m(), 0.6);
        let out = pi.update(-0.05, 0.1);
        assert!(out.command_m < 0.6 - 0.005 && !out.saturated, "{out:?}");
        for _ in 0..10_000 {
            assert!(pi.update(-1.0, 0.1).command_m >= 0.03);
        }
        assert_eq!(pi.integral_m(), 0.03);
    }

    #[test]
    fn bad_samples_do_not_move_the_command() {
        let mut pi = FlowPi::new(GAINS, 0.03, 0.6, 0.06);
        assert_eq!(pi.update(f64::NAN, 0.1).command_m, 0.06);
        assert_eq!(pi.update(0.0, -1.0).command_m, 0.06);
        assert_eq!(pi.integral_m(), 0.06);
    }
}
