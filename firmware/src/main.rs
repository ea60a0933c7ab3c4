//! Controller firmware for the reconf robots on an STM32F405.
//!
//! A thin board layer around the hardware-independent `reconf-control` crate:
//!
//! * `control` (priority 2, every 10 ms): reads the encoders (and temperatures), runs
//!   [`reconf_control::Controller::tick`], applies the motor and heater duties.
//! * `uart_rx` (interrupt, priority 3): moves received bytes into a queue.
//! * `comms` (priority 1): decodes frames, answers requests, sends telemetry every 50 ms.
//!
//! Two builds: the board (default) with PWM, timer-encoder and watchdog peripherals
//! (`board.rs`), and `--features qemu` for QEMU's `netduinoplus2` machine with the simulated
//! plant in place of pins (`emulated.rs`). Outputs are off at reset, in the panic and fault
//! handlers, on host silence and on every fault.
#![no_std]
#![no_main]

#[cfg(not(feature = "qemu"))]
mod board;
#[cfg(not(feature = "qemu"))]
use board as io;
#[cfg(feature = "qemu")]
mod emulated;
#[cfg(feature = "qemu")]
use emulated as io;

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m_rt::exception;
use reconf_control::Instant;
use reconf_protocol::Fault;
use rtic_monotonics::systick::prelude::*;

systick_monotonic!(Mono, 1_000);

/// Size of the receive queue between the UART interrupt and the comms task.
pub const RX_QUEUE: usize = 1024;
/// Telemetry period (ms).
pub const TELEMETRY_PERIOD_MS: u64 = 50;

/// A decimal number from a build-time string (digits only; saturates at `u32::MAX`).
const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut i = 0;
    let mut v: u32 = 0;
    while i < b.len() {
        v = v.saturating_mul(10).saturating_add((b[i] - b'0') as u32);
        i += 1;
    }
    v
}

const fn parse_u8(s: &str) -> u8 {
    let v = parse_u32(s);
    if v > 255 { 255 } else { v as u8 }
}

/// Firmware version, from the package version.
pub const FIRMWARE_VERSION: [u8; 3] = [
    parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
    parse_u8(env!("CARGO_PKG_VERSION_PATCH")),
];

/// Received bytes the UART interrupt dropped because the queue was full, since the comms task
/// last handed them to the controller.
static RX_DROPPED: AtomicU32 = AtomicU32::new(0);

/// What the board layer found at start-up.
pub struct Boot {
    /// SysTick input clock (Hz).
    pub systick_hz: u32,
    /// A fault to latch (the chip restarted from its watchdog: a hang, a panic or a fault).
    pub reset_fault: Option<Fault>,
    /// Every heater starts in cool-down (any reset but a power-on).
    pub cool_heaters: bool,
}

fn now() -> Instant {
    Instant::from_ms(Mono::now().duration_since_epoch().as_millis())
}

/// Every output off, then stop for good: the board waits for its independent watchdog to reset
/// the chip (the controller then starts with `Fault::Reset` latched), the emulator exits through
/// semihosting with failure.
fn stop() -> ! {
    cortex_m::interrupt::disable();
    io::emergency_off();
    io::halt()
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    stop()
}

// The runtime's own fault and default handlers spin with the PWM at its last duty until the
// watchdog fires; these turn the outputs off first. RTIC binds only the USART2 interrupt, its
// dispatchers and SysTick (the monotonic), so these vectors are free for cortex-m-rt. The
// faults run at priority 0 or above, so no task preempts them; `init` enables MemManage,
// BusFault and UsageFault in SHCSR so that they are not all escalated to HardFault.

/// HardFault, without the trampoline: the stacked frame is not needed to stop.
#[exception(trampoline = false)]
unsafe fn HardFault() -> ! {
    stop()
}

/// NMI: on the board only the clock security system raises it (the HSE crystal failed).
#[exception]
unsafe fn NonMaskableInt() -> ! {
    stop()
}

#[exception]
fn MemoryManagement() -> ! {
    stop()
}

#[exception]
fn BusFault() -> ! {
    stop()
}

#[exception]
fn UsageFault() -> ! {
    stop()
}

/// An interrupt or exception nothing was written for.
#[exception]
unsafe fn DefaultHandler(_irqn: i16) -> ! {
    stop()
}

#[rtic::app(device = stm32f4xx_hal::pac, peripherals = true, dispatchers = [EXTI1, EXTI2])]
mod app {
    use cortex_m::peripheral::scb::Exception;
    use heapless::spsc::{Consumer, Producer, Queue};
    use reconf_control::{Controller, ControllerConfig};
    use reconf_protocol::{DeviceMessage, FrameDecoder, Request, encode_to_array};
    use rtic_monotonics::systick::prelude::*;
    use stm32f4xx_hal::pac::USART2;
    use stm32f4xx_hal::prelude::*;
    use stm32f4xx_hal::serial::{Rx, Tx};

