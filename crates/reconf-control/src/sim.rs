//! A simulated plant: DC gearmotor with capstan, tendon load and quadrature encoder, and a
//! lumped-capacitance heated joint with a thermistor. Used by the host tests and by the
//! emulator build of the firmware in place of pins.

use crate::encoder::pins_for_count;

/// A DC gearmotor turning a capstan that pulls a tendon against an elastic joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimMotor {
    /// Output-shaft speed at duty 1 without load (rad/s).
    pub free_speed_rad_s: f32,
    /// Mechanical time constant (s).
    pub time_constant_s: f32,
    /// Duty needed to overcome static friction.
    pub friction_duty: f32,
    /// Duty needed per radian of shaft angle to hold the tendon against the joint's spring.
    pub spring_duty_per_rad: f32,
    /// Quadrature counts per output-shaft revolution.
    pub counts_per_rev: f32,
    /// When true the shaft cannot turn (a jammed tendon).
    pub blocked: bool,
    speed_rad_s: f32,
    angle_rad: f32,
}

impl SimMotor {
    /// The micro gearmotor of [`crate::motor::MotorConfig::micro_gearmotor_capstan`] pulling
    /// an origami leg (the load needs 5 % duty per revolution).
    pub fn micro_gearmotor() -> Self {
        Self {
            free_speed_rad_s: 104.7,
            time_constant_s: 0.02,
            friction_duty: 0.03,
            spring_duty_per_rad: 0.05 / (2.0 * core::f32::consts::PI),
            counts_per_rev: 12.0 * 29.86,
            blocked: false,
            speed_rad_s: 0.0,
            angle_rad: 0.0,
        }
    }

    /// Advances by `dt_s` with `duty` applied.
    pub fn step(&mut self, duty: f32, dt_s: f32) {
        if dt_s.is_nan() || dt_s <= 0.0 || self.blocked {
            self.speed_rad_s = 0.0;
            return;
        }
        let duty = if duty.is_finite() { crate::clamp(duty, -1.0, 1.0) } else { 0.0 };
        let net = duty - self.spring_duty_per_rad * self.angle_rad.max(0.0);
        let drive = if net.abs() <= self.friction_duty { 0.0 } else { net - self.friction_duty * net.signum() };
        // Integrate the first-order speed response in small substeps.
        let n = 10;
        let h = dt_s / n as f32;
        for _ in 0..n {
            let target = self.free_speed_rad_s * drive;
            self.speed_rad_s += (target - self.speed_rad_s) * (h / self.time_constant_s).min(1.0);
            self.angle_rad += self.speed_rad_s * h;
        }
    }

    /// Shaft angle (rad).
    pub fn angle_rad(&self) -> f32 {
        self.angle_rad
    }

    /// Encoder count.
    pub fn count(&self) -> i32 {
        libm::floorf(self.angle_rad / (2.0 * core::f32::consts::PI) * self.counts_per_rev) as i32
    }

    /// Encoder pin levels (A, B).
    pub fn pins(&self) -> (bool, bool) {
        pins_for_count(self.count())
    }
}

/// A heated joint: heat capacity, loss to ambient, and a thermistor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimHeater {
    /// Heat capacity (J/K).
    pub capacity_j_per_k: f32,
    /// Loss to ambient (W/K).
    pub loss_w_per_k: f32,
    /// Ambient temperature (°C).
    pub ambient_c: f32,
    /// Power at duty 1 (W).
    pub full_power_w: f32,
    temperature_c: f32,
    energy_j: f32,
}

impl SimHeater {
    /// A joint at ambient temperature heated with `full_power_w` at duty 1.
    pub fn new(capacity_j_per_k: f32, loss_w_per_k: f32, full_power_w: f32) -> Self {
        Self { capacity_j_per_k, loss_w_per_k, ambient_c: 25.0, full_power_w, temperature_c: 25.0, energy_j: 0.0 }
    }

    /// Advances by `dt_s` with `duty` applied.
    pub fn step(&mut self, duty: f32, dt_s: f32) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let duty = if duty.is_finite() { crate::clamp(duty, 0.0, 1.0) } else { 0.0 };
        let power = duty * self.full_power_w;
        self.energy_j += power * dt_s;
        let loss = self.loss_w_per_k * (self.temperature_c - self.ambient_c);
        self.temperature_c += (power - loss) * dt_s / self.capacity_j_per_k;
    }

    /// Temperature (°C).
    pub fn temperature_c(&self) -> f32 {
        self.temperature_c
    }

    /// Energy delivered since creation (J).
    pub fn energy_j(&self) -> f32 {
        self.energy_j
    }
}

/// The whole simulated robot: five motors and four heated joints, wired like the controller's
/// standard layout ([`crate::ControllerConfig::standard`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPlant {
    /// Motors, by channel.
    pub motors: [SimMotor; reconf_protocol::N_MOTORS],
    /// Heated joints, by channel.
    pub heaters: [SimHeater; reconf_protocol::N_HEATERS],
    /// Injected wiring faults (see [`SimPlant::inject`]).
    pub faults: PlantFaults,
}

