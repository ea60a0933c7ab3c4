//! The messages. Host to controller: [`Request`] (a sequence number and one [`Command`]).
//! Controller to host: [`DeviceMessage`] (a [`Reply`] acknowledging a request, or periodic
//! [`Telemetry`] with its own sequence number so that gaps show).
//!
//! Every command is an absolute set-point ("move tendon 2 to 12 mm", "keep heater 0 softening
//! for the next 1000 ms"), never a relative step, so a retried request is harmless. The
//! controller also answers a repeated sequence number with its cached reply instead of
//! executing the command again.

use serde::{Deserialize, Serialize};

/// Number of motor channels on the controller (FL, FR, RL, RR and body for the locomotion
/// robot; M1, M2, M3 for the tunable bistable module).
pub const N_MOTORS: usize = 5;
/// Number of heater channels (SVJ / SMB resistance wires).
pub const N_HEATERS: usize = 4;

/// Motor channel indices of the locomotion robot (thesis section 2.4.2).
pub mod motor {
    /// Front-left leg.
    pub const FL: u8 = 0;
    /// Front-right leg.
    pub const FR: u8 = 1;
    /// Rear-left leg.
    pub const RL: u8 = 2;
    /// Rear-right leg.
    pub const RR: u8 = 3;
    /// Central body (inching).
    pub const BODY: u8 = 4;
    /// Bistable module: M1 pulls the left actuation cable (bends to negative angles).
    pub const M1: u8 = 0;
    /// Bistable module: M2 pulls the right actuation cable (bends to positive angles).
    pub const M2: u8 = 1;
    /// Bistable module: M3 sets the adjustable cable length `L_c`.
    pub const M3: u8 = 2;
}

/// Leg masks of [`Command::Gait`]: bit `i` is leg motor channel `i` (see [`motor`]).
/// Legs outside the mask hold where they are, which is how the robot turns (thesis
/// section 2.4.3: actuating only the left legs turns it left).
pub mod legs {
    use super::motor;

    /// All four legs.
    pub const ALL: u8 = LEFT | RIGHT;
    /// Front-left and rear-left legs.
    pub const LEFT: u8 = (1 << motor::FL) | (1 << motor::RL);
    /// Front-right and rear-right legs.
    pub const RIGHT: u8 = (1 << motor::FR) | (1 << motor::RR);
}

/// A request from the host.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Chosen by the host, echoed in the [`Reply`]; a repeated `seq` is not executed twice.
    pub seq: u16,
    /// What to do.
    pub command: Command,
}

/// Commands. Lengths are metres, speeds metres per second, angles radians, times as named.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Opens a session; answered with [`ReplyData::Hello`]. Counts as host activity.
    Hello,
    /// Keeps the host-silence watchdog fed; answered with [`ReplyData::Done`].
    Heartbeat,
    /// Clears a latched fault and enables the outputs. Required after boot and after every
    /// fault.
    Arm,
    /// Stops every motor, turns every heater off, stops any sequence and disarms.
    AllOff,
    /// Like [`Command::AllOff`], then ends the session (the emulator build also exits).
    Shutdown,
    /// Asks for a [`ReplyData::Status`].
    Status,
    /// Stops one motor where it is (duty 0, no holding).
    MotorStop {
        /// Motor channel, `0..N_MOTORS`.
        channel: u8,
    },
    /// Moves a tendon to an absolute displacement along a trapezoidal profile and holds it.
    MotorMove {
        /// Motor channel, `0..N_MOTORS`.
        channel: u8,
        /// Target tendon displacement (m), 0 = released.
        position_m: f32,
        /// Cruise speed (m/s), positive.
        speed_m_s: f32,
    },
    /// Sets a heater channel for the next `lease_ms` milliseconds; after that it turns off
    /// unless the same command is sent again.
    Heater {
        /// Heater channel, `0..N_HEATERS`.
        channel: u8,
        /// Soften, hold or off.
        mode: HeaterMode,
        /// How long the setting stays valid (ms), at most the controller's maximum lease.
        lease_ms: u32,
    },
    /// Runs a locomotion gait (thesis section 2.4.3) on the leg and body motors.
    Gait(GaitParams),
    /// Runs the bistable module's tuning procedure (thesis section 3.2.1).
    TuneBistable(TuneParams),
    /// Stops a running gait or tuning sequence; motors hold, heaters turn off.
    Abort,
    /// Declares a motor's present position to be tendon displacement 0 (the tendon slack at
    /// its rest length). After every reset the encoder zero is unknown, so absolute moves
    /// of a channel are refused ([`CommandError::NotHomed`]) until this is sent for it.
    ZeroHere {
        /// Motor channel, `0..N_MOTORS`.
        channel: u8,
    },
    /// Fault injection into a simulated plant (the emulator and the host's simulated
    /// controller only; a real board answers [`CommandError::NotSupported`]).
    InjectFault(PlantFault),
}

