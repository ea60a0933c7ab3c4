//! One tendon motor channel: a DC gearmotor with a magnetic quadrature encoder driving a
//! capstan (thesis section 2.4.2: Pololu gearmotors, 4760 encoders, PID speed control, stop at
//! a tendon displacement).
//!
//! Control law, every period: the trapezoidal profile gives a reference position and speed;
//! the commanded speed is the reference speed plus `position_kp` times the position error; a
//! speed PID with feed-forward (`speed / free_speed`) turns it into a duty. At the end of the
//! profile the channel holds the target.

use reconf_protocol::{MotorState, MotorTelemetry};

use crate::pid::{Pid, PidGains};
use crate::trajectory::Trapezoid;
use crate::{Instant, clamp};

/// Configuration of one motor channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorConfig {
    /// Quadrature counts per output-shaft revolution (encoder CPR times gear ratio).
    pub counts_per_rev: f32,
    /// Capstan radius (m): tendon displacement = shaft angle times this.
    pub capstan_radius_m: f32,
    /// Smallest commandable tendon displacement (m).
    pub min_position_m: f32,
    /// Largest commandable tendon displacement (m).
    pub max_position_m: f32,
    /// Largest commandable speed (m/s).
    pub max_speed_m_s: f32,
    /// Acceleration of planned moves (m/s²).
    pub accel_m_s2: f32,
    /// Tendon speed at duty 1 without load (m/s), for feed-forward.
    pub free_speed_m_s: f32,
    /// Speed loop gains (duty per m/s).
    pub speed_pid: PidGains,
    /// Position loop gain (1/s).
    pub position_kp: f32,
    /// A move has arrived within this distance of its target (m).
    pub position_tolerance_m: f32,
    /// Weight of a new speed sample in the low-pass speed estimate (0..1].
    pub speed_filter: f32,
    /// Stall: lagging the reference by more than this (m) ...
    pub stall_following_error_m: f32,
    /// ... with the speed magnitude below this (m/s) ...
    pub stall_speed_m_s: f32,
    /// ... for this long (s) is a stall.
    pub stall_time_s: f32,
    /// The motor turns backwards for positive duty (leads swapped): drive it negated.
    pub invert_motor: bool,
    /// The encoder counts backwards (A and B swapped): read it negated.
    pub invert_encoder: bool,
    /// Runaway: the position further than this from the reference (m), at any speed, is a
    /// fault. A motor or encoder wired backwards drives away from the target at full duty
    /// (about 0.5 m/s): this trips within a few control periods.
    pub max_following_error_m: f32,
    /// The measured position more than this outside `[min, max]_position_m` (m) is a fault.
    pub limit_margin_m: f32,
    /// Dead encoder: while the reference moves, at least this duty magnitude (well above what the
    /// gearbox's friction takes: at duty 0.1 the free motor turns at a tenth of its free speed,
    /// about 600 counts/s) ...
    pub no_counts_duty: f32,
    /// ... with not one encoder count for this long (s) is a fault. While holding, a loaded
    /// tendon legitimately keeps the count still at some duty: the hold limit covers that.
    pub no_counts_time_s: f32,
    /// Holding: at least this duty magnitude (a gearmotor near stall heats up; past 3 mm of
    /// error the stall check takes over) ...
    pub hold_duty_limit: f32,
    /// ... for this long (s) is a fault (a tendon pulled against a stop or overloaded).
    pub hold_time_s: f32,
}

impl MotorConfig {
    /// A Pololu micro metal gearmotor (about 30:1, 1000 rpm at the output) with the 12 CPR
    /// magnetic encoder (4760) and a 5 mm capstan, limited to 60 mm of tendon travel.
    pub const fn micro_gearmotor_capstan() -> Self {
        Self {
            counts_per_rev: 12.0 * 29.86,
            capstan_radius_m: 0.005,
            min_position_m: 0.0,
            max_position_m: 0.060,
            max_speed_m_s: 0.100,
            accel_m_s2: 0.5,
            free_speed_m_s: 0.52,
            speed_pid: PidGains { kp: 4.0, ki: 40.0, kd: 0.0, out_min: -1.0, out_max: 1.0, integral_limit: 0.25 },
            position_kp: 8.0,
            position_tolerance_m: 0.0003,
            speed_filter: 0.5,
            stall_following_error_m: 0.003,
            stall_speed_m_s: 0.002,
            stall_time_s: 0.5,
            invert_motor: false,
            invert_encoder: false,
            max_following_error_m: 0.005,
            limit_margin_m: 0.003,
            no_counts_duty: 0.1,
            no_counts_time_s: 0.05,
            hold_duty_limit: 0.35,
            hold_time_s: 3.0,
        }
    }

