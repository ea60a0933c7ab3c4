//! `simulate`: the rapier physics simulation of a three-tendon stack (section 4.3).
//! Millimetres at this edge; the simulator is SI.

use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use reconf_origami::ModuleGeometry;
use reconf_origami::chain::compose_chain;
use reconf_record::foxglove::Level;
use reconf_record::{RunInfo, RunRecorder};
use reconf_sim::config::{PHYSICS_DT_S, STEPS_PER_CONTROL};
use reconf_sim::schedule::{Observation, Ramp, RandomWalk, RunReport, RunSettings, Schedule, Script, run_observed};
use reconf_sim::{Payload, Routing, Sim, SimConfig, SimState};
use reconf_units::{m_to_mm, mm_to_m};
use serde_json::{Value, json};

use crate::errors::{interrupted_error, invalid, lib_error, read_input};
use crate::origami::{StackArgs, TendonKind, module_json};
use crate::output::{Format, print, r6, round};
use crate::recording::{catch_interrupt, interrupted, report_recording};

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
        Row {
            t_s: s.time_s,
            command_mm: s.command_m.map(m_to_mm),
            achieved_mm: sim.displacement_m().map(m_to_mm),
            ee_mm: end_effector_mm(s),
            ee_speed_mm_s: m_to_mm(s.end_effector_velocity_m_s.norm()),
            tensions_n: s.tensions_n,
            energy_j: s.energy_j,
            contacts: s.contacts,
        }
    }

    fn json(&self) -> Value {
        let r = r6;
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

/// The end effector's position, mm.
fn end_effector_mm(state: &SimState) -> [f64; 3] {
    [0, 1, 2].map(|k| m_to_mm(state.end_effector_m[k]))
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
    let central = args.tendons == TendonKind::Center;
    let (stiffness, soft) = check_flags(&args, modules.len(), central)?;
    let mut schedule = schedule(&args, central)?;
    let config = sim_config(&args, &modules, central)?;
    if let Some(path) = &args.export_mjcf {
        let xml = reconf_sim::mjcf::mjcf(&config, &stiffness, &reconf_sim::mjcf::MjcfOptions::default())
            .map_err(lib_error)?;
        std::fs::write(path, xml).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut sim = Sim::new(config).map_err(lib_error)?;
    sim.reset(&stiffness).map_err(lib_error)?;
    for (j, s) in soft.iter().enumerate() {
        sim.set_rigid(j / 3, j % 3, !s).map_err(lib_error)?;
    }
    // Checked before a recording is opened (the run checks it again).
    schedule.validate(&sim.command_limit()).map_err(lib_error)?;
    let mut recorder = match &args.record {
        Some(path) => Some(start_recording(path, &args, &modules, &stiffness, central)?),
        None => None,
    };
    let (rows, report) = run(&mut sim, &mut schedule, &args, &mut recorder)?;
    let state = sim.state();
    if let Some(mut r) = recorder {
        let [x, y, z] = end_effector_mm(state);
        let note = format!("finished at t = {:.1} s, end effector ({x:.3}, {y:.3}, {z:.3}) mm", state.time_s);
        r.log(state.time_s, Level::Info, "simulate", &note).map_err(lib_error)?;
        report_recording(&r.finish().map_err(lib_error)?);
    }
    if let Some(p) = &args.plot {
        plot(p, &rows, &modules, state)?;
    }
    print(&render(&args, &rows, &modules, state, report.settled)?)?;
    if report.stopped {
        return Err(interrupted_error());
    }
    Ok(())
}

/// Checks the flags that need the number of modules; the SVJ stiffness (3 per module) and
/// which SVJs are soft.
fn check_flags(args: &SimulateArgs, n: usize, central: bool) -> Result<(Vec<f64>, Vec<bool>)> {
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
    Ok((stiffness, soft))
}

/// The command schedule the flags give: `--script`, `--random-seed` or a ramp to
/// `--tendon-mm` (checked by [`check_flags`]: one of them is given).
fn schedule(args: &SimulateArgs, central: bool) -> Result<Schedule> {
    if let Some(path) = &args.script {
        let text = read_input(path, "script")?;
        let script = Script::parse(&text).map_err(lib_error).with_context(|| path.display().to_string())?;
        return Ok(Schedule::Script(script));
    }
    if let Some(seed) = args.random_seed {
        return Ok(Schedule::RandomWalk(RandomWalk::new(seed)));
    }
    let d = &args.tendon_mm;
    let goal_mm = if central { [d[0], 0.0, 0.0] } else { [d[0], d[1], d[2]] };
    Ok(Schedule::Ramp(Ramp::new(goal_mm.map(mm_to_m))))
}

/// The simulation the flags and the stack file describe.
fn sim_config(args: &SimulateArgs, modules: &[ModuleGeometry], central: bool) -> Result<SimConfig> {
    let mut config = SimConfig::new(modules.to_vec());
    for (k, (plate, link)) in args.stack.masses()?.into_iter().enumerate().take(modules.len()) {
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
    Ok(config)
}

/// Runs the schedule: a row per control step (and the start), each recorded; Ctrl-C while
/// recording stops the run. A failed step is logged to the recording, which is finished,
/// before its error is returned.
fn run(
    sim: &mut Sim,
    schedule: &mut Schedule,
    args: &SimulateArgs,
    recorder: &mut Option<RunRecorder>,
) -> Result<(Vec<Row>, RunReport)> {
    let mut rows: Vec<Row> = Vec::with_capacity(args.steps + 1);
    let mut record_failure: Option<anyhow::Error> = None;
    let settings = RunSettings { steps: args.steps, settle: args.settle };
    let result = run_observed(sim, schedule, &settings, &mut |seen, sim| {
        rows.push(Row::of(sim));
        let Some(r) = recorder.as_mut() else { return ControlFlow::Continue(()) };
        record(r, seen, sim).unwrap_or_else(|e| {
            record_failure = Some(e);
            ControlFlow::Break(())
        })
    });
    if let Some(e) = record_failure {
        return Err(e);
    }
    match result {
        Ok(report) => Ok((rows, report)),
        Err(e) => {
            // The recording keeps the run up to the failure, and says what failed.
            if let Some(mut r) = recorder.take() {
                let _ = r.log(sim.state().time_s, Level::Error, "simulate", &e.to_string());
                let _ = r.finish();
            }
            Err(lib_error(e))
        }
    }
}

/// Records what the run shows; `Break` on Ctrl-C after a control step.
fn record(r: &mut RunRecorder, seen: Observation, sim: &Sim) -> Result<ControlFlow<()>> {
    r.record_sim(sim).map_err(lib_error)?;
    let t_s = sim.state().time_s;
    match seen {
        Observation::Step(_) if interrupted() => {
            r.log(t_s, Level::Warning, "simulate", "stopped by Ctrl-C").map_err(lib_error)?;
            return Ok(ControlFlow::Break(()));
        }
        Observation::Settled(settled) => {
            let note = if settled { "settled" } else { "did not settle within the step budget" };
            r.log(t_s, Level::Info, "simulate", note).map_err(lib_error)?;
        }
        _ => {}
    }
    Ok(ControlFlow::Continue(()))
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
    let stack_file = recorded_stack_file(args, modules)?;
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
    r.log(0.0, Level::Info, "simulate", &note).map_err(lib_error)?;
    Ok(r)
}

/// The stack file a recording keeps (its name and text): the one given, or the stack the
/// flags built written as one.
fn recorded_stack_file(args: &SimulateArgs, modules: &[ModuleGeometry]) -> Result<(String, Vec<u8>)> {
    if let Some(p) = &args.stack.stack {
        let text = read_input(p, "stack file")?;
        let name = p.file_name().map_or("stack.toml".into(), |n| n.to_string_lossy().into_owned());
        return Ok((name, text.into_bytes()));
    }
    let preset = format!("{:?}", args.stack.preset).to_lowercase();
    let mut text = format!("# The stack that reconf-cli simulate built from its flags.\npreset = \"{preset}\"\n");
    for g in modules {
        let c = format!("{:?}", g.chirality()).to_uppercase();
        writeln!(text, "\n[[modules]]\nchirality = \"{c}\"\nk_tube_nm_per_rad = {}", g.tube_stiffness())?;
    }
    Ok(("stack.toml".to_string(), text.into_bytes()))
}

/// The run's final state as JSON (`final`).
fn final_json(state: &SimState, modules: &[ModuleGeometry], settled: bool) -> Value {
    let results = compose_chain(modules, &state.shapes);
    json!({
        "end_effector_mm": end_effector_mm(state).map(r6),
        "diagonals_mm": state.modules.iter().flat_map(|m| m.diagonals_m.map(|b| r6(m_to_mm(b)))).collect::<Vec<_>>(),
        "svj_angles_rad": state.modules.iter().flat_map(|m| m.svj_angles_rad.map(r6)).collect::<Vec<_>>(),
        "tensions_n": state.tensions_n.map(r6),
        "energy_j": round(state.energy_j, 9),
        "settled": settled,
        "link_drift_mm": m_to_mm(state.link_drift_m),
        "modules": results.iter().map(module_json).collect::<Vec<_>>(),
    })
}

/// The output in `--format`.
fn render(
    args: &SimulateArgs,
    rows: &[Row],
    modules: &[ModuleGeometry],
    state: &SimState,
    settled: bool,
) -> Result<String> {
    let mut out = String::new();
    match args.format {
        Format::Json => {
            let steps: Vec<Value> = rows.iter().map(Row::json).collect();
            let doc = json!({ "steps": steps, "final": final_json(state, modules, settled) });
            out = serde_json::to_string_pretty(&doc)?;
            out.push('\n');
        }
        Format::Csv => {
            out.push_str(CSV_HEADER);
            out.push('\n');
            for r in rows {
                let v = r.json();
                let cells: Vec<String> = CSV_HEADER.split(',').map(|k| v[k].to_string()).collect();
                out.push_str(&cells.join(","));
                out.push('\n');
            }
        }
        Format::Table => {
            let settle_note = match (args.settle, settled) {
                (false, _) => "",
                (true, true) => ", settled",
                (true, false) => ", NOT settled within --steps",
            };
            table(&mut out, rows, state, settle_note)?;
        }
    }
    Ok(out)
}

/// The table: a line per row, then the final state.
fn table(out: &mut String, rows: &[Row], state: &SimState, settle_note: &str) -> std::fmt::Result {
    writeln!(
        out,
        "{:>7} {:>23} {:>23} {:>29} {:>9} {:>23}",
        "t_s", "command_mm", "achieved_mm", "end_effector_mm", "mm/s", "tension_n"
    )?;
    for r in rows {
        let ([c1, c2, c3], [a1, a2, a3], [x, y, z], [t1, t2, t3]) =
            (r.command_mm, r.achieved_mm, r.ee_mm, r.tensions_n);
        writeln!(
            out,
            "{:>7.2} {c1:>7.3} {c2:>7.3} {c3:>7.3} {a1:>7.3} {a2:>7.3} {a3:>7.3} {x:>9.3} {y:>9.3} {z:>9.3} {:>9.3} \
             {t1:>7.2} {t2:>7.2} {t3:>7.2}",
            r.t_s, r.ee_speed_mm_s
        )?;
    }
    let [x, y, z] = end_effector_mm(state);
    writeln!(
        out,
        "final: end effector ({x:.3}, {y:.3}, {z:.3}) mm, elastic energy {:.6} J{settle_note}",
        state.energy_j
    )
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
        let ee = end_effector_mm(state);
        crate::stack_plot::draw_stack_on(&lower, modules, &state.shapes, ee)?;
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