/// A wiring or hardware fault a simulated plant can be told to have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlantFault {
    /// The motor's leads are swapped: positive duty turns it backwards.
    InvertedMotor {
        /// Motor channel.
        channel: u8,
    },
    /// The encoder's A and B lines are swapped: it counts backwards.
    InvertedEncoder {
        /// Motor channel.
        channel: u8,
    },
    /// The encoder gives no counts (unplugged, dead sensor).
    DeadEncoder {
        /// Motor channel.
        channel: u8,
    },
    /// The heater's switch is stuck on: it heats at full power whatever the duty.
    StuckHeater {
        /// Heater channel.
        channel: u8,
    },
}

/// Heater modes; the power of each comes from the channel's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeaterMode {
    /// Off.
    Off,
    /// Full softening power (an SVJ: 3 V over 3.1 ohm, ~20 s).
    Soften,
    /// Low holding power that keeps a softened joint soft (an SVJ: 0.1 A).
    Hold,
}

/// The three gaits of the locomotion robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Gait {
    /// Pairs FR+RL and FL+RR alternate (1.8 s cycle).
    Walk,
    /// All four legs bend (0.85 s) and release (to 1.7 s), 1.8 s cycle.
    Crawl,
    /// Body + rear legs, release rear, front legs + release body, release front.
    Inch,
}

/// Parameters of a locomotion gait (thesis section 2.4.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitParams {
    /// Which gait.
    pub gait: Gait,
    /// Number of cycles, at least 1.
    pub cycles: u16,
    /// Tendon displacement of an actuated leg (m).
    pub displacement_m: f32,
    /// Tendon displacement of the body motor where the gait pulls it (m): inching
    /// contracts the central body much further than it collapses a leg's module 4.
    /// Gaits that keep the body still ignore it; it must be finite and not negative.
    pub body_displacement_m: f32,
    /// Motor (tendon) speed (m/s).
    pub speed_m_s: f32,
    /// Which legs the gait actuates ([`legs`]); not empty. The body motor is not masked.
    pub legs: u8,
}

/// Parameters of the bistable tuning procedure (thesis section 3.2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TuneParams {
    /// Target initial bending angle of the shape-morphing beams (rad), negative = left (M1).
    pub theta_in_rad: f32,
    /// Target adjustable cable length (m).
    pub lc_m: f32,
    /// Heater channel of the shape-morphing beams' resistance wire.
    pub heater_channel: u8,
    /// Heating time (s); the thesis uses about 200 s at 10 V.
    pub heat_s: f32,
    /// Time to hold the bent shape while cooling (s); the thesis uses about 320 s.
    pub hold_s: f32,
}

/// Messages from the controller.
#[allow(clippy::large_enum_variant, reason = "no_std: no Box; messages are Copy and live on the stack briefly")]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DeviceMessage {
    /// Answer to a [`Request`].
    Reply(Reply),
    /// Periodic state report.
    Telemetry(Telemetry),
}

/// Answer to the request with sequence number `ack`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reply {
    /// The request's `seq`.
    pub ack: u16,
    /// Outcome.
    pub result: Result<ReplyData, CommandError>,
}

/// Successful outcomes.
#[allow(clippy::large_enum_variant, reason = "no_std: no Box; messages are Copy and live on the stack briefly")]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ReplyData {
    /// Accepted and applied.
    Done,
    /// Answer to [`Command::Hello`].
    Hello(DeviceInfo),
    /// Answer to [`Command::Status`].
    Status(Status),
}

