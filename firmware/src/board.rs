//! The STM32F405RG board (64-pin package).
//!
//! | function | peripheral | pins |
//! |---|---|---|
//! | host link, 115200 Bd | USART2 | PA2 TX, PA3 RX |
//! | motor PWM FL, FR, RL, RR (20 kHz) | TIM1 CH1..CH4 | PA8, PA9, PA10, PA11 |
//! | motor PWM body (20 kHz) | TIM10 CH1 | PB8 |
//! | motor direction FL, FR, RL, RR, body | GPIO | PC0, PC1, PC2, PC3, PC4 |
//! | encoder FL | TIM2 encoder mode | PA15, PB3 |
//! | encoder FR | TIM3 | PB4, PB5 |
//! | encoder RL | TIM4 | PB6, PB7 |
//! | encoder RR | TIM5 | PA0, PA1 |
//! | encoder body | TIM8 | PC6, PC7 |
//! | heater 0, 1 (SVJ, 1 kHz) | TIM12 CH1, CH2 | PB14, PB15 |
//! | heater 2 (SVJ) | TIM13 CH1 | PA6 |
//! | heater 3 (SMB) | TIM14 CH1 | PA7 |
//!
//! The motor drivers take PWM + direction (e.g. a DRV8838 per motor); the heaters are
//! low-side MOSFETs. Gate and enable lines need pull-downs so that everything is off while the
//! pins float during reset. The independent watchdog resets the chip (outputs off) if the
//! control loop stops for 100 ms, after a panic too (the panic handler forces the outputs low and
//! waits); the controller then starts with [`Fault::Reset`] latched.

use reconf_control::encoder::CountExtender;
use reconf_control::{ControllerConfig, Inputs, Instant, Outputs};
use reconf_protocol::{Board, Fault, N_MOTORS};
use stm32f4xx_hal::gpio::{AnyPin, Output};
use stm32f4xx_hal::pac::{self, TIM1, TIM2, TIM3, TIM4, TIM5, TIM8, TIM10, TIM12, TIM13, TIM14, USART2};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::qei::Qei;
use stm32f4xx_hal::rcc::Config as RccConfig;
use stm32f4xx_hal::serial::{Config, Serial};
use stm32f4xx_hal::timer::ErasedChannel;
use stm32f4xx_hal::watchdog::IndependentWatchdog;

/// Reported in the handshake.
pub const BOARD: Board = Board::Stm32f405;

/// Motor and heater outputs, encoders and the hardware watchdog.
pub struct Plant {
    motor_pwm:
        (ErasedChannel<TIM1>, ErasedChannel<TIM1>, ErasedChannel<TIM1>, ErasedChannel<TIM1>, ErasedChannel<TIM10>),
    motor_dir: [AnyPin<Output>; N_MOTORS],
    heater_pwm: (ErasedChannel<TIM12>, ErasedChannel<TIM12>, ErasedChannel<TIM13>, ErasedChannel<TIM14>),
    encoders: (Qei<TIM2>, Qei<TIM3>, Qei<TIM4>, Qei<TIM5>, Qei<TIM8>),
    extenders: [CountExtender; N_MOTORS],
    iwdg: IndependentWatchdog,
}

fn counts(max: u16, fraction: f32) -> u16 {
    // `max == 0` means 65536.
    let full = if max == 0 { 65_536.0 } else { f32::from(max) };
    let f = if fraction.is_finite() { fraction.clamp(0.0, 1.0) } else { 0.0 };
    (f * full).min(65_535.0) as u16
}

macro_rules! set_duty {
    ($ch:expr, $fraction:expr) => {{
        let max = $ch.get_max_duty();
        $ch.set_duty(counts(max, $fraction));
    }};
}

