//! The controller: motor and heater channels, the host watchdog and the sequencer behind the
//! protocol's commands. The firmware calls [`Controller::handle`] for each valid frame and
//! [`Controller::tick`] once per control period, and applies the returned [`Outputs`].
//!
//! Safety rules enforced here:
//! * outputs are off at start-up and stay off until [`Command::Arm`];
//! * any fault (host silence, a motor's stall, runaway, limits or dead encoder, thermal
//!   runaway) turns every output off, stops any sequence, disarms and is latched until the
//!   host re-arms; a heater channel configured past its limits latches a fault that arming
//!   cannot clear;
//! * absolute moves need a known zero ([`Command::ZeroHere`]) since the last reset;
//! * while disarmed or faulted the returned outputs are zero whatever the channels hold.

use reconf_protocol::{
    Board, Command, CommandError, DeviceInfo, Fault, HeaterMode, N_HEATERS, N_MOTORS, PROTOCOL_VERSION, PlantFault,
    Reply, ReplyData, Request, SequencerState, Status, Telemetry,
};

use crate::Instant;
use crate::heater::{HeaterChannel, HeaterConfig, HeaterError};
use crate::motor::{MotorChannel, MotorConfig, MotorError, MotorFault};
use crate::sequencer::{SequenceError, Sequencer, TuningConfig};
use crate::watchdog::{HOST_SILENCE_TIMEOUT_MS, HostWatchdog};

/// Everything configurable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Motor channels (FL, FR, RL, RR, body; or M1, M2, M3 for the bistable module).
    pub motors: [MotorConfig; N_MOTORS],
    /// Heater channels.
    pub heaters: [HeaterConfig; N_HEATERS],
    /// Control period (µs).
    pub control_period_us: u32,
    /// Host-silence timeout (ms).
    pub watchdog_timeout_ms: u32,
    /// Tuning procedure mechanics.
    pub tuning: TuningConfig,
    /// Reported in the hello reply.
    pub firmware_version: [u8; 3],
    /// Reported in the hello reply.
    pub board: Board,
}

/// Heater channel of the bistable module's shape-morphing beams in the default layout.
pub const SMB_HEATER: u8 = 3;

impl ControllerConfig {
    /// Five micro gearmotors with capstans, three SVJ heaters (channels 0..3) and one SMB heater
    /// (channel [`SMB_HEATER`]), 100 Hz control, 500 ms watchdog.
    pub fn standard(board: Board, firmware_version: [u8; 3]) -> Self {
        Self {
            motors: [MotorConfig::micro_gearmotor_capstan(); N_MOTORS],
            heaters: [HeaterConfig::svj(), HeaterConfig::svj(), HeaterConfig::svj(), HeaterConfig::smb()],
            control_period_us: 10_000,
            watchdog_timeout_ms: HOST_SILENCE_TIMEOUT_MS,
            tuning: TuningConfig::default(),
            firmware_version,
            board,
        }
    }
}

/// Sensor readings of one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Encoder counts per motor.
    pub encoder_counts: [i32; N_MOTORS],
    /// Temperatures per heater, where a sensor exists (°C).
    pub temperatures_c: [Option<f32>; N_HEATERS],
}

/// Drive levels for one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Motor duties, -1..1.
    pub motor_duty: [f32; N_MOTORS],
    /// Heater duties, 0..1.
    pub heater_duty: [f32; N_HEATERS],
}

impl Outputs {
    /// Everything off.
    pub const OFF: Outputs = Outputs { motor_duty: [0.0; N_MOTORS], heater_duty: [0.0; N_HEATERS] };
}

/// The controller.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    motors: [MotorChannel; N_MOTORS],
    heaters: [HeaterChannel; N_HEATERS],
    watchdog: HostWatchdog,
    sequencer: Sequencer,
    armed: bool,
    fault: Option<Fault>,
    last_reply: Option<Reply>,
    telemetry_seq: u32,
    now: Instant,
    rx_frames: u32,
    rx_bad_frames: u32,
    shutdown_requested: bool,
    silence_before_ms: u32,
    rx_dropped_bytes: u32,
    loop_overruns: u32,
    /// A heater channel whose configuration fails [`HeaterConfig::validate`].
    config_fault: Option<Fault>,
    /// A fault injection for the simulated plant, until the board layer takes it.
    plant_fault: Option<PlantFault>,
}

