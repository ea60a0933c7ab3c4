//! Small hardware traits (embedded-hal 1.0 has no encoder, motor or heater traits).
//!
//! The firmware implements them for timers in encoder mode and PWM channels on the board, and
//! for the simulated plant ([`crate::sim`]) in the emulator build.

/// A quadrature encoder: a free-running signed count (four counts per full A/B cycle).
pub trait QuadratureEncoder {
    /// The count now. It may wrap; [`crate::encoder::CountExtender`] widens a 16-bit counter.
    fn count(&mut self) -> i32;
}

/// An H-bridge motor driver.
pub trait MotorDriver {
    /// Drives with `duty` in -1..1 (positive pulls the tendon in); 0 coasts.
    fn set_duty(&mut self, duty: f32);
}

/// A low-side switched resistance-wire heater.
pub trait HeaterDriver {
    /// Drives with `duty` in 0..1 of the supply voltage's full power.
    fn set_duty(&mut self, duty: f32);
}

/// An optional temperature sensor on a heated joint.
pub trait TemperatureSensor {
    /// Degrees Celsius, or `None` if the reading failed.
    fn temperature_c(&mut self) -> Option<f32>;
}
