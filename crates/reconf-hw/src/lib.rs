//! Host side of the link to the reconf controller (the STM32F405 firmware or its emulator
//! build) over a serial port.
//!
//! * [`Link::open`] opens the port and performs the handshake (hello, retried until the
//!   controller answers; the protocol version must match).
//! * Commands are absolute set-points and each request is resent with the same sequence
//!   number until it is answered, so retries are harmless.
//! * Waiting calls ([`Link::wait_for`], [`Link::pump_for`], [`Link::heat_for`]) send
//!   heartbeats, so the controller's 500 ms host-silence watchdog stays fed.
//! * Telemetry is collected in the background of every read ([`Link::take_telemetry`]);
//!   gaps in its sequence numbers are counted ([`Link::lost_telemetry`]).
//! * [`Link::shutdown`] and [`Link::close`] leave every output off, and so does dropping the
//!   link; a lost port is [`HwError::PortLost`], never a hang: every read has a deadline.
//! * [`SimulatedController`] runs the firmware's control logic against the simulated plant
//!   on a pseudo-terminal, for tests and demos without hardware.
//!
//! Units are SI (m, m/s, rad, s) as in [`reconf_protocol`].

mod error;
mod link;
mod simulated;

pub use error::{HwError, Result, describe};
pub use link::{Link, LinkConfig, command_name};
pub use reconf_control::sequencer::cycle_s as gait_cycle_s;
pub use reconf_protocol as protocol;
pub use simulated::{SimulatedController, TELEMETRY_PERIOD};
