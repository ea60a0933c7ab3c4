//! The STM32F405RG board (64-pin package).
//!
//! | function | peripheral | AF | pins |
//! |---|---|---|---|
//! | host link, 115200 Bd | USART2 | 7 | PA2 TX, PA3 RX |
//! | motor PWM FL (20 kHz) | TIM1 CH1 | 1 | PA8 |
//! | motor PWM FR, RL (20 kHz) | TIM1 CH2N, CH3N (complementary outputs only) | 1 | PB0, PB1 |
//! | motor PWM RR (20 kHz) | TIM11 CH1 | 3 | PB9 |
//! | motor PWM body (20 kHz) | TIM10 CH1 | 3 | PB8 |
//! | motor direction FL, FR, RL, RR, body | GPIO | - | PC0, PC1, PC2, PC3, PC8 |
//! | encoder FL | TIM2 encoder mode | 1 | PA15, PB3 |
//! | encoder FR | TIM3 | 2 | PB4, PB5 |
//! | encoder RL | TIM4 | 2 | PB6, PB7 |
//! | encoder RR | TIM5 | 2 | PA0, PA1 |
//! | encoder body | TIM8 | 3 | PC6, PC7 |
//! | heater 0, 1 (SVJ, 1 kHz) | TIM12 CH1, CH2 | 9 | PB14, PB15 |
//! | heater 2 (SVJ) | TIM13 CH1 | 9 | PA6 |
//! | heater 3 (SMB) | TIM14 CH1 | 9 | PA7 |
//! | thermistors (optional, see [`THERMISTORS`]) | ADC1 IN4, IN5, IN15, IN14 | analog | PA4, PA5, PC5, PC4 |
//! | crystal ([`HSE_HZ`], 8 MHz unless set at build time) | HSE | - | PH0 OSC_IN, PH1 OSC_OUT |
//!
//! Left free on purpose: PA9, PA10 (USART1) and PA11, PA12 (USB OTG FS), which the ROM
//! bootloader drives when BOOT0 is high, and PA13, PA14 (SWD). No output sits on a pin the
//! bootloader touches (also USART3 on PB10, PB11, PC10, PC11 and CAN2 on PB5, PB13), so a
//! board in the bootloader keeps every motor and heater input floating, i.e. off.
//!
//! The motor drivers take PWM + direction (e.g. a DRV8838 per motor); the heaters are
//! low-side MOSFETs. Gate and enable lines need pull-downs so that everything is off while the
//! pins float during reset. The independent watchdog resets the chip (outputs off) if the
//! control loop stops for 100 ms, after a panic or fault too (the handlers force the outputs low
//! and wait); the controller then starts with [`Fault::Reset`] latched.

use reconf_control::encoder::CountExtender;
use reconf_control::heater::ThermalConfig;
use reconf_control::{ControllerConfig, Inputs, Instant, Outputs};
use reconf_protocol::{Board, Fault, N_HEATERS, N_MOTORS, PlantFault};
use stm32f4xx_hal::gpio::{Alternate, AnyPin, Output, PB0, PB1};
use stm32f4xx_hal::pac::{self, TIM1, TIM2, TIM3, TIM4, TIM5, TIM8, TIM10, TIM11, TIM12, TIM13, TIM14, USART2};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::qei::Qei;
use stm32f4xx_hal::rcc::{Config as RccConfig, Enable, Rcc, Reset};
use stm32f4xx_hal::serial::{Config, Serial};
use stm32f4xx_hal::timer::{ErasedChannel, PwmChannelDisabled};
use stm32f4xx_hal::watchdog::IndependentWatchdog;

use crate::Boot;

/// Reported in the handshake.
pub const BOARD: Board = Board::Stm32f405;

/// The HSE crystal's frequency (Hz): 8 MHz unless `RECONF_HSE_HZ` was set for the build
/// (`build.rs` checks it: 4..26 MHz, and the PLL must reach exactly 168 MHz from it). The
/// crystal is the default clock because the internal RC oscillator is only trimmed to ±1 % at
/// 25 °C and drifts by several percent with temperature, on a board next to heaters; the
/// `hsi` feature builds for a board without one.
#[cfg(not(feature = "hsi"))]
pub const HSE_HZ: u32 = crate::parse_u32(env!("RECONF_HSE_HZ"));

