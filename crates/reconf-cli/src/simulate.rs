//! `simulate`: the rapier physics simulation of a three-tendon stack (section 4.3).
//! Millimetres at this edge; the simulator is SI.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use reconf_origami::ModuleGeometry;
use reconf_origami::chain::compose_chain;
use reconf_origami::geometry::MM;
use reconf_sim::config::{PHYSICS_DT_S, STEPS_PER_CONTROL};
use reconf_sim::{Payload, Routing, Sim, SimConfig, SimError, SimState};
use serde_json::{Value, json};

use reconf_record::foxglove::Level;
use reconf_record::{RunInfo, RunRecorder};

use crate::origami::{StackArgs, TendonKind, module_json};
use crate::output::{Format, invalid, print};
use crate::recording::{catch_interrupt, interrupted, record_error};

/// Gravity switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Gravity along -z (9.81 m/s^2).
    On,
    /// No gravity.
    Off,
}

/// `simulate`: step the physics model of a stack under tendon commands.
///
/// Stack files take per-module `plate_mass_kg` and `link_mass_kg` (defaults 0.02 kg and
/// 0.002 kg) and `[[obstacles]]` (plane, box). Time: physics step 0.01 s, control step 0.1 s.
#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub stack: StackArgs,
    /// Tendon routing: three zigzag tendons (section 4.2.1) or the central tendon of chapter 2
    /// with binary SVJs (`--soft`).
    #[arg(long, value_enum, default_value = "three")]
    pub tendons: TendonKind,
    /// Central tendon: which SVJs are soft, 3 per module (1 = soft, 0 = rigid at its rest
    /// length); default all soft.
    #[arg(long, value_delimiter = ',', value_name = "0|1,...")]
    pub soft: Vec<u8>,
    /// SVJ stiffness S, 3 per module (or one for all), N·m/rad; default 1 each.
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "S1,...")]
    pub stiffness: Vec<f64>,
    /// Control steps to run (0.1 s each); with `--settle`, the most to wait for rest.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// CSV `t_s,d1_mm,d2_mm,d3_mm` of commanded tendon displacements (pull, mm; 0 = rest
    /// length), each row held until the next.
    #[arg(long, value_name = "FILE.csv", conflicts_with_all = ["random_seed", "tendon_mm"])]
    pub script: Option<PathBuf>,
    /// Random commands: each control step moves each displacement by a uniform step in
    /// [-1, 1] mm, clipped to the reachable range (the thesis's action).
    #[arg(long, value_name = "SEED", conflicts_with = "tendon_mm")]
    pub random_seed: Option<u64>,
    /// Hold these displacements D1,D2,D3 (mm; one value for the central tendon), reached at
    /// 1 mm per control step from rest.
    #[arg(allow_hyphen_values = true, long, value_delimiter = ',', value_name = "D1,D2,D3")]
    pub tendon_mm: Vec<f64>,
    /// With `--tendon-mm`: run until the stack is at rest (plates slower than 0.01 mm/s,
    /// tensions steady, taut tendons within 0.1 um of their commands) and print that state.
    #[arg(long, requires = "tendon_mm")]
    pub settle: bool,
    /// The thesis's payload on the top plate: 0.2 kg cylinder, radius 15 mm, height 3 mm.
    #[arg(long)]
    pub payload: bool,
    /// Gravity along -z.
    #[arg(long, value_enum, default_value = "on")]
    pub gravity: OnOff,
    /// A ground plane at z = 0 (the base's bottom surface).
    #[arg(long)]
    pub ground: bool,
    /// Friction coefficient of every contact.
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.5)]
    pub friction: f64,
    /// Tendon force limit (the motor's capacity), N.
    #[arg(allow_hyphen_values = true, long, default_value_t = 400.0, value_name = "N")]
    pub max_tension_n: f64,
    /// Output format: one row per control step (table, csv) or `{"steps", "final"}` (json).
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Also write the same stack (geometry, masses, stiffness, payload, gravity) as a MuJoCo
    /// MJCF model, the thesis's kind of model (section 4.3), for side-by-side runs.
    #[arg(long, value_name = "FILE.xml")]
    pub export_mjcf: Option<PathBuf>,
    /// Plot the end-effector track (x-z, x-y) and the tensions against time (.svg or .png).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Record the run (every control step: plate frames, a 3D scene, tendons, diagonals and
    /// SVJ angles, energies, contacts, notes) to an MCAP file for Foxglove. Log times are the
    /// simulation clock from 0. Ctrl-C stops the run and finishes the file.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub record_opts: crate::recording::RecordOpts,
}

