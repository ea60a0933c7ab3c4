//! The host-silence watchdog: trips within 500 ms plus at most one control period, turns every
//! output off, and stays latched until an explicit re-arm.

mod common;

use common::Rig;
use proptest::prelude::*;
use reconf_control::ControllerConfig;
use reconf_protocol::{Board, Command, CommandError, Fault, HeaterMode};

fn rig_with_period(period_us: u32) -> Rig {
    let mut config = ControllerConfig::standard(Board::Emulated, [0, 1, 0]);
    config.control_period_us = period_us;
    let mut rig = Rig::with_config(config);
    rig.send(Command::Arm).expect("arm");
    for channel in 0..5 {
        rig.send(Command::ZeroHere { channel }).expect("zero");
    }
    rig
}

/// Silence starts after the last frame at `last_frame_us`; returns the trip time (µs).
fn trip_time_us(period_us: u32, silence_start_us: u64) -> (u64, u64) {
    let mut rig = rig_with_period(period_us);
    rig.heartbeat_ms = None;
    while rig.now.as_us() < silence_start_us {
        rig.tick();
    }
    rig.send(Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 2000 }).expect("on");
    rig.send(Command::MotorMove { channel: 1, position_m: 0.05, speed_m_s: 0.02 }).expect("move");
    let last_frame = rig.now.as_us();
    loop {
        rig.tick();
        if rig.ctl.fault().is_some() {
            break;
        }
        assert!(rig.outputs.heater_duty[0] > 0.0, "on until the trip");
        assert!(rig.now.as_us() < last_frame + 2_000_000, "never tripped");
    }
    assert_eq!(rig.ctl.fault(), Some(Fault::HostSilence));
    assert_eq!(rig.outputs.heater_duty, [0.0; 4], "heaters off at the trip");
    assert_eq!(rig.outputs.motor_duty, [0.0; 5], "motors off at the trip");
    // The tick that tripped ran at now - period.
    (last_frame, rig.now.as_us() - u64::from(period_us))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        rng_seed: proptest::test_runner::RngSeed::Fixed(3),
        ..ProptestConfig::default()
    })]

    #[test]
    fn trips_within_500_ms_plus_one_period(
        period_us in prop_oneof![Just(1_000u32), Just(10_000u32), 500u32..20_000],
        start_us in 0u64..300_000,
    ) {
        let (last, trip) = trip_time_us(period_us, start_us);
        let silence = trip - last;
        prop_assert!(silence > 500_000, "tripped early after {} us", silence);
        prop_assert!(silence <= 500_000 + u64::from(period_us), "tripped late after {} us", silence);
    }
}

#[test]
fn fault_is_latched_until_rearm() {
    let mut rig = rig_with_period(10_000);
    rig.heartbeat_ms = None;
    rig.run_ms(600);
    assert_eq!(rig.ctl.fault(), Some(Fault::HostSilence));
    assert!(!rig.ctl.is_armed());
    // The host comes back: the fault stays until it re-arms.
    rig.heartbeat_ms = Some(100);
    rig.run_ms(1000);
    assert_eq!(rig.ctl.fault(), Some(Fault::HostSilence));
    assert_eq!(rig.telemetry().fault, Some(Fault::HostSilence));
    let refused = rig.send(Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 500 });
    assert_eq!(refused, Err(CommandError::Faulted(Fault::HostSilence)));
    let refused = rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.01 });
    assert_eq!(refused, Err(CommandError::Faulted(Fault::HostSilence)));
    // Turning things off is always allowed.
    rig.send(Command::Heater { channel: 0, mode: HeaterMode::Off, lease_ms: 0 }).expect("off");
    rig.send(Command::MotorStop { channel: 0 }).expect("stop");
    rig.send(Command::Arm).expect("re-arm");
    assert_eq!(rig.ctl.fault(), None);
    rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.01 }).expect("ok");
}

#[test]
fn no_trip_while_disarmed_and_bad_frames_do_not_feed_it() {
    let mut rig = Rig::new();
    rig.heartbeat_ms = None;
    rig.run_ms(2000);
    assert_eq!(rig.ctl.fault(), None, "nothing to protect while disarmed");
    rig.send(Command::Arm).expect("arm");
    for _ in 0..60 {
        rig.ctl.note_bad_frame();
        rig.run_ms(10);
    }
    assert_eq!(rig.ctl.fault(), Some(Fault::HostSilence));
    assert_eq!(rig.telemetry().rx_bad_frames, 60);
}

#[test]
fn outputs_are_off_before_arming() {
    let mut rig = Rig::new();
    let refused = rig.send(Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 500 });
    assert_eq!(refused, Err(CommandError::NotArmed));
    let refused = rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.01 });
    assert_eq!(refused, Err(CommandError::NotArmed));
    rig.run_ms(100);
    assert_eq!(rig.outputs, reconf_control::Outputs::OFF);
}

#[test]
fn a_reset_fault_from_boot_is_latched_until_arm() {
    let mut rig = Rig::new();
    rig.ctl.latch_fault(Fault::Reset, rig.now);
    assert_eq!(rig.telemetry().fault, Some(Fault::Reset));
    let refused = rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.01 });
    assert_eq!(refused, Err(CommandError::Faulted(Fault::Reset)));
    rig.send(Command::Arm).expect("arm");
    assert_eq!(rig.ctl.fault(), None);
}
