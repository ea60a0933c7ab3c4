//! Emulator build for QEMU's `netduinoplus2` machine (an STM32F405).
//!
//! QEMU models the USARTs, SysTick and the NVIC but not the clock controller, GPIO or the
//! timers' encoder and PWM modes, so:
//! * clocks stay at reset (HSI 16 MHz, no PLL: waiting for a PLL would hang), while QEMU's
//!   SysTick counts at its fixed 168 MHz;
//! * motors, encoders and heaters are the simulated plant of `reconf_control::sim`, whose
//!   thermistors let the thermal-runaway checks run;
//! * the host link is USART2 (QEMU's second `-serial`), as on the board;
//! * a plant monitor, independent of the controller, counts outputs that are on more than
//!   one control period past the 500 ms host-silence limit, or a heater on longer than its
//!   maximum softening time; at `Shutdown` the emulator exits through semihosting with
//!   status 0 only if it counted none (and status 1 from the panic and fault handlers);
//! * fault injections the host requests (`Command::InjectFault`) go to the simulated plant.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m_semihosting::debug;
use reconf_control::sim::SimPlant;
use reconf_control::{ControllerConfig, Inputs, Instant, Outputs};
use reconf_protocol::{Board, N_HEATERS, PlantFault};
use stm32f4xx_hal::pac::{self, USART2};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::serial::{Config, Serial};

/// Reported in the handshake.
pub const BOARD: Board = Board::Emulated;

/// SysTick input clock as QEMU models it.
const QEMU_SYSCLK_HZ: u32 = 168_000_000;

/// Low 32 bits of the time of the last valid host frame (ms); compared with wrapping.
static LAST_HOST_FRAME_MS: AtomicU32 = AtomicU32::new(0);
static VIOLATIONS: AtomicU32 = AtomicU32::new(0);

/// The simulated robot and its monitor.
pub struct Plant {
    sim: SimPlant,
    heater_on_since_ms: [Option<u64>; N_HEATERS],
    max_soften_ms: [u64; N_HEATERS],
    period_ms: u64,
}

/// Clocks at reset, USART2 at 115200 Bd, the simulated plant; returns the SysTick clock.
///
/// The emulator never restarts from a watchdog (and QEMU has no reset flags to read), so
/// there is no reset fault to report and the heaters start cold.
pub fn init(dp: pac::Peripherals) -> (Serial<USART2>, Plant, crate::Boot) {
    let mut rcc = dp.RCC.constrain();
    let gpioa = dp.GPIOA.split(&mut rcc);
    let serial =
        match Serial::new(dp.USART2, (gpioa.pa2, gpioa.pa3), Config::default().baudrate(115_200.bps()), &mut rcc) {
            Ok(s) => s,
            Err(_) => panic!("USART2 configuration"),
        };
    let config = ControllerConfig::standard(BOARD, crate::FIRMWARE_VERSION);
    let plant = Plant {
        sim: SimPlant::new(&config),
        heater_on_since_ms: [None; N_HEATERS],
        max_soften_ms: core::array::from_fn(|i| (config.heaters[i].max_soften_s * 1000.0) as u64),
        period_ms: u64::from(config.control_period_us / 1000),
    };
    (serial, plant, crate::Boot { systick_hz: QEMU_SYSCLK_HZ, reset_fault: None, cool_heaters: false })
}

impl Plant {
    /// Encoder counts and temperatures of the simulated plant.
    pub fn read(&mut self) -> Inputs {
        self.sim.inputs()
    }

    /// Applies the duties to the simulated plant for one period and checks them.
    pub fn apply(&mut self, outputs: &Outputs, dt_s: f32, now: Instant) {
        let now_ms = now.as_us() / 1000;
        let silence_ms = (now_ms as u32).wrapping_sub(LAST_HOST_FRAME_MS.load(Ordering::Relaxed));
        let any_on = outputs.motor_duty.iter().chain(&outputs.heater_duty).any(|&d| d != 0.0);
        if any_on && u64::from(silence_ms) > 500 + 2 * self.period_ms {
            VIOLATIONS.fetch_add(1, Ordering::Relaxed);
        }
        for (i, &d) in outputs.heater_duty.iter().enumerate() {
            match (d > 0.0, self.heater_on_since_ms[i]) {
                (true, None) => self.heater_on_since_ms[i] = Some(now_ms),
                (true, Some(since)) if now_ms - since > self.max_soften_ms[i] + self.period_ms => {
                    VIOLATIONS.fetch_add(1, Ordering::Relaxed);
                }
                (false, _) => self.heater_on_since_ms[i] = None,
                _ => {}
            }
        }
        self.sim.step(outputs, dt_s);
    }

    /// A fault injection the host asked for (through the controller): the simulated plant has
    /// it from now on.
    pub fn inject(&mut self, fault: PlantFault) {
        self.sim.inject(fault);
    }
}

/// The simulated joints have thermistors: turn on thermal-runaway protection (a softening phase
/// must warm its joint by 3 °C within 5 s; PLA joints stay below 120 °C, the polycarbonate
/// beams below 220 °C).
pub fn configure(config: ControllerConfig) -> ControllerConfig {
    reconf_control::sim::with_thermistors(config)
}

/// A valid host frame arrived.
pub fn note_host_frame(now: Instant) {
    LAST_HOST_FRAME_MS.store((now.as_us() / 1000) as u32, Ordering::Relaxed);
}

/// The host ended the session: end the emulation with the monitor's verdict.
pub fn on_shutdown() {
    let ok = VIOLATIONS.load(Ordering::Relaxed) == 0;
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
}

/// Panic or fault: the simulated outputs have no pins, and nothing steps the plant after this.
pub fn emergency_off() {}

/// After [`emergency_off`]: end the emulation with a failure.
pub fn halt() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