/// One printed row (one control step).
struct Row {
    t_s: f64,
    command_mm: [f64; 3],
    achieved_mm: [f64; 3],
    ee_mm: [f64; 3],
    ee_speed_mm_s: f64,
    tensions_n: [f64; 3],
    energy_j: f64,
    contacts: usize,
}

impl Row {
    fn of(sim: &Sim) -> Row {
        let s = sim.state();
        let d = sim.displacement_m();
        Row {
            t_s: s.time_s,
            command_mm: s.command_m.map(|v| v / MM),
            achieved_mm: d.map(|v| v / MM),
            ee_mm: [0, 1, 2].map(|k| s.end_effector_m[k] / MM),
            ee_speed_mm_s: s.end_effector_velocity_m_s.norm() / MM,
            tensions_n: s.tensions_n,
            energy_j: s.energy_j,
            contacts: s.contacts,
        }
    }

    fn json(&self) -> Value {
        let r = |v: f64| (v * 1e6).round() / 1e6;
        json!({
            "t_s": r(self.t_s),
            "d1_mm": r(self.command_mm[0]), "d2_mm": r(self.command_mm[1]), "d3_mm": r(self.command_mm[2]),
            "l1_mm": r(self.achieved_mm[0]), "l2_mm": r(self.achieved_mm[1]), "l3_mm": r(self.achieved_mm[2]),
            "ee_x_mm": r(self.ee_mm[0]), "ee_y_mm": r(self.ee_mm[1]), "ee_z_mm": r(self.ee_mm[2]),
            "ee_speed_mm_s": r(self.ee_speed_mm_s),
            "tension1_n": r(self.tensions_n[0]), "tension2_n": r(self.tensions_n[1]), "tension3_n": r(self.tensions_n[2]),
            "energy_j": r(self.energy_j),
            "contacts": self.contacts,
        })
    }
}

const CSV_HEADER: &str = "t_s,d1_mm,d2_mm,d3_mm,l1_mm,l2_mm,l3_mm,ee_x_mm,ee_y_mm,ee_z_mm,ee_speed_mm_s,tension1_n,tension2_n,tension3_n,energy_j,contacts";

/// A command schedule: `(t_s, d_mm)` rows held until the next.
fn read_script(path: &Path) -> Result<Vec<(f64, [f64; 3])>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading script {}", path.display()))
        .map_err(|e| invalid(format!("{e:#}")))?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || (n == 0 && line.starts_with("t_s")) {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| invalid(format!("{}:{}: {e} (expected t_s,d1_mm,d2_mm,d3_mm)", path.display(), n + 1)))?;
        if v.len() != 4 || v.iter().any(|x| !x.is_finite()) {
            return Err(invalid(format!(
                "{}:{}: expected 4 finite numbers t_s,d1_mm,d2_mm,d3_mm",
                path.display(),
                n + 1
            )));
        }
        if let Some((t, _)) = rows.last()
            && v[0] < *t
        {
            return Err(invalid(format!("{}:{}: times must not decrease", path.display(), n + 1)));
        }
        rows.push((v[0], [v[1], v[2], v[3]]));
    }
    if rows.is_empty() {
        return Err(invalid(format!("{}: no command rows", path.display())));
    }
    Ok(rows)
}

/// xorshift64*: a reproducible command sequence from `--random-seed`.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn sim_error(e: SimError) -> anyhow::Error {
    match e {
        SimError::InvalidParameter(_) => invalid(e.to_string()),
        SimError::Origami(o) => crate::origami::lib_error(o),
        other => anyhow::Error::new(other),
    }
}

