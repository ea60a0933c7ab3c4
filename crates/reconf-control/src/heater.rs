//! One resistance-wire heater channel with hard safety limits.
//!
//! An SVJ (thesis section 2.1) softens with about 3 V over its 3.1 ohm wire for 20 s (~58 J)
//! and stays soft with a small hold current (0.1 A). A shape-morphing beam of the bistable
//! module (section 3.2.1) heats with 10 V over 9 ohm for about 200 s. The driver switches the
//! supply with PWM; power is `duty * V_supply² / R`.
//!
//! Safety, enforced here whatever the host sends:
//! * off unless a command is in force: every on-command carries a lease (at most
//!   `max_lease_ms`) and the output turns off before the lease runs out unless it is renewed
//!   by sending the same command again;
//! * a softening phase ends after `max_soften_s` of on-time or `soften_energy_budget_j`,
//!   whichever comes first; a holding phase after `max_hold_s` or `hold_energy_budget_j`;
//! * holding never exceeds `hold_duty_cap`;
//! * after a softening phase (or a holding phase that hit its limit) the channel cools down
//!   for `cooldown_s` before it may start that phase again;
//! * optionally (with a temperature sensor), thermal-runaway protection in the manner of 3D
//!   printer firmware: too hot, no sensor reading, or no temperature rise within a window
//!   while softening is a fault.
//!
//! Limits are checked ahead of each control period: the output is switched on for the next
//! period only if the whole period fits the lease, the on-time and the energy budget.

use reconf_protocol::{HeaterMode, HeaterState, HeaterTelemetry};

use crate::{Instant, s_to_us};

/// Thermal-runaway protection settings (for a channel with a temperature sensor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalConfig {
    /// Hard maximum temperature (°C).
    pub max_temperature_c: f32,
    /// A softening phase must raise the temperature by at least this (°C) ...
    pub min_rise_c: f32,
    /// ... within this long (s) of its start.
    pub rise_window_s: f32,
}

impl ThermalConfig {
    /// An SVJ's PLA: at most 120 °C, and a softening phase must warm the joint by 3 °C within
    /// 5 s.
    pub const SVJ: ThermalConfig = ThermalConfig { max_temperature_c: 120.0, min_rise_c: 3.0, rise_window_s: 5.0 };
    /// The polycarbonate beams: at most 220 °C, 3 °C within 5 s.
    pub const SMB: ThermalConfig = ThermalConfig { max_temperature_c: 220.0, min_rise_c: 3.0, rise_window_s: 5.0 };
}

/// Configuration of one heater channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeaterConfig {
    /// Supply voltage switched by the driver (V).
    pub supply_voltage_v: f32,
    /// Wire resistance (ohm).
    pub resistance_ohm: f32,
    /// Softening voltage (V): softening applies this voltage's power.
    pub soften_voltage_v: f32,
    /// Hold current (A): holding applies `I² R`.
    pub hold_current_a: f32,
    /// Most on-time of one softening phase (s).
    pub max_soften_s: f32,
    /// Most energy of one softening phase (J).
    pub soften_energy_budget_j: f32,
    /// Most on-time of one holding phase (s).
    pub max_hold_s: f32,
    /// Most energy of one holding phase (J).
    pub hold_energy_budget_j: f32,
    /// Largest holding duty (0..1).
    pub hold_duty_cap: f32,
    /// Cool-down after a softening phase before the next (s).
    pub cooldown_s: f32,
    /// Longest lease accepted (ms).
    pub max_lease_ms: u32,
    /// Thermal-runaway protection, for channels with a sensor.
    pub thermal: Option<ThermalConfig>,
    /// Most current the driver and wiring carry (A): the switched current is
    /// `supply / resistance` whatever the duty.
    pub max_current_a: f32,
    /// Most average power the joint or beam may take (W).
    pub max_power_w: f32,
}

impl HeaterConfig {
    /// An SVJ (3.1 ohm, 3 V for 20 s = 58 J, 0.1 A hold) on a 12 V supply, with 50 % margin on
    /// time and 30 % on energy.
    pub const fn svj() -> Self {
        Self {
            supply_voltage_v: 12.0,
            resistance_ohm: 3.1,
            soften_voltage_v: 3.0,
            hold_current_a: 0.1,
            max_soften_s: 30.0,
            soften_energy_budget_j: 75.0,
            max_hold_s: 900.0,
            hold_energy_budget_j: 40.0,
            hold_duty_cap: 0.02,
            cooldown_s: 20.0,
            max_lease_ms: 2000,
            thermal: None,
            max_current_a: 5.0,
            max_power_w: 4.0,
        }
    }