/// SYSCLK from the PLL, whichever oscillator feeds it.
const SYSCLK_HZ: u32 = 168_000_000;

/// How long the crystal may take to start (ms; typically 2 ms) before the board falls back to
/// the internal oscillator rather than hang with its outputs floating.
#[cfg(not(feature = "hsi"))]
const HSE_STARTUP_MS: u32 = 50;

/// Every PWM pin on GPIOA: PA6, PA7 (heaters 2, 3), PA8 (motor FL).
const GATE_PINS_A: u32 = (1 << 6) | (1 << 7) | (1 << 8);
/// Every PWM pin on GPIOB: PB0, PB1 (motors FR, RL), PB8 (body), PB9 (RR), PB14, PB15
/// (heaters 0, 1).
const GATE_PINS_B: u32 = (1 << 0) | (1 << 1) | (1 << 8) | (1 << 9) | (1 << 14) | (1 << 15);

/// An ADC input that no other function on the board uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdcPin {
    /// PA4, ADC1 IN4 (meant for heater 0).
    Pa4,
    /// PA5, ADC1 IN5 (meant for heater 1).
    Pa5,
    /// PC5, ADC1 IN15 (meant for heater 2).
    Pc5,
    /// PC4, ADC1 IN14 (meant for heater 3).
    Pc4,
}

impl AdcPin {
    const fn adc_channel(self) -> u8 {
        match self {
            Self::Pa4 => 4,
            Self::Pa5 => 5,
            Self::Pc5 => 15,
            Self::Pc4 => 14,
        }
    }
}

/// An NTC thermistor on a heated joint, read ratiometrically through a divider: `pullup_ohm`
/// from VDDA (3.3 V) to the pin, the NTC from the pin to ground, 100 nF across the NTC (it
/// charges the ADC's sampling capacitor and filters the heater's switching noise). Pick
/// `pullup_ohm` near the NTC's resistance at the temperature that matters (softening), where
/// the divider is most sensitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thermistor {
    /// The ADC input.
    pub pin: AdcPin,
    /// Fixed resistor from VDDA to the pin (Ω).
    pub pullup_ohm: f32,
    /// The NTC's resistance at 25 °C (Ω).
    pub r25_ohm: f32,
    /// The NTC's Beta (K), e.g. 3950 for the common 100 kΩ printer thermistors.
    pub beta_k: f32,
    /// The controller's thermal-runaway limits for this channel.
    pub thermal: ThermalConfig,
}

/// Runaway limits for an SVJ's PLA (as the emulator uses): at most 120 °C, and a softening
/// phase must warm the joint by 3 °C within 5 s. Check the rise on the bench: a sensor
/// glued to the joint lags the wire.
#[allow(dead_code, reason = "for THERMISTORS entries; none is fitted by default")]
pub const SVJ_THERMAL: ThermalConfig = ThermalConfig::SVJ;
/// Runaway limits for the polycarbonate beams: at most 220 °C, 3 °C within 5 s.
#[allow(dead_code, reason = "for THERMISTORS entries; none is fitted by default")]
pub const SMB_THERMAL: ThermalConfig = ThermalConfig::SMB;

/// Thermistor per heater channel (0..2 SVJs, 3 the beams); `None`: not fitted, and that
/// channel has no thermal-runaway check (its on-time and energy budgets and a thermal fuse in
/// series with the wire protect it, see README.md). None is fitted by default. A fitted one,
/// e.g. a 100 kΩ B3950 NTC on SVJ 0:
///
/// ```text
/// Some(Thermistor { pin: AdcPin::Pa4, pullup_ohm: 22_000.0, r25_ohm: 100_000.0, beta_k: 3950.0, thermal: SVJ_THERMAL }),
/// ```
pub const THERMISTORS: [Option<Thermistor>; N_HEATERS] = [None, None, None, None];

const _: () = assert!(thermistors_valid(&THERMISTORS), "THERMISTORS: a pin used twice or a non-positive value");

const fn thermistors_valid(table: &[Option<Thermistor>; N_HEATERS]) -> bool {
    let mut i = 0;
    while i < N_HEATERS {
        if let Some(t) = &table[i] {
            if !(t.pullup_ohm > 0.0 && t.r25_ohm > 0.0 && t.beta_k > 0.0) {
                return false;
            }
            let mut j = i + 1;
            while j < N_HEATERS {
                if let Some(u) = &table[j]
                    && u.pin.adc_channel() == t.pin.adc_channel()
                {
                    return false;
                }
                j += 1;
            }
        }
        i += 1;
    }
    true
}

