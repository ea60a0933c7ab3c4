//! `reconf-cli hw`: talk to the robot's controller over a serial port (or to the built-in
//! simulated controller with `--simulate`).
//!
//! Every subcommand opens the link (handshake), does its job while keeping the controller's
//! 500 ms watchdog fed, and closes it with every output off. Millimetres and seconds at this
//! interface; the link speaks SI.

use reconf_units::{deg_to_rad, m_to_mm, mm_to_m};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use reconf_hw::protocol::{
    DeviceInfo, Gait, HeaterMode, N_HEATERS, N_MOTORS, PlantFault, SequencerState, Status, Telemetry, TuneParams,
};
use reconf_hw::{HwError, Link, LinkConfig, SimulatedController};
use serde_json::{Value, json};

use crate::errors::{self, lib_error};
use crate::output::{self, Format};

/// Heater channel of the bistable module's shape-morphing beams (the controller's layout).
const SMB_HEATER: u8 = 3;

/// Arguments of `reconf-cli hw`.
#[derive(Debug, Args)]
pub struct HwArgs {
    /// Serial port of the controller (e.g. /dev/ttyACM0, or the pseudo-terminal QEMU reports).
    #[arg(long, value_name = "PATH", required_unless_present = "simulate", conflicts_with = "simulate")]
    port: Option<String>,
    /// Use the built-in simulated controller (the firmware's control logic on a simulated robot).
    #[arg(long)]
    simulate: bool,
    /// Baud rate (ignored by pseudo-terminals).
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Output format on stdout.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// Talk to a controller that reports the emulator build (QEMU) on `--port`; refused
    /// otherwise, so that a board flashed with the emulator image is never driven.
    #[arg(long)]
    allow_emulated: bool,
    /// Before the command, take every motor's present position as tendon displacement 0
    /// (tendons slack at their rest length). The controller refuses absolute moves of a
    /// motor whose zero it does not know since its last reset.
    #[arg(long)]
    zero_here: bool,
    /// With `--simulate`: give the simulated robot a wiring fault, then run the command:
    /// `inverted-motor[:M]`, `inverted-encoder[:M]`, `dead-encoder[:M]` (motor M), `stuck-heater[:H]`
    /// (heater H), or lost-host (this host stops its heartbeats). Without a channel: the one
    /// the command drives (`pull --motor`, `heat --heater`), else 0. The fault must trip, turn
    /// every output off and end the command with the fault's name (exit 1).
    #[arg(long, value_name = "FAULT")]
    inject: Option<String>,
    #[command(subcommand)]
    command: HwCommand,
}

/// A parsed `--inject`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Injection {
    Plant(PlantFault),
    LostHost,
}

/// Parses `--inject`; without `:N` the fault goes on the channel the command drives
/// (`pull --motor`, `heat --heater`; 0 otherwise).
fn parse_injection(text: &str, command: &HwCommand) -> Result<Injection> {
    if text == "lost-host" {
        return Ok(Injection::LostHost);
    }
    let bad = || {
        errors::invalid(format!(
            "--inject {text}: give inverted-motor[:M], inverted-encoder[:M], dead-encoder[:M] (M 0..{}), stuck-heater[:H] (H 0..{}) or lost-host",
            N_MOTORS - 1,
            N_HEATERS - 1
        ))
    };
    let (kind, channel) = match text.split_once(':') {
        Some((kind, c)) => (kind, c.parse::<u8>().map_err(|_| bad())?),
        None => {
            let default = match command {
                HwCommand::Pull(p) if text != "stuck-heater" => p.motor,
                HwCommand::Heat(h) if text == "stuck-heater" => h.heater,
                _ => 0,
            };
            (text, default)
        }
    };
    let motor = usize::from(channel) < N_MOTORS;
    let fault = match kind {
        "inverted-motor" if motor => PlantFault::InvertedMotor { channel },
        "inverted-encoder" if motor => PlantFault::InvertedEncoder { channel },
        "dead-encoder" if motor => PlantFault::DeadEncoder { channel },
        "stuck-heater" if usize::from(channel) < N_HEATERS => PlantFault::StuckHeater { channel },
        _ => return Err(bad()),
    };
    Ok(Injection::Plant(fault))
}