    /// Tendon displacement per encoder count (m).
    pub fn m_per_count(&self) -> f32 {
        2.0 * core::f32::consts::PI * self.capstan_radius_m / self.counts_per_rev
    }
}

/// A refused motor command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorError {
    /// Target outside the limits or speed not in (0, max].
    OutOfRange,
    /// The channel's zero is unknown since the last reset ([`MotorChannel::zero_here`]).
    NotHomed,
}

/// A motor fault (the controller latches it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorFault {
    /// Lagging the reference without motion.
    Stall,
    /// The encoder moved faster than the motor can turn (noise, a broken wire, a bad count).
    Encoder,
    /// The position strayed from the reference by more than the bound.
    FollowingError,
    /// The measured position left the travel limits.
    PositionLimit,
    /// High duty without a single encoder count.
    NoEncoderCounts,
    /// Holding at high duty for too long.
    HoldLimit,
}

/// State of one motor channel.
#[derive(Debug, Clone, Copy)]
pub struct MotorChannel {
    config: MotorConfig,
    pid: Pid,
    state: MotorState,
    profile: Option<(Trapezoid, Instant)>,
    target_m: f32,
    speed_m_s: f32,
    position_m: f32,
    measured_speed_m_s: f32,
    duty: f32,
    last_tick: Option<Instant>,
    stall_since: Option<Instant>,
    /// Encoder count (after inversion) at the last update, and the count that is zero.
    count: i32,
    zero_count: i32,
    homed: bool,
    /// Since when the duty has been high with the count unchanged, and that count.
    no_counts_since: Option<(Instant, i32)>,
    hard_hold_since: Option<Instant>,
}

impl MotorChannel {
    /// An idle channel.
    pub fn new(config: MotorConfig) -> Self {
        Self {
            config,
            pid: Pid::new(config.speed_pid),
            state: MotorState::Idle,
            profile: None,
            target_m: 0.0,
            speed_m_s: 0.0,
            position_m: 0.0,
            measured_speed_m_s: 0.0,
            duty: 0.0,
            last_tick: None,
            stall_since: None,
            count: 0,
            zero_count: 0,
            homed: false,
            no_counts_since: None,
            hard_hold_since: None,
        }
    }

    /// Takes the present position as tendon displacement 0 (stops the channel first).
    pub fn zero_here(&mut self) {
        self.stop();
        self.zero_count = self.count;
        self.position_m = 0.0;
        self.measured_speed_m_s = 0.0;
        self.homed = true;
    }

    /// Whether the channel has a known zero.
    pub fn is_homed(&self) -> bool {
        self.homed
    }

    /// Its configuration.
    pub fn config(&self) -> &MotorConfig {
        &self.config
    }

    /// Checks a move without applying it.
    pub fn validate_move(&self, target_m: f32, speed_m_s: f32) -> Result<(), MotorError> {
        if !self.homed {
            return Err(MotorError::NotHomed);
        }
        let c = &self.config;
        let in_range = target_m.is_finite()
            && target_m >= c.min_position_m
            && target_m <= c.max_position_m
            && speed_m_s.is_finite()
            && speed_m_s > 0.0
            && speed_m_s <= c.max_speed_m_s;
        if in_range { Ok(()) } else { Err(MotorError::OutOfRange) }
    }

    /// Moves to the absolute tendon displacement `target_m` at `speed_m_s`. Repeating the
    /// current move changes nothing (so retries are harmless).
    pub fn command_move(&mut self, target_m: f32, speed_m_s: f32, now: Instant) -> Result<(), MotorError> {
        self.validate_move(target_m, speed_m_s)?;
        if self.state != MotorState::Idle && self.target_m == target_m && self.speed_m_s == speed_m_s {
            return Ok(());
        }
        let start = match (self.state, self.profile) {
            (MotorState::Moving, Some((p, t0))) => p.sample(now.s_since(t0)).0,
            _ => self.position_m,
        };
        let profile =
            Trapezoid::new(start, target_m, speed_m_s, self.config.accel_m_s2).ok_or(MotorError::OutOfRange)?;
        if self.state == MotorState::Idle {
            self.pid.reset();
        }
        self.profile = Some((profile, now));
        self.target_m = target_m;
        self.speed_m_s = speed_m_s;
        self.state = MotorState::Moving;
        self.stall_since = None;
        Ok(())
    }

    /// Stops driving (duty 0) and forgets the move.
    pub fn stop(&mut self) {
        self.state = MotorState::Idle;
        self.profile = None;
        self.duty = 0.0;
        self.stall_since = None;
        self.no_counts_since = None;
        self.hard_hold_since = None;
        self.pid.reset();
    }

