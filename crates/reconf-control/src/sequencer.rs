//! Sequencers: the locomotion gaits of thesis section 2.4.3 and the bistable module's tuning
//! procedure of section 3.2.1. They run inside the controller, one control period at a time,
//! and command the motor and heater channels through the same checks as host commands.

use reconf_protocol::{
    Gait, GaitParams, HeaterMode, N_HEATERS, N_MOTORS, SequencerState, TuneParams, TuneStep, legs, motor,
};

use crate::heater::HeaterChannel;
use crate::motor::MotorChannel;
use crate::{Instant, s_to_us};

/// What a gait phase does to one motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Leave it as it is.
    Keep,
    /// Pull the tendon to the gait's displacement.
    Pull,
    /// Release the tendon (displacement 0).
    Release,
}

/// One phase of a gait: how long it lasts and what each motor does at its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitPhase {
    /// Duration (s).
    pub duration_s: f32,
    /// Per motor channel (FL, FR, RL, RR, body).
    pub actions: [Action; N_MOTORS],
}

use Action::{Keep as K, Pull as P, Release as R};

const WALK: [GaitPhase; 4] = [
    // FR + RL swing forward and up, then touch down; then FL + RR. 1.8 s cycle.
    GaitPhase { duration_s: 0.45, actions: [K, P, P, K, K] },
    GaitPhase { duration_s: 0.45, actions: [K, R, R, K, K] },
    GaitPhase { duration_s: 0.45, actions: [P, K, K, P, K] },
    GaitPhase { duration_s: 0.45, actions: [R, K, K, R, K] },
];

const CRAWL: [GaitPhase; 3] = [
    // All legs bend until t = 0.85 s, release until 1.7 s, rest to the 1.8 s cycle.
    GaitPhase { duration_s: 0.85, actions: [P, P, P, P, K] },
    GaitPhase { duration_s: 0.85, actions: [R, R, R, R, K] },
    GaitPhase { duration_s: 0.10, actions: [K, K, K, K, K] },
];

const INCH: [GaitPhase; 4] = [
    // Body and rear legs (t = 2.9 s), release rear legs (4.1 s), front legs and release the
    // body (5.8 s), release the front legs.
    GaitPhase { duration_s: 2.9, actions: [K, K, P, P, P] },
    GaitPhase { duration_s: 1.2, actions: [K, K, R, R, K] },
    GaitPhase { duration_s: 1.7, actions: [P, P, K, K, R] },
    GaitPhase { duration_s: 1.2, actions: [R, R, K, K, K] },
];

/// The phase table of a gait.
pub fn gait_phases(gait: Gait) -> &'static [GaitPhase] {
    match gait {
        Gait::Walk => &WALK,
        Gait::Crawl => &CRAWL,
        Gait::Inch => &INCH,
    }
}

/// Whether a gait pulls the body motor (it then needs a body displacement).
pub fn pulls_body(gait: Gait) -> bool {
    gait_phases(gait).iter().any(|p| p.actions[usize::from(motor::BODY)] == Action::Pull)
}

/// Duration of one gait cycle (s).
pub fn cycle_s(gait: Gait) -> f32 {
    gait_phases(gait).iter().map(|p| p.duration_s).sum()
}

/// Mechanical settings of the tuning procedure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuningConfig {
    /// Actuation-cable displacement per radian of bending (m/rad).
    pub bend_m_per_rad: f32,
    /// Largest bending angle used (rad); the thesis bends within ±160°.
    pub max_bend_rad: f32,
    /// M3 displacement at which the spring is slack (m).
    pub m3_slack_m: f32,
    /// Cable length `L_c` at M3 displacement 0 (m); M3 displacement = this - `L_c`.
    pub lc_at_zero_m: f32,
    /// Smallest and largest `L_c` (m); the thesis uses 8 to 40 mm.
    pub lc_range_m: (f32, f32),
    /// Speed of the bending and cable moves (m/s).
    pub move_speed_m_s: f32,
    /// A move that has not arrived this long (s) after its planned duration aborts.
    pub move_timeout_margin_s: f32,
    /// Lease of each heater renewal (ms), renewed every control period.
    pub heater_lease_ms: u32,
}

impl Default for TuningConfig {
    fn default() -> Self {
        Self {
            bend_m_per_rad: 0.006,
            max_bend_rad: 160.0_f32.to_radians(),
            m3_slack_m: 0.0,
            lc_at_zero_m: 0.048,
            lc_range_m: (0.008, 0.040),
            move_speed_m_s: 0.010,
            move_timeout_margin_s: 3.0,
            heater_lease_ms: 500,
        }
    }
}