/// Clocks (HSI + PLL at 168 MHz), outputs off, encoders, USART2; returns the SysTick clock and,
/// after a watchdog or software reset (a hang or a panic), [`Fault::Reset`] to latch.
pub fn init(dp: pac::Peripherals) -> (Serial<USART2>, Plant, u32, Option<Fault>) {
    let csr = dp.RCC.csr().read();
    let abnormal_reset = csr.wdgrstf().bit_is_set() || csr.wwdgrstf().bit_is_set() || csr.sftrstf().bit_is_set();
    dp.RCC.csr().modify(|_, w| w.rmvf().set_bit());
    let reset_fault = abnormal_reset.then_some(Fault::Reset);
    let mut rcc = dp.RCC.freeze(RccConfig::hsi().sysclk(168.MHz()));
    let sysclk = rcc.clocks.sysclk().raw();
    let gpioa = dp.GPIOA.split(&mut rcc);
    let gpiob = dp.GPIOB.split(&mut rcc);
    let gpioc = dp.GPIOC.split(&mut rcc);

    let motor_dir = [
        gpioc.pc0.into_push_pull_output().erase(),
        gpioc.pc1.into_push_pull_output().erase(),
        gpioc.pc2.into_push_pull_output().erase(),
        gpioc.pc3.into_push_pull_output().erase(),
        gpioc.pc4.into_push_pull_output().erase(),
    ];

    let (_, (m0, m1, m2, m3, ..)) = dp.TIM1.pwm_hz(20.kHz(), &mut rcc);
    let (_, (m4, ..)) = dp.TIM10.pwm_hz(20.kHz(), &mut rcc);
    let (_, (h0, h1, ..)) = dp.TIM12.pwm_hz(1.kHz(), &mut rcc);
    let (_, (h2, ..)) = dp.TIM13.pwm_hz(1.kHz(), &mut rcc);
    let (_, (h3, ..)) = dp.TIM14.pwm_hz(1.kHz(), &mut rcc);
    let mut motor_pwm = (
        m0.with(gpioa.pa8).erase(),
        m1.with(gpioa.pa9).erase(),
        m2.with(gpioa.pa10).erase(),
        m3.with(gpioa.pa11).erase(),
        m4.with(gpiob.pb8).erase(),
    );
    let mut heater_pwm = (
        h0.with(gpiob.pb14).erase(),
        h1.with(gpiob.pb15).erase(),
        h2.with(gpioa.pa6).erase(),
        h3.with(gpioa.pa7).erase(),
    );
    set_duty!(motor_pwm.0, 0.0);
    set_duty!(motor_pwm.1, 0.0);
    set_duty!(motor_pwm.2, 0.0);
    set_duty!(motor_pwm.3, 0.0);
    set_duty!(motor_pwm.4, 0.0);
    set_duty!(heater_pwm.0, 0.0);
    set_duty!(heater_pwm.1, 0.0);
    set_duty!(heater_pwm.2, 0.0);
    set_duty!(heater_pwm.3, 0.0);
    motor_pwm.0.enable();
    motor_pwm.1.enable();
    motor_pwm.2.enable();
    motor_pwm.3.enable();
    motor_pwm.4.enable();
    heater_pwm.0.enable();
    heater_pwm.1.enable();
    heater_pwm.2.enable();
    heater_pwm.3.enable();

    let encoders = (
        Qei::new(dp.TIM2, (gpioa.pa15.into_input(), gpiob.pb3.into_input()), &mut rcc),
        Qei::new(dp.TIM3, (gpiob.pb4.into_input(), gpiob.pb5), &mut rcc),
        Qei::new(dp.TIM4, (gpiob.pb6, gpiob.pb7), &mut rcc),
        Qei::new(dp.TIM5, (gpioa.pa0, gpioa.pa1), &mut rcc),
        Qei::new(dp.TIM8, (gpioc.pc6, gpioc.pc7), &mut rcc),
    );
    let raw = raw_counts(&encoders);
    let extenders = raw.map(CountExtender::new);

    let serial =
        match Serial::new(dp.USART2, (gpioa.pa2, gpioa.pa3), Config::default().baudrate(115_200.bps()), &mut rcc) {
            Ok(s) => s,
            Err(_) => panic!("USART2 configuration"),
        };

    let mut iwdg = IndependentWatchdog::new(dp.IWDG);
    iwdg.start(100.millis());

    let plant = Plant { motor_pwm, motor_dir, heater_pwm, encoders, extenders, iwdg };
    (serial, plant, sysclk, reset_fault)
}