fn check_command(d_mm: &[f64; 3], limit_m: &[f64; 3]) -> Result<()> {
    for i in 0..3 {
        if !(d_mm[i].is_finite() && d_mm[i] >= 0.0 && d_mm[i] * MM <= limit_m[i] + 1e-12) {
            return Err(invalid(format!(
                "tendon {} displacement {} mm is outside [0, {:.3}] mm (0 = rest length; the most is every \
                 diagonal of its side folded, or every module flat for the central tendon)",
                i + 1,
                d_mm[i],
                limit_m[i] / MM
            )));
        }
    }
    Ok(())
}

/// Opens the recording: run metadata, the stack file (or the stack the flags built, as a
/// stack file), and a note with the settings.
fn start_recording(
    path: &Path,
    args: &SimulateArgs,
    modules: &[ModuleGeometry],
    stiffness: &[f64],
    central: bool,
) -> Result<RunRecorder> {
    catch_interrupt();
    let stack_file = match &args.stack.stack {
        Some(p) => {
            let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
            let name = p.file_name().map_or("stack.toml".into(), |n| n.to_string_lossy().into_owned());
            (name, bytes)
        }
        None => {
            let preset = format!("{:?}", args.stack.preset).to_lowercase();
            let mut text =
                format!("# The stack that reconf-cli simulate built from its flags.\npreset = \"{preset}\"\n");
            for g in modules {
                let c = format!("{:?}", g.chirality()).to_uppercase();
                text.push_str(&format!(
                    "\n[[modules]]\nchirality = \"{c}\"\nk_tube_nm_per_rad = {}\n",
                    g.tube_stiffness()
                ));
            }
            ("stack.toml".to_string(), text.into_bytes())
        }
    };
    let mut metadata = std::collections::BTreeMap::new();
    let list = |v: &[f64]| v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(",");
    metadata.insert("stiffness_nm_per_rad".into(), list(stiffness));
    metadata.insert("gravity".into(), format!("{:?}", args.gravity).to_lowercase());
    metadata.insert("payload".into(), args.payload.to_string());
    metadata.insert("ground".into(), args.ground.to_string());
    metadata.insert("friction".into(), args.friction.to_string());
    metadata.insert("max_tension_n".into(), args.max_tension_n.to_string());
    metadata.insert("physics_dt_s".into(), PHYSICS_DT_S.to_string());
    metadata.insert("control_dt_s".into(), (PHYSICS_DT_S * STEPS_PER_CONTROL as f64).to_string());
    metadata.insert("recorded_every".into(), "control step".into());
    let info = RunInfo { source: "reconf-cli simulate".into(), metadata, stack_file: Some(stack_file) };
    let mut r = RunRecorder::create(path, args.record_opts.options(), modules, central, false, &info)
        .map_err(|e| anyhow::Error::new(e).context(format!("recording to {}", path.display())))?;
    let commands = if let Some(p) = &args.script {
        format!("script {}", p.display())
    } else if let Some(seed) = args.random_seed {
        format!("random commands, seed {seed}")
    } else {
        format!("hold {:?} mm", args.tendon_mm)
    };
    let note = format!(
        "{} modules, {} tendons, {commands}, {} control steps",
        modules.len(),
        if central { "central" } else { "three" },
        args.steps
    );
    r.log(0.0, Level::Info, "simulate", &note).map_err(record_error)?;
    Ok(r)
}