impl Controller {
    /// A disarmed controller with every output off. A heater channel whose configuration
    /// fails [`HeaterConfig::validate`] latches [`Fault::HeaterConfig`] for good.
    pub fn new(config: ControllerConfig) -> Self {
        let config_fault = (0..N_HEATERS)
            .find(|&i| config.heaters[i].validate().is_err())
            .map(|i| Fault::HeaterConfig { channel: i as u8 });
        let mut c = Self::unchecked(config);
        c.config_fault = config_fault;
        c.fault = config_fault;
        c
    }

    fn unchecked(config: ControllerConfig) -> Self {
        Self {
            config,
            motors: config.motors.map(MotorChannel::new),
            heaters: config.heaters.map(HeaterChannel::new),
            watchdog: HostWatchdog::new(config.watchdog_timeout_ms),
            sequencer: Sequencer::new(config.tuning),
            armed: false,
            fault: None,
            last_reply: None,
            telemetry_seq: 0,
            now: Instant(0),
            rx_frames: 0,
            rx_bad_frames: 0,
            shutdown_requested: false,
            silence_before_ms: 0,
            rx_dropped_bytes: 0,
            loop_overruns: 0,
            config_fault: None,
            plant_fault: None,
        }
    }

    /// Its configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// True while outputs are enabled.
    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// True once the host sent [`Command::Shutdown`].
    pub fn shutdown_requested(&self) -> bool {
        self.shutdown_requested
    }

    /// The motor channels.
    pub fn motors(&self) -> &[MotorChannel; N_MOTORS] {
        &self.motors
    }

    /// The heater channels.
    pub fn heaters(&self) -> &[HeaterChannel; N_HEATERS] {
        &self.heaters
    }

    /// Latches a fault found outside the control loop, e.g. [`Fault::Reset`] when the chip
    /// restarted from its hardware watchdog: the host must see it and re-arm.
    pub fn latch_fault(&mut self, fault: Fault, now: Instant) {
        self.trip(fault, now);
    }

    /// The board layer lost `bytes` received bytes (a full queue, or UART errors).
    pub fn note_rx_dropped(&mut self, bytes: u32) {
        self.rx_dropped_bytes = self.rx_dropped_bytes.wrapping_add(bytes);
    }

    /// A control period finished after the next one was due.
    pub fn note_loop_overrun(&mut self) {
        self.loop_overruns = self.loop_overruns.wrapping_add(1);
    }

    /// After any reset but a power-on: every heater starts in cool-down (a reset may have
    /// come in the middle of a softening phase, whose heat is still in the joint).
    pub fn start_cooling_after_reset(&mut self, now: Instant) {
        self.heaters.iter_mut().for_each(|h| h.start_cooling(now));
    }

    /// The fault injection the host asked for, once (the emulator's board layer applies it
    /// to its simulated plant).
    pub fn take_plant_fault(&mut self) -> Option<PlantFault> {
        self.plant_fault.take()
    }

    /// Counts a frame the decoder dropped (it does not feed the watchdog).
    pub fn note_bad_frame(&mut self) {
        self.rx_bad_frames = self.rx_bad_frames.wrapping_add(1);
    }

    /// The hello reply's content.
    pub fn device_info(&self) -> DeviceInfo {
        DeviceInfo {
            protocol_version: PROTOCOL_VERSION,
            firmware_version: self.config.firmware_version,
            board: self.config.board,
            n_motors: N_MOTORS as u8,
            n_heaters: N_HEATERS as u8,
            control_period_us: self.config.control_period_us,
            watchdog_timeout_ms: self.watchdog.timeout_ms(),
            max_lease_ms: self.config.heaters.iter().map(|h| h.max_lease_ms).min().unwrap_or(0),
        }
    }

    /// Handles one valid request received at `now`. A request repeating the previous one's
    /// sequence number gets the previous reply and is not executed again.
    pub fn handle(&mut self, request: &Request, now: Instant) -> Reply {
        self.silence_before_ms = self.host_silence_ms(now);
        self.watchdog.feed(now);
        self.rx_frames = self.rx_frames.wrapping_add(1);
        if let Some(last) = self.last_reply.filter(|r| r.ack == request.seq) {
            return last;
        }
        let reply = Reply { ack: request.seq, result: self.execute(&request.command, now) };
        self.last_reply = Some(reply);
        reply
    }

