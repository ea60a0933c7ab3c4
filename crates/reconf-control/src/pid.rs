//! PID controller with output limits and anti-windup.
//!
//! Anti-windup is conditional integration (the integrator does not grow while the output is
//! saturated in the direction it would push) plus a hard clamp on the integral term. The
//! derivative acts on the measurement, not the error, so set-point steps do not kick.

use crate::clamp;

/// Gains and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f32,
    /// Integral gain (per second).
    pub ki: f32,
    /// Derivative gain (seconds).
    pub kd: f32,
    /// Output lower limit.
    pub out_min: f32,
    /// Output upper limit.
    pub out_max: f32,
    /// Largest magnitude of the integral term's contribution to the output.
    pub integral_limit: f32,
}

/// PID state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    gains: PidGains,
    integral: f32,
    last_measurement: Option<f32>,
}

impl Pid {
    /// A reset controller.
    pub fn new(gains: PidGains) -> Self {
        Self { gains, integral: 0.0, last_measurement: None }
    }

    /// Forgets the integral and the derivative history.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.last_measurement = None;
    }

    /// The integral term's current contribution to the output.
    pub fn integral_term(&self) -> f32 {
        self.integral
    }

    /// One update with `feedforward` added before saturation; returns the limited output.
    /// A non-positive or non-finite `dt_s` only applies the proportional and feedforward part.
    pub fn update(&mut self, setpoint: f32, measurement: f32, feedforward: f32, dt_s: f32) -> f32 {
        let g = self.gains;
        let error = setpoint - measurement;
        let valid_dt = dt_s.is_finite() && dt_s > 0.0;
        let derivative = match (self.last_measurement, valid_dt) {
            (Some(last), true) => -(measurement - last) / dt_s,
            _ => 0.0,
        };
        self.last_measurement = Some(measurement);
        let unsaturated_without_i = feedforward + g.kp * error + g.kd * derivative;
        if valid_dt {
            let candidate = clamp(self.integral + g.ki * error * dt_s, -g.integral_limit, g.integral_limit);
            let total = unsaturated_without_i + candidate;
            let pushes_further = (total > g.out_max && error > 0.0) || (total < g.out_min && error < 0.0);
            if !pushes_further {
                self.integral = candidate;
            }
        }
        let out = unsaturated_without_i + self.integral;
        if out.is_finite() { clamp(out, g.out_min, g.out_max) } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: PidGains = PidGains { kp: 1.0, ki: 5.0, kd: 0.0, out_min: -1.0, out_max: 1.0, integral_limit: 1.0 };

    #[test]
    fn integral_does_not_wind_up_while_saturated() {
        let mut pid = Pid::new(GAINS);
        for _ in 0..1000 {
            let out = pid.update(10.0, 0.0, 0.0, 0.01);
            assert_eq!(out, 1.0);
        }
        // Error of 10 with kp = 1 saturates alone: nothing may have been integrated.
        assert_eq!(pid.integral_term(), 0.0);
    }

    #[test]
    fn integral_removes_steady_state_error() {
        // Plant: y = u - 0.3 (a constant disturbance), instantaneous.
        let mut pid = Pid::new(PidGains { kp: 0.5, ..GAINS });
        let mut y = 0.0;
        for _ in 0..2000 {
            let u = pid.update(0.5, y, 0.0, 0.01);
            y = u - 0.3;
        }
        assert!((y - 0.5).abs() < 1e-3, "y = {y}");
    }

    #[test]
    fn bad_dt_is_harmless() {
        let mut pid = Pid::new(GAINS);
        assert_eq!(pid.update(0.5, 0.0, 0.0, f32::NAN), 0.5);
        assert_eq!(pid.update(0.5, 0.0, 0.0, -1.0), 0.5);
        assert_eq!(pid.update(f32::NAN, 0.0, 0.0, 0.01), 0.0);
    }
}