/// `simulate`.
pub fn simulate(mut args: SimulateArgs) -> Result<()> {
    if let Some(p) = &args.plot {
        crate::plot::check_path(p)?;
    }
    if args.stack.stack.is_none() && args.stack.modules.is_none() && args.stack.chirality.is_empty() {
        args.stack.modules = Some(2);
    }
    let modules = args.stack.build()?;
    let n = modules.len();
    let stiffness: Vec<f64> = match args.stiffness.len() {
        0 => vec![1.0; 3 * n],
        1 => vec![args.stiffness[0]; 3 * n],
        l if l == 3 * n => args.stiffness.clone(),
        l => return Err(invalid(format!("--stiffness needs 1 or {} entries (3 per module, N·m/rad), got {l}", 3 * n))),
    };
    if args.steps == 0 {
        return Err(invalid("--steps must be at least 1"));
    }
    if args.script.is_none() && args.random_seed.is_none() && args.tendon_mm.is_empty() {
        return Err(invalid("give the commands: --script FILE.csv, --random-seed SEED or --tendon-mm D1,D2,D3"));
    }
    let central = args.tendons == TendonKind::Center;
    let want = if central { 1 } else { 3 };
    if !args.tendon_mm.is_empty() && args.tendon_mm.len() != want {
        return Err(invalid(format!("--tendon-mm needs {want} displacement(s), got {}", args.tendon_mm.len())));
    }
    if !central && !args.soft.is_empty() {
        return Err(invalid("--soft is for --tendons center (three tendons take --stiffness)"));
    }
    let soft: Vec<bool> = match args.soft.len() {
        0 => vec![true; 3 * n],
        l if l == 3 * n && args.soft.iter().all(|s| *s <= 1) => args.soft.iter().map(|s| *s == 1).collect(),
        l => return Err(invalid(format!("--soft needs {} entries of 0 (rigid) or 1 (soft), got {l}", 3 * n))),
    };
    let script = args.script.as_deref().map(read_script).transpose()?;
    let mut config = SimConfig::new(modules.clone());
    for (k, (plate, link)) in args.stack.masses()?.into_iter().enumerate().take(n) {
        if let Some(m) = plate {
            config.masses[k].plate_mass_kg = m;
        }
        if let Some(m) = link {
            config.masses[k].link_mass_kg = m;
        }
    }
    config.routing = if central { Routing::Central } else { Routing::ThreeTendons };
    config.gravity = args.gravity == OnOff::On;
    config.payload = args.payload.then_some(Payload::THESIS);
    config.ground = args.ground;
    config.friction = args.friction;
    config.tendon.max_tension_n = args.max_tension_n;
    config.obstacles = args.stack.obstacles()?;
    if let Some(path) = &args.export_mjcf {
        let xml = reconf_sim::mjcf::mjcf(&config, &stiffness, &reconf_sim::mjcf::MjcfOptions::default())
            .map_err(sim_error)?;
        std::fs::write(path, xml).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut sim = Sim::new(config).map_err(sim_error)?;
    sim.reset(&stiffness).map_err(sim_error)?;
    for (j, s) in soft.iter().enumerate() {
        sim.set_rigid(j / 3, j % 3, !s).map_err(sim_error)?;
    }
    let limit = sim.command_limit();
    if let Some(rows) = &script {
        for (_, d) in rows {
            check_command(d, &limit)?;
        }
    }
    let hold: Option<[f64; 3]> = if args.tendon_mm.is_empty() {
        None
    } else {
        let d = if central {
            [args.tendon_mm[0], 0.0, 0.0]
        } else {
            [args.tendon_mm[0], args.tendon_mm[1], args.tendon_mm[2]]
        };
        check_command(&d, &limit)?;
        Some(d)
    };
    let mut rng = args.random_seed.map(|s| Rng(s.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1));
    let mut recorder = match &args.record {
        Some(path) => Some(start_recording(path, &args, &modules, &stiffness, central)?),
        None => None,
    };
    if let Some(r) = recorder.as_mut() {
        r.record_sim(&sim).map_err(record_error)?;
    }
    let mut rows: Vec<Row> = Vec::with_capacity(args.steps + 1);
    rows.push(Row::of(&sim));
    let mut stopped_by_user = false;
    let mut command = [0.0; 3];
    let mut settled = false;
    let control_dt = PHYSICS_DT_S * STEPS_PER_CONTROL as f64;
    for step in 0..args.steps {
        let t = step as f64 * control_dt;
        if let Some(script) = &script {
            if let Some((_, d)) = script.iter().rev().find(|(ts, _)| *ts <= t + 1e-9) {
                command = d.map(|v| v * MM);
            }
        } else if let Some(rng) = rng.as_mut() {
            for i in 0..3 {
                command[i] = (command[i] + (2.0 * rng.uniform() - 1.0) * MM).clamp(0.0, limit[i]);
            }
        } else if let Some(d) = hold {
            for i in 0..3 {
                let goal = d[i] * MM;
                command[i] += (goal - command[i]).clamp(-MM, MM);
            }
        }
        sim.set_command(command).map_err(sim_error)?;
        if let Err(e) = sim.control_step() {
            // The recording keeps the run up to the failure, and says what failed.
            if let Some(mut r) = recorder.take() {
                let _ = r.log(sim.state().time_s, Level::Error, "simulate", &e.to_string());
                let _ = r.finish();
            }
            return Err(sim_error(e));
        }
        rows.push(Row::of(&sim));
        if let Some(r) = recorder.as_mut() {
            r.record_sim(&sim).map_err(record_error)?;
            if interrupted() {
                stopped_by_user = true;
                r.log(sim.state().time_s, Level::Warning, "simulate", "stopped by Ctrl-C").map_err(record_error)?;
                break;
            }
        }
        if args.settle
            && let Some(d) = hold
            && command.iter().zip(d).all(|(c, g)| (c - g * MM).abs() < 1e-12)
        {
            settled = sim.settle(args.steps - step - 1).map_err(sim_error)?;
            rows.push(Row::of(&sim));
            if let Some(r) = recorder.as_mut() {
                r.record_sim(&sim).map_err(record_error)?;
                let note = if settled { "settled" } else { "did not settle within the step budget" };
                r.log(sim.state().time_s, Level::Info, "simulate", note).map_err(record_error)?;
            }
            break;
        }
    }
    let state = sim.state();
    if let Some(mut r) = recorder.take() {
        let note = format!(
            "finished at t = {:.1} s, end effector ({:.3}, {:.3}, {:.3}) mm",
            state.time_s,
            state.end_effector_m[0] / MM,
            state.end_effector_m[1] / MM,
            state.end_effector_m[2] / MM
        );
        r.log(state.time_s, Level::Info, "simulate", &note).map_err(record_error)?;
        let summary = r.finish().map_err(record_error)?;
        eprintln!("recorded {} messages to {} ({} bytes)", summary.messages, summary.path.display(), summary.bytes);
    }
    if let Some(p) = &args.plot {
        plot(p, &rows, &modules, state)?;
    }
    let results = compose_chain(&modules, &state.shapes);
    let ee_mm: [f64; 3] = [0, 1, 2].map(|k| (state.end_effector_m[k] / MM * 1e6).round() / 1e6);
    let tensions: [f64; 3] = state.tensions_n.map(|t| (t * 1e6).round() / 1e6);
    let final_json = json!({
        "end_effector_mm": ee_mm,
        "diagonals_mm": state.modules.iter().flat_map(|m| m.diagonals_m.map(|b| (b / MM * 1e6).round() / 1e6)).collect::<Vec<_>>(),
        "svj_angles_rad": state.modules.iter().flat_map(|m| m.svj_angles_rad.map(|a| (a * 1e6).round() / 1e6)).collect::<Vec<_>>(),
        "tensions_n": tensions,
        "energy_j": (state.energy_j * 1e9).round() / 1e9,
        "settled": settled,
        "link_drift_mm": state.link_drift_m / MM,
        "modules": results.iter().map(module_json).collect::<Vec<_>>(),
    });
    let mut out = String::new();
    match args.format {
        Format::Json => {
            let doc = json!({ "steps": rows.iter().map(Row::json).collect::<Vec<_>>(), "final": final_json });
            out = serde_json::to_string_pretty(&doc)?;
            out.push('\n');
        }
        Format::Csv => {
            out.push_str(CSV_HEADER);
            out.push('\n');
            for r in &rows {
                let v = r.json();
                let cells: Vec<String> = CSV_HEADER.split(',').map(|k| v[k].to_string()).collect();
                out.push_str(&cells.join(","));
                out.push('\n');
            }
        }
        Format::Table => {
            writeln!(
                out,
                "{:>7} {:>23} {:>23} {:>29} {:>9} {:>23}",
                "t_s", "command_mm", "achieved_mm", "end_effector_mm", "mm/s", "tension_n"
            )?;
            for r in &rows {
                writeln!(
                    out,
                    "{:>7.2} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>7.2} {:>7.2} {:>7.2}",
                    r.t_s,
                    r.command_mm[0],
                    r.command_mm[1],
                    r.command_mm[2],
                    r.achieved_mm[0],
                    r.achieved_mm[1],
                    r.achieved_mm[2],
                    r.ee_mm[0],
                    r.ee_mm[1],
                    r.ee_mm[2],
                    r.ee_speed_mm_s,
                    r.tensions_n[0],
                    r.tensions_n[1],
                    r.tensions_n[2]
                )?;
            }
            let e = state.end_effector_m / MM;
            writeln!(
                out,
                "final: end effector ({:.3}, {:.3}, {:.3}) mm, elastic energy {:.6} J{}",
                e.x,
                e.y,
                e.z,
                state.energy_j,
                if args.settle { if settled { ", settled" } else { ", NOT settled within --steps" } } else { "" }
            )?;
        }
    }
    print(&out)?;
    if stopped_by_user {
        return Err(crate::output::interrupted_error());
    }
    Ok(())
}

/// Top: the end-effector track (front and top views) and the tensions against time; bottom:
/// the final shape of the stack.
fn plot(path: &Path, rows: &[Row], modules: &[ModuleGeometry], state: &SimState) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting failed: {e}");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (upper, lower) = root.split_vertically(420);
        let ee = [0, 1, 2].map(|k| state.end_effector_m[k] / MM);
        crate::origami::draw_stack_on(&lower, modules, &state.shapes, ee)?;
        let panels = upper.split_evenly((1, 3));
        let span = |f: &dyn Fn(&Row) -> f64| {
            let lo = rows.iter().map(f).fold(f64::INFINITY, f64::min);
            let hi = rows.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
            let pad = ((hi - lo) * 0.1).max(1.0);
            (lo - pad)..(hi + pad)
        };
        for (p, (title, xa, ya, xf, yf)) in panels.iter().zip([
            ("end effector, front (x-z)", "x (mm)", "z (mm)", 0usize, 2usize),
            ("end effector, top (x-y)", "x (mm)", "y (mm)", 0, 1),
        ]) {
            let mut chart = ChartBuilder::on(p)
                .caption(title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(span(&|r: &Row| r.ee_mm[xf]), span(&|r: &Row| r.ee_mm[yf]))
                .map_err(|e| err(&e))?;
            chart.configure_mesh().x_desc(xa).y_desc(ya).draw().map_err(|e| err(&e))?;
            chart
                .draw_series(LineSeries::new(rows.iter().map(|r| (r.ee_mm[xf], r.ee_mm[yf])), &RED))
                .map_err(|e| err(&e))?;
            if let Some(last) = rows.last() {
                chart
                    .draw_series(std::iter::once(Circle::new((last.ee_mm[xf], last.ee_mm[yf]), 4, RED.filled())))
                    .map_err(|e| err(&e))?;
            }
        }
        let t_end = rows.last().map_or(1.0, |r| r.t_s.max(0.1));
        let t_max = rows.iter().flat_map(|r| r.tensions_n).fold(1.0_f64, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(&panels[2])
            .caption("tendon tensions", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, 0.0..t_max)
            .map_err(|e| err(&e))?;
        chart.configure_mesh().x_desc("t (s)").y_desc("tension (N)").draw().map_err(|e| err(&e))?;
        for (i, c) in [RED, BLUE, GREEN].iter().enumerate() {
            chart
                .draw_series(LineSeries::new(rows.iter().map(|r| (r.t_s, r.tensions_n[i])), c))
                .map_err(|e| err(&e))?
                .label(format!("tendon {}", i + 1))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c));
        }
        chart.configure_series_labels().border_style(BLACK).background_style(WHITE).draw().map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    crate::plot::save(path, &svg)
}
