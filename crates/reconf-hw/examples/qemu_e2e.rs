//! End-to-end test of the emulator firmware: boots it in `qemu-system-arm -M netduinoplus2`,
//! connects over the emulated serial port (a pseudo-terminal), and checks the handshake, a
//! tendon move, softening and releasing a joint, the host-silence watchdog, and QEMU's exit
//! status after `Shutdown` (the firmware's own plant monitor decides it).
//!
//! Usage: `qemu_e2e FIRMWARE_ELF [QEMU_BINARY]`. Prints one line per check and a closing
//! `N passed, M failed`; exits non-zero on any failure. Bounded in time: QEMU is killed after
//! 90 s whatever happens.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use reconf_hw::protocol::{
    Board, Fault, Gait, HeaterMode, HeaterState, MotorState, PROTOCOL_VERSION, PlantFault, SequencerState, TuneParams,
    TuneStep,
};
use reconf_hw::{Link, LinkConfig};

const HARD_LIMIT: Duration = Duration::from_secs(90);

struct Checks {
    passed: u32,
    failed: u32,
}

impl Checks {
    fn check(&mut self, name: &str, ok: bool, detail: impl std::fmt::Display) {
        if ok {
            self.passed += 1;
            println!("PASS {name}: {detail}");
        } else {
            self.failed += 1;
            println!("FAIL {name}: {detail}");
        }
    }
}

/// Starts QEMU and returns it with the path of the pseudo-terminal of its second serial port
/// (USART2, the firmware's host link).
fn start_qemu(qemu: &str, elf: &str) -> Result<(Child, String), String> {
    let mut child = Command::new(qemu)
        .args(["-M", "netduinoplus2", "-display", "none", "-monitor", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-serial", "null", "-serial", "pty", "-kernel", elf])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {qemu}: {e}"))?;
    let (sender, receiver) = mpsc::channel();
    for stream in [
        child.stdout.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        child.stderr.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
    ]
    .into_iter()
    .flatten()
    {
        let sender = sender.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                eprintln!("qemu: {line}");
                if let Some(rest) = line.split("redirected to ").nth(1)
                    && line.contains("serial1")
                {
                    let path = rest.split_whitespace().next().unwrap_or_default().to_owned();
                    let _ = sender.send(path);
                }
            }
        });
    }
    match receiver.recv_timeout(Duration::from_secs(10)) {
        Ok(path) => Ok((child, path)),
        Err(_) => {
            let _ = child.kill();
            Err("QEMU did not report its serial pseudo-terminal".into())
        }
    }
}

