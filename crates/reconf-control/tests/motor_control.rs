//! The motor channel's PID and profile on the simulated gearmotor.

mod common;

use common::Rig;
use reconf_control::Instant;
use reconf_control::motor::{MotorChannel, MotorConfig, MotorFault};
use reconf_control::sim::SimMotor;
use reconf_protocol::{Command, CommandError, Fault, MotorState};

const PERIOD_US: u64 = 10_000;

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
    let mut ch = MotorChannel::new(cfg);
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
        let mut ch = MotorChannel::new(cfg);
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
    let mut ch = MotorChannel::new(cfg);
    for (x, v) in [(-0.001, 0.01), (0.061, 0.01), (0.01, 0.0), (0.01, 0.2), (f32::NAN, 0.01)] {
        assert!(ch.command_move(x, v, Instant(0)).is_err(), "{x} {v}");
    }
    assert_eq!(ch.state(), MotorState::Idle);
}

#[test]
fn a_jammed_tendon_is_a_stall_and_anti_windup_limits_the_overshoot_after_a_short_jam() {
    let cfg = MotorConfig::micro_gearmotor_capstan();
    // Long jam: a stall fault.
    let mut ch = MotorChannel::new(cfg);
    let mut motor = SimMotor::micro_gearmotor();
    motor.blocked = true;
    ch.command_move(0.02, 0.05, Instant(0)).expect("ok");
    let r = simulate(&mut ch, &mut motor, Instant(0), 3000, |_, _, _| {});
    assert_eq!(r, Err(MotorFault::Stall));
    assert_eq!(ch.state(), MotorState::Idle);

    // Short jam (0.3 s < stall time): the integrator must not have wound up.
    let mut ch = MotorChannel::new(cfg);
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
fn controller_latches_a_stall_and_needs_rearm() {
    let mut rig = Rig::armed();
    rig.plant.motors[2].blocked = true;
    rig.send(Command::MotorMove { channel: 2, position_m: 0.02, speed_m_s: 0.05 }).expect("ok");
    assert!(rig.run_until(3000, |r| r.ctl.fault().is_some()));
    assert_eq!(rig.ctl.fault(), Some(Fault::MotorStall { channel: 2 }));
    assert_eq!(rig.outputs.motor_duty, [0.0; 5]);
    let refused = rig.send(Command::MotorMove { channel: 1, position_m: 0.01, speed_m_s: 0.05 });
    assert_eq!(refused, Err(CommandError::Faulted(Fault::MotorStall { channel: 2 })));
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
    let mut ch = MotorChannel::new(cfg);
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