    /// A shape-morphing beam of the bistable module (9 ohm, 10 V for ~200 s) on a 12 V supply.
    pub const fn smb() -> Self {
        Self {
            supply_voltage_v: 12.0,
            resistance_ohm: 9.0,
            soften_voltage_v: 10.0,
            hold_current_a: 0.1,
            max_soften_s: 260.0,
            soften_energy_budget_j: 2900.0,
            max_hold_s: 600.0,
            hold_energy_budget_j: 60.0,
            hold_duty_cap: 0.02,
            cooldown_s: 60.0,
            max_lease_ms: 2000,
            thermal: None,
            max_current_a: 5.0,
            max_power_w: 15.0,
        }
    }

    /// Power at duty 1 (W).
    pub fn full_power_w(&self) -> f32 {
        self.supply_voltage_v * self.supply_voltage_v / self.resistance_ohm
    }

    /// Checks the channel's numbers against its limits: every value finite and positive, the
    /// softening voltage within the supply (duty at most 1), the switched current
    /// `supply / resistance` within `max_current_a`, the softening and holding powers within
    /// `max_power_w` (a hold current above the hold duty cap is allowed: the cap binds). The
    /// controller refuses to arm with a channel that fails.
    pub fn validate(&self) -> Result<(), &'static str> {
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if ![
            self.supply_voltage_v,
            self.resistance_ohm,
            self.soften_voltage_v,
            self.hold_current_a,
            self.max_soften_s,
            self.soften_energy_budget_j,
            self.max_hold_s,
            self.hold_energy_budget_j,
            self.hold_duty_cap,
            self.cooldown_s,
            self.max_current_a,
            self.max_power_w,
        ]
        .into_iter()
        .all(positive)
            || self.max_lease_ms == 0
        {
            return Err("every supply, resistance, power, time and budget must be finite and positive");
        }
        if self.soften_voltage_v > self.supply_voltage_v {
            return Err("softening voltage above the supply voltage");
        }
        if self.hold_duty_cap > 1.0 {
            return Err("hold duty cap above 1");
        }
        if self.supply_voltage_v / self.resistance_ohm > self.max_current_a {
            return Err("supply over resistance exceeds the channel's current limit");
        }
        let soften_power = self.soften_voltage_v * self.soften_voltage_v / self.resistance_ohm;
        let hold_power = self.hold_current_a * self.hold_current_a * self.resistance_ohm;
        if soften_power > self.max_power_w || hold_power > self.max_power_w {
            return Err("softening or holding power exceeds the channel's power limit");
        }
        if let Some(t) = self.thermal
            && !(t.max_temperature_c.is_finite() && t.min_rise_c.is_finite() && t.rise_window_s > 0.0)
        {
            return Err("thermal limits must be finite");
        }
        Ok(())
    }

    /// Duty that applies the softening voltage's power.
    pub fn soften_duty(&self) -> f32 {
        let r = self.soften_voltage_v / self.supply_voltage_v;
        (r * r).min(1.0)
    }

    /// Duty that applies the hold current's power, capped.
    pub fn hold_duty(&self) -> f32 {
        let p = self.hold_current_a * self.hold_current_a * self.resistance_ohm;
        (p / self.full_power_w()).min(self.hold_duty_cap)
    }
}

/// A refused heater command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeaterError {
    /// The lease is zero or longer than the maximum.
    BadLease,
    /// The channel is cooling down.
    CoolingDown {
        /// Remaining cool-down (ms).
        remaining_ms: u32,
    },
}

/// A heater fault (the controller latches it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeaterFault {
    /// Too hot, sensor lost, or no temperature rise while softening.
    ThermalRunaway,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Off,
    Softening,
    Holding,
}

/// State of one heater channel. Off when created.
#[derive(Debug, Clone, Copy)]
pub struct HeaterChannel {
    config: HeaterConfig,
    phase: Phase,
    lease_until: Instant,
    phase_start: Instant,
    // Integer micro-joules and microseconds: exact accumulation over long phases.
    phase_energy_uj: u64,
    phase_on_us: u64,
    duty: f32,
    last_tick: Option<Instant>,
    soften_blocked_until: Instant,
    hold_blocked_until: Instant,
    start_temperature_c: Option<f32>,
    temperature_c: Option<f32>,
    now: Instant,
    /// What the output does since the last tick (a phase ended by a command between two
    /// ticks is still on until the next tick).
    output_phase: Phase,
    /// The duty applied since the last tick, for the energy and on-time accounts.
    output_duty: f32,
    /// Lowest temperature since the output went off: a rise above it while off means the
    /// switch is stuck on.
    off_floor_c: Option<f32>,
}

