//! The host link against the simulated controller on a pseudo-terminal: handshake, commands,
//! telemetry, the watchdog, shutdown, and a lost port.

use std::io::Write;
use std::time::{Duration, Instant};

use reconf_hw::protocol::{Board, CommandError, Fault, HeaterMode, HeaterState, MotorState, N_HEATERS};
use reconf_hw::{HwError, Link, LinkConfig, SimulatedController};

fn simulated_config() -> LinkConfig {
    LinkConfig { allow_emulated: true, ..LinkConfig::default() }
}

fn connect() -> (SimulatedController, Link) {
    let mut sim = SimulatedController::spawn().expect("pty pair");
    let port = sim.take_port().expect("port");
    let mut link = Link::connect(port, simulated_config()).expect("handshake");
    for channel in 0..5 {
        link.zero_here(channel).expect("zero");
    }
    (sim, link)
}

#[test]
fn an_emulated_board_is_refused_unless_allowed() {
    let mut sim = SimulatedController::spawn().expect("pty pair");
    let port = sim.take_port().expect("port");
    let r = Link::connect(port, LinkConfig::default());
    assert!(matches!(r, Err(HwError::EmulatedBoard)), "{r:?}");
}

#[test]
fn moves_need_a_zero_after_a_reset() {
    let mut sim = SimulatedController::spawn().expect("pty pair");
    let mut link = Link::connect(sim.take_port().expect("port"), simulated_config()).expect("handshake");
    link.arm().expect("arm");
    let r = link.move_tendon(1, 0.01, 0.02);
    assert!(matches!(r, Err(HwError::Refused { error: CommandError::NotHomed, .. })), "{r:?}");
    assert!(r.expect_err("refused").to_string().contains("zero"));
    link.zero_here(1).expect("zero");
    link.move_tendon(1, 0.01, 0.02).expect("homed");
    assert_eq!(link.status().expect("status").telemetry.homed_mask, 0b10);
}

#[test]
fn injected_wiring_faults_trip_their_named_faults_and_turn_everything_off() {
    use reconf_hw::protocol::PlantFault as P;
    for (fault, expected, within_ms) in [
        (P::InvertedMotor { channel: 1 }, Fault::PositionLimit { channel: 1 }, 300),
        (P::InvertedEncoder { channel: 1 }, Fault::PositionLimit { channel: 1 }, 300),
        (P::DeadEncoder { channel: 1 }, Fault::NoEncoderCounts { channel: 1 }, 300),
    ] {
        let (_sim, mut link) = connect();
        link.arm().expect("arm");
        link.inject_fault(fault).expect("inject");
        let started = Instant::now();
        link.move_tendon(1, 0.03, 0.05).expect("move");
        let r = link.wait_motor_settled(1, Duration::from_secs(3));
        match r {
            Err(HwError::FaultLatched { fault: f }) => {
                assert_eq!(f, expected, "{fault:?}");
                assert!(started.elapsed() < Duration::from_millis(within_ms), "{fault:?}: {:?}", started.elapsed());
            }
            other => panic!("{fault:?}: {other:?}"),
        }
        let t = link.latest_telemetry().expect("telemetry");
        assert!(!t.armed && t.motors.iter().all(|m| m.duty == 0.0) && t.heaters.iter().all(|h| h.duty == 0.0));
        let text = HwError::FaultLatched { fault: expected }.to_string();
        assert!(text.contains(expected.name()) && text.contains("motor 1"), "{text}");
    }
}

#[test]
fn handshake_reports_the_device() {
    let (_sim, link) = connect();
    let info = link.info();
    assert_eq!(info.board, Board::Emulated);
    assert_eq!(info.n_motors, 5);
    assert_eq!(usize::from(info.n_heaters), N_HEATERS);
    assert_eq!(info.watchdog_timeout_ms, 500);
    link.close().expect("close");
}