    fn gate(&self) -> Result<(), CommandError> {
        if let Some(fault) = self.fault {
            Err(CommandError::Faulted(fault))
        } else if !self.armed {
            Err(CommandError::NotArmed)
        } else if self.sequencer.is_running() {
            Err(CommandError::Busy)
        } else {
            Ok(())
        }
    }

    fn execute(&mut self, command: &Command, now: Instant) -> Result<ReplyData, CommandError> {
        match *command {
            Command::Hello => Ok(ReplyData::Hello(self.device_info())),
            Command::Heartbeat => Ok(ReplyData::Done),
            Command::Status => Ok(ReplyData::Status(Status {
                telemetry: self.snapshot(self.telemetry_seq),
                host_silence_ms: self.silence_before_ms,
            })),
            Command::Arm => {
                if let Some(f) = self.config_fault {
                    return Err(CommandError::Faulted(f));
                }
                self.fault = None;
                self.armed = true;
                Ok(ReplyData::Done)
            }
            Command::ZeroHere { channel } => {
                if self.sequencer.is_running() {
                    return Err(CommandError::Busy);
                }
                let m = self.motors.get_mut(usize::from(channel)).ok_or(CommandError::BadChannel)?;
                m.zero_here();
                Ok(ReplyData::Done)
            }
            Command::InjectFault(fault) => {
                if self.config.board != Board::Emulated {
                    return Err(CommandError::NotSupported);
                }
                let ok = match fault {
                    PlantFault::InvertedMotor { channel }
                    | PlantFault::InvertedEncoder { channel }
                    | PlantFault::DeadEncoder { channel } => usize::from(channel) < N_MOTORS,
                    PlantFault::StuckHeater { channel } => usize::from(channel) < N_HEATERS,
                };
                if !ok {
                    return Err(CommandError::BadChannel);
                }
                self.plant_fault = Some(fault);
                Ok(ReplyData::Done)
            }
            Command::AllOff => {
                self.all_off(now);
                self.armed = false;
                Ok(ReplyData::Done)
            }
            Command::Shutdown => {
                self.all_off(now);
                self.armed = false;
                self.shutdown_requested = true;
                Ok(ReplyData::Done)
            }
            Command::Abort => {
                self.sequencer.abort();
                self.heaters.iter_mut().for_each(|h| h.force_off(now));
                Ok(ReplyData::Done)
            }
            Command::MotorStop { channel } => {
                let m = self.motors.get_mut(usize::from(channel)).ok_or(CommandError::BadChannel)?;
                m.stop();
                Ok(ReplyData::Done)
            }
            Command::MotorMove { channel, position_m, speed_m_s } => {
                self.gate()?;
                let m = self.motors.get_mut(usize::from(channel)).ok_or(CommandError::BadChannel)?;
                m.command_move(position_m, speed_m_s, now).map_err(|e| match e {
                    MotorError::NotHomed => CommandError::NotHomed,
                    MotorError::OutOfRange => CommandError::OutOfRange,
                })?;
                Ok(ReplyData::Done)
            }
            Command::Heater { channel, mode, lease_ms } => {
                // A gait drives only the motors: the host keeps its joints soft meanwhile
                // (section 2.4.3 holds the moving joints with 0.1 A). The tuning procedure
                // drives a heater itself, so it keeps them to itself.
                if mode != HeaterMode::Off {
                    match self.gate() {
                        Err(CommandError::Busy) if matches!(self.sequencer.state(), SequencerState::Gait { .. }) => {}
                        other => other?,
                    }
                }
                let h = self.heaters.get_mut(usize::from(channel)).ok_or(CommandError::BadChannel)?;
                h.command(mode, lease_ms, now).map_err(|e| match e {
                    HeaterError::BadLease => CommandError::BadLease,
                    HeaterError::CoolingDown { remaining_ms } => CommandError::CoolingDown { remaining_ms },
                })?;
                Ok(ReplyData::Done)
            }
            Command::Gait(params) => {
                self.gate()?;
                self.sequencer.start_gait(params, &self.motors, now).map_err(sequence_error)?;
                Ok(ReplyData::Done)
            }
            Command::TuneBistable(params) => {
                self.gate()?;
                self.sequencer.start_tuning(params, &self.motors, &self.heaters, now).map_err(sequence_error)?;
                Ok(ReplyData::Done)
            }
        }
    }