impl HeaterChannel {
    /// An off channel.
    pub fn new(config: HeaterConfig) -> Self {
        Self {
            config,
            phase: Phase::Off,
            lease_until: Instant(0),
            phase_start: Instant(0),
            phase_energy_uj: 0,
            phase_on_us: 0,
            duty: 0.0,
            last_tick: None,
            soften_blocked_until: Instant(0),
            hold_blocked_until: Instant(0),
            start_temperature_c: None,
            temperature_c: None,
            now: Instant(0),
            output_phase: Phase::Off,
            output_duty: 0.0,
            off_floor_c: None,
        }
    }

    /// Its configuration.
    pub fn config(&self) -> &HeaterConfig {
        &self.config
    }

    /// The duty applied since the last [`HeaterChannel::tick`].
    pub fn duty(&self) -> f32 {
        self.duty
    }

    /// Checks a command without applying it.
    pub fn validate(&self, mode: HeaterMode, lease_ms: u32, now: Instant) -> Result<(), HeaterError> {
        if mode != HeaterMode::Off && (lease_ms == 0 || lease_ms > self.config.max_lease_ms) {
            return Err(HeaterError::BadLease);
        }
        let blocked_until = match (mode, self.phase) {
            (HeaterMode::Off, _) | (HeaterMode::Soften, Phase::Softening) | (HeaterMode::Hold, Phase::Holding) => {
                return Ok(());
            }
            (HeaterMode::Soften, _) => self.soften_blocked_until,
            (HeaterMode::Hold, _) => self.hold_blocked_until,
        };
        if now < blocked_until {
            let remaining_ms = u32::try_from(blocked_until.us_since(now).div_ceil(1000)).unwrap_or(u32::MAX);
            return Err(HeaterError::CoolingDown { remaining_ms });
        }
        Ok(())
    }

    /// Applies an absolute setting valid for `lease_ms`. Repeating the current mode renews the
    /// lease without starting a new phase. The output changes at the next tick.
    pub fn command(&mut self, mode: HeaterMode, lease_ms: u32, now: Instant) -> Result<(), HeaterError> {
        self.validate(mode, lease_ms, now)?;
        let lease_until = now.plus_us(u64::from(lease_ms) * 1000);
        match (mode, self.phase) {
            (HeaterMode::Off, _) => self.end_phase(now, false),
            (HeaterMode::Soften, Phase::Softening) | (HeaterMode::Hold, Phase::Holding) => {
                self.lease_until = lease_until;
            }
            (HeaterMode::Soften, _) | (HeaterMode::Hold, _) => {
                self.end_phase(now, false);
                let phase = if mode == HeaterMode::Soften { Phase::Softening } else { Phase::Holding };
                self.phase = phase;
                self.lease_until = lease_until;
                // Off and on again between two ticks is no new phase: the output never went
                // off, so the on-time and energy of the running phase carry on.
                if self.output_phase != phase {
                    self.phase_start = now;
                    self.phase_energy_uj = 0;
                    self.phase_on_us = 0;
                    self.start_temperature_c = self.temperature_c;
                }
            }
        }
        Ok(())
    }

    /// Blocks softening and holding for the cool-down time from `now` (after a reset: the
    /// joint may have been softening when the controller restarted).
    pub fn start_cooling(&mut self, now: Instant) {
        self.force_off(now);
        let until = now.plus_us(s_to_us(self.config.cooldown_s));
        self.soften_blocked_until = self.soften_blocked_until.max(until);
        self.hold_blocked_until = self.hold_blocked_until.max(until);
    }

    /// Turns the output off now (fault, all-off, watchdog).
    pub fn force_off(&mut self, now: Instant) {
        self.end_phase(now, false);
    }

    fn end_phase(&mut self, now: Instant, hit_limit: bool) {
        match self.phase {
            Phase::Softening => {
                self.soften_blocked_until = now.plus_us(s_to_us(self.config.cooldown_s));
            }
            Phase::Holding if hit_limit => {
                self.hold_blocked_until = now.plus_us(s_to_us(self.config.cooldown_s));
            }
            _ => {}
        }
        self.phase = Phase::Off;
        self.duty = 0.0;
    }

