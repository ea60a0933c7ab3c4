//! Hardware-independent control logic of the reconf controller.
//!
//! Everything here is `no_std`, allocation-free and takes time as an argument ([`Instant`]),
//! so the same code runs in the firmware and in host tests with a mock clock.
//!
//! * [`motor`]: one tendon motor channel: quadrature counting ([`encoder`]), speed and position
//!   PID with anti-windup ([`pid`]), trapezoidal moves ([`trajectory`]), tendon displacement
//!   through the capstan radius, stall detection and limits.
//! * [`heater`]: one resistance-wire heater channel (SVJ or SMB) with hard safety: off by
//!   default, on-time and energy budget per phase, hold duty cap, cool-down, expiring lease,
//!   optional thermal-runaway checks.
//! * [`watchdog`]: the host-silence watchdog (500 ms) with a latched fault.
//! * [`sequencer`]: the gaits of thesis section 2.4.3 and the bistable tuning procedure of 3.2.1.
//! * [`controller`]: ties them together behind [`reconf_protocol`]'s commands.
//! * [`sim`]: simulated motor, encoder and heater, for tests and the emulator firmware.
//! * [`hal`]: the small hardware traits the firmware implements.
//!
//! # Units
//!
//! | quantity | unit |
//! |---|---|
//! | tendon displacement | m |
//! | speed | m/s |
//! | angle | rad |
//! | time | [`Instant`] in µs; durations in s (`_s`) or ms (`_ms`) as named |
//! | energy, power | J, W |
//! | motor and heater drive | duty, -1..1 (motor) or 0..1 (heater) |
//!
//! Numbers are `f32`, the firmware's precision.
#![cfg_attr(not(test), no_std)]

pub mod controller;
pub mod encoder;
pub mod hal;
pub mod heater;
pub mod motor;
pub mod pid;
pub mod sequencer;
pub mod sim;
pub mod trajectory;
pub mod watchdog;

pub use controller::{Controller, ControllerConfig, Inputs, Outputs};

/// A point in time: microseconds since boot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Instant(pub u64);

impl Instant {
    /// From microseconds since boot.
    pub const fn from_us(us: u64) -> Self {
        Instant(us)
    }

    /// From milliseconds since boot.
    pub const fn from_ms(ms: u64) -> Self {
        Instant(ms * 1000)
    }

    /// Microseconds since boot.
    pub const fn as_us(self) -> u64 {
        self.0
    }

    /// Milliseconds since boot (saturating to `u32`).
    pub fn as_ms_u32(self) -> u32 {
        u32::try_from(self.0 / 1000).unwrap_or(u32::MAX)
    }

    /// This instant plus `us` microseconds.
    pub const fn plus_us(self, us: u64) -> Self {
        Instant(self.0.saturating_add(us))
    }

    /// Microseconds from `earlier` to `self`, 0 if `earlier` is later.
    pub const fn us_since(self, earlier: Instant) -> u64 {
        self.0.saturating_sub(earlier.0)
    }

    /// Seconds from `earlier` to `self`, 0 if `earlier` is later.
    pub fn s_since(self, earlier: Instant) -> f32 {
        self.us_since(earlier) as f32 * 1e-6
    }
}

/// Seconds to the nearest whole microsecond (negative and NaN give 0).
pub fn s_to_us(seconds: f32) -> u64 {
    if seconds.is_finite() && seconds > 0.0 { libm::round(f64::from(seconds) * 1e6) as u64 } else { 0 }
}

pub(crate) fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}