fn wait_exit(child: &mut Child, timeout: Duration) -> Option<i32> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status.code().unwrap_or(-1));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn run(link: &mut Link, checks: &mut Checks) -> Result<(), reconf_hw::HwError> {
    let info = link.info();
    checks.check(
        "handshake",
        info.board == Board::Emulated && info.protocol_version == PROTOCOL_VERSION,
        format_args!(
            "board {:?}, protocol {}, firmware {}.{}.{}, {} motors, {} heaters, watchdog {} ms",
            info.board,
            info.protocol_version,
            info.firmware_version[0],
            info.firmware_version[1],
            info.firmware_version[2],
            info.n_motors,
            info.n_heaters,
            info.watchdog_timeout_ms
        ),
    );
    link.arm()?;
    // After a reset the controller knows no encoder zero: moves are refused until zeroed.
    let refused = link.move_tendon(0, 0.015, 0.0186);
    checks.check(
        "moves refused before zeroing",
        matches!(refused, Err(reconf_hw::HwError::Refused { error: reconf_hw::protocol::CommandError::NotHomed, .. })),
        format_args!("{refused:?}"),
    );
    for channel in 0..5 {
        link.zero_here(channel)?;
    }

    // Soften the joint's SVJ (heater 0) while pulling its tendon (motor 0) to 15 mm at the
    // thesis's walking motor speed, 18.6 mm/s.
    let started = Instant::now();
    link.set_heater(0, HeaterMode::Soften, Duration::from_millis(1000))?;
    link.move_tendon(0, 0.015, 0.0186)?;
    let mut soften_duty = 0.0_f32;
    while started.elapsed() < Duration::from_secs(3) {
        link.set_heater(0, HeaterMode::Soften, Duration::from_millis(1000))?;
        link.pump_for(Duration::from_millis(200))?;
        for tel in link.take_telemetry() {
            soften_duty = soften_duty.max(tel.heaters[0].duty);
        }
    }
    let t = link.wait_motor_settled(0, Duration::from_secs(3))?;
    let m = t.motors[0];
    checks.check(
        "tendon to 15 mm",
        m.state == MotorState::Holding && (m.position_m - 0.015).abs() < 0.0005,
        format_args!("{:?} at {:.2} mm", m.state, m.position_m * 1e3),
    );
    let h = t.heaters[0];
    checks.check(
        "joint softening",
        h.state == HeaterState::Softening && soften_duty > 0.05 && h.phase_energy_j > 5.0,
        format_args!(
            "{:?}, duty {:.4}, {:.1} J in {:.1} s, {:.1} °C",
            h.state,
            soften_duty,
            h.phase_energy_j,
            h.phase_on_s,
            h.temperature_c.unwrap_or(f32::NAN)
        ),
    );

    // Keep it soft with the hold current, then switch off and release the tendon.
    link.heat_for(0, HeaterMode::Hold, Duration::from_millis(600), |_| {})?;
    link.move_tendon(0, 0.0, 0.0186)?;
    let t = link.wait_for("the release", Duration::from_secs(4), |t| {
        t.motors[0].state == MotorState::Holding && t.motors[0].position_m.abs() < 0.0005
    })?;
    checks.check(
        "joint released",
        t.heaters[0].duty == 0.0 && t.heaters[0].state == HeaterState::Cooling && t.motors[0].position_m.abs() < 0.0005,
        format_args!(
            "heater {:?} duty {}, tendon at {:.2} mm",
            t.heaters[0].state,
            t.heaters[0].duty,
            t.motors[0].position_m * 1e3
        ),
    );

    // Go silent with a heater on and a motor holding: the watchdog must trip after 500 ms.
    link.set_heater(1, HeaterMode::Soften, Duration::from_millis(2000))?;
    link.move_tendon(2, 0.01, 0.02)?;
    let silent_from = Instant::now();
    let mut tripped_after = None;
    let mut on_before_trip = false;
    let deadline = silent_from + Duration::from_millis(1800);
    while Instant::now() < deadline {
        link.listen_silently(Duration::from_millis(10))?;
        for tel in link.take_telemetry() {
            match tel.fault {
                None => on_before_trip |= tel.heaters[1].duty > 0.0,
                Some(_) if tripped_after.is_none() => {
                    let all_off = tel.heaters.iter().all(|h| h.duty == 0.0) && tel.motors.iter().all(|m| m.duty == 0.0);
                    tripped_after = Some((silent_from.elapsed(), tel.fault, all_off));
                }
                Some(_) => {}
            }
        }
    }
    // Host-clock bounds: not before the 500 ms (less the last reply's latency), and late by at
    // most a telemetry period plus scheduling slack on a loaded machine. The exact bound,
    // 500 ms plus at most one control period, is proven with a mock clock in reconf-control.
    let ok = matches!(tripped_after, Some((after, Some(Fault::HostSilence), true))
        if after >= Duration::from_millis(450) && after <= Duration::from_millis(1500));
    checks.check(
        "watchdog trips on host silence",
        ok && on_before_trip,
        format_args!("first fault telemetry {tripped_after:?}, heater on before: {on_before_trip}"),
    );
    let status = link.status()?;
    checks.check(
        "status shows the latched fault",
        status.telemetry.fault == Some(Fault::HostSilence) && !status.telemetry.armed && status.host_silence_ms >= 500,
        format_args!(
            "fault {:?}, armed {}, silence {} ms",
            status.telemetry.fault, status.telemetry.armed, status.host_silence_ms
        ),
    );
    link.arm()?;
    let status = link.status()?;
    checks.check(
        "re-arm clears the fault",
        status.telemetry.fault.is_none() && status.telemetry.armed,
        format_args!("fault {:?}", status.telemetry.fault),
    );
    // A crawling cycle (thesis: 42.3 mm/s, bend 0.85 s, release to 1.7 s) and a short run of
    // the bistable tuning procedure (theta_in = -30 deg, L_c = 25 mm; 1 s heat, 0.5 s hold
    // instead of the thesis's 200 s and 320 s).
    link.start_gait(reconf_protocol::GaitParams {
        gait: Gait::Crawl,
        cycles: 1,
        displacement_m: 0.010,
        body_displacement_m: 0.0,
        speed_m_s: 0.0423,
        legs: reconf_protocol::legs::ALL,
    })?;
    let started = Instant::now();
    let end = link.wait_sequence_done(Duration::from_secs(10))?;
    checks.check(
        "crawl gait",
        end == SequencerState::Finished,
        format_args!("{end:?} after {:.2} s", started.elapsed().as_secs_f64()),
    );
    let params =
        TuneParams { theta_in_rad: (-30.0_f32).to_radians(), lc_m: 0.025, heater_channel: 3, heat_s: 1.0, hold_s: 0.5 };
    link.tune_bistable(params)?;
    let mut heated = false;
    let started = Instant::now();
    let t = link.wait_for("the tuning to end", Duration::from_secs(30), |t| {
        heated |= matches!(t.sequencer, SequencerState::Tuning(TuneStep::Heat)) && t.heaters[3].duty > 0.5;
        !matches!(t.sequencer, SequencerState::Tuning(_))
    })?;
    checks.check(
        "bistable tuning procedure",
        t.sequencer == SequencerState::Finished && heated && (t.motors[2].position_m - 0.023).abs() < 0.0005,
        format_args!(
            "{:?} after {:.1} s, beams heated: {heated}, M3 at {:.2} mm (L_c 25 mm)",
            t.sequencer,
            started.elapsed().as_secs_f64(),
            t.motors[2].position_m * 1e3
        ),
    );
    // Wiring faults injected into the emulated plant: each trips its named fault and turns
    // every output off (motors 1 and 4: the gait and the tuning above are done with them).
    // Injected faults stay in the plant: the dead encoder first (its channel then reads a
    // still, in-range position), the reversed encoder last (its channel ends outside its
    // travel, and is zeroed again so that the controller can be re-armed cleanly).
    for (fault, expected) in [
        (PlantFault::DeadEncoder { channel: 4 }, Fault::NoEncoderCounts { channel: 4 }),
        (PlantFault::InvertedEncoder { channel: 1 }, Fault::PositionLimit { channel: 1 }),
    ] {
        link.arm()?;
        link.inject_fault(fault)?;
        let channel = expected.channel().unwrap_or(0);
        let started = Instant::now();
        link.move_tendon(channel, 0.03, 0.05)?;
        let r = link.wait_motor_settled(channel, Duration::from_secs(3));
        let took = started.elapsed();
        let off = link.latest_telemetry().is_some_and(|t| {
            !t.armed && t.motors.iter().all(|m| m.duty == 0.0) && t.heaters.iter().all(|h| h.duty == 0.0)
        });
        checks.check(
            &format!("injected {fault:?}"),
            matches!(r, Err(reconf_hw::HwError::FaultLatched { fault: f }) if f == expected)
                && off
                && took < Duration::from_millis(500),
            format_args!("{r:?} after {} ms, every output off: {off}", took.as_millis()),
        );
    }
    link.zero_here(1)?;
    link.arm()?;
    let status = link.status()?;
    checks.check(
        "telemetry and frames",
        link.bad_frames() == 0,
        format_args!(
            "{} telemetry messages lost, {} bad frames from the device, {} bad frames at the device, {} bytes dropped at the device, {} control-loop overruns",
            link.lost_telemetry(),
            link.bad_frames(),
            status.telemetry.rx_bad_frames,
            status.telemetry.rx_dropped_bytes,
            status.telemetry.loop_overruns
        ),
    );
    Ok(())
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(elf) = args.next() else {
        eprintln!("usage: qemu_e2e FIRMWARE_ELF [QEMU_BINARY]");
        return ExitCode::from(2);
    };
    let qemu = args.next().unwrap_or_else(|| "qemu-system-arm".into());
    let started = Instant::now();
    let mut checks = Checks { passed: 0, failed: 0 };
    let (mut child, pty) = match start_qemu(&qemu, &elf) {
        Ok(x) => x,
        Err(e) => {
            checks.check("qemu boots", false, e);
            println!("{} passed, {} failed", checks.passed, checks.failed);
            return ExitCode::FAILURE;
        }
    };
    // The hard limit: a watchdog thread kills QEMU, which makes every port read fail.
    let pid = child.id();
    std::thread::spawn(move || {
        std::thread::sleep(HARD_LIMIT);
        eprintln!("hard time limit reached: killing QEMU");
        let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
    });
    // The emulator build reports itself as such: accepted here on purpose.
    let config = LinkConfig { handshake_attempts: 40, allow_emulated: true, ..LinkConfig::default() };
    match Link::open(&pty, config) {
        Ok(mut link) => {
            if let Err(e) = run(&mut link, &mut checks) {
                checks.check("link", false, format_args!("{e}"));
            }
            let r = link.shutdown();
            checks.check("shutdown acknowledged", r.is_ok(), format_args!("{r:?}"));
        }
        Err(e) => checks.check("handshake", false, format_args!("{e}")),
    }
    match wait_exit(&mut child, Duration::from_secs(10)) {
        Some(code) => checks.check(
            "qemu exit status",
            code == 0,
            format_args!("{code} (0: the firmware's plant monitor saw no violation)"),
        ),
        None => {
            let _ = child.kill();
            let _ = child.wait();
            checks.check("qemu exit status", false, "QEMU did not exit after shutdown");
        }
    }
    println!("e2e took {:.1} s", started.elapsed().as_secs_f64());
    println!("{} passed, {} failed", checks.passed, checks.failed);
    if checks.failed == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE }
}
