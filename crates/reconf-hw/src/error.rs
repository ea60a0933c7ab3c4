//! The crate's error type.

use reconf_protocol::{CommandError, Fault, FrameError};

/// Everything that can go wrong on the link.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HwError {
    /// The serial port could not be opened or configured.
    #[error("cannot open serial port {port}")]
    Open {
        /// The port's path.
        port: String,
        /// The cause.
        #[source]
        source: serialport::Error,
    },
    /// The port failed or disappeared (unplugged, emulator exited).
    #[error("serial port lost")]
    PortLost(#[source] std::io::Error),
    /// The controller did not answer the handshake.
    #[error("no answer to the handshake after {attempts} attempts")]
    Handshake {
        /// Hello requests sent.
        attempts: u32,
    },
    /// The controller speaks another protocol version.
    #[error("controller speaks protocol version {device}, this host speaks {host}")]
    VersionMismatch {
        /// The controller's version.
        device: u8,
        /// Ours.
        host: u8,
    },
    /// No reply to a request after all retries.
    #[error("no reply to {command} after {attempts} attempts")]
    Timeout {
        /// The command's name.
        command: &'static str,
        /// Attempts made.
        attempts: u32,
    },
    /// The controller refused a command.
    #[error("controller refused {command}: {}", describe(error))]
    Refused {
        /// The command's name.
        command: &'static str,
        /// Its reason.
        error: CommandError,
    },
    /// A reply of the wrong kind arrived.
    #[error("unexpected reply to {command}")]
    UnexpectedReply {
        /// The command's name.
        command: &'static str,
    },
    /// A waited-for condition did not occur in time.
    #[error("timed out after {waited_ms} ms waiting for {what}")]
    WaitTimeout {
        /// What was awaited.
        what: &'static str,
        /// How long (ms).
        waited_ms: u64,
    },
    /// A set-point outside what the protocol can carry or the controller accepts.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A message could not be framed.
    #[error("cannot frame message: {0}")]
    Frame(FrameError),
    /// The controller latched a fault while the host waited (every output is off).
    #[error("the controller latched a fault: {fault} (every output is off; re-arm to clear)")]
    FaultLatched {
        /// The fault.
        fault: Fault,
    },
    /// The port answers as an emulator or simulated build where a real board was expected.
    #[error(
        "the controller on this port is the emulator build (board Emulated), not a real board: flash the board \
         image, or pass --allow-emulated to talk to an emulator on purpose"
    )]
    EmulatedBoard,
}

/// Human-readable reason for a refused command.
pub fn describe(error: &CommandError) -> String {
    match error {
        CommandError::NotArmed => "outputs are disarmed (arm first)".into(),
        CommandError::Faulted(fault) => format!("fault latched: {} (re-arm to clear)", fault),
        CommandError::BadChannel => "no such channel".into(),
        CommandError::OutOfRange => "set-point outside the channel's limits".into(),
        CommandError::BadLease => "lease is zero or longer than the maximum".into(),
        CommandError::CoolingDown { remaining_ms } => {
            format!("heater cooling down for another {remaining_ms} ms")
        }
        CommandError::HeaterBudgetSpent => "heater spent its budget for this phase".into(),
        CommandError::Busy => "a sequence is running (abort it first)".into(),
        CommandError::NotHomed => {
            "the motor's zero is unknown since the controller's last reset (zero it first: `hw --zero-here`, \
             with the tendon slack at its rest length)"
                .into()
        }
        CommandError::NotSupported => "this build cannot do that (fault injection needs a simulated plant)".into(),
    }
}

/// The crate's result type.
pub type Result<T, E = HwError> = std::result::Result<T, E>;
