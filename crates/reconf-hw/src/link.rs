//! The link to one controller over a serial port.

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use reconf_protocol::{
    Command, CommandError, DeviceInfo, DeviceMessage, FrameDecoder, FrameError, GaitParams, HeaterMode, MotorState,
    PROTOCOL_VERSION, Reply, ReplyData, Request, SequencerState, Status, Telemetry, TuneParams, encode_to_array,
};
use serialport::SerialPort;

use crate::error::{HwError, Result};

/// Link settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkConfig {
    /// Baud rate (ignored by pseudo-terminals).
    pub baud_rate: u32,
    /// How long to wait for each reply.
    pub reply_timeout: Duration,
    /// Sends of one request before giving up (same sequence number, so harmless).
    pub attempts: u32,
    /// Hello requests before the handshake fails.
    pub handshake_attempts: u32,
    /// Heartbeat period while waiting (well inside the controller's 500 ms watchdog).
    pub heartbeat_interval: Duration,
    /// Telemetry messages kept for [`Link::take_telemetry`]; older ones are dropped.
    pub telemetry_buffer: usize,
    /// Accept a controller that reports [`reconf_protocol::Board::Emulated`] (the QEMU build or the host's
    /// simulated controller). Off by default, so that a board flashed with the emulator
    /// image is refused rather than driven.
    pub allow_emulated: bool,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            baud_rate: 115_200,
            reply_timeout: Duration::from_millis(250),
            attempts: 4,
            handshake_attempts: 20,
            heartbeat_interval: Duration::from_millis(150),
            telemetry_buffer: 4096,
            allow_emulated: false,
        }
    }
}

const READ_SLICE: Duration = Duration::from_millis(10);

/// An open, handshaken link. Dropping it without [`Link::shutdown`] still tries to turn every
/// output off.
pub struct Link {
    port: Box<dyn SerialPort>,
    config: LinkConfig,
    decoder: FrameDecoder<DeviceMessage>,
    seq: u16,
    info: Option<DeviceInfo>,
    telemetry: VecDeque<Telemetry>,
    latest: Option<Telemetry>,
    lost_telemetry: u64,
    other_version: Option<u8>,
    last_sent: Instant,
    closed: bool,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("port", &self.port.name())
            .field("info", &self.info)
            .field("seq", &self.seq)
            .field("decoder", &self.decoder)
            .finish()
    }
}

/// Short name of a command, for errors.
pub fn command_name(command: &Command) -> &'static str {
    match command {
        Command::Hello => "hello",
        Command::Heartbeat => "heartbeat",
        Command::Arm => "arm",
        Command::AllOff => "all-off",
        Command::Shutdown => "shutdown",
        Command::Status => "status",
        Command::MotorStop { .. } => "motor stop",
        Command::MotorMove { .. } => "motor move",
        Command::Heater { .. } => "heater",
        Command::Gait(_) => "gait",
        Command::TuneBistable(_) => "tune-bistable",
        Command::Abort => "abort",
        Command::ZeroHere { .. } => "zero here",
        Command::InjectFault(_) => "inject fault",
    }
}

impl Link {
    /// Opens `path` and performs the handshake.
    pub fn open(path: &str, config: LinkConfig) -> Result<Self> {
        let port = serialport::new(path, config.baud_rate)
            .timeout(READ_SLICE)
            .open()
            .map_err(|source| HwError::Open { port: path.to_owned(), source })?;
        Self::connect(port, config)
    }

    /// Performs the handshake on an already open port.
    pub fn connect(mut port: Box<dyn SerialPort>, config: LinkConfig) -> Result<Self> {
        port.set_timeout(READ_SLICE)
            .map_err(|source| HwError::Open { port: port.name().unwrap_or_default(), source })?;
        let mut link = Self {
            port,
            config,
            decoder: FrameDecoder::default(),
            seq: 0,
            info: None,
            telemetry: VecDeque::new(),
            latest: None,
            lost_telemetry: 0,
            other_version: None,
            last_sent: Instant::now(),
            closed: false,
        };
        link.handshake()?;
        Ok(link)
    }

