//! Trapezoidal (or, for short moves, triangular) velocity profiles from rest to rest.

/// A move from `start` to `end` with cruise speed `v_max` and acceleration `a_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trapezoid {
    start: f32,
    direction: f32,
    distance: f32,
    v_peak: f32,
    a_max: f32,
    t_accel: f32,
    t_cruise: f32,
}

impl Trapezoid {
    /// Plans the move; `v_max` and `a_max` must be positive and finite (else `None`).
    pub fn new(start: f32, end: f32, v_max: f32, a_max: f32) -> Option<Self> {
        let ok = |x: f32| x.is_finite() && x > 0.0;
        if !ok(v_max) || !ok(a_max) || !start.is_finite() || !end.is_finite() {
            return None;
        }
        let distance = (end - start).abs();
        let direction = if end >= start { 1.0 } else { -1.0 };
        let d_accel = v_max * v_max / (2.0 * a_max);
        let (v_peak, t_accel, t_cruise) = if 2.0 * d_accel >= distance {
            let v = libm::sqrtf(a_max * distance);
            (v, v / a_max, 0.0)
        } else {
            (v_max, v_max / a_max, (distance - 2.0 * d_accel) / v_max)
        };
        Some(Self { start, direction, distance, v_peak, a_max, t_accel, t_cruise })
    }

    /// Total duration (s).
    pub fn duration_s(&self) -> f32 {
        2.0 * self.t_accel + self.t_cruise
    }

    /// Final position.
    pub fn end(&self) -> f32 {
        self.start + self.direction * self.distance
    }

    /// Position and velocity `t_s` seconds after the start (clamped to the move).
    pub fn sample(&self, t_s: f32) -> (f32, f32) {
        let t = if t_s.is_finite() { t_s.max(0.0) } else { 0.0 };
        let (s, v) = if t < self.t_accel {
            (0.5 * self.a_max * t * t, self.a_max * t)
        } else if t < self.t_accel + self.t_cruise {
            let d_accel = 0.5 * self.v_peak * self.t_accel;
            (d_accel + self.v_peak * (t - self.t_accel), self.v_peak)
        } else if t < self.duration_s() {
            let remaining = self.duration_s() - t;
            (self.distance - 0.5 * self.a_max * remaining * remaining, self.a_max * remaining)
        } else {
            (self.distance, 0.0)
        };
        (self.start + self.direction * s.min(self.distance), self.direction * v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(start: f32, end: f32, v: f32, a: f32, expect_duration_s: f32) {
        let p = Trapezoid::new(start, end, v, a).expect("valid");
        assert!((p.duration_s() - expect_duration_s).abs() < 1e-4, "{}", p.duration_s());
        assert_eq!(p.sample(0.0).0, start);
        assert!((p.sample(p.duration_s() + 1.0).0 - end).abs() < 1e-6);
        let mut last = start;
        let n = 200;
        for i in 0..=n {
            let t = p.duration_s() * i as f32 / n as f32;
            let (x, vel) = p.sample(t);
            assert!(vel.abs() <= v + 1e-5);
            assert!((x - last) * (end - start) >= -1e-6, "monotonic");
            last = x;
        }
    }

    #[test]
    fn trapezoid_and_triangle() {
        // 10 mm at 18.6 mm/s, 100 mm/s^2: accel 0.186 s over 1.73 mm, cruise 0.3516 s.
        check(0.0, 0.010, 0.0186, 0.1, 2.0 * 0.186 + (0.010 - 0.0186 * 0.186) / 0.0186);
        // Short move: triangle, peak sqrt(a d).
        check(0.005, 0.004, 0.1, 0.1, 2.0 * libm::sqrtf(0.1 * 0.001) / 0.1);
        check(0.0, 0.0, 0.1, 0.1, 0.0);
    }

    #[test]
    fn invalid_profiles() {
        assert!(Trapezoid::new(0.0, 1.0, 0.0, 1.0).is_none());
        assert!(Trapezoid::new(0.0, 1.0, 1.0, f32::INFINITY).is_none());
        assert!(Trapezoid::new(f32::NAN, 1.0, 1.0, 1.0).is_none());
    }
}