#[derive(Debug, Subcommand)]
enum HwCommand {
    /// Handshake and report the controller (firmware version, channels, watchdog).
    Ping,
    /// Controller state, including any latched fault.
    Status,
    /// Clear a latched fault and enable the outputs.
    Arm,
    /// Take a motor's (or every motor's) present position as tendon displacement 0.
    Zero(ZeroArgs),
    /// Pull (or release) a tendon to an absolute displacement at a speed.
    Pull(PullArgs),
    /// Soften, hold or turn off a heated joint.
    Heat(HeatArgs),
    /// Run a locomotion gait (thesis section 2.4.3).
    Gait(GaitArgs),
    /// Run the bistable tuning procedure (section 3.2.1) from `reconf-cli inverse-el --format json`.
    TuneBistable(TuneArgs),
    /// Record telemetry to an MCAP file (motors, heaters, status, faults; controller clock).
    Record(RecordArgs),
}

#[derive(Debug, Args)]
struct ZeroArgs {
    /// Motor channel; all five when absent.
    #[arg(long)]
    motor: Option<u8>,
}

#[derive(Debug, Args)]
struct PullArgs {
    /// Motor channel (0 FL, 1 FR, 2 RL, 3 RR, 4 body; or 0 M1, 1 M2, 2 M3).
    #[arg(long, default_value_t = 0)]
    motor: u8,
    /// Target tendon displacement (mm), 0 = released.
    #[arg(allow_hyphen_values = true, long, value_name = "MM")]
    to_mm: f64,
    /// Tendon speed (mm/s); the thesis walks at 18.6 and crawls at 42.3.
    #[arg(allow_hyphen_values = true, long, value_name = "MM_PER_S", default_value_t = 18.6)]
    speed_mm_s: f64,
    /// Keep holding the target this long (s) before the link closes and the motor stops.
    #[arg(allow_hyphen_values = true, long, value_name = "S", default_value_t = 0.0)]
    hold_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum HeatMode {
    /// Full softening power (an SVJ: 3 V for about 20 s, ~58 J).
    Soften,
    /// The small hold current that keeps a softened joint soft.
    Hold,
    /// Off.
    Off,
}

#[derive(Debug, Args)]
struct HeatArgs {
    /// What to do.
    #[arg(value_enum)]
    mode: HeatMode,
    /// Heater channel (0..2 SVJs, 3 the bistable module's beams).
    #[arg(long, default_value_t = 0)]
    heater: u8,
    /// How long (s); softening defaults to the thesis's 20 s, holding needs a value.
    #[arg(allow_hyphen_values = true, long, value_name = "S")]
    seconds: Option<f64>,
}

/// Which gait (section 2.4.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GaitArg {
    /// FR + RL and FL + RR swing in turn; module 1 collapsed, module 2's forward SVJ soft.
    Walk,
    /// All legs bend and release module 2; module 1 bent by 90 deg (robot lying flat).
    Crawl,
    /// Between two walls 450 mm apart: body and rear legs, then front legs and body release.
    Inch,
}

impl GaitArg {
    /// The protocol's gait.
    pub fn gait(self) -> Gait {
        match self {
            GaitArg::Walk => Gait::Walk,
            GaitArg::Crawl => Gait::Crawl,
            GaitArg::Inch => Gait::Inch,
        }
    }
}

/// Which legs a gait actuates; the others hold where they are. Section 2.4.3 turns the
/// robot by actuating one side only (left to turn left, it says; the simulated robot turns
/// away from the actuated side, see docs/robot-simulation.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ValueEnum)]
pub(crate) enum LegSet {
    /// All four legs.
    #[default]
    All,
    /// Front-left and rear-left.
    Left,
    /// Front-right and rear-right.
    Right,
}

impl LegSet {
    /// The protocol's leg mask.
    pub(crate) fn mask(self) -> u8 {
        match self {
            Self::All => reconf_protocol::legs::ALL,
            Self::Left => reconf_protocol::legs::LEFT,
            Self::Right => reconf_protocol::legs::RIGHT,
        }
    }
}

#[derive(Debug, Args)]
struct GaitArgs {
    /// Which gait.
    #[arg(value_enum)]
    gait: GaitArg,
    /// Number of cycles.
    #[arg(long, default_value_t = 3)]
    cycles: u16,
    /// Tendon displacement of an actuated leg (mm); defaults as `simulate-robot`'s (walk 5,
    /// crawl 3, inch 25).
    #[arg(allow_hyphen_values = true, long, value_name = "MM")]
    displacement_mm: Option<f64>,
    /// Tendon displacement of the body motor where the gait pulls it (mm; inching contracts
    /// the central body, default 50); walking and crawling keep the body still.
    #[arg(allow_hyphen_values = true, long, value_name = "MM")]
    body_displacement_mm: Option<f64>,
    /// Motor speed (mm/s); defaults to the thesis's 18.6 (walk), 42.3 (crawl) and 25 (inch,
    /// from the thesis's phase times).
    #[arg(allow_hyphen_values = true, long, value_name = "MM_PER_S")]
    speed_mm_s: Option<f64>,
    /// Legs the gait actuates (the others hold): one side only turns the robot.
    #[arg(long, value_enum, default_value_t = LegSet::All)]
    legs: LegSet,
}

