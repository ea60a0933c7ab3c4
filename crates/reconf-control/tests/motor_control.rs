//! The motor channel's PID and profile on the simulated gearmotor.

mod common;

use common::Rig;
use reconf_control::Instant;
use reconf_control::motor::{MotorChannel, MotorConfig, MotorFault};
use reconf_control::sim::SimMotor;
use reconf_protocol::{Command, CommandError, Fault, GaitParams, MotorState};

const PERIOD_US: u64 = 10_000;

/// A channel with its zero at the present position (as after `ZeroHere`).
fn homed(cfg: MotorConfig) -> MotorChannel {
    let mut ch = MotorChannel::new(cfg);
    ch.zero_here();
    ch
}

fn simulate(
    channel: &mut MotorChannel,
    motor: &mut SimMotor,
    from: Instant,
    ms: u64,
    mut each: impl FnMut(Instant, &MotorChannel, f32),
) -> Result<Instant, MotorFault> {
    let mut now = from;
    let until = from.plus_us(ms * 1000);
    while now < until {
        let duty = channel.update(motor.count(), now)?;
        motor.step(duty, PERIOD_US as f32 * 1e-6);
        each(now, channel, duty);
        now = now.plus_us(PERIOD_US);
    }
    Ok(now)
}

#[test]
fn speed_loop_tracks_the_walking_speed_and_stops_at_the_displacement() {
    // 20 mm at the thesis's walking motor speed, 18.6 mm/s.
    let cfg = MotorConfig::micro_gearmotor_capstan();
    let mut ch = homed(cfg);
    let mut motor = SimMotor::micro_gearmotor();
    let t0 = simulate(&mut ch, &mut motor, Instant(0), 50, |_, _, _| {}).expect("idle");
    ch.command_move(0.020, 0.0186, t0).expect("in range");
    let mut cruise_speeds = Vec::new();
    let end = simulate(&mut ch, &mut motor, t0, 2000, |now, ch, _| {
        let t = now.s_since(t0);
        if (0.3..0.9).contains(&t) {
            cruise_speeds.push(ch.telemetry().speed_m_s);
        }
    })
    .expect("no stall");
    let mean = cruise_speeds.iter().sum::<f32>() / cruise_speeds.len() as f32;
    assert!((mean - 0.0186).abs() < 0.0186 * 0.05, "cruise speed {mean} m/s");
    assert_eq!(ch.state(), MotorState::Holding);
    assert!((ch.position_m() - 0.020).abs() <= cfg.position_tolerance_m, "{}", ch.position_m());
    // Settled: it stays put within one count for another second.
    let held = ch.position_m();
    simulate(&mut ch, &mut motor, end, 1000, |_, ch, _| {
        assert!((ch.position_m() - held).abs() <= 1.5 * cfg.m_per_count());
    })
    .expect("no stall");
}

#[test]
fn position_converges_for_many_targets_and_speeds() {
    let cfg = MotorConfig::micro_gearmotor_capstan();
    for &(target, speed) in &[(0.001, 0.005), (0.010, 0.0423), (0.035, 0.100), (0.060, 0.050), (0.0, 0.020)] {
        let mut ch = homed(cfg);
        let mut motor = SimMotor::micro_gearmotor();
        ch.command_move(0.030_f32.min(cfg.max_position_m), 0.05, Instant(0)).expect("ok");
        let t = simulate(&mut ch, &mut motor, Instant(0), 1500, |_, _, _| {}).expect("no stall");
        ch.command_move(target, speed, t).expect("in range");
        let planned = (target - ch.position_m()).abs() / speed + speed / cfg.accel_m_s2;
        let budget_ms = (planned * 1000.0) as u64 + 500;
        let mut max_overshoot = 0.0_f32;
        let start = ch.position_m();
        simulate(&mut ch, &mut motor, t, budget_ms, |_, ch, _| {
            let past = (ch.position_m() - target) * (target - start).signum();
            max_overshoot = max_overshoot.max(past);
        })
        .expect("no stall");
        assert_eq!(ch.state(), MotorState::Holding, "target {target} speed {speed}");
        assert!((ch.position_m() - target).abs() <= cfg.position_tolerance_m);
        assert!(max_overshoot < 0.0005, "overshoot {max_overshoot} m");
    }
}

#[test]
fn out_of_range_moves_are_refused() {
    let cfg = MotorConfig::micro_gearmotor_capstan();
    let mut ch = homed(cfg);
    for (x, v) in [(-0.001, 0.01), (0.061, 0.01), (0.01, 0.0), (0.01, 0.2), (f32::NAN, 0.01)] {
        assert!(ch.command_move(x, v, Instant(0)).is_err(), "{x} {v}");
    }
    assert_eq!(ch.state(), MotorState::Idle);
}