#[test]
fn drives_a_tendon_and_heats_a_joint() {
    let (_sim, mut link) = connect();
    assert!(matches!(link.move_tendon(1, 0.01, 0.02), Err(HwError::Refused { error: CommandError::NotArmed, .. })));
    link.arm().expect("arm");
    link.move_tendon(1, 0.012, 0.02).expect("move");
    let t = link.wait_motor_settled(1, Duration::from_secs(5)).expect("settles");
    let m = t.motors[1];
    assert_eq!(m.state, MotorState::Holding);
    assert!((m.position_m - 0.012).abs() < 0.0005, "{}", m.position_m);
    assert!(matches!(link.move_tendon(1, 0.5, 0.02), Err(HwError::Refused { error: CommandError::OutOfRange, .. })));
    let mut max_duty = 0.0_f32;
    link.heat_for(0, HeaterMode::Soften, Duration::from_millis(600), |t| {
        max_duty = max_duty.max(t.heaters[0].duty);
    })
    .expect("heat");
    assert!(max_duty > 0.05, "softening duty {max_duty}");
    let t = link.wait_for("the heater off", Duration::from_secs(1), |t| t.heaters[0].duty == 0.0).expect("off");
    assert_eq!(t.heaters[0].state, HeaterState::Cooling);
    assert_eq!(link.lost_telemetry(), 0);
    link.shutdown().expect("shutdown");
}

#[test]
fn silence_trips_the_watchdog_and_status_shows_the_latched_fault() {
    let (_sim, mut link) = connect();
    link.arm().expect("arm");
    link.set_heater(0, HeaterMode::Soften, Duration::from_millis(2000)).expect("heat");
    let started = Instant::now();
    link.listen_silently(Duration::from_millis(800)).expect("listen");
    let t = link.latest_telemetry().expect("telemetry");
    assert_eq!(t.fault, Some(Fault::HostSilence));
    assert!(t.heaters.iter().all(|h| h.duty == 0.0));
    assert!(started.elapsed() >= Duration::from_millis(500));
    let status = link.status().expect("status");
    assert_eq!(status.telemetry.fault, Some(Fault::HostSilence));
    assert!(status.host_silence_ms >= 500, "{}", status.host_silence_ms);
    assert!(matches!(
        link.set_heater(0, HeaterMode::Soften, Duration::from_millis(500)),
        Err(HwError::Refused { error: CommandError::Faulted(Fault::HostSilence), .. })
    ));
    link.arm().expect("re-arm");
    assert_eq!(link.status().expect("status").telemetry.fault, None);
}

#[test]
fn a_lost_port_is_an_error_not_a_hang() {
    let (mut sim, mut link) = connect();
    sim.stop();
    drop(sim);
    let started = Instant::now();
    let r = link.status();
    assert!(r.is_err(), "status on a dead port: {r:?}");
    assert!(started.elapsed() < Duration::from_secs(3));
    let started = Instant::now();
    drop(link); // the best-effort all-off on drop must not hang either
    assert!(started.elapsed() < Duration::from_secs(3));
}

#[test]
fn nobody_there_fails_the_handshake_in_bounded_time() {
    let (_device_side, host_side) = serialport::TTYPort::pair().expect("pty pair");
    let config =
        LinkConfig { handshake_attempts: 3, reply_timeout: Duration::from_millis(100), ..LinkConfig::default() };
    let started = Instant::now();
    let r = Link::connect(Box::new(host_side), LinkConfig { allow_emulated: true, ..config });
    assert!(matches!(r, Err(HwError::Handshake { attempts: 3 })), "{r:?}");
    assert!(started.elapsed() < Duration::from_secs(2));
}

#[test]
fn line_noise_before_the_handshake_is_survived_and_counted() {
    let mut sim = SimulatedController::spawn().expect("pty pair");
    let mut port = sim.take_port().expect("port");
    // Garbage, a zero (frame end), a truncated frame and an over-long run.
    let mut noise = vec![0x55u8, 0x13, 0x00, 0x07, 0x42, 0x99, 0x00];
    noise.extend(std::iter::repeat_n(0xAB, 600));
    port.write_all(&noise).expect("write noise");
    let mut link = Link::connect(port, simulated_config()).expect("handshake after noise");
    let status = link.status().expect("status");
    assert!(status.telemetry.rx_bad_frames >= 2, "bad frames counted: {}", status.telemetry.rx_bad_frames);
    link.close().expect("close");
}