/// Reported for a thermistor reading no working sensor gives (open, shorted, ADC stuck, or a
/// temperature outside [`PLAUSIBLE_C`]): far above every runaway limit, so the runaway check
/// trips at once, heating or not, rather than the channel heating on without a sensor.
pub const SENSOR_FAULT_C: f32 = 1000.0;
/// Temperatures a working sensor on a joint can report (°C).
pub const PLAUSIBLE_C: (f32, f32) = (-30.0, 300.0);
/// ADC samples averaged per reading.
const ADC_SAMPLES: u32 = 4;

impl Thermistor {
    /// Temperature (°C) from the mean 12-bit ADC code, by the Beta model
    /// `1/T = 1/T25 + ln(R/R25)/B`; [`SENSOR_FAULT_C`] if the reading is implausible.
    pub fn temperature_c(&self, code: f32) -> f32 {
        // The two rails: an open NTC reads full scale, a shorted one zero.
        if !(1.0..=4094.0).contains(&code) {
            return SENSOR_FAULT_C;
        }
        // Code k covers k..k+1 LSB of 4096; the pin sits at R / (R + R_pullup) of VDDA.
        let x = (code + 0.5) / 4096.0;
        let r_ohm = self.pullup_ohm * x / (1.0 - x);
        let inv_t = 1.0 / 298.15 + ln(r_ohm / self.r25_ohm) / self.beta_k;
        let t_c = 1.0 / inv_t - 273.15;
        if (PLAUSIBLE_C.0..=PLAUSIBLE_C.1).contains(&t_c) { t_c } else { SENSOR_FAULT_C }
    }
}

/// Natural logarithm (`core` has none without `std`, and a dependency for one function is not
/// worth it): `x = m * 2^e` with `m` in `[√½, √2)`, `ln m = 2 atanh(s)`, `s = (m-1)/(m+1)`,
/// `|s| < 0.172`, summed to `s^9` (truncation error below 1e-9). NaN for `x <= 0`, subnormal,
/// infinite or NaN.
fn ln(x: f32) -> f32 {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32;
    if x.is_nan() || x <= 0.0 || exponent == 0 || exponent == 0xff {
        return f32::NAN;
    }
    let mut e = exponent - 127;
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    if m > core::f32::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = s * (2.0 + s2 * (2.0 / 3.0 + s2 * (2.0 / 5.0 + s2 * (2.0 / 7.0 + s2 * (2.0 / 9.0)))));
    e as f32 * core::f32::consts::LN_2 + series
}

/// ADC1 for the thermistors: single software-started conversions, 12 bit, 144 cycles of
/// sampling at 21 MHz (the 100 nF at each pin makes the source impedance irrelevant).
struct Adc {
    adc: pac::ADC1,
}

impl Adc {
    fn new(adc: pac::ADC1, common: &pac::ADC_COMMON, rcc: &mut pac::RCC) -> Self {
        pac::ADC1::enable(rcc);
        pac::ADC1::reset(rcc);
        // APB2 84 MHz / 4 = 21 MHz (at most 36 MHz).
        common.ccr().modify(|_, w| w.adcpre().div4());
        adc.cr1().write(|w| w.res().twelve_bit());
        adc.cr2().write(|w| w.adon().set_bit());
        for t in THERMISTORS.iter().flatten() {
            let ch = t.pin.adc_channel();
            if ch < 10 {
                adc.smpr2().modify(|_, w| w.smp(ch).cycles144());
            } else {
                adc.smpr1().modify(|_, w| w.smp(ch - 10).cycles144());
            }
        }
        // t_STAB after ADON: 3 µs.
        cortex_m::asm::delay(SYSCLK_HZ / 1_000_000 * 3);
        Self { adc }
    }