/// What the controller is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviceInfo {
    /// Protocol version the firmware speaks ([`crate::PROTOCOL_VERSION`]).
    pub protocol_version: u8,
    /// Firmware version, major.minor.patch.
    pub firmware_version: [u8; 3],
    /// Which build.
    pub board: Board,
    /// Motor channels.
    pub n_motors: u8,
    /// Heater channels.
    pub n_heaters: u8,
    /// Control period (µs).
    pub control_period_us: u32,
    /// Host-silence timeout (ms).
    pub watchdog_timeout_ms: u32,
    /// Longest heater lease accepted (ms).
    pub max_lease_ms: u32,
}

/// Which firmware build answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Board {
    /// The STM32F405 board.
    Stm32f405,
    /// The emulator build with simulated motors, encoders and heaters.
    Emulated,
}

/// A latched fault; every output is off until [`Command::Arm`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Fault {
    /// No valid frame from the host within the watchdog timeout.
    HostSilence,
    /// A motor drove at high duty without moving.
    MotorStall {
        /// Motor channel.
        channel: u8,
    },
    /// The encoder reported an impossible transition burst.
    Encoder {
        /// Motor channel.
        channel: u8,
    },
    /// A heater's temperature did not rise while heating (sensor off the joint) or exceeded
    /// its maximum.
    ThermalRunaway {
        /// Heater channel.
        channel: u8,
    },
    /// The controller restarted after a panic or watchdog reset.
    Reset,
    /// A motor's position lagged or led its reference by more than the bound, whatever its
    /// speed (a motor or encoder wired backwards runs away from the target).
    FollowingError {
        /// Motor channel.
        channel: u8,
    },
    /// A motor's measured position left its travel limits (plus a margin).
    PositionLimit {
        /// Motor channel.
        channel: u8,
    },
    /// A motor drove at high duty with no encoder counts at all (a dead or unplugged encoder,
    /// or a jammed gearbox).
    NoEncoderCounts {
        /// Motor channel.
        channel: u8,
    },
    /// A motor holding its position drove hard for too long (pulling against a stop or an
    /// overloaded tendon).
    HoldLimit {
        /// Motor channel.
        channel: u8,
    },
    /// A heater channel's configuration (supply, resistance, powers, budgets) is outside its
    /// limits: the controller refuses to arm.
    HeaterConfig {
        /// Heater channel.
        channel: u8,
    },
}

impl Fault {
    /// A short name for logs and the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::HostSilence => "host-silence",
            Self::MotorStall { .. } => "motor-stall",
            Self::Encoder { .. } => "encoder",
            Self::ThermalRunaway { .. } => "thermal-runaway",
            Self::Reset => "reset",
            Self::FollowingError { .. } => "following-error",
            Self::PositionLimit { .. } => "position-limit",
            Self::NoEncoderCounts { .. } => "no-encoder-counts",
            Self::HoldLimit { .. } => "hold-limit",
            Self::HeaterConfig { .. } => "heater-config",
        }
    }

    /// What the channel is: `motor` or `heater`.
    fn channel_kind(&self) -> &'static str {
        match self {
            Self::ThermalRunaway { .. } | Self::HeaterConfig { .. } => "heater",
            _ => "motor",
        }
    }

    /// The channel the fault is on, if it is on one.
    pub fn channel(&self) -> Option<u8> {
        match *self {
            Self::HostSilence | Self::Reset => None,
            Self::MotorStall { channel }
            | Self::Encoder { channel }
            | Self::ThermalRunaway { channel }
            | Self::FollowingError { channel }
            | Self::PositionLimit { channel }
            | Self::NoEncoderCounts { channel }
            | Self::HoldLimit { channel }
            | Self::HeaterConfig { channel } => Some(channel),
        }
    }
}

