//! A simulated controller on a pseudo-terminal: the firmware's control logic
//! ([`reconf_control::Controller`]) driving the simulated plant ([`reconf_control::sim`]) in a
//! thread, speaking the real protocol. Lets the host side run without hardware.

use std::io::{self, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use reconf_control::sim::SimPlant;
use reconf_control::{Controller, ControllerConfig};
use reconf_protocol::{Board, DeviceMessage, FrameDecoder, Request, encode_to_array};
use serialport::{SerialPort, TTYPort};

use crate::error::{HwError, Result};

/// Telemetry period of the simulated controller.
pub const TELEMETRY_PERIOD: Duration = Duration::from_millis(50);

/// A running simulated controller. Dropping it stops the thread and closes the port.
#[derive(Debug)]
pub struct SimulatedController {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    host_side: Option<TTYPort>,
    path: Option<String>,
}

impl SimulatedController {
    /// Starts the controller with the standard configuration and thermistors on the
    /// simulated joints (as the emulator build).
    pub fn spawn() -> Result<Self> {
        let version = env!("CARGO_PKG_VERSION").split('.').map(|p| p.parse().unwrap_or(0));
        let mut v = [0u8; 3];
        for (slot, part) in v.iter_mut().zip(version) {
            *slot = part;
        }
        Self::spawn_with(reconf_control::sim::with_thermistors(ControllerConfig::standard(Board::Emulated, v)))
    }

    /// Starts the controller with `config`.
    pub fn spawn_with(config: ControllerConfig) -> Result<Self> {
        let (mut device_side, host_side) =
            TTYPort::pair().map_err(|source| HwError::Open { port: "pseudo-terminal pair".into(), source })?;
        device_side
            .set_timeout(Duration::from_millis(2))
            .map_err(|source| HwError::Open { port: "pseudo-terminal".into(), source })?;
        let path = host_side.name();
        let stop = Arc::new(AtomicBool::new(false));
        let stop_flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("simulated-controller".into())
            .spawn(move || serve(device_side, config, &stop_flag))
            .map_err(HwError::PortLost)?;
        Ok(Self { stop, thread: Some(thread), host_side: Some(host_side), path })
    }

    /// The host side of the port, to pass to [`crate::Link::connect`] (once).
    pub fn take_port(&mut self) -> Option<Box<dyn SerialPort>> {
        self.host_side.take().map(|p| Box::new(p) as Box<dyn SerialPort>)
    }

    /// Path of the host side's pseudo-terminal.
    pub fn path(&self) -> Option<&str> {
        self.path.as_deref()
    }

    /// Stops the controller and closes its side of the port (the host sees a lost port).
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for SimulatedController {
    fn drop(&mut self) {
        self.stop();
    }
}

fn serve(mut port: TTYPort, config: ControllerConfig, stop: &AtomicBool) {
    let start = Instant::now();
    let now = || reconf_control::Instant::from_us(start.elapsed().as_micros() as u64);
    let mut controller = Controller::new(config);
    let mut plant = SimPlant::new(&config);
    let mut decoder = FrameDecoder::<Request>::default();
    let period = Duration::from_micros(u64::from(config.control_period_us));
    let mut next_tick = Instant::now();
    let mut next_telemetry = Instant::now();
    let mut buf = [0u8; 1024];
    let send = |port: &mut TTYPort, msg: &DeviceMessage| -> io::Result<()> {
        match encode_to_array(msg) {
            Ok((frame, n)) => port.write_all(&frame[..n]),
            Err(_) => Ok(()),
        }
    };
    while !stop.load(Ordering::SeqCst) {
        // Drain everything the host sent before running the control periods, so that a
        // starved thread does not mistake queued frames for host silence.
        loop {
            match port.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    for &b in &buf[..n] {
                        match decoder.push(b) {
                            Some(Ok(request)) => {
                                let reply = controller.handle(&request, now());
                                if send(&mut port, &DeviceMessage::Reply(reply)).is_err() {
                                    return;
                                }
                            }
                            Some(Err(_)) => controller.note_bad_frame(),
                            None => {}
                        }
                    }
                }
                Err(e) if matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock) => break,
                // The host closed its side: keep running (it may reopen) until stopped.
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(2));
                    break;
                }
            }
        }
        while Instant::now() >= next_tick {
            if let Some(fault) = controller.take_plant_fault() {
                plant.inject(fault);
            }
            // Each period is stamped with its scheduled time, not the wall clock: a thread
            // starved for a while catches up period by period, and the controller sees the
            // plant move at the rate it is stepped (a starved host must not look like a dead
            // encoder).
            let stamp = reconf_control::Instant::from_us(next_tick.duration_since(start).as_micros() as u64);
            let outputs = controller.tick(stamp, &plant.inputs());
            plant.step(&outputs, period.as_secs_f32());
            next_tick += period;
        }
        if Instant::now() >= next_telemetry {
            let t = controller.telemetry();
            let _ = send(&mut port, &DeviceMessage::Telemetry(t));
            next_telemetry += TELEMETRY_PERIOD;
        }
    }
}