    /// One control period at `now`, with the next period `period_s` long and the sensor
    /// reading (if any); returns the duty to apply until the next tick.
    pub fn tick(&mut self, now: Instant, period_s: f32, temperature_c: Option<f32>) -> Result<f32, HeaterFault> {
        let dt_us = self.last_tick.map_or(0, |t| now.us_since(t));
        if self.output_duty > 0.0 {
            self.phase_energy_uj += energy_uj(self.output_duty * self.config.full_power_w(), dt_us);
            self.phase_on_us += dt_us;
        }
        self.last_tick = Some(now);
        self.now = now;
        self.temperature_c = temperature_c;
        if let Some(thermal) = self.config.thermal {
            let too_hot = temperature_c.is_some_and(|t| t.is_nan() || t > thermal.max_temperature_c);
            let heating = self.phase != Phase::Off;
            let lost_sensor = heating && temperature_c.is_none();
            // Off since the last tick and warmer than the coolest reading since it went off by
            // more than a softening phase's minimum rise: heat is coming from somewhere (a
            // switch stuck on).
            let off = self.output_duty <= 0.0 && self.phase == Phase::Off;
            self.off_floor_c = match (off, temperature_c, self.off_floor_c) {
                (true, Some(t), Some(floor)) => Some(floor.min(t)),
                (true, Some(t), None) => Some(t),
                _ => None,
            };
            let heating_while_off = match (off, temperature_c, self.off_floor_c) {
                (true, Some(t), Some(floor)) => t - floor > thermal.min_rise_c,
                _ => false,
            };
            let no_rise = self.phase == Phase::Softening
                && now.s_since(self.phase_start) >= thermal.rise_window_s
                && match (self.start_temperature_c, temperature_c) {
                    (Some(t0), Some(t)) => t - t0 < thermal.min_rise_c,
                    _ => true,
                };
            if too_hot || lost_sensor || no_rise || heating_while_off {
                self.end_phase(now, true);
                self.output_phase = Phase::Off;
                self.output_duty = 0.0;
                return Err(HeaterFault::ThermalRunaway);
            }
        }
        let (level, max_on_s, budget_j) = match self.phase {
            Phase::Off => {
                self.duty = 0.0;
                self.output_phase = Phase::Off;
                self.output_duty = 0.0;
                return Ok(0.0);
            }
            Phase::Softening => {
                (self.config.soften_duty(), self.config.max_soften_s, self.config.soften_energy_budget_j)
            }
            Phase::Holding => (self.config.hold_duty(), self.config.max_hold_s, self.config.hold_energy_budget_j),
        };
        let period = if period_s.is_finite() && period_s > 0.0 { period_s } else { 0.0 };
        let period_us = s_to_us(period);
        let next_energy_uj = self.phase_energy_uj + energy_uj(level * self.config.full_power_w(), period_us);
        if now.plus_us(s_to_us(period)) > self.lease_until {
            self.end_phase(now, false);
        } else if self.phase_on_us + period_us > s_to_us(max_on_s) || next_energy_uj > joules_to_uj(budget_j) {
            self.end_phase(now, true);
        } else {
            self.duty = level;
        }
        self.output_phase = if self.duty > 0.0 { self.phase } else { Phase::Off };
        self.output_duty = self.duty;
        Ok(self.duty)
    }

    /// Report for telemetry.
    pub fn telemetry(&self) -> HeaterTelemetry {
        let state = match self.phase {
            Phase::Softening => HeaterState::Softening,
            Phase::Holding => HeaterState::Holding,
            Phase::Off if self.now < self.soften_blocked_until => HeaterState::Cooling,
            Phase::Off => HeaterState::Off,
        };
        let lease_left_ms = if self.phase == Phase::Off {
            0
        } else {
            u32::try_from(self.lease_until.us_since(self.now) / 1000).unwrap_or(u32::MAX)
        };
        HeaterTelemetry {
            state,
            duty: self.duty,
            phase_energy_j: self.phase_energy_uj as f32 * 1e-6,
            phase_on_s: self.phase_on_us as f32 * 1e-6,
            lease_left_ms,
            temperature_c: self.temperature_c,
        }
    }

    /// True while a softening or holding phase is in force.
    pub fn is_on(&self) -> bool {
        self.phase != Phase::Off
    }
}

/// Energy (µJ, rounded up) of `power_w` for `dt_us`.
fn energy_uj(power_w: f32, dt_us: u64) -> u64 {
    let uj = f64::from(power_w) * dt_us as f64;
    if uj.is_finite() && uj > 0.0 { libm::ceil(uj) as u64 } else { 0 }
}