/// `name on motor N`, `name on heater N`, or `name`.
impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.channel() {
            Some(c) => write!(f, "{} on {} {c}", self.name(), self.channel_kind()),
            None => f.write_str(self.name()),
        }
    }
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CommandError {
    /// Outputs are disarmed: send [`Command::Arm`] first.
    NotArmed,
    /// A fault is latched: inspect it, then send [`Command::Arm`].
    Faulted(Fault),
    /// No such motor or heater channel.
    BadChannel,
    /// A set-point is outside the channel's limits or not finite.
    OutOfRange,
    /// The lease is zero or longer than the maximum.
    BadLease,
    /// The heater must cool down before it may soften again.
    CoolingDown {
        /// Remaining cool-down (ms).
        remaining_ms: u32,
    },
    /// The heater spent its on-time or energy budget for this phase.
    HeaterBudgetSpent,
    /// A sequence is running; send [`Command::Abort`] first.
    Busy,
    /// The motor's zero is unknown since the last reset: send [`Command::ZeroHere`] first.
    NotHomed,
    /// This build cannot do that (fault injection on a real board).
    NotSupported,
}

/// Sequencer state reported in telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SequencerState {
    /// No sequence.
    Idle,
    /// A gait is running: cycle and phase index.
    Gait {
        /// Which gait.
        gait: Gait,
        /// Completed cycles.
        cycle: u16,
        /// Phase within the cycle.
        phase: u8,
    },
    /// The tuning procedure is running.
    Tuning(TuneStep),
    /// The last sequence finished.
    Finished,
    /// The last sequence was aborted (by the host, a fault or a refused step).
    Aborted,
}

/// Steps of the bistable tuning procedure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TuneStep {
    /// M3 slackens the spring.
    SlackSpring,
    /// M1 or M2 bends the module to `theta_in`.
    Bend,
    /// The beams are heated.
    Heat,
    /// The bend is held while the beams cool.
    HoldCooling,
    /// The actuation cable is released.
    Release,
    /// M3 sets `L_c`.
    SetCableLength,
}

/// Motor channel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MotorState {
    /// Not driven.
    Idle,
    /// Following a trapezoidal move.
    Moving,
    /// At the target, holding it.
    Holding,
}

/// Heater channel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HeaterState {
    /// Off and free to start.
    Off,
    /// Full power softening phase.
    Softening,
    /// Low-duty holding phase.
    Holding,
    /// Off, cooling down before the next softening phase.
    Cooling,
}

/// One motor's report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorTelemetry {
    /// Tendon displacement (m).
    pub position_m: f32,
    /// Tendon speed (m/s).
    pub speed_m_s: f32,
    /// Final target of the current move (m).
    pub target_m: f32,
    /// Drive duty, -1..1.
    pub duty: f32,
    /// State.
    pub state: MotorState,
}

/// One heater's report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeaterTelemetry {
    /// State.
    pub state: HeaterState,
    /// Output duty, 0..1.
    pub duty: f32,
    /// Energy delivered in the current or last phase (J).
    pub phase_energy_j: f32,
    /// Time on in the current or last phase (s).
    pub phase_on_s: f32,
    /// Remaining lease (ms).
    pub lease_left_ms: u32,
    /// Temperature (degrees Celsius) where the channel has a sensor.
    pub temperature_c: Option<f32>,
}

/// Periodic report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Increments by one per telemetry message; a jump means messages were lost.
    pub seq: u32,
    /// Controller time since boot (ms).
    pub uptime_ms: u32,
    /// Outputs enabled.
    pub armed: bool,
    /// Latched fault, if any.
    pub fault: Option<Fault>,
    /// Motors.
    pub motors: [MotorTelemetry; N_MOTORS],
    /// Heaters.
    pub heaters: [HeaterTelemetry; N_HEATERS],
    /// Sequencer.
    pub sequencer: SequencerState,
    /// Frames received and accepted.
    pub rx_frames: u32,
    /// Frames received and dropped (CRC, COBS, version, decode or overflow errors).
    pub rx_bad_frames: u32,
    /// Received bytes lost at the controller: dropped on a full receive queue, or lost or
    /// garbled by the UART (overrun, framing, noise or parity error).
    pub rx_dropped_bytes: u32,
    /// Control periods that finished after the next one was due.
    pub loop_overruns: u32,
    /// Bit k set: motor k has a known zero ([`Command::ZeroHere`] since the last reset).
    pub homed_mask: u8,
}

/// Answer to [`Command::Status`]: the latest telemetry plus the watchdog's view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Same content as a telemetry message.
    pub telemetry: Telemetry,
    /// Time since the last valid host frame (ms).
    pub host_silence_ms: u32,
}