    /// Mean code of [`ADC_SAMPLES`] conversions of `channel` (7.4 µs each); `None` if one
    /// does not finish within 10 000 polls, far longer than a conversion takes.
    fn mean_code(&mut self, channel: u8) -> Option<f32> {
        let adc = &self.adc;
        adc.sqr1().write(|w| w.l().set(0));
        // SAFETY: `channel` comes from `AdcPin::adc_channel`, 4..15, a valid SQ1 value.
        #[allow(unsafe_code)]
        adc.sqr3().write(|w| unsafe { w.sq1().bits(channel) });
        let mut sum = 0u32;
        for _ in 0..ADC_SAMPLES {
            adc.cr2().modify(|_, w| w.swstart().set_bit());
            let mut polls = 0u32;
            while adc.sr().read().eoc().bit_is_clear() {
                polls += 1;
                if polls > 10_000 {
                    return None;
                }
            }
            // Reading DR clears EOC.
            sum += u32::from(adc.dr().read().data().bits());
        }
        Some(sum as f32 / ADC_SAMPLES as f32)
    }
}

/// A TIM1 channel driven on its complementary pin only (CH2N on PB0, CH3N on PB1): the main
/// pins PA9 and PA10 belong to USART1, which the ROM bootloader drives, and the 64-pin package
/// has no other TIM1 CH2/CH3 pins. With only CCxNE set (MOE = 1, set by the HAL's automatic
/// output enable), OCxN = OCxREF xor CCxNP: with CCxNP = 0 the same PWM mode 1 waveform as a
/// main output, active high, no dead time (DTG = 0). The HAL has no complementary-only
/// channel, hence the registers.
struct Tim1Complementary<PIN> {
    /// CCR index: 1 for CH2, 2 for CH3.
    index: usize,
    _pin: PIN,
}

impl<PIN> Tim1Complementary<PIN> {
    /// Takes the HAL's unused channel `C` (so nothing else configures it) and its CHxN pin,
    /// already in AF1; the output starts at duty 0.
    fn new<const C: u8>(_channel: PwmChannelDisabled<TIM1, C>, pin: PIN) -> Self {
        const { assert!(C == 1 || C == 2, "TIM1 CH2N and CH3N only") };
        let tim = tim1();
        tim.ccr(usize::from(C)).write(|w| w.ccr().set(0));
        if C == 1 {
            tim.ccmr1_output().modify(|_, w| {
                w.oc2pe().set_bit();
                w.oc2m().pwm_mode1()
            });
            tim.ccer().modify(|_, w| {
                w.cc2e().clear_bit();
                w.cc2np().clear_bit();
                w.cc2ne().set_bit()
            });
        } else {
            tim.ccmr2_output().modify(|_, w| {
                w.oc3pe().set_bit();
                w.oc3m().pwm_mode1()
            });
            tim.ccer().modify(|_, w| {
                w.cc3e().clear_bit();
                w.cc3np().clear_bit();
                w.cc3ne().set_bit()
            });
        }
        Self { index: usize::from(C), _pin: pin }
    }

    /// Like the HAL's: ARR + 1, 0 meaning 65536.
    fn get_max_duty(&self) -> u16 {
        (tim1().arr().read().arr().bits()).wrapping_add(1)
    }

    fn set_duty(&mut self, duty: u16) {
        tim1().ccr(self.index).write(|w| w.ccr().set(duty));
    }
}

fn tim1() -> &'static pac::tim1::RegisterBlock {
    // SAFETY: TIM1 runs PWM for the HAL's channel 1 and for `Tim1Complementary`; each touches
    // only its own channel's mode, enable and compare bits, and ARR is only read.
    #[allow(unsafe_code)]
    unsafe {
        &*TIM1::ptr()
    }
}

/// Motor PWM FL, FR, RL, RR, body.
type MotorPwm = (
    ErasedChannel<TIM1>,
    Tim1Complementary<PB0<Alternate<1>>>,
    Tim1Complementary<PB1<Alternate<1>>>,
    ErasedChannel<TIM11>,
    ErasedChannel<TIM10>,
);

/// Encoders FL, FR, RL, RR, body.
type Encoders = (Qei<TIM2>, Qei<TIM3>, Qei<TIM4>, Qei<TIM5>, Qei<TIM8>);