    /// True when idle or holding the target.
    pub fn is_settled(&self) -> bool {
        self.state != MotorState::Moving
    }

    /// Current tendon displacement (m).
    pub fn position_m(&self) -> f32 {
        self.position_m
    }

    /// Current state.
    pub fn state(&self) -> MotorState {
        self.state
    }

    /// One control period: takes the encoder count at `now`, returns the duty to apply (with
    /// the motor's inversion applied). Any fault stops the channel.
    pub fn update(&mut self, count: i32, now: Instant) -> Result<f32, MotorFault> {
        let c = self.config;
        let count = if c.invert_encoder { count.wrapping_neg() } else { count };
        self.count = count;
        let position = count.wrapping_sub(self.zero_count) as f32 * c.m_per_count();
        let dt = self.last_tick.map_or(0.0, |t| now.s_since(t));
        if dt > 0.0 {
            let raw_speed = (position - self.position_m) / dt;
            // Twice the free speed, plus two counts of quantisation, is beyond any real motion.
            let plausible = 2.0 * c.free_speed_m_s + 2.0 * c.m_per_count() / dt;
            if raw_speed.abs() > plausible {
                self.position_m = position;
                self.last_tick = Some(now);
                self.stop();
                return Err(MotorFault::Encoder);
            }
            self.measured_speed_m_s += c.speed_filter * (raw_speed - self.measured_speed_m_s);
        }
        self.position_m = position;
        self.last_tick = Some(now);
        if self.homed
            && (position < c.min_position_m - c.limit_margin_m || position > c.max_position_m + c.limit_margin_m)
        {
            self.stop();
            return Err(MotorFault::PositionLimit);
        }
        let Some((profile, t0)) = self.profile.filter(|_| self.state != MotorState::Idle) else {
            self.duty = 0.0;
            return Ok(0.0);
        };
        let t = now.s_since(t0);
        let (x_ref, v_ref) = profile.sample(t);
        // Catching up after a disturbance is limited to 1.5 times the move's speed, so that a
        // tendon that was held back does not race (and overshoot) once it is free.
        let v_limit = (1.5 * self.speed_m_s).min(c.max_speed_m_s);
        let v_cmd = clamp(v_ref + c.position_kp * (x_ref - position), -v_limit, v_limit);
        let feedforward = v_cmd / c.free_speed_m_s;
        self.duty = self.pid.update(v_cmd, self.measured_speed_m_s, feedforward, dt);
        if self.state == MotorState::Moving
            && t >= profile.duration_s()
            && (position - self.target_m).abs() <= c.position_tolerance_m
        {
            self.state = MotorState::Holding;
        }
        if (x_ref - position).abs() > c.max_following_error_m {
            self.stop();
            return Err(MotorFault::FollowingError);
        }
        match self.no_counts_since {
            // Only while the reference itself moves: at the end of a move a loaded tendon may
            // stand still at some duty.
            _ if self.state != MotorState::Moving
                || t >= profile.duration_s()
                || self.duty.abs() < c.no_counts_duty =>
            {
                self.no_counts_since = None
            }
            Some((_, at)) if at != count => self.no_counts_since = Some((now, count)),
            Some((since, _)) if now.s_since(since) >= c.no_counts_time_s => {
                self.stop();
                return Err(MotorFault::NoEncoderCounts);
            }
            Some(_) => {}
            None => self.no_counts_since = Some((now, count)),
        }
        match self.hard_hold_since {
            // At the end of the profile, arrived (holding) or not (pulling against a load).
            _ if t < profile.duration_s() || self.duty.abs() < c.hold_duty_limit => self.hard_hold_since = None,
            Some(since) if now.s_since(since) >= c.hold_time_s => {
                self.stop();
                return Err(MotorFault::HoldLimit);
            }
            Some(_) => {}
            None => self.hard_hold_since = Some(now),
        }
        let stalling =
            (x_ref - position).abs() > c.stall_following_error_m && self.measured_speed_m_s.abs() < c.stall_speed_m_s;
        match (stalling, self.stall_since) {
            (false, _) => self.stall_since = None,
            (true, None) => self.stall_since = Some(now),
            (true, Some(since)) if now.s_since(since) >= c.stall_time_s => {
                self.stop();
                return Err(MotorFault::Stall);
            }
            (true, Some(_)) => {}
        }
        Ok(if c.invert_motor { -self.duty } else { self.duty })
    }

    /// Report for telemetry.
    pub fn telemetry(&self) -> MotorTelemetry {
        MotorTelemetry {
            position_m: self.position_m,
            speed_m_s: self.measured_speed_m_s,
            target_m: self.target_m,
            duty: self.duty,
            state: self.state,
        }
    }
}