/// The wiring faults a [`SimPlant`] has been given.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantFaults {
    /// Motor leads swapped.
    pub inverted_motor: [bool; reconf_protocol::N_MOTORS],
    /// Encoder lines swapped: counts mirrored about the count at the injection.
    pub inverted_encoder: [Option<i32>; reconf_protocol::N_MOTORS],
    /// Encoder dead: the count frozen at its value at the injection.
    pub dead_encoder: [Option<i32>; reconf_protocol::N_MOTORS],
    /// Heater switch stuck on: full power whatever the duty.
    pub stuck_heater: [bool; reconf_protocol::N_HEATERS],
}

impl SimPlant {
    /// Motors as [`SimMotor::micro_gearmotor`]; heaters sized for `config`'s heater channels
    /// (SVJs reach PLA's glass transition, about 60 °C, after about 58 J; the SMB reaches
    /// polycarbonate's, about 147 °C, after about 200 s at 10 V).
    pub fn new(config: &crate::ControllerConfig) -> Self {
        Self {
            motors: [SimMotor::micro_gearmotor(); reconf_protocol::N_MOTORS],
            heaters: core::array::from_fn(|i| {
                let h = &config.heaters[i];
                let soften_w = h.soften_duty() * h.full_power_w();
                let soften_j = soften_w * h.max_soften_s / 1.3;
                // Lumped model: loss at the glass transition is half the softening power.
                let t_glass_rise = if soften_j > 500.0 { 122.0 } else { 35.0 };
                let loss = 0.5 * soften_w / t_glass_rise;
                SimHeater::new(0.5 * soften_j / t_glass_rise, loss, h.full_power_w())
            }),
            faults: PlantFaults::default(),
        }
    }

    /// From now on the plant has `fault` (an encoder fault keeps the count continuous at
    /// the moment of injection, as a wire coming loose would).
    pub fn inject(&mut self, fault: reconf_protocol::PlantFault) {
        use reconf_protocol::PlantFault as F;
        let f = &mut self.faults;
        match fault {
            F::InvertedMotor { channel } => {
                if let Some(x) = f.inverted_motor.get_mut(usize::from(channel)) {
                    *x = true;
                }
            }
            F::InvertedEncoder { channel } => {
                let now = self.motors.get(usize::from(channel)).map(SimMotor::count);
                if let (Some(x), Some(c)) = (f.inverted_encoder.get_mut(usize::from(channel)), now) {
                    *x = Some(c);
                }
            }
            F::DeadEncoder { channel } => {
                let now = self.motors.get(usize::from(channel)).map(SimMotor::count);
                if let (Some(x), Some(c)) = (f.dead_encoder.get_mut(usize::from(channel)), now) {
                    *x = Some(c);
                }
            }
            F::StuckHeater { channel } => {
                if let Some(x) = f.stuck_heater.get_mut(usize::from(channel)) {
                    *x = true;
                }
            }
        }
    }

    fn count(&self, i: usize) -> i32 {
        let c = self.motors[i].count();
        if let Some(frozen) = self.faults.dead_encoder[i] {
            frozen
        } else if let Some(base) = self.faults.inverted_encoder[i] {
            base.wrapping_mul(2).wrapping_sub(c)
        } else {
            c
        }
    }

    /// Sensor readings for the controller.
    pub fn inputs(&self) -> crate::Inputs {
        crate::Inputs {
            encoder_counts: core::array::from_fn(|i| self.count(i)),
            temperatures_c: core::array::from_fn(|i| Some(self.heaters[i].temperature_c())),
        }
    }

    /// Applies `outputs` for `dt_s`.
    pub fn step(&mut self, outputs: &crate::Outputs, dt_s: f32) {
        for ((m, &d), &inverted) in self.motors.iter_mut().zip(&outputs.motor_duty).zip(&self.faults.inverted_motor) {
            m.step(if inverted { -d } else { d }, dt_s);
        }
        for ((h, &d), &stuck) in self.heaters.iter_mut().zip(&outputs.heater_duty).zip(&self.faults.stuck_heater) {
            h.step(if stuck { 1.0 } else { d }, dt_s);
        }
    }
}

/// `config` with thermistors on every simulated joint: thermal-runaway protection on
/// ([`crate::heater::ThermalConfig::SVJ`] for the SVJs, [`crate::heater::ThermalConfig::SMB`]
/// for the beams). The simulated plants report temperatures, a bare board does not.
pub fn with_thermistors(mut config: crate::ControllerConfig) -> crate::ControllerConfig {
    use crate::heater::ThermalConfig;
    for (i, h) in config.heaters.iter_mut().enumerate() {
        let smb = i == usize::from(crate::controller::SMB_HEATER);
        h.thermal = Some(if smb { ThermalConfig::SMB } else { ThermalConfig::SVJ });
    }
    config
}