#[derive(Debug, Args)]
struct TuneArgs {
    /// JSON printed by `reconf-cli inverse-el --format json` ("-" for stdin).
    #[arg(long, value_name = "FILE")]
    input: PathBuf,
    /// Which of its solutions to apply.
    #[arg(long, default_value_t = 0)]
    solution: usize,
    /// Heater channel of the beams' resistance wire.
    #[arg(long, default_value_t = SMB_HEATER)]
    heater: u8,
    /// Heating time at 10 V (s).
    #[arg(allow_hyphen_values = true, long, value_name = "S", default_value_t = 200.0)]
    heat_s: f64,
    /// Holding time while the beams cool (s).
    #[arg(allow_hyphen_values = true, long, value_name = "S", default_value_t = 320.0)]
    hold_s: f64,
}

#[derive(Debug, Args)]
struct RecordArgs {
    /// Output file: MCAP with `/hw/motors`, `/hw/heaters`, `/hw/status` and `/log` (fault
    /// changes, notes); log times are the controller's clock. Ctrl-C ends the recording and
    /// finishes the file.
    #[arg(long, value_name = "FILE.mcap")]
    output: PathBuf,
    /// How long to record (s).
    #[arg(allow_hyphen_values = true, long, value_name = "S", default_value_t = 10.0)]
    seconds: f64,
    #[command(flatten)]
    record_opts: crate::recording::RecordOpts,
}

/// A link and, with `--simulate`, the simulated controller behind it. The link is declared
/// first so that it is dropped (outputs off) while the controller still runs.
struct Session {
    link: Link,
    _simulated: Option<SimulatedController>,
}

impl Session {
    fn open(args: &HwArgs) -> Result<Self> {
        let mut config =
            LinkConfig { baud_rate: args.baud, allow_emulated: args.allow_emulated, ..LinkConfig::default() };
        if args.inject.as_deref() == Some("lost-host") {
            // No heartbeats while waiting: the controller's 500 ms watchdog must trip.
            config.heartbeat_interval = Duration::from_secs(3600);
        }
        let session = if args.simulate {
            let mut sim = SimulatedController::spawn().context("starting the simulated controller")?;
            let port = sim.take_port().context("simulated controller has no port")?;
            config.allow_emulated = true;
            let link = Link::connect(port, config).context("handshake with the simulated controller")?;
            Self { link, _simulated: Some(sim) }
        } else {
            let port = args.port.as_deref().unwrap_or_default();
            let link = Link::open(port, config)
                .map_err(lib_error)
                .with_context(|| format!("connecting to the controller on {port}"))?;
            Self { link, _simulated: None }
        };
        let i = session.link.info();
        eprintln!(
            "controller: {} ({}), firmware {}.{}.{}, protocol {}",
            match i.board {
                reconf_hw::protocol::Board::Stm32f405 => "STM32F405 board",
                reconf_hw::protocol::Board::Emulated => "emulator build",
            },
            if args.simulate { "simulated on this host".to_string() } else { args.port.clone().unwrap_or_default() },
            i.firmware_version[0],
            i.firmware_version[1],
            i.firmware_version[2],
            i.protocol_version
        );
        Ok(session)
    }

    fn close(self) -> Result<()> {
        let Session { link, _simulated } = self;
        link.close().context("turning every output off")
    }
}

fn seconds(s: f64, what: &str) -> Result<Duration> {
    if !(0.0..=24.0 * 3600.0).contains(&s) {
        return Err(errors::invalid(format!(
            "{what} must be between 0 and 86400 s, got {}",
            reconf_bistable::units::Readable(s)
        )));
    }
    Ok(Duration::from_secs_f64(s))
}

/// Runs `reconf-cli hw …`.
pub fn run(args: HwArgs) -> Result<()> {
    validate(&args)?;
    let injection = args.inject.as_deref().map(|t| parse_injection(t, &args.command)).transpose()?;
    let mut session = Session::open(&args)?;
    let result = prepare(&args, injection, &mut session.link).and_then(|()| dispatch(&args, &mut session.link));
    // An injected fault must show: watch a little longer after the command.
    let result = match (result, injection) {
        (Ok(()), Some(_)) => watch_for_fault(&mut session.link, Duration::from_secs(2)),
        (r, _) => r,
    };
    let closed = session.close();
    result.and(closed)
}