#[test]
fn a_jammed_tendon_is_a_stall_and_anti_windup_limits_the_overshoot_after_a_short_jam() {
    // The stall and anti-windup logic alone: the runaway, dead-encoder and hold checks
    // (which a jam at high duty trips first, see `runaway_and_dead_encoders_trip_...`) are
    // set out of the way.
    let cfg =
        MotorConfig { max_following_error_m: 1.0, no_counts_time_s: 100.0, ..MotorConfig::micro_gearmotor_capstan() };
    // Long jam: a stall fault.
    let mut ch = homed(cfg);
    let mut motor = SimMotor::micro_gearmotor();
    motor.blocked = true;
    ch.command_move(0.02, 0.05, Instant(0)).expect("ok");
    let r = simulate(&mut ch, &mut motor, Instant(0), 3000, |_, _, _| {});
    assert_eq!(r, Err(MotorFault::Stall));
    assert_eq!(ch.state(), MotorState::Idle);

    // Short jam (0.3 s < stall time): the integrator must not have wound up.
    let mut ch = homed(cfg);
    let mut motor = SimMotor::micro_gearmotor();
    ch.command_move(0.02, 0.02, Instant(0)).expect("ok");
    let t = simulate(&mut ch, &mut motor, Instant(0), 300, |_, _, _| {}).expect("moving");
    motor.blocked = true;
    let t = simulate(&mut ch, &mut motor, t, 300, |_, _, _| {}).expect("short jam");
    motor.blocked = false;
    let mut max_pos = 0.0_f32;
    simulate(&mut ch, &mut motor, t, 3000, |_, ch, _| max_pos = max_pos.max(ch.position_m())).expect("recovers");
    assert!(max_pos < 0.0205, "overshoot to {max_pos}");
    assert!((ch.position_m() - 0.02).abs() <= cfg.position_tolerance_m);
}

#[test]
fn controller_latches_a_jam_and_needs_rearm() {
    let mut rig = Rig::armed();
    rig.plant.motors[2].blocked = true;
    rig.send(Command::MotorMove { channel: 2, position_m: 0.02, speed_m_s: 0.05 }).expect("ok");
    assert!(rig.run_until(3000, |r| r.ctl.fault().is_some()));
    // Driving and not one count: a jam and a dead encoder look the same without current
    // sensing, and both stop within the 50 ms window.
    assert_eq!(rig.ctl.fault(), Some(Fault::NoEncoderCounts { channel: 2 }));
    assert_eq!(rig.outputs.motor_duty, [0.0; 5]);
    let refused = rig.send(Command::MotorMove { channel: 1, position_m: 0.01, speed_m_s: 0.05 });
    assert_eq!(refused, Err(CommandError::Faulted(Fault::NoEncoderCounts { channel: 2 })));
    rig.plant.motors[2].blocked = false;
    rig.send(Command::Arm).expect("re-arm");
    rig.send(Command::MotorMove { channel: 1, position_m: 0.01, speed_m_s: 0.05 }).expect("ok");
}

#[test]
fn retried_request_is_not_executed_twice_and_absolute_setpoints_are_idempotent() {
    let mut rig = Rig::armed();
    let mv = Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.02 };
    rig.send(mv).expect("ok");
    rig.run_ms(300);
    let before = rig.ctl.motors()[0].telemetry();
    // The same absolute set-point again (new seq): the move continues, not restarts.
    rig.send(mv).expect("ok");
    rig.tick();
    let after = rig.ctl.motors()[0].telemetry();
    assert!(after.position_m >= before.position_m);
    assert!(after.duty > 0.0);
    let req = reconf_protocol::Request { seq: 999, command: Command::AllOff };
    let first = rig.ctl.handle(&req, rig.now);
    rig.send(Command::Arm).expect("arm");
    // A late duplicate of an older seq is executed again only if it is not the latest.
    let dup = rig.ctl.handle(&reconf_protocol::Request { seq: 1000, command: Command::Heartbeat }, rig.now);
    let dup2 = rig.ctl.handle(&reconf_protocol::Request { seq: 1000, command: Command::AllOff }, rig.now);
    assert_eq!(dup, dup2, "same seq: cached reply");
    assert!(rig.ctl.is_armed(), "the duplicate AllOff was not executed");
    assert_eq!(first.ack, 999);
}