/// Why a sequence could not start or stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceError {
    /// A parameter is out of range.
    OutOfRange,
    /// A channel refused a step (cool-down, stall, limits) or a move timed out.
    StepFailed,
    /// A motor the sequence drives has no known zero since the last reset.
    NotHomed,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct GaitRun {
    gait: Gait,
    cycles: u16,
    displacement_m: f32,
    body_displacement_m: f32,
    speed_m_s: f32,
    legs: u8,
    cycle: u16,
    phase: u8,
    phase_start: Instant,
    entered: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct TuneRun {
    params: TuneParams,
    step: TuneStep,
    step_start: Instant,
    entered: bool,
    deadline: Instant,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Run {
    Idle,
    Gait(GaitRun),
    Tune(TuneRun),
    Finished,
    Aborted,
}

/// The sequencer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sequencer {
    run: Run,
    tuning: TuningConfig,
}

impl Sequencer {
    /// An idle sequencer.
    pub fn new(tuning: TuningConfig) -> Self {
        Self { run: Run::Idle, tuning }
    }

    /// True while a gait or the tuning procedure runs.
    pub fn is_running(&self) -> bool {
        matches!(self.run, Run::Gait(_) | Run::Tune(_))
    }

    /// Report for telemetry.
    pub fn state(&self) -> SequencerState {
        match self.run {
            Run::Idle => SequencerState::Idle,
            Run::Gait(g) => SequencerState::Gait { gait: g.gait, cycle: g.cycle, phase: g.phase },
            Run::Tune(t) => SequencerState::Tuning(t.step),
            Run::Finished => SequencerState::Finished,
            Run::Aborted => SequencerState::Aborted,
        }
    }

    /// Stops a running sequence (the motors hold, the caller turns heaters off).
    pub fn abort(&mut self) {
        if self.is_running() {
            self.run = Run::Aborted;
        }
    }

    /// Starts a gait after checking its parameters against the motors' limits. Only the
    /// legs in the mask `legs` ([`legs`]) move; the others hold where they are. The body
    /// motor pulls to `body_displacement_m` (checked only where the gait pulls it).
    pub fn start_gait(
        &mut self,
        params: GaitParams,
        motors: &[MotorChannel; N_MOTORS],
        now: Instant,
    ) -> Result<(), SequenceError> {
        let GaitParams { gait, cycles, displacement_m, body_displacement_m, speed_m_s, legs } = params;
        if motors.iter().any(|m| !m.is_homed()) {
            return Err(SequenceError::NotHomed);
        }
        let body = usize::from(motor::BODY);
        let ok = cycles >= 1
            && motors
                .iter()
                .all(|m| m.validate_move(displacement_m, speed_m_s).is_ok() && m.validate_move(0.0, speed_m_s).is_ok())
            && displacement_m > 0.0
            && body_displacement_m.is_finite()
            && body_displacement_m >= 0.0
            && (!pulls_body(gait)
                || (body_displacement_m > 0.0 && motors[body].validate_move(body_displacement_m, speed_m_s).is_ok()))
            && legs != 0
            && legs & !legs::ALL == 0;
        if !ok {
            return Err(SequenceError::OutOfRange);
        }
        self.run = Run::Gait(GaitRun {
            gait,
            cycles,
            displacement_m,
            body_displacement_m,
            speed_m_s,
            legs,
            cycle: 0,
            phase: 0,
            phase_start: now,
            entered: false,
        });
        Ok(())
    }

    /// Starts the tuning procedure after checking its parameters.
    pub fn start_tuning(
        &mut self,
        params: TuneParams,
        motors: &[MotorChannel; N_MOTORS],
        heaters: &[HeaterChannel; N_HEATERS],
        now: Instant,
    ) -> Result<(), SequenceError> {
        let c = &self.tuning;
        let heater = heaters.get(usize::from(params.heater_channel));
        let bend_m = libm::fabsf(params.theta_in_rad) * c.bend_m_per_rad;
        let m3_target = c.lc_at_zero_m - params.lc_m;
        let bend_motor = &motors[usize::from(bend_motor_for(params.theta_in_rad))];
        let m3 = &motors[usize::from(motor::M3)];
        if !bend_motor.is_homed() || !m3.is_homed() {
            return Err(SequenceError::NotHomed);
        }
        let ok = params.theta_in_rad.is_finite()
            && libm::fabsf(params.theta_in_rad) <= c.max_bend_rad
            && params.lc_m >= c.lc_range_m.0
            && params.lc_m <= c.lc_range_m.1
            && params.heat_s.is_finite()
            && params.heat_s > 0.0
            && params.hold_s.is_finite()
            && params.hold_s >= 0.0
            && heater.is_some_and(|h| params.heat_s <= h.config().max_soften_s)
            && bend_motor.validate_move(bend_m, c.move_speed_m_s).is_ok()
            && m3.validate_move(m3_target, c.move_speed_m_s).is_ok()
            && m3.validate_move(c.m3_slack_m, c.move_speed_m_s).is_ok();
        if !ok {
            return Err(SequenceError::OutOfRange);
        }
        self.run =
            Run::Tune(TuneRun { params, step: TuneStep::SlackSpring, step_start: now, entered: false, deadline: now });
        Ok(())
    }

    /// One control period. On an error the sequence is aborted.
    pub fn step(
        &mut self,
        now: Instant,
        motors: &mut [MotorChannel; N_MOTORS],
        heaters: &mut [HeaterChannel; N_HEATERS],
    ) -> Result<(), SequenceError> {
        let result = match &mut self.run {
            Run::Gait(g) => step_gait(g, now, motors).map(|done| done.then_some(Run::Finished)),
            Run::Tune(t) => step_tune(t, &self.tuning, now, motors, heaters).map(|done| done.then_some(Run::Finished)),
            _ => Ok(None),
        };
        match result {
            Ok(Some(next)) => {
                self.run = next;
                Ok(())
            }
            Ok(None) => Ok(()),
            Err(e) => {
                self.run = Run::Aborted;
                Err(e)
            }
        }
    }
}

fn bend_motor_for(theta_in_rad: f32) -> u8 {
    if theta_in_rad < 0.0 { motor::M1 } else { motor::M2 }
}

/// Returns `Ok(true)` when the last cycle has finished.
fn step_gait(g: &mut GaitRun, now: Instant, motors: &mut [MotorChannel; N_MOTORS]) -> Result<bool, SequenceError> {
    let phases = gait_phases(g.gait);
    let Some(mut phase) = phases.get(usize::from(g.phase)) else {
        return Ok(true);
    };
    if g.entered && now.s_since(g.phase_start) >= phase.duration_s {
        g.phase += 1;
        g.phase_start = now;
        g.entered = false;
        if usize::from(g.phase) >= phases.len() {
            g.phase = 0;
            g.cycle += 1;
            if g.cycle >= g.cycles {
                return Ok(true);
            }
        }
        phase = &phases[usize::from(g.phase)];
    }
    if !g.entered {
        for (channel, (m, action)) in motors.iter_mut().zip(phase.actions).enumerate() {
            if channel != usize::from(motor::BODY) && g.legs & (1 << channel) == 0 {
                continue;
            }
            let target = match action {
                Action::Keep => continue,
                Action::Pull if channel == usize::from(motor::BODY) => g.body_displacement_m,
                Action::Pull => g.displacement_m,
                Action::Release => 0.0,
            };
            m.command_move(target, g.speed_m_s, now).map_err(|_| SequenceError::StepFailed)?;
        }
        g.entered = true;
    }
    Ok(false)
}

fn move_and_wait(
    t: &mut TuneRun,
    c: &TuningConfig,
    now: Instant,
    m: &mut MotorChannel,
    target_m: f32,
) -> Result<bool, SequenceError> {
    if !t.entered {
        m.command_move(target_m, c.move_speed_m_s, now).map_err(|_| SequenceError::StepFailed)?;
        let planned_s =
            libm::fabsf(target_m - m.position_m()) / c.move_speed_m_s + c.move_speed_m_s / m.config().accel_m_s2;
        t.deadline = now.plus_us(s_to_us(planned_s + c.move_timeout_margin_s));
        t.entered = true;
        return Ok(false);
    }
    if m.is_settled() {
        return Ok(true);
    }
    if now > t.deadline { Err(SequenceError::StepFailed) } else { Ok(false) }
}

/// Returns `Ok(true)` when the procedure has finished.
fn step_tune(
    t: &mut TuneRun,
    c: &TuningConfig,
    now: Instant,
    motors: &mut [MotorChannel; N_MOTORS],
    heaters: &mut [HeaterChannel; N_HEATERS],
) -> Result<bool, SequenceError> {
    let p = t.params;
    let bend = usize::from(bend_motor_for(p.theta_in_rad));
    let m3 = usize::from(motor::M3);
    let heater = heaters.get_mut(usize::from(p.heater_channel)).ok_or(SequenceError::OutOfRange)?;
    let step_done = match t.step {
        TuneStep::SlackSpring => move_and_wait(t, c, now, &mut motors[m3], c.m3_slack_m)?,
        TuneStep::Bend => {
            let target = libm::fabsf(p.theta_in_rad) * c.bend_m_per_rad;
            move_and_wait(t, c, now, &mut motors[bend], target)?
        }
        TuneStep::Heat => {
            if t.entered && !heater.is_on() {
                // The channel's own limits ended the phase early.
                return Err(SequenceError::StepFailed);
            }
            t.entered = true;
            if now.s_since(t.step_start) >= p.heat_s {
                heater.force_off(now);
                true
            } else {
                heater.command(HeaterMode::Soften, c.heater_lease_ms, now).map_err(|_| SequenceError::StepFailed)?;
                false
            }
        }
        TuneStep::HoldCooling => now.s_since(t.step_start) >= p.hold_s,
        TuneStep::Release => move_and_wait(t, c, now, &mut motors[bend], 0.0)?,
        TuneStep::SetCableLength => move_and_wait(t, c, now, &mut motors[m3], c.lc_at_zero_m - p.lc_m)?,
    };
    if step_done {
        let next = match t.step {
            TuneStep::SlackSpring => TuneStep::Bend,
            TuneStep::Bend => TuneStep::Heat,
            TuneStep::Heat => TuneStep::HoldCooling,
            TuneStep::HoldCooling => TuneStep::Release,
            TuneStep::Release => TuneStep::SetCableLength,
            TuneStep::SetCableLength => return Ok(true),
        };
        t.step = next;
        t.step_start = now;
        t.entered = false;
    }
    Ok(false)
}