    fn handshake(&mut self) -> Result<()> {
        let attempts = self.config.handshake_attempts.max(1);
        for _ in 0..attempts {
            self.seq = self.seq.wrapping_add(1);
            let request = Request { seq: self.seq, command: Command::Hello };
            self.send(&request)?;
            if let Some(reply) = self.await_reply(self.seq, self.config.reply_timeout)? {
                match reply.result {
                    Ok(ReplyData::Hello(info)) if info.protocol_version == PROTOCOL_VERSION => {
                        if info.board == reconf_protocol::Board::Emulated && !self.config.allow_emulated {
                            return Err(HwError::EmulatedBoard);
                        }
                        self.info = Some(info);
                        return Ok(());
                    }
                    Ok(ReplyData::Hello(info)) => {
                        return Err(HwError::VersionMismatch { device: info.protocol_version, host: PROTOCOL_VERSION });
                    }
                    _ => return Err(HwError::UnexpectedReply { command: "hello" }),
                }
            }
        }
        if let Some(device) = self.other_version {
            return Err(HwError::VersionMismatch { device, host: PROTOCOL_VERSION });
        }
        Err(HwError::Handshake { attempts })
    }

    /// What the controller said about itself in the handshake.
    pub fn info(&self) -> DeviceInfo {
        self.info.unwrap_or(DeviceInfo {
            protocol_version: PROTOCOL_VERSION,
            firmware_version: [0; 3],
            board: reconf_protocol::Board::Emulated,
            n_motors: 0,
            n_heaters: 0,
            control_period_us: 0,
            watchdog_timeout_ms: 0,
            max_lease_ms: 0,
        })
    }

    fn send(&mut self, request: &Request) -> Result<()> {
        let (buf, n) = encode_to_array(request).map_err(HwError::Frame)?;
        self.port.write_all(&buf[..n]).map_err(HwError::PortLost)?;
        self.last_sent = Instant::now();
        Ok(())
    }

