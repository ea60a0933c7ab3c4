//! Recording the controller's telemetry (`reconf-cli hw record`).
//!
//! Topics: `/hw/motors` (`reconf.Motors`), `/hw/heaters` (`reconf.Heaters`), `/hw/status`
//! (`reconf.ControllerStatus`) and `/log` (`foxglove.Log`: every change of the latched fault,
//! and the host's notes). Log time: the controller's clock (its uptime, ms resolution);
//! publish time: the host's wall clock when the report arrived. Lengths in mm. The controller
//! measures no motor current, so none is recorded.

use std::collections::BTreeMap;
use std::path::Path;

use reconf_protocol::Telemetry;
use serde::Serialize;

use crate::foxglove::{self, Level, Log};
use crate::writer::{ChannelId, Recorder, RecorderOptions, RecordingSummary};
use crate::{Result, schemas};

#[derive(Serialize)]
struct MotorsMsg {
    t_s: f64,
    position_mm: Vec<f64>,
    speed_mm_s: Vec<f64>,
    target_mm: Vec<f64>,
    duty: Vec<f64>,
    state: Vec<String>,
}

#[derive(Serialize)]
struct HeatersMsg {
    t_s: f64,
    state: Vec<String>,
    duty: Vec<f64>,
    phase_energy_j: Vec<f64>,
    phase_on_s: Vec<f64>,
    lease_left_ms: Vec<u32>,
    temperature_c: Vec<Option<f64>>,
}

#[derive(Serialize)]
struct StatusMsg {
    t_s: f64,
    seq: u32,
    uptime_ms: u32,
    armed: bool,
    fault: Option<String>,
    sequencer: String,
    rx_frames: u32,
    rx_bad_frames: u32,
    rx_dropped_bytes: u32,
    loop_overruns: u32,
    homed_mask: u8,
    lost: u64,
}

/// Records telemetry reports as they arrive.
#[derive(Debug)]
pub struct TelemetryRecorder {
    rec: Recorder,
    motors: ChannelId,
    heaters: ChannelId,
    status: ChannelId,
    log: ChannelId,
    last_fault: Option<Option<String>>,
    last_uptime_ns: u64,
}

/// Rounds an `f32` report to the digits it carries.
fn f(v: f32) -> f64 {
    let x = f64::from(v);
    if x == 0.0 { 0.0 } else { (x * 1e6).round() / 1e6 }
}

impl TelemetryRecorder {
    /// A new recording; `metadata` describes the controller and the link.
    pub fn create(
        path: impl AsRef<Path>,
        options: RecorderOptions,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self> {
        let mut rec = Recorder::create(path, options)?;
        let motors = rec.channel("/hw/motors", schemas::MOTORS)?;
        let heaters = rec.channel("/hw/heaters", schemas::HEATERS)?;
        let status = rec.channel("/hw/status", schemas::CONTROLLER_STATUS)?;
        let log = rec.channel("/log", foxglove::LOG)?;
        let mut meta = metadata;
        meta.insert("log_time".into(), "controller clock (uptime), ns".into());
        meta.insert("publish_time".into(), "host wall clock at receipt (Unix epoch), ns".into());
        meta.insert("units".into(), "mm, mm/s, J, s, deg C".into());
        rec.metadata("reconf.hardware", meta)?;
        rec.flush()?;
        Ok(Self { rec, motors, heaters, status, log, last_fault: None, last_uptime_ns: 0 })
    }

    /// One report; `lost` is the link's count of telemetry messages lost so far.
    pub fn record(&mut self, t: &Telemetry, lost: u64) -> Result<()> {
        let ns = u64::from(t.uptime_ms) * 1_000_000;
        self.last_uptime_ns = ns;
        let t_s = f64::from(t.uptime_ms) * 1e-3;
        let m = &t.motors;
        let motors = MotorsMsg {
            t_s,
            position_mm: m.iter().map(|c| f(c.position_m * 1e3)).collect(),
            speed_mm_s: m.iter().map(|c| f(c.speed_m_s * 1e3)).collect(),
            target_mm: m.iter().map(|c| f(c.target_m * 1e3)).collect(),
            duty: m.iter().map(|c| f(c.duty)).collect(),
            state: m.iter().map(|c| format!("{:?}", c.state)).collect(),
        };
        self.rec.write(self.motors, ns, &motors)?;
        let h = &t.heaters;
        let heaters = HeatersMsg {
            t_s,
            state: h.iter().map(|c| format!("{:?}", c.state)).collect(),
            duty: h.iter().map(|c| f(c.duty)).collect(),
            phase_energy_j: h.iter().map(|c| f(c.phase_energy_j)).collect(),
            phase_on_s: h.iter().map(|c| f(c.phase_on_s)).collect(),
            lease_left_ms: h.iter().map(|c| c.lease_left_ms).collect(),
            temperature_c: h.iter().map(|c| c.temperature_c.map(f)).collect(),
        };
        self.rec.write(self.heaters, ns, &heaters)?;
        let fault = t.fault.map(|x| x.to_string());
        let status = StatusMsg {
            t_s,
            seq: t.seq,
            uptime_ms: t.uptime_ms,
            armed: t.armed,
            fault: fault.clone(),
            sequencer: format!("{:?}", t.sequencer),
            rx_frames: t.rx_frames,
            rx_bad_frames: t.rx_bad_frames,
            rx_dropped_bytes: t.rx_dropped_bytes,
            loop_overruns: t.loop_overruns,
            homed_mask: t.homed_mask,
            lost,
        };
        self.rec.write(self.status, ns, &status)?;
        if self.last_fault.as_ref() != Some(&fault) {
            let (level, text) = match &fault {
                Some(x) => (Level::Error, format!("fault latched: {x}")),
                None if self.last_fault.is_some() => (Level::Info, "fault cleared".to_string()),
                None => (Level::Info, "no fault".to_string()),
            };
            self.rec.write(self.log, ns, &Log::new(ns, level, "controller", &text))?;
            self.last_fault = Some(fault);
        }
        Ok(())
    }

    /// A note from the host, stamped with the last report's controller time.
    pub fn note(&mut self, level: Level, message: &str) -> Result<()> {
        let ns = self.last_uptime_ns;
        self.rec.write(self.log, ns, &Log::new(ns, level, "host", message))
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.rec.messages()
    }

    /// Writes the summary and the index and closes the file.
    pub fn finish(self) -> Result<RecordingSummary> {
        self.rec.finish()
    }
}