    use super::{FIRMWARE_VERSION, Mono, Ordering, RX_DROPPED, RX_QUEUE, TELEMETRY_PERIOD_MS, io, now};

    #[shared]
    struct Shared {
        controller: Controller,
    }

    #[local]
    struct Local {
        rx: Rx<USART2>,
        tx: Tx<USART2>,
        producer: Producer<'static, u8, RX_QUEUE>,
        consumer: Consumer<'static, u8, RX_QUEUE>,
        decoder: FrameDecoder<Request>,
        plant: io::Plant,
    }

    #[init(local = [queue: Queue<u8, RX_QUEUE> = Queue::new()])]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut scb = cx.core.SCB;
        scb.enable(Exception::MemoryManagement);
        scb.enable(Exception::BusFault);
        scb.enable(Exception::UsageFault);
        // `io::init` drives the outputs off first, before the clocks start.
        let (serial, plant, boot) = io::init(cx.device);
        Mono::start(cx.core.SYST, boot.systick_hz);
        let (tx, mut rx) = serial.split();
        rx.listen();
        let (producer, consumer) = cx.local.queue.split();
        let config = io::configure(ControllerConfig::standard(io::BOARD, FIRMWARE_VERSION));
        let mut controller = Controller::new(config);
        if let Some(fault) = boot.reset_fault {
            controller.latch_fault(fault, now());
        }
        if boot.cool_heaters {
            controller.start_cooling_after_reset(now());
        }
        control::spawn().ok();
        comms::spawn().ok();
        (Shared { controller }, Local { rx, tx, producer, consumer, decoder: FrameDecoder::default(), plant })
    }

    #[idle]
    fn idle(_: idle::Context) -> ! {
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[task(binds = USART2, local = [rx, producer], priority = 3)]
    fn uart_rx(cx: uart_rx::Context) {
        loop {
            match cx.local.rx.read() {
                // A full queue drops the byte (counted); the decoder resynchronises at the
                // next frame.
                Ok(byte) => {
                    if cx.local.producer.enqueue(byte).is_err() {
                        RX_DROPPED.fetch_add(1, Ordering::Relaxed);
                    }
                }
                Err(nb::Error::WouldBlock) => break,
                // Overrun, framing, noise or parity: the hardware lost or garbled at least one
                // byte (the HAL discards it and clears the flag); counted with the queue drops.
                Err(nb::Error::Other(_)) => {
                    RX_DROPPED.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }

    #[task(shared = [controller], local = [plant], priority = 2)]
    async fn control(mut cx: control::Context) {
        let period_us = cx.shared.controller.lock(|c| c.config().control_period_us);
        let period = u64::from(period_us / 1000).max(1).millis();
        let dt_s = period_us as f32 * 1e-6;
        let mut next = Mono::now();
        loop {
            let t = now();
            let inputs = cx.local.plant.read();
            let (outputs, plant_fault) = cx.shared.controller.lock(|c| (c.tick(t, &inputs), c.take_plant_fault()));
            if let Some(fault) = plant_fault {
                cx.local.plant.inject(fault);
            }
            cx.local.plant.apply(&outputs, dt_s, t);
            next += period;
            // Finished after the next period was due. The late periods still run (back to
            // back), so the simulated plant keeps pace with the clock.
            if Mono::now() > next {
                cx.shared.controller.lock(|c| c.note_loop_overrun());
            }
            Mono::delay_until(next).await;
        }
    }

    fn send(tx: &mut Tx<USART2>, message: &DeviceMessage) {
        if let Ok((frame, n)) = encode_to_array(message) {
            for &byte in &frame[..n] {
                let _ = nb::block!(tx.write(byte));
            }
        }
    }

    #[task(shared = [controller], local = [tx, consumer, decoder], priority = 1)]
    async fn comms(mut cx: comms::Context) {
        let mut next_telemetry = Mono::now();
        loop {
            let dropped = RX_DROPPED.swap(0, Ordering::Relaxed);
            if dropped > 0 {
                cx.shared.controller.lock(|c| c.note_rx_dropped(dropped));
            }
            while let Some(byte) = cx.local.consumer.dequeue() {
                match cx.local.decoder.push(byte) {
                    Some(Ok(request)) => {
                        let t = now();
                        io::note_host_frame(t);
                        let (reply, shutdown) =
                            cx.shared.controller.lock(|c| (c.handle(&request, t), c.shutdown_requested()));
                        send(cx.local.tx, &DeviceMessage::Reply(reply));
                        if shutdown {
                            Mono::delay(200u64.millis()).await;
                            io::on_shutdown();
                        }
                    }
                    Some(Err(_)) => cx.shared.controller.lock(|c| c.note_bad_frame()),
                    None => {}
                }
            }
            if Mono::now() >= next_telemetry {
                let telemetry = cx.shared.controller.lock(|c| c.telemetry());
                send(cx.local.tx, &DeviceMessage::Telemetry(telemetry));
                next_telemetry += TELEMETRY_PERIOD_MS.millis();
            }
            Mono::delay(1u64.millis()).await;
        }
    }
}