    /// Reads what is available (waiting at most one short slice); returns replies seen.
    fn read_once(&mut self, replies: &mut Vec<Reply>) -> Result<()> {
        let mut buf = [0u8; 512];
        let n = match self.port.read(&mut buf) {
            Ok(0) => {
                return Err(HwError::PortLost(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    "end of file on the serial port",
                )));
            }
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                ) =>
            {
                return Ok(());
            }
            Err(e) => return Err(HwError::PortLost(e)),
        };
        for &byte in &buf[..n] {
            match self.decoder.push(byte) {
                Some(Ok(DeviceMessage::Reply(reply))) => replies.push(reply),
                Some(Ok(DeviceMessage::Telemetry(t))) => self.record(t),
                Some(Err(FrameError::Version { found })) => self.other_version = Some(found),
                Some(Err(_)) | None => {}
            }
        }
        Ok(())
    }

    fn record(&mut self, t: Telemetry) {
        if let Some(last) = self.latest
            && t.seq > last.seq.wrapping_add(1)
        {
            self.lost_telemetry += u64::from(t.seq - last.seq - 1);
        }
        self.latest = Some(t);
        if self.telemetry.len() >= self.config.telemetry_buffer {
            self.telemetry.pop_front();
        }
        self.telemetry.push_back(t);
    }

    fn await_reply(&mut self, seq: u16, timeout: Duration) -> Result<Option<Reply>> {
        let deadline = Instant::now() + timeout;
        let mut replies = Vec::new();
        while Instant::now() < deadline {
            self.read_once(&mut replies)?;
            if let Some(r) = replies.iter().find(|r| r.ack == seq) {
                return Ok(Some(*r));
            }
            replies.clear();
        }
        Ok(None)
    }

    /// Sends `command` and waits for its reply, resending it (same sequence number) on
    /// silence. A refusal is [`HwError::Refused`].
    pub fn request(&mut self, command: Command) -> Result<ReplyData> {
        self.seq = self.seq.wrapping_add(1);
        let request = Request { seq: self.seq, command };
        let attempts = self.config.attempts.max(1);
        for _ in 0..attempts {
            self.send(&request)?;
            if let Some(reply) = self.await_reply(request.seq, self.config.reply_timeout)? {
                return reply
                    .result
                    .map_err(|error: CommandError| HwError::Refused { command: command_name(&command), error });
            }
        }
        Err(HwError::Timeout { command: command_name(&command), attempts })
    }

    fn expect_done(&mut self, command: Command) -> Result<()> {
        match self.request(command)? {
            ReplyData::Done => Ok(()),
            _ => Err(HwError::UnexpectedReply { command: command_name(&command) }),
        }
    }

    /// Feeds the watchdog.
    pub fn heartbeat(&mut self) -> Result<()> {
        self.expect_done(Command::Heartbeat)
    }

    /// Clears a latched fault and enables the outputs.
    pub fn arm(&mut self) -> Result<()> {
        self.expect_done(Command::Arm)
    }

    /// Stops every motor, turns every heater off and disarms.
    pub fn all_off(&mut self) -> Result<()> {
        self.expect_done(Command::AllOff)
    }

    /// The controller's state, including any latched fault.
    pub fn status(&mut self) -> Result<Status> {
        match self.request(Command::Status)? {
            ReplyData::Status(s) => Ok(s),
            _ => Err(HwError::UnexpectedReply { command: "status" }),
        }
    }

    /// Moves a tendon to the absolute displacement `position_m` at `speed_m_s`.
    pub fn move_tendon(&mut self, channel: u8, position_m: f32, speed_m_s: f32) -> Result<()> {
        if !position_m.is_finite() || !speed_m_s.is_finite() || speed_m_s <= 0.0 {
            return Err(HwError::InvalidArgument(format!("tendon target {position_m} m at {speed_m_s} m/s")));
        }
        self.expect_done(Command::MotorMove { channel, position_m, speed_m_s })
    }

    /// Declares motor `channel`'s present position as tendon displacement 0 (needed once
    /// per controller reset before absolute moves).
    pub fn zero_here(&mut self, channel: u8) -> Result<()> {
        self.request(Command::ZeroHere { channel }).map(|_| ())
    }

    /// Tells a simulated plant to have `fault` (emulator and simulated controller only).
    pub fn inject_fault(&mut self, fault: reconf_protocol::PlantFault) -> Result<()> {
        self.request(Command::InjectFault(fault)).map(|_| ())
    }

    /// Stops one motor.
    pub fn stop_motor(&mut self, channel: u8) -> Result<()> {
        self.expect_done(Command::MotorStop { channel })
    }

    /// Sets a heater for `lease` (renew it by calling again before it runs out).
    pub fn set_heater(&mut self, channel: u8, mode: HeaterMode, lease: Duration) -> Result<()> {
        let lease_ms = u32::try_from(lease.as_millis()).unwrap_or(u32::MAX);
        self.expect_done(Command::Heater { channel, mode, lease_ms })
    }

    /// Keeps a heater in `mode` for `duration`, renewing its lease, then turns it off. `each`
    /// sees every telemetry message meanwhile.
    pub fn heat_for(
        &mut self,
        channel: u8,
        mode: HeaterMode,
        duration: Duration,
        mut each: impl FnMut(&Telemetry),
    ) -> Result<()> {
        let lease = Duration::from_millis(u64::from(self.info().max_lease_ms.clamp(100, 1000)));
        let renew_every = lease / 3;
        let start = Instant::now();
        let mut next = start;
        while start.elapsed() < duration {
            if Instant::now() >= next {
                let left = duration.saturating_sub(start.elapsed());
                self.set_heater(channel, mode, lease.min(left.max(Duration::from_millis(1))))?;
                next = Instant::now() + renew_every;
            }
            self.pump_for(READ_SLICE)?;
            for t in self.telemetry.iter() {
                each(t);
            }
            self.telemetry.clear();
            if let Some(fault) = self.latest.and_then(|t| t.fault) {
                return Err(HwError::FaultLatched { fault });
            }
        }
        self.set_heater(channel, HeaterMode::Off, Duration::ZERO)
    }

    /// Starts a gait on the legs in the mask `params.legs` (`reconf_protocol::legs`).
    pub fn start_gait(&mut self, params: GaitParams) -> Result<()> {
        self.expect_done(Command::Gait(params))
    }

    /// Starts the bistable tuning procedure.
    pub fn tune_bistable(&mut self, params: TuneParams) -> Result<()> {
        self.expect_done(Command::TuneBistable(params))
    }

    /// Stops a running sequence.
    pub fn abort(&mut self) -> Result<()> {
        self.expect_done(Command::Abort)
    }

    /// Reads for `duration`, sending heartbeats when due.
    pub fn pump_for(&mut self, duration: Duration) -> Result<()> {
        let deadline = Instant::now() + duration;
        let mut replies = Vec::new();
        loop {
            if self.last_sent.elapsed() >= self.config.heartbeat_interval {
                // Fire and forget: the reply is read and ignored like any stray reply.
                self.seq = self.seq.wrapping_add(1);
                self.send(&Request { seq: self.seq, command: Command::Heartbeat })?;
            }
            self.read_once(&mut replies)?;
            replies.clear();
            if Instant::now() >= deadline {
                return Ok(());
            }
        }
    }

    /// Reads for `duration` without sending anything (the host goes silent).
    pub fn listen_silently(&mut self, duration: Duration) -> Result<()> {
        let deadline = Instant::now() + duration;
        let mut replies = Vec::new();
        while Instant::now() < deadline {
            self.read_once(&mut replies)?;
            replies.clear();
        }
        Ok(())
    }

    /// Waits (heartbeating) until a telemetry message satisfies `done`; returns it.
    pub fn wait_for(
        &mut self,
        what: &'static str,
        timeout: Duration,
        mut done: impl FnMut(&Telemetry) -> bool,
    ) -> Result<Telemetry> {
        let start = Instant::now();
        let mut checked = self.latest.map(|t| t.seq);
        loop {
            if let Some(t) = self.latest
                && checked != Some(t.seq)
            {
                checked = Some(t.seq);
                if let Some(fault) = t.fault {
                    return Err(HwError::FaultLatched { fault });
                }
                if done(&t) {
                    return Ok(t);
                }
            }
            if start.elapsed() >= timeout {
                return Err(HwError::WaitTimeout {
                    what,
                    waited_ms: u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX),
                });
            }
            self.pump_for(READ_SLICE)?;
        }
    }

    /// Waits until motor `channel` holds its target (or is idle).
    pub fn wait_motor_settled(&mut self, channel: u8, timeout: Duration) -> Result<Telemetry> {
        self.wait_for("the motor to settle", timeout, |t| {
            t.motors.get(usize::from(channel)).is_some_and(|m| m.state != MotorState::Moving)
        })
    }

    /// Waits until a gait or tuning sequence has finished or stopped.
    pub fn wait_sequence_done(&mut self, timeout: Duration) -> Result<SequencerState> {
        let t = self.wait_for("the sequence to end", timeout, |t| {
            matches!(t.sequencer, SequencerState::Finished | SequencerState::Aborted | SequencerState::Idle)
                || t.fault.is_some()
        })?;
        Ok(t.sequencer)
    }

    /// Telemetry received since the last call (at most `telemetry_buffer` messages).
    pub fn take_telemetry(&mut self) -> Vec<Telemetry> {
        self.telemetry.drain(..).collect()
    }

    /// The newest telemetry message.
    pub fn latest_telemetry(&self) -> Option<Telemetry> {
        self.latest
    }

    /// Telemetry messages that never arrived (gaps in their sequence numbers).
    pub fn lost_telemetry(&self) -> u64 {
        self.lost_telemetry
    }

    /// Frames from the controller that were dropped (CRC, framing, version).
    pub fn bad_frames(&self) -> u32 {
        self.decoder.stats().frames_bad
    }

    /// Turns every output off and ends the session (the emulator exits).
    pub fn shutdown(mut self) -> Result<()> {
        self.closed = true;
        self.expect_done(Command::Shutdown)
    }

    /// Turns every output off and closes the link, leaving the controller running.
    pub fn close(mut self) -> Result<()> {
        self.closed = true;
        self.all_off()
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        if !self.closed {
            // Best effort: a lost port simply fails here.
            let _ = self.all_off();
        }
    }
}