/// `--zero-here` and `--inject`, before the command.
fn prepare(args: &HwArgs, injection: Option<Injection>, link: &mut Link) -> Result<()> {
    if args.zero_here {
        for channel in 0..N_MOTORS as u8 {
            link.zero_here(channel).map_err(lib_error)?;
        }
    }
    if let Some(Injection::Plant(fault)) = injection {
        link.inject_fault(fault).map_err(lib_error)?;
    }
    Ok(())
}

/// Listens for `duration` (heartbeats unless they are switched off); a latched fault is an
/// error naming it.
fn watch_for_fault(link: &mut Link, duration: Duration) -> Result<()> {
    let r = link.wait_for("a fault", duration, |_| false);
    match r {
        Err(HwError::WaitTimeout { .. }) => Err(anyhow::anyhow!(
            "the injected fault did not trip within {} s of the command (nothing latched)",
            duration.as_secs()
        )),
        Err(e) => Err(lib_error(e)),
        Ok(_) => Ok(()),
    }
}

fn validate(args: &HwArgs) -> Result<()> {
    if args.inject.is_some() && !args.simulate {
        return Err(errors::invalid("--inject needs --simulate (a real board has no plant to inject into)"));
    }
    match &args.command {
        HwCommand::Pull(p) => {
            if usize::from(p.motor) >= N_MOTORS {
                return Err(errors::invalid(format!("--motor must be 0..{}, got {}", N_MOTORS - 1, p.motor)));
            }
            if !p.to_mm.is_finite() || !p.speed_mm_s.is_finite() || p.speed_mm_s <= 0.0 {
                return Err(errors::invalid("--to-mm must be finite and --speed-mm-s positive"));
            }
            seconds(p.hold_s, "--hold-s")?;
        }
        HwCommand::Heat(h) => {
            if usize::from(h.heater) >= N_HEATERS {
                return Err(errors::invalid(format!("--heater must be 0..{}, got {}", N_HEATERS - 1, h.heater)));
            }
            if h.mode == HeatMode::Hold && h.seconds.is_none() {
                return Err(errors::invalid("heat hold needs --seconds"));
            }
            if let Some(s) = h.seconds {
                seconds(s, "--seconds")?;
            }
        }
        HwCommand::Gait(g) => {
            if g.cycles == 0 {
                return Err(errors::invalid("--cycles must be at least 1"));
            }
        }
        HwCommand::TuneBistable(t) => {
            seconds(t.heat_s, "--heat-s")?;
            seconds(t.hold_s, "--hold-s")?;
        }
        HwCommand::Record(r) => {
            seconds(r.seconds, "--seconds")?;
        }
        HwCommand::Zero(z) => {
            if let Some(m) = z.motor
                && usize::from(m) >= N_MOTORS
            {
                return Err(errors::invalid(format!("--motor must be 0..{}, got {m}", N_MOTORS - 1)));
            }
        }
        HwCommand::Ping | HwCommand::Status | HwCommand::Arm => {}
    }
    Ok(())
}

fn dispatch(args: &HwArgs, link: &mut Link) -> Result<()> {
    let format = args.format;
    match &args.command {
        HwCommand::Ping => ping(link, format),
        HwCommand::Status => {
            let status = link.status().map_err(lib_error)?;
            print_status(&status, format)
        }
        HwCommand::Arm => {
            link.arm().map_err(lib_error)?;
            let status = link.status().map_err(lib_error)?;
            print_status(&status, format)
        }
        HwCommand::Zero(z) => {
            let channels: Vec<u8> = match z.motor {
                Some(m) => vec![m],
                None => (0..N_MOTORS as u8).collect(),
            };
            for &c in &channels {
                link.zero_here(c).map_err(lib_error)?;
            }
            let status = link.status().map_err(lib_error)?;
            print_value(&json!({"zeroed": channels, "homed_mask": status.telemetry.homed_mask}), format)
        }
        HwCommand::Pull(p) => pull(link, p, format),
        HwCommand::Heat(h) => heat(link, h, format),
        HwCommand::Gait(g) => gait(link, g, format),
        HwCommand::TuneBistable(t) => tune(link, t, format),
        HwCommand::Record(r) => record(link, r, format),
    }
}

fn info_json(info: &DeviceInfo) -> Value {
    json!({
        "protocol_version": info.protocol_version,
        "firmware_version": format!("{}.{}.{}", info.firmware_version[0], info.firmware_version[1], info.firmware_version[2]),
        "board": format!("{:?}", info.board),
        "n_motors": info.n_motors,
        "n_heaters": info.n_heaters,
        "control_period_ms": f64::from(info.control_period_us) / 1000.0,
        "watchdog_timeout_ms": info.watchdog_timeout_ms,
        "max_lease_ms": info.max_lease_ms,
    })
}

