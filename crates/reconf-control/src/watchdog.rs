//! Host-silence watchdog: while the outputs are armed, a gap of more than `timeout` between
//! two valid host frames trips it. The controller then turns every output off and latches
//! [`reconf_protocol::Fault::HostSilence`] until the host re-arms.

use crate::Instant;

/// Default host-silence timeout (ms).
pub const HOST_SILENCE_TIMEOUT_MS: u32 = 500;

/// The watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HostWatchdog {
    timeout_us: u64,
    last_frame: Instant,
}

impl HostWatchdog {
    /// A watchdog with the given timeout.
    pub fn new(timeout_ms: u32) -> Self {
        Self { timeout_us: u64::from(timeout_ms) * 1000, last_frame: Instant(0) }
    }

    /// A valid frame arrived at `now`.
    pub fn feed(&mut self, now: Instant) {
        self.last_frame = self.last_frame.max(now);
    }

    /// Time since the last valid frame (µs).
    pub fn silence_us(&self, now: Instant) -> u64 {
        now.us_since(self.last_frame)
    }

    /// True when the host has been silent for longer than the timeout.
    pub fn expired(&self, now: Instant) -> bool {
        self.silence_us(now) > self.timeout_us
    }

    /// The timeout (ms).
    pub fn timeout_ms(&self) -> u32 {
        u32::try_from(self.timeout_us / 1000).unwrap_or(u32::MAX)
    }
}