/// A budget in joules as whole micro-joules (rounded down).
fn joules_to_uj(j: f32) -> u64 {
    let uj = f64::from(j) * 1e6;
    if uj.is_finite() && uj > 0.0 { libm::floor(uj) as u64 } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_US: u64 = 10_000;

    fn run(h: &mut HeaterChannel, from: Instant, until: Instant) -> f32 {
        let mut t = from;
        let mut energy = 0.0;
        while t < until {
            let d = h.tick(t, PERIOD_US as f32 * 1e-6, None).expect("no thermal config");
            energy += d * h.config().full_power_w() * PERIOD_US as f32 * 1e-6;
            t = t.plus_us(PERIOD_US);
        }
        energy
    }

    #[test]
    fn svj_soften_delivers_about_58_j_in_20_s() {
        let c = HeaterConfig::svj();
        assert!((c.soften_duty() * c.full_power_w() * 20.0 - 58.06).abs() < 0.1);
        let mut h = HeaterChannel::new(c);
        let mut t = Instant::from_ms(0);
        let mut energy = 0.0;
        // Host renews a 1 s lease every 500 ms for 20 s.
        while t < Instant::from_ms(20_000) {
            h.command(HeaterMode::Soften, 1000, t).expect("allowed");
            energy += run(&mut h, t, t.plus_us(500_000));
            t = t.plus_us(500_000);
        }
        assert!((energy - 58.06).abs() < 0.5, "energy {energy}");
    }

    #[test]
    fn lease_expires_without_renewal() {
        let mut h = HeaterChannel::new(HeaterConfig::svj());
        h.command(HeaterMode::Soften, 300, Instant(0)).expect("allowed");
        run(&mut h, Instant(0), Instant::from_ms(290));
        assert!(h.is_on());
        run(&mut h, Instant::from_ms(290), Instant::from_ms(310));
        assert!(!h.is_on());
        assert_eq!(h.duty(), 0.0);
    }

    #[test]
    fn cooldown_blocks_reheating() {
        let mut h = HeaterChannel::new(HeaterConfig::svj());
        h.command(HeaterMode::Soften, 1000, Instant(0)).expect("allowed");
        run(&mut h, Instant(0), Instant::from_ms(500));
        h.command(HeaterMode::Off, 0, Instant::from_ms(500)).expect("off always allowed");
        let err = h.command(HeaterMode::Soften, 1000, Instant::from_ms(1500));
        assert_eq!(err, Err(HeaterError::CoolingDown { remaining_ms: 19_000 }));
        assert!(h.command(HeaterMode::Soften, 1000, Instant::from_ms(20_500)).is_ok());
    }

    #[test]
    fn bad_leases_are_refused() {
        let mut h = HeaterChannel::new(HeaterConfig::svj());
        assert_eq!(h.command(HeaterMode::Soften, 0, Instant(0)), Err(HeaterError::BadLease));
        assert_eq!(h.command(HeaterMode::Hold, 2001, Instant(0)), Err(HeaterError::BadLease));
    }

    #[test]
    fn thermal_runaway_without_rise() {
        let mut c = HeaterConfig::svj();
        c.thermal = Some(ThermalConfig { max_temperature_c: 120.0, min_rise_c: 5.0, rise_window_s: 5.0 });
        let mut h = HeaterChannel::new(c);
        h.tick(Instant(0), 0.01, Some(25.0)).expect("idle");
        h.command(HeaterMode::Soften, 2000, Instant(0)).expect("allowed");
        let mut t = Instant(0);
        let mut result = Ok(0.0);
        while t < Instant::from_ms(8000) && result.is_ok() {
            if t.as_us().is_multiple_of(1_000_000) {
                h.command(HeaterMode::Soften, 2000, t).expect("renew");
            }
            result = h.tick(t, 0.01, Some(26.0));
            t = t.plus_us(PERIOD_US);
        }
        // Faults at the first tick at or after the 5 s window.
        assert_eq!(t, Instant::from_ms(5010));
        assert_eq!(result, Err(HeaterFault::ThermalRunaway));
        assert!(!h.is_on());
        // Too hot while holding is a fault as well; a lost sensor too.
        let mut h = HeaterChannel::new(c);
        h.command(HeaterMode::Hold, 1000, Instant(0)).expect("allowed");
        assert_eq!(h.tick(Instant(0), 0.01, Some(130.0)), Err(HeaterFault::ThermalRunaway));
        let mut h = HeaterChannel::new(c);
        h.command(HeaterMode::Hold, 1000, Instant(0)).expect("allowed");
        assert_eq!(h.tick(Instant(0), 0.01, None), Err(HeaterFault::ThermalRunaway));
    }
}