fn print_value(value: &Value, format: Format) -> Result<()> {
    match format {
        Format::Json => output::print(&format!("{value}\n")),
        Format::Csv => {
            let Value::Object(map) = value else { return output::print(&format!("{value}\n")) };
            let header: Vec<&str> = map.keys().map(String::as_str).collect();
            let row: Vec<String> = map.values().map(csv_cell).collect();
            output::print(&format!("{}\n{}\n", header.join(","), row.join(",")))
        }
        Format::Table => {
            let Value::Object(map) = value else { return output::print(&format!("{value}\n")) };
            let width = map.keys().map(String::len).max().unwrap_or(0);
            let mut s = String::new();
            for (k, v) in map {
                let shown = match v {
                    Value::String(t) => t.clone(),
                    other => other.to_string(),
                };
                s.push_str(&format!("{k:<width$}  {shown}\n"));
            }
            output::print(&s)
        }
    }
}

fn csv_cell(v: &Value) -> String {
    let text = match v {
        Value::String(t) => t.clone(),
        other => other.to_string(),
    };
    if text.contains([',', '"', '\n']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text }
}

fn ping(link: &mut Link, format: Format) -> Result<()> {
    let started = Instant::now();
    link.heartbeat().map_err(lib_error)?;
    let rtt_ms = started.elapsed().as_secs_f64() * 1000.0;
    let mut v = info_json(&link.info());
    v["round_trip_ms"] = json!((rtt_ms * 1000.0).round() / 1000.0);
    print_value(&v, format)
}

fn status_json(status: &Status) -> Value {
    let t = &status.telemetry;
    json!({
        "armed": t.armed,
        "fault": t.fault.map_or(Value::Null, |f| json!(f.to_string())),
        "sequencer": format!("{:?}", t.sequencer),
        "uptime_s": f64::from(t.uptime_ms) / 1000.0,
        "host_silence_ms": status.host_silence_ms,
        "motors_mm": t.motors.iter().map(|m| (f64::from(m.position_m) * 1e4).round() / 10.0).collect::<Vec<_>>(),
        "motor_states": t.motors.iter().map(|m| format!("{:?}", m.state)).collect::<Vec<_>>(),
        "heater_states": t.heaters.iter().map(|h| format!("{:?}", h.state)).collect::<Vec<_>>(),
        "heater_duties": t.heaters.iter().map(|h| h.duty).collect::<Vec<_>>(),
        "rx_frames": t.rx_frames,
        "rx_bad_frames": t.rx_bad_frames,
        "rx_dropped_bytes": t.rx_dropped_bytes,
        "loop_overruns": t.loop_overruns,
        "homed": (0..N_MOTORS).map(|i| t.homed_mask & (1 << i) != 0).collect::<Vec<_>>(),
    })
}

fn print_status(status: &Status, format: Format) -> Result<()> {
    print_value(&status_json(status), format)
}

fn pull(link: &mut Link, p: &PullArgs, format: Format) -> Result<()> {
    link.arm().map_err(lib_error)?;
    let (to_m, speed_m_s) = (mm_to_m(p.to_mm) as f32, mm_to_m(p.speed_mm_s) as f32);
    let from_m = link.latest_telemetry().map_or(0.0, |t| t.motors[usize::from(p.motor)].position_m);
    link.move_tendon(p.motor, to_m, speed_m_s).map_err(lib_error)?;
    let planned_s = f64::from((to_m - from_m).abs() / speed_m_s);
    let started = Instant::now();
    let t = link.wait_motor_settled(p.motor, Duration::from_secs_f64(planned_s + 5.0)).map_err(lib_error)?;
    let took_s = started.elapsed().as_secs_f64();
    if p.hold_s > 0.0 {
        link.pump_for(Duration::from_secs_f64(p.hold_s)).map_err(lib_error)?;
    }
    let m = t.motors[usize::from(p.motor)];
    print_value(
        &json!({
            "motor": p.motor,
            "target_mm": p.to_mm,
            "position_mm": (f64::from(m.position_m) * 1e4).round() / 10.0,
            "state": format!("{:?}", m.state),
            "took_s": (took_s * 100.0).round() / 100.0,
        }),
        format,
    )
}