fn raw_counts(e: &(Qei<TIM2>, Qei<TIM3>, Qei<TIM4>, Qei<TIM5>, Qei<TIM8>)) -> [u16; N_MOTORS] {
    // The 32-bit TIM2 and TIM5 are read like the 16-bit ones; the extender widens all.
    [e.0.count() as u16, e.1.count(), e.2.count(), e.3.count() as u16, e.4.count()]
}

impl Plant {
    /// Encoder counts (no temperature sensors on this board).
    pub fn read(&mut self) -> Inputs {
        let raw = raw_counts(&self.encoders);
        let mut inputs = Inputs::default();
        for (i, r) in raw.into_iter().enumerate() {
            inputs.encoder_counts[i] = self.extenders[i].update(r);
        }
        inputs
    }

    /// Drives the outputs for the next period and feeds the hardware watchdog.
    pub fn apply(&mut self, outputs: &Outputs, _dt_s: f32, _now: Instant) {
        let m = &outputs.motor_duty;
        for (pin, &d) in self.motor_dir.iter_mut().zip(m) {
            if d < 0.0 { pin.set_high() } else { pin.set_low() }
        }
        set_duty!(self.motor_pwm.0, m[0].abs());
        set_duty!(self.motor_pwm.1, m[1].abs());
        set_duty!(self.motor_pwm.2, m[2].abs());
        set_duty!(self.motor_pwm.3, m[3].abs());
        set_duty!(self.motor_pwm.4, m[4].abs());
        let h = &outputs.heater_duty;
        set_duty!(self.heater_pwm.0, h[0]);
        set_duty!(self.heater_pwm.1, h[1]);
        set_duty!(self.heater_pwm.2, h[2]);
        set_duty!(self.heater_pwm.3, h[3]);
        self.iwdg.feed();
    }
}

/// The board's channel configuration: the standard one (no temperature sensors fitted, so no
/// thermal-runaway checks).
pub fn configure(config: ControllerConfig) -> ControllerConfig {
    config
}

/// A valid host frame arrived (the controller's watchdog does the work on the board).
pub fn note_host_frame(_now: Instant) {}

/// The host ended the session: the controller is already disarmed; keep running.
pub fn on_shutdown() {}

/// Panic: force every PWM and gate pin to a plain output driven low.
pub fn emergency_off() {
    // SAFETY: the panic handler runs with interrupts disabled and never returns, so nothing
    // else uses these registers any more.
    #[allow(unsafe_code)]
    let dp = unsafe { pac::Peripherals::steal() };
    // GPIOA: PA6, PA7 (heaters), PA8..PA11 (motors). GPIOB: PB8 (motor), PB14, PB15 (heaters).
    let pins_a: u32 = (1 << 6) | (1 << 7) | (1 << 8) | (1 << 9) | (1 << 10) | (1 << 11);
    let pins_b: u32 = (1 << 8) | (1 << 14) | (1 << 15);
    force_low(&dp.GPIOA, pins_a);
    // GPIOB has the same register layout; the PAC gives it its own type.
    let gpiob = &dp.GPIOB;
    gpiob.bsrr().write(|w| {
        #[allow(unsafe_code)]
        unsafe {
            w.bits(pins_b << 16)
        }
    });
    gpiob.moder().modify(|r, w| {
        #[allow(unsafe_code)]
        unsafe {
            w.bits(moder_outputs(r.bits(), pins_b))
        }
    });
}

fn force_low(gpio: &pac::GPIOA, pins: u32) {
    gpio.bsrr().write(|w| {
        #[allow(unsafe_code)]
        unsafe {
            w.bits(pins << 16)
        }
    });
    gpio.moder().modify(|r, w| {
        #[allow(unsafe_code)]
        unsafe {
            w.bits(moder_outputs(r.bits(), pins))
        }
    });
}

/// MODER value with every pin in `pins` set to general-purpose output (0b01).
fn moder_outputs(moder: u32, pins: u32) -> u32 {
    let mut v = moder;
    for n in 0..16 {
        if pins & (1 << n) != 0 {
            v = (v & !(0b11 << (2 * n))) | (0b01 << (2 * n));
        }
    }
    v
}
