//! A controller wired to the simulated plant, driven by a mock clock.
#![allow(dead_code, reason = "each test file uses a different part")]

use reconf_control::sim::SimPlant;
use reconf_control::{Controller, ControllerConfig, Instant, Outputs};
use reconf_protocol::{Board, Command, CommandError, ReplyData, Request, Telemetry};

pub struct Rig {
    pub ctl: Controller,
    pub plant: SimPlant,
    pub now: Instant,
    pub period_us: u64,
    /// Heartbeat period of the simulated host; `None` = silent host.
    pub heartbeat_ms: Option<u64>,
    pub outputs: Outputs,
    seq: u16,
    last_heartbeat: Instant,
}

impl Rig {
    pub fn new() -> Self {
        Self::with_config(ControllerConfig::standard(Board::Emulated, [0, 1, 0]))
    }

    pub fn with_config(config: ControllerConfig) -> Self {
        let plant = SimPlant::new(&config);
        Self {
            period_us: u64::from(config.control_period_us),
            ctl: Controller::new(config),
            plant,
            now: Instant(0),
            heartbeat_ms: Some(100),
            outputs: Outputs::OFF,
            seq: 0,
            last_heartbeat: Instant(0),
        }
    }

    pub fn send(&mut self, command: Command) -> Result<ReplyData, CommandError> {
        self.seq = self.seq.wrapping_add(1);
        let reply = self.ctl.handle(&Request { seq: self.seq, command }, self.now);
        assert_eq!(reply.ack, self.seq);
        reply.result
    }

    /// Armed, with every motor zeroed where it stands (the start of every session).
    pub fn armed() -> Self {
        let mut rig = Self::new();
        rig.send(Command::Arm).expect("arm");
        for channel in 0..reconf_protocol::N_MOTORS as u8 {
            rig.send(Command::ZeroHere { channel }).expect("zero");
        }
        rig
    }

    /// One control period.
    pub fn tick(&mut self) {
        if let Some(every) = self.heartbeat_ms
            && self.now.us_since(self.last_heartbeat) >= every * 1000
        {
            self.send(Command::Heartbeat).expect("heartbeat always accepted");
            self.last_heartbeat = self.now;
        }
        self.outputs = self.ctl.tick(self.now, &self.plant.inputs());
        self.plant.step(&self.outputs, self.period_us as f32 * 1e-6);
        self.now = self.now.plus_us(self.period_us);
    }

    pub fn run_ms(&mut self, ms: u64) {
        let until = self.now.plus_us(ms * 1000);
        while self.now < until {
            self.tick();
        }
    }

    /// Runs until `done` holds or `max_ms` passed; returns whether `done` held.
    pub fn run_until(&mut self, max_ms: u64, mut done: impl FnMut(&Rig) -> bool) -> bool {
        let until = self.now.plus_us(max_ms * 1000);
        while self.now < until {
            if done(self) {
                return true;
            }
            self.tick();
        }
        done(self)
    }

    pub fn telemetry(&mut self) -> Telemetry {
        self.ctl.telemetry()
    }
}