fn heat(link: &mut Link, h: &HeatArgs, format: Format) -> Result<()> {
    let (mode, default_s) = match h.mode {
        HeatMode::Off => {
            link.set_heater(h.heater, HeaterMode::Off, Duration::ZERO).map_err(lib_error)?;
            return print_value(&json!({"heater": h.heater, "mode": "off"}), format);
        }
        HeatMode::Soften => (HeaterMode::Soften, 20.0),
        HeatMode::Hold => (HeaterMode::Hold, 0.0),
    };
    link.arm().map_err(lib_error)?;
    let duration = seconds(h.seconds.unwrap_or(default_s), "--seconds")?;
    let mut last: Option<Telemetry> = None;
    let mut max_temperature_c: Option<f32> = None;
    link.heat_for(h.heater, mode, duration, |t| {
        let ht = t.heaters[usize::from(h.heater)];
        if let Some(c) = ht.temperature_c {
            max_temperature_c = Some(max_temperature_c.map_or(c, |m| m.max(c)));
        }
        last = Some(*t);
    })
    .map_err(lib_error)?;
    let ht = last.map(|t| t.heaters[usize::from(h.heater)]);
    print_value(
        &json!({
            "heater": h.heater,
            "mode": format!("{:?}", h.mode).to_lowercase(),
            "seconds": duration.as_secs_f64(),
            "energy_j": ht.map(|x| (f64::from(x.phase_energy_j) * 100.0).round() / 100.0),
            "on_s": ht.map(|x| (f64::from(x.phase_on_s) * 100.0).round() / 100.0),
            "max_temperature_c": max_temperature_c,
        }),
        format,
    )
}

fn gait(link: &mut Link, g: &GaitArgs, format: Format) -> Result<()> {
    use reconf_robot::gait::{default_body_displacement_m, default_displacement_m, default_speed_m_s};
    let gait = g.gait.gait();
    // The board runs the gaits with the settings the simulation was calibrated with.
    let d_mm = g.displacement_mm.unwrap_or(m_to_mm(default_displacement_m(gait)));
    let body_mm = g.body_displacement_mm.unwrap_or(m_to_mm(default_body_displacement_m(gait)));
    let v = g.speed_mm_s.unwrap_or(m_to_mm(default_speed_m_s(gait)));
    link.arm().map_err(lib_error)?;
    link.start_gait(reconf_protocol::GaitParams {
        gait,
        cycles: g.cycles,
        displacement_m: mm_to_m(d_mm) as f32,
        body_displacement_m: mm_to_m(body_mm) as f32,
        speed_m_s: mm_to_m(v) as f32,
        legs: g.legs.mask(),
    })
    .map_err(lib_error)?;
    let cycle_s = f64::from(reconf_hw::gait_cycle_s(gait));
    let started = Instant::now();
    let end =
        link.wait_sequence_done(Duration::from_secs_f64(cycle_s * f64::from(g.cycles) + 10.0)).map_err(lib_error)?;
    let took = started.elapsed().as_secs_f64();
    let fault = link.latest_telemetry().and_then(|t| t.fault);
    if end != SequencerState::Finished {
        bail!("gait ended as {end:?} (fault: {fault:?})");
    }
    print_value(
        &json!({
            "gait": format!("{:?}", g.gait).to_lowercase(),
            "cycles": g.cycles,
            "displacement_mm": d_mm,
            "body_displacement_mm": body_mm,
            "speed_mm_s": v,
            "legs": format!("{:?}", g.legs).to_lowercase(),
            "took_s": (took * 100.0).round() / 100.0,
        }),
        format,
    )
}

/// Reads the tuning (`theta_in`, `L_c`) from `inverse-el --format json` output.
fn tuning_from_inverse_json(text: &str, index: usize) -> Result<(f64, f64)> {
    let v: Value = serde_json::from_str(text).map_err(|e| errors::invalid(format!("not JSON: {e}")))?;
    if v.get("feasible") == Some(&Value::Bool(false)) {
        return Err(errors::infeasible("inverse-el found no feasible tuning for that target: nothing to apply"));
    }
    let solutions = v
        .get("solutions")
        .and_then(Value::as_array)
        .ok_or_else(|| errors::invalid("expected an object with a \"solutions\" list (inverse-el --format json)"))?;
    let s = solutions
        .get(index)
        .ok_or_else(|| errors::invalid(format!("--solution {index}: only {} solution(s)", solutions.len())))?;
    let theta_in_deg = s
        .get("theta_in_deg")
        .and_then(Value::as_f64)
        .ok_or_else(|| errors::invalid("solution has no numeric theta_in_deg"))?;
    let lc_mm = s
        .get("lc_mm")
        .and_then(Value::as_f64)
        .ok_or_else(|| errors::invalid("solution has no numeric lc_mm (a released cable cannot be set by M3)"))?;
    Ok((theta_in_deg, lc_mm))
}