    fn all_off(&mut self, now: Instant) {
        self.sequencer.abort();
        self.motors.iter_mut().for_each(MotorChannel::stop);
        self.heaters.iter_mut().for_each(|h| h.force_off(now));
    }

    fn trip(&mut self, fault: Fault, now: Instant) {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
        self.armed = false;
        self.all_off(now);
    }

    /// One control period at `now`; returns the outputs to apply until the next one.
    pub fn tick(&mut self, now: Instant, inputs: &Inputs) -> Outputs {
        self.now = now;
        if self.armed && self.watchdog.expired(now) {
            self.trip(Fault::HostSilence, now);
        }
        if self.fault.is_none() && self.sequencer.step(now, &mut self.motors, &mut self.heaters).is_err() {
            self.heaters.iter_mut().for_each(|h| h.force_off(now));
        }
        let mut out = Outputs::OFF;
        for (channel, m) in self.motors.iter_mut().enumerate() {
            match m.update(inputs.encoder_counts[channel], now) {
                Ok(duty) => out.motor_duty[channel] = duty,
                Err(e) => {
                    let channel = channel as u8;
                    let fault = match e {
                        MotorFault::Stall => Fault::MotorStall { channel },
                        MotorFault::Encoder => Fault::Encoder { channel },
                        MotorFault::FollowingError => Fault::FollowingError { channel },
                        MotorFault::PositionLimit => Fault::PositionLimit { channel },
                        MotorFault::NoEncoderCounts => Fault::NoEncoderCounts { channel },
                        MotorFault::HoldLimit => Fault::HoldLimit { channel },
                    };
                    self.fault.get_or_insert(fault);
                }
            }
        }
        let period_s = self.config.control_period_us as f32 * 1e-6;
        for (channel, h) in self.heaters.iter_mut().enumerate() {
            match h.tick(now, period_s, inputs.temperatures_c[channel]) {
                Ok(duty) => out.heater_duty[channel] = duty,
                Err(_) => {
                    let fault = Fault::ThermalRunaway { channel: channel as u8 };
                    self.fault.get_or_insert(fault);
                }
            }
        }
        if let Some(fault) = self.fault {
            self.trip(fault, now);
        }
        if self.armed { out } else { Outputs::OFF }
    }

    fn snapshot(&self, seq: u32) -> Telemetry {
        Telemetry {
            seq,
            uptime_ms: self.now.as_ms_u32(),
            armed: self.armed,
            fault: self.fault,
            motors: core::array::from_fn(|i| self.motors[i].telemetry()),
            heaters: core::array::from_fn(|i| self.heaters[i].telemetry()),
            sequencer: self.sequencer.state(),
            rx_frames: self.rx_frames,
            rx_bad_frames: self.rx_bad_frames,
            rx_dropped_bytes: self.rx_dropped_bytes,
            loop_overruns: self.loop_overruns,
            homed_mask: self.motors.iter().enumerate().fold(0u8, |m, (i, c)| m | (u8::from(c.is_homed()) << i)),
        }
    }

    /// The next telemetry message (its `seq` increments by one per call).
    pub fn telemetry(&mut self) -> Telemetry {
        let t = self.snapshot(self.telemetry_seq);
        self.telemetry_seq = self.telemetry_seq.wrapping_add(1);
        t
    }

    /// Time since the last valid host frame (ms).
    pub fn host_silence_ms(&self, now: Instant) -> u32 {
        u32::try_from(self.watchdog.silence_us(now) / 1000).unwrap_or(u32::MAX)
    }
}

fn sequence_error(e: SequenceError) -> CommandError {
    match e {
        SequenceError::NotHomed => CommandError::NotHomed,
        SequenceError::OutOfRange | SequenceError::StepFailed => CommandError::OutOfRange,
    }
}