#[test]
fn an_impossible_encoder_jump_is_an_encoder_fault() {
    let cfg = MotorConfig::micro_gearmotor_capstan();
    let mut ch = homed(cfg);
    ch.update(0, Instant(0)).expect("first sample");
    ch.update(3, Instant::from_ms(10)).expect("3 counts in 10 ms is plausible");
    assert_eq!(ch.update(5000, Instant::from_ms(20)), Err(MotorFault::Encoder));

    let mut rig = Rig::armed();
    rig.send(Command::MotorMove { channel: 3, position_m: 0.02, speed_m_s: 0.02 }).expect("ok");
    rig.run_ms(100);
    // Corrupt the count: the simulated shaft jumps by ten revolutions.
    let mut inputs = rig.plant.inputs();
    inputs.encoder_counts[3] += 3600;
    rig.outputs = rig.ctl.tick(rig.now, &inputs);
    assert_eq!(rig.ctl.fault(), Some(Fault::Encoder { channel: 3 }));
    assert_eq!(rig.outputs, reconf_control::Outputs::OFF);
}

/// Injects `fault` into motor 1 of a homed, armed rig standing at `from_m`, then commands a
/// move to `to_m` at `speed`; returns the latched fault, how long after the command it
/// tripped (ms) and the largest travel of the real tendon meanwhile (mm).
fn trip(fault: reconf_protocol::PlantFault, from_m: f32, to_m: f32, speed: f32) -> (Option<Fault>, u64, f32) {
    let mut rig = Rig::armed();
    if from_m > 0.0 {
        rig.send(Command::MotorMove { channel: 1, position_m: from_m, speed_m_s: 0.05 }).expect("ok");
        assert!(rig.run_until(3000, |r| r.ctl.motors()[1].is_settled()));
    }
    rig.run_ms(50);
    rig.plant.inject(fault);
    let start = rig.plant.motors[1].count();
    rig.send(Command::MotorMove { channel: 1, position_m: to_m, speed_m_s: speed }).expect("ok");
    let t0 = rig.now;
    let mut travel = 0.0_f32;
    let m_per_count = reconf_control::motor::MotorConfig::micro_gearmotor_capstan().m_per_count();
    rig.run_until(2000, |r| {
        travel = travel.max(((r.plant.motors[1].count() - start) as f32 * m_per_count).abs());
        r.ctl.fault().is_some()
    });
    assert_eq!(rig.outputs, reconf_control::Outputs::OFF, "{fault:?}: every output off");
    assert!(!rig.ctl.is_armed(), "disarmed");
    (rig.ctl.fault(), rig.now.us_since(t0) / 1000, travel * 1e3)
}

#[test]
fn runaway_and_dead_encoders_trip_their_faults_quickly_and_every_output_goes_off() {
    use reconf_protocol::PlantFault as P;
    // From rest, a motor or encoder wired backwards drives the tendon below 0: the position
    // limit (3 mm margin) trips. Within 100 ms, before 8 mm of travel.
    for speed in [0.0186, 0.05, 0.1] {
        for f in [P::InvertedMotor { channel: 1 }, P::InvertedEncoder { channel: 1 }] {
            let (fault, ms, mm) = trip(f, 0.0, 0.03, speed);
            eprintln!("{f:?} from rest at {speed} m/s: {fault:?} after {ms} ms, {mm:.2} mm");
            assert_eq!(fault, Some(Fault::PositionLimit { channel: 1 }), "{f:?} at {speed} m/s");
            assert!(ms <= 100 && mm < 8.0, "{f:?} at {speed} m/s: {ms} ms, {mm:.2} mm");
        }
        // A dead encoder: no counts at drive for 50 ms; within 100 ms, before 4 mm.
        let (fault, ms, mm) = trip(P::DeadEncoder { channel: 1 }, 0.0, 0.03, speed);
        eprintln!("dead encoder at {speed} m/s: {fault:?} after {ms} ms, {mm:.2} mm");
        assert_eq!(fault, Some(Fault::NoEncoderCounts { channel: 1 }), "dead encoder at {speed} m/s");
        assert!(ms <= 100 && mm < 4.0, "dead encoder at {speed} m/s: {ms} ms, {mm:.2} mm");
    }
    // Mid-travel, a reversed channel runs away from its target: the following error trips,
    // whatever the speed, within 150 ms.
    for f in [P::InvertedMotor { channel: 1 }, P::InvertedEncoder { channel: 1 }] {
        let (fault, ms, mm) = trip(f, 0.03, 0.045, 0.05);
        eprintln!("{f:?} mid-travel: {fault:?} after {ms} ms, {mm:.2} mm");
        assert_eq!(fault, Some(Fault::FollowingError { channel: 1 }), "{f:?} mid-travel");
        assert!(ms <= 150 && mm < 10.0, "{f:?} mid-travel: {ms} ms, {mm:.2} mm");
    }
}