fn tune(link: &mut Link, t: &TuneArgs, format: Format) -> Result<()> {
    let text = errors::read_input(&t.input, "inverse-el output")?;
    let (theta_in_deg, lc_mm) = tuning_from_inverse_json(&text, t.solution)?;
    let params = TuneParams {
        theta_in_rad: deg_to_rad(theta_in_deg) as f32,
        lc_m: mm_to_m(lc_mm) as f32,
        heater_channel: t.heater,
        heat_s: t.heat_s as f32,
        hold_s: t.hold_s as f32,
    };
    link.arm().map_err(lib_error)?;
    link.tune_bistable(params).map_err(lib_error)?;
    eprintln!(
        "tuning theta_in = {theta_in_deg:.2} deg, L_c = {lc_mm:.2} mm: heat {:.0} s, hold {:.0} s",
        t.heat_s, t.hold_s
    );
    let started = Instant::now();
    let budget = Duration::from_secs_f64(t.heat_s + t.hold_s + 60.0);
    let mut last_step = None;
    let end = loop {
        let tel = link
            .wait_for(
                "the next tuning step",
                budget.saturating_sub(started.elapsed()),
                |tel| !matches!(tel.sequencer, SequencerState::Tuning(step) if Some(step) == last_step),
            )
            .map_err(lib_error)?;
        match tel.sequencer {
            SequencerState::Tuning(step) => {
                eprintln!("{:>7.1} s  {step:?}", started.elapsed().as_secs_f64());
                last_step = Some(step);
            }
            other => break (other, tel),
        }
    };
    let (state, tel) = end;
    if state != SequencerState::Finished {
        bail!("tuning ended as {state:?} (fault: {:?})", tel.fault);
    }
    print_value(
        &json!({
            "theta_in_deg": theta_in_deg,
            "lc_mm": lc_mm,
            "m3_mm": (f64::from(tel.motors[2].position_m) * 1e4).round() / 10.0,
            "took_s": (started.elapsed().as_secs_f64() * 10.0).round() / 10.0,
            "result": "finished",
        }),
        format,
    )
}