/// Motor and heater outputs, encoders, thermistors and the hardware watchdog.
pub struct Plant {
    motor_pwm: MotorPwm,
    motor_dir: [AnyPin<Output>; N_MOTORS],
    heater_pwm: (ErasedChannel<TIM12>, ErasedChannel<TIM12>, ErasedChannel<TIM13>, ErasedChannel<TIM14>),
    encoders: Encoders,
    extenders: [CountExtender; N_MOTORS],
    adc: Option<Adc>,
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

/// Encoder input filter: an edge counts once the input has been stable for 6 samples at
/// f_DTS / 32, with f_DTS = 84 MHz on every encoder timer: 6 * 32 / 84 MHz = 2.3 µs. That
/// rejects spikes coupled from the 20 kHz motor PWM and the heater switching into the encoder
/// leads, which would otherwise count (and can look like a runaway or a stall), while the
/// fastest real signal (12 CPR at about 30 000 rpm on the motor shaft: 6000 counts/s, an edge
/// every 170 µs) passes with a 2.3 µs delay. f_DTS is the timer clock divided by CKD: TIM2..5
/// run at 84 MHz (APB1 x 2), TIM8 at 168 MHz (APB2 x 2), so TIM8 gets CKD = 2.
const ENCODER_FDTS_HZ: u32 = 84_000_000;

macro_rules! filter_encoder {
    ($TIM:ty, $timer_clock_hz:expr) => {{
        // SAFETY: still in `init`, nothing else runs; the `Qei` owns the timer and only the
        // input filter and clock-division fields change, which it never writes again.
        #[allow(unsafe_code)]
        let tim = unsafe { &*<$TIM>::ptr() };
        let ratio = $timer_clock_hz / ENCODER_FDTS_HZ;
        tim.cr1().modify(|_, w| match ratio {
            0 | 1 => w.ckd().div1(),
            2 | 3 => w.ckd().div2(),
            _ => w.ckd().div4(),
        });
        tim.ccmr1_input().modify(|_, w| {
            w.ic1f().fdts_div32_n6();
            w.ic2f().fdts_div32_n6()
        });
    }};
}

/// Starts the crystal and waits at most [`HSE_STARTUP_MS`] for it (at the reset clock, HSI
/// 16 MHz); turns it off again and returns false if it is not ready by then.
#[cfg(not(feature = "hsi"))]
fn hse_starts(rcc: &pac::RCC) -> bool {
    rcc.cr().modify(|_, w| w.hseon().set_bit());
    for _ in 0..HSE_STARTUP_MS {
        if rcc.cr().read().hserdy().bit_is_set() {
            return true;
        }
        cortex_m::asm::delay(16_000);
    }
    rcc.cr().modify(|_, w| w.hseon().clear_bit());
    false
}

/// PLL at 168 MHz from the crystal, or from HSI with the `hsi` feature or when the crystal
/// does not start. With the crystal, the clock security system is on: if the crystal stops,
/// the hardware switches to HSI and raises the NMI, whose handler turns every output off and
/// waits for the watchdog; after that reset the board starts on whichever oscillator runs.
fn clocks(rcc: Rcc) -> Rcc {
    #[cfg(not(feature = "hsi"))]
    {
        if hse_starts(&rcc) {
            let rcc = rcc.freeze(RccConfig::hse(HSE_HZ.Hz()).sysclk(SYSCLK_HZ.Hz()));
            rcc.cr().modify(|_, w| w.csson().set_bit());
            return rcc;
        }
        // No crystal: run on HSI as a board without one does (the protocol has no way to
        // report it yet).
    }
    rcc.freeze(RccConfig::hsi().sysclk(SYSCLK_HZ.Hz()))
}

/// Outputs low, clocks (PLL at 168 MHz), PWM, encoders, thermistors, USART2 and the watchdog.
/// Returns the SysTick clock, [`Fault::Reset`] to latch after a watchdog or software reset (a
/// hang, a panic or a fault), and whether the heaters must start in cool-down (any reset but
/// a power-on: the joint may have been softening).
pub fn init(dp: pac::Peripherals) -> (Serial<USART2>, Plant, Boot) {
    let csr = dp.RCC.csr().read();
    let abnormal_reset = csr.wdgrstf().bit_is_set() || csr.wwdgrstf().bit_is_set() || csr.sftrstf().bit_is_set();
    let power_on = csr.porrstf().bit_is_set();
    dp.RCC.csr().modify(|_, w| w.rmvf().set_bit());
    let reset_fault = abnormal_reset.then_some(Fault::Reset);

    let mut rcc = dp.RCC.constrain();
    let gpioa = dp.GPIOA.split(&mut rcc);
    let gpiob = dp.GPIOB.split(&mut rcc);
    let gpioc = dp.GPIOC.split(&mut rcc);
    // Every gate driven low before the clocks start (the crystal may take a while); the
    // timers take the pins over below.
    let pa6 = gpioa.pa6.into_push_pull_output();
    let pa7 = gpioa.pa7.into_push_pull_output();
    let pa8 = gpioa.pa8.into_push_pull_output();
    let pb0 = gpiob.pb0.into_push_pull_output();
    let pb1 = gpiob.pb1.into_push_pull_output();
    let pb8 = gpiob.pb8.into_push_pull_output();
    let pb9 = gpiob.pb9.into_push_pull_output();
    let pb14 = gpiob.pb14.into_push_pull_output();
    let pb15 = gpiob.pb15.into_push_pull_output();
    let motor_dir = [
        gpioc.pc0.into_push_pull_output().erase(),
        gpioc.pc1.into_push_pull_output().erase(),
        gpioc.pc2.into_push_pull_output().erase(),
        gpioc.pc3.into_push_pull_output().erase(),
        gpioc.pc8.into_push_pull_output().erase(),
    ];

    let mut rcc = clocks(rcc);
    let sysclk = rcc.clocks.sysclk().raw();
    let apb1_timer_hz = rcc.clocks.timclk1().raw();
    let apb2_timer_hz = rcc.clocks.timclk2().raw();

    let (_, (m0, m1, m2, ..)) = dp.TIM1.pwm_hz(20.kHz(), &mut rcc);
    let (_, (m3, ..)) = dp.TIM11.pwm_hz(20.kHz(), &mut rcc);
    let (_, (m4, ..)) = dp.TIM10.pwm_hz(20.kHz(), &mut rcc);
    let (_, (h0, h1, ..)) = dp.TIM12.pwm_hz(1.kHz(), &mut rcc);
    let (_, (h2, ..)) = dp.TIM13.pwm_hz(1.kHz(), &mut rcc);
    let (_, (h3, ..)) = dp.TIM14.pwm_hz(1.kHz(), &mut rcc);
    let mut motor_pwm = (
        m0.with(pa8).erase(),
        Tim1Complementary::new(m1, pb0.into_alternate::<1>()),
        Tim1Complementary::new(m2, pb1.into_alternate::<1>()),
        m3.with(pb9).erase(),
        m4.with(pb8).erase(),
    );
    let mut heater_pwm = (h0.with(pb14).erase(), h1.with(pb15).erase(), h2.with(pa6).erase(), h3.with(pa7).erase());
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
    motor_pwm.3.enable();
    motor_pwm.4.enable();
    heater_pwm.0.enable();
    heater_pwm.1.enable();
    heater_pwm.2.enable();
    heater_pwm.3.enable();

    // Pull-ups on every encoder line: open-collector (Hall) encoders need them, and an
    // unplugged encoder then reads a steady level instead of a floating, noise-counting one.
    let encoders = (
        Qei::new(dp.TIM2, (gpioa.pa15.into_pull_up_input(), gpiob.pb3.into_pull_up_input()), &mut rcc),
        Qei::new(dp.TIM3, (gpiob.pb4.into_pull_up_input(), gpiob.pb5.into_pull_up_input()), &mut rcc),
        Qei::new(dp.TIM4, (gpiob.pb6.into_pull_up_input(), gpiob.pb7.into_pull_up_input()), &mut rcc),
        Qei::new(dp.TIM5, (gpioa.pa0.into_pull_up_input(), gpioa.pa1.into_pull_up_input()), &mut rcc),
        Qei::new(dp.TIM8, (gpioc.pc6.into_pull_up_input(), gpioc.pc7.into_pull_up_input()), &mut rcc),
    );
    filter_encoder!(TIM2, apb1_timer_hz);
    filter_encoder!(TIM3, apb1_timer_hz);
    filter_encoder!(TIM4, apb1_timer_hz);
    filter_encoder!(TIM5, apb1_timer_hz);
    filter_encoder!(TIM8, apb2_timer_hz);
    let raw = raw_counts(&encoders);
    let extenders = raw.map(CountExtender::new);

    let fitted = |pin: AdcPin| THERMISTORS.iter().flatten().any(|t| t.pin == pin);
    if fitted(AdcPin::Pa4) {
        let _ = gpioa.pa4.into_analog();
    }
    if fitted(AdcPin::Pa5) {
        let _ = gpioa.pa5.into_analog();
    }
    if fitted(AdcPin::Pc5) {
        let _ = gpioc.pc5.into_analog();
    }
    if fitted(AdcPin::Pc4) {
        let _ = gpioc.pc4.into_analog();
    }
    let adc = THERMISTORS.iter().any(Option::is_some).then(|| Adc::new(dp.ADC1, &dp.ADC_COMMON, &mut rcc));

    let serial =
        match Serial::new(dp.USART2, (gpioa.pa2, gpioa.pa3), Config::default().baudrate(115_200.bps()), &mut rcc) {
            Ok(s) => s,
            Err(_) => panic!("USART2 configuration"),
        };

    let mut iwdg = IndependentWatchdog::new(dp.IWDG);
    iwdg.start(100.millis());

    let plant = Plant { motor_pwm, motor_dir, heater_pwm, encoders, extenders, adc, iwdg };
    (serial, plant, Boot { systick_hz: sysclk, reset_fault, cool_heaters: !power_on })
}

fn raw_counts(e: &Encoders) -> [u16; N_MOTORS] {
    // The 32-bit TIM2 and TIM5 are read like the 16-bit ones; the extender widens all.
    [e.0.count() as u16, e.1.count(), e.2.count(), e.3.count() as u16, e.4.count()]
}

impl Plant {
    /// Encoder counts, and the temperatures of the channels with a thermistor.
    pub fn read(&mut self) -> Inputs {
        let raw = raw_counts(&self.encoders);
        let mut inputs = Inputs::default();
        for (i, r) in raw.into_iter().enumerate() {
            inputs.encoder_counts[i] = self.extenders[i].update(r);
        }
        if let Some(adc) = &mut self.adc {
            for (i, t) in THERMISTORS.iter().enumerate() {
                if let Some(t) = t {
                    let c = adc.mean_code(t.pin.adc_channel()).map_or(SENSOR_FAULT_C, |code| t.temperature_c(code));
                    inputs.temperatures_c[i] = Some(c);
                }
            }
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

    /// Fault injection needs a simulated plant: a real board has nothing to inject into (the
    /// controller refuses the command on this board anyway).
    pub fn inject(&mut self, _fault: PlantFault) {}
}

/// The board's channel configuration: the standard one, with thermal-runaway protection on the
/// heater channels that have a thermistor in [`THERMISTORS`].
pub fn configure(mut config: ControllerConfig) -> ControllerConfig {
    for (h, t) in config.heaters.iter_mut().zip(THERMISTORS) {
        if let Some(t) = t {
            h.thermal = Some(t.thermal);
        }
    }
    config
}

/// A valid host frame arrived (the controller's watchdog does the work on the board).
pub fn note_host_frame(_now: Instant) {}

/// The host ended the session: the controller is already disarmed; keep running.
pub fn on_shutdown() {}

/// Drives `pins` of a GPIO port low, then makes them general-purpose outputs (ODR first, so no
/// pin glitches high). GPIOA and GPIOB have the same layout but their own PAC types.
macro_rules! force_low {
    ($gpio:expr, $pins:expr) => {{
        let gpio = &$gpio;
        let pins: u32 = $pins;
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
    }};
}

/// Panic or fault: force every PWM pin (motors and heaters) to a plain output driven low.
/// Works at any point, also before `init` has clocked the GPIO ports.
pub fn emergency_off() {
    // SAFETY: the panic and fault handlers run with interrupts disabled and never return, so
    // nothing else uses these registers any more.
    #[allow(unsafe_code)]
    let dp = unsafe { pac::Peripherals::steal() };
    dp.RCC.ahb1enr().modify(|_, w| {
        w.gpioaen().set_bit();
        w.gpioben().set_bit()
    });
    cortex_m::asm::dsb();
    force_low!(dp.GPIOA, GATE_PINS_A);
    force_low!(dp.GPIOB, GATE_PINS_B);
}

/// After [`emergency_off`]: wait for the independent watchdog to reset the chip. It is started
/// here too (a no-op if it runs), in case the fault came before `init` started it; then it
/// fires after about 0.5 s (its reset prescaler and reload).
pub fn halt() -> ! {
    // SAFETY: the start key can only start the watchdog, never stop or slow it.
    #[allow(unsafe_code)]
    let iwdg = unsafe { &*pac::IWDG::ptr() };
    iwdg.kr().write(|w| w.key().start());
    loop {
        cortex_m::asm::wfi();
    }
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