#[test]
fn inversion_settings_correct_a_reversed_motor_or_encoder() {
    use reconf_protocol::PlantFault as P;
    for (f, fix) in [
        (P::InvertedMotor { channel: 1 }, MotorConfig { invert_motor: true, ..MotorConfig::micro_gearmotor_capstan() }),
        (
            P::InvertedEncoder { channel: 1 },
            MotorConfig { invert_encoder: true, ..MotorConfig::micro_gearmotor_capstan() },
        ),
    ] {
        let mut config = reconf_control::ControllerConfig::standard(reconf_protocol::Board::Emulated, [0, 1, 0]);
        config.motors[1] = fix;
        let mut rig = Rig::with_config(config);
        rig.plant.inject(f);
        rig.send(Command::Arm).expect("arm");
        rig.send(Command::ZeroHere { channel: 1 }).expect("zero");
        rig.send(Command::MotorMove { channel: 1, position_m: 0.02, speed_m_s: 0.05 }).expect("ok");
        assert!(rig.run_until(3000, |r| r.ctl.motors()[1].is_settled() || r.ctl.fault().is_some()));
        assert_eq!(rig.ctl.fault(), None, "{f:?}");
        assert!((rig.ctl.motors()[1].position_m() - 0.02).abs() < 5e-4, "{f:?}");
    }
}

#[test]
fn moves_need_a_zero_and_zeroing_refuses_during_a_sequence() {
    let mut rig = Rig::new();
    rig.send(Command::Arm).expect("arm");
    let mv = Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.02 };
    assert_eq!(rig.send(mv), Err(CommandError::NotHomed));
    let gait = Command::Gait(GaitParams {
        gait: reconf_protocol::Gait::Walk,
        cycles: 1,
        displacement_m: 0.01,
        body_displacement_m: 0.0,
        speed_m_s: 0.0186,
        legs: reconf_protocol::legs::ALL,
    });
    assert_eq!(rig.send(gait), Err(CommandError::NotHomed));
    assert_eq!(rig.ctl.telemetry().homed_mask, 0);
    rig.send(Command::ZeroHere { channel: 0 }).expect("zero");
    assert_eq!(rig.ctl.telemetry().homed_mask, 0b1);
    rig.send(mv).expect("homed: accepted");
    assert_eq!(rig.send(Command::ZeroHere { channel: 9 }), Err(CommandError::BadChannel));
    for channel in 1..5 {
        rig.send(Command::ZeroHere { channel }).expect("zero");
    }
    rig.run_ms(1000);
    rig.send(gait).expect("every motor homed");
    assert_eq!(rig.send(Command::ZeroHere { channel: 0 }), Err(CommandError::Busy));
}

/// Holding 10 mm against this spring takes duty 0.38 at 2.8 mm of error (measured on the
/// simulated gearmotor); against the easy one duty 0.23 at the target.
const SPRING_HARD: f32 = 0.25;
const SPRING_EASY: f32 = 0.1;

#[test]
fn holding_hard_is_limited() {
    let mut rig = Rig::armed();
    // A stiff tendon: holding 10 mm (2 rad at the capstan) takes more than the hold limit's
    // duty (0.35) while the error stays under the stall check's 3 mm.
    rig.plant.motors[0].spring_duty_per_rad = SPRING_HARD;
    rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.05 }).expect("ok");
    // The profile takes 0.3 s; from its end the hard hold is timed.
    let t0 = rig.now.plus_us(300_000);
    assert!(rig.run_until(5000, |r| r.ctl.fault().is_some()));
    let ms = rig.now.us_since(t0) / 1000;
    assert_eq!(rig.ctl.fault(), Some(Fault::HoldLimit { channel: 0 }));
    assert!((2900..=3200).contains(&ms), "{ms} ms");
    assert_eq!(rig.outputs, reconf_control::Outputs::OFF);
    // A holding load below the limit holds indefinitely.
    let mut rig = Rig::armed();
    rig.plant.motors[0].spring_duty_per_rad = SPRING_EASY;
    rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.05 }).expect("ok");
    rig.run_ms(6000);
    assert_eq!(rig.ctl.fault(), None);
}