fn record(link: &mut Link, r: &RecordArgs, format: Format) -> Result<()> {
    use reconf_record::foxglove::Level;
    let duration = seconds(r.seconds, "--seconds")?;
    let info = link.info();
    let mut metadata = std::collections::BTreeMap::new();
    for (k, v) in info_json(&info).as_object().into_iter().flatten() {
        metadata.insert(k.clone(), v.as_str().map_or_else(|| v.to_string(), str::to_string));
    }
    metadata.insert("source".into(), "reconf-cli hw record".into());
    crate::recording::catch_interrupt();
    let mut rec = reconf_record::TelemetryRecorder::create(&r.output, r.record_opts.options(), metadata)
        .map_err(|e| anyhow::Error::new(e).context(format!("recording to {}", r.output.display())))?;
    let started = Instant::now();
    let mut n = 0u64;
    let mut result = Ok(());
    let mut stopped = false;
    while started.elapsed() < duration {
        if crate::recording::interrupted() {
            stopped = true;
            break;
        }
        if let Err(e) = link.pump_for(Duration::from_millis(100)) {
            // Keep what arrived, say why it ended, and still finish the file.
            let _ = rec.note(Level::Error, &format!("link lost: {e}"));
            result = Err(lib_error(e));
            break;
        }
        let lost = link.lost_telemetry();
        for t in link.take_telemetry() {
            rec.record(&t, lost).map_err(lib_error)?;
            n += 1;
        }
    }
    if stopped {
        rec.note(Level::Warning, "stopped by Ctrl-C").map_err(lib_error)?;
    }
    let summary = rec.finish().map_err(lib_error)?;
    result?;
    let printed = print_value(
        &json!({
            "file": r.output.display().to_string(),
            "messages": n,
            "lost": link.lost_telemetry(),
            "seconds": (started.elapsed().as_secs_f64() * 10.0).round() / 10.0,
            "bytes": summary.bytes,
            "stopped_by_user": stopped,
        }),
        format,
    );
    if stopped {
        printed?;
        return Err(errors::interrupted_error());
    }
    printed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sim_args(command: HwCommand) -> HwArgs {
        HwArgs {
            port: None,
            simulate: true,
            baud: 115_200,
            format: Format::Json,
            allow_emulated: false,
            zero_here: true,
            inject: None,
            command,
        }
    }

    #[test]
    fn reads_inverse_el_json() {
        let text = r#"{"feasible":true,"target":{},"solutions":[{"theta_in_deg":-57.39,"lc_mm":27.11,"class":"SB"}]}"#;
        assert_eq!(tuning_from_inverse_json(text, 0).expect("ok"), (-57.39, 27.11));
        assert!(tuning_from_inverse_json(text, 1).is_err());
        let infeasible = r#"{"feasible":false,"solutions":[]}"#;
        let e = tuning_from_inverse_json(infeasible, 0).expect_err("infeasible");
        assert!(e.to_string().contains("no feasible"));
        let slack = r#"{"feasible":true,"solutions":[{"theta_in_deg":-62.2,"lc_mm":null}]}"#;
        assert!(tuning_from_inverse_json(slack, 0).is_err());
        assert!(tuning_from_inverse_json("[1,2]", 0).is_err());
        assert!(tuning_from_inverse_json("not json", 0).is_err());
    }

    #[test]
    fn bad_arguments_are_refused_before_connecting() {
        let bad = [
            HwCommand::Pull(PullArgs { motor: 9, to_mm: 1.0, speed_mm_s: 1.0, hold_s: 0.0 }),
            HwCommand::Pull(PullArgs { motor: 0, to_mm: f64::NAN, speed_mm_s: 1.0, hold_s: 0.0 }),
            HwCommand::Heat(HeatArgs { mode: HeatMode::Hold, heater: 0, seconds: None }),
            HwCommand::Heat(HeatArgs { mode: HeatMode::Soften, heater: 7, seconds: Some(1.0) }),
            HwCommand::Gait(GaitArgs {
                gait: GaitArg::Walk,
                cycles: 0,
                displacement_mm: None,
                body_displacement_mm: None,
                speed_mm_s: None,
                legs: LegSet::All,
            }),
        ];
        for command in bad {
            assert!(validate(&sim_args(command)).is_err());
        }
    }

    #[test]
    fn pull_heat_and_gait_on_the_simulated_controller() {
        run(sim_args(HwCommand::Pull(PullArgs { motor: 1, to_mm: 6.0, speed_mm_s: 18.6, hold_s: 0.0 })))
            .unwrap_or_else(|e| panic!("pull: {e:#}"));
        run(sim_args(HwCommand::Heat(HeatArgs { mode: HeatMode::Soften, heater: 0, seconds: Some(0.5) })))
            .unwrap_or_else(|e| panic!("heat: {e:#}"));
        run(sim_args(HwCommand::Gait(GaitArgs {
            gait: GaitArg::Crawl,
            cycles: 1,
            displacement_mm: Some(10.0),
            body_displacement_mm: None,
            speed_mm_s: None,
            legs: LegSet::Left,
        })))
        .unwrap_or_else(|e| panic!("gait: {e:#}"));
        // A target past the tendon's travel is refused by the controller: exit code 2.
        let e = run(sim_args(HwCommand::Pull(PullArgs { motor: 0, to_mm: 500.0, speed_mm_s: 10.0, hold_s: 0.0 })))
            .expect_err("out of range");
        assert_eq!(errors::exit_code(&e), crate::errors::exit::INVALID_INPUT);
    }

    #[test]
    fn tune_bistable_runs_the_procedure_from_inverse_el_output() {
        let dir = std::env::temp_dir().join(format!("reconf-hw-tune-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let input = dir.join("inverse.json");
        std::fs::write(&input, r#"{"feasible":true,"solutions":[{"theta_in_deg":-30.0,"lc_mm":25.0}]}"#)
            .expect("write");
        run(sim_args(HwCommand::TuneBistable(TuneArgs {
            input: input.clone(),
            solution: 0,
            heater: SMB_HEATER,
            heat_s: 1.0,
            hold_s: 0.5,
        })))
        .unwrap_or_else(|e| panic!("tuning finishes: {e:#}"));
        let output = dir.join("telemetry.mcap");
        let record_opts = crate::recording::RecordOpts { compression: crate::recording::CompressionArg::Zstd };
        run(sim_args(HwCommand::Record(RecordArgs { output: output.clone(), seconds: 0.5, record_opts })))
            .unwrap_or_else(|e| panic!("record: {e:#}"));
        let info = reconf_record::inspect::info(&output).expect("a valid recording");
        assert!(info.complete);
        let count = |topic: &str| info.channels.iter().find(|c| c.topic == topic).map_or(0, |c| c.messages);
        // 50 ms telemetry for 0.5 s: about 10 reports, each on three topics.
        assert!(count("/hw/motors") >= 5, "{info:?}");
        assert_eq!(count("/hw/motors"), count("/hw/heaters"));
        assert_eq!(count("/hw/motors"), count("/hw/status"));
        let mut csv = Vec::new();
        reconf_record::inspect::export_csv(&output, "/hw/status", &mut csv).expect("export");
        let csv = String::from_utf8(csv).expect("utf-8");
        let header = csv.lines().next().expect("header");
        assert!(header.starts_with("log_time_s,t_s,seq,uptime_ms,armed"), "{header}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
